//! Slow, independent reference evaluations for the integration tests: the
//! spherical harmonics by the textbook associated-Legendre recurrence, not by
//! the crate's Wigner functions.

use num_complex::Complex64;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spectral_core::sht::coefficient_index;

/// `sum_{l,m} c_l^m Y_l^m(theta, phi)` for a real function (returns the real part).
pub fn evaluate(coefficients: &[Complex64], bandwidth: usize, theta: f64, phi: f64) -> f64 {
    let x = theta.cos();
    let s = theta.sin();
    let mut total = 0.0;
    for m in 0..bandwidth {
        // P_m^m = (-1)^m (2m-1)!! s^m, then upward in l.
        let mut pmm = 1.0;
        for k in 1..=m {
            pmm *= -((2 * k - 1) as f64) * s;
        }
        let mut p_prev = 0.0;
        let mut p = pmm;
        for l in m..bandwidth {
            if l > m {
                let next = if l == m + 1 {
                    x * (2 * m + 1) as f64 * pmm
                } else {
                    ((2 * l - 1) as f64 * x * p - (l + m - 1) as f64 * p_prev) / (l - m) as f64
                };
                p_prev = p;
                p = next;
            }
            let ratio: f64 = ((l - m + 1)..=(l + m)).map(|k| k as f64).product();
            let norm = ((2 * l + 1) as f64 / (4.0 * std::f64::consts::PI) / ratio).sqrt();
            let y = Complex64::from_polar(norm * p, m as f64 * phi);
            let c = coefficients[coefficient_index(l, m as i64)];
            // c_l^m Y_l^m + c_l^-m Y_l^-m = 2 Re(c_l^m Y_l^m) for m > 0 (real function).
            let term = (c * y).re;
            total += if m == 0 { term } else { 2.0 * term };
        }
    }
    total
}

/// Random coefficients of a real function band-limited to `bandwidth`.
pub fn random_real_coefficients(bandwidth: usize, seed: u64) -> Vec<Complex64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut c = vec![Complex64::new(0.0, 0.0); bandwidth * bandwidth];
    for l in 0..bandwidth {
        c[coefficient_index(l, 0)] = Complex64::new(rng.gen_range(-1.0..1.0), 0.0);
        for m in 1..=l as i64 {
            let value = Complex64::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0));
            c[coefficient_index(l, m)] = value;
            c[coefficient_index(l, -m)] = value.conj() * if m % 2 == 0 { 1.0 } else { -1.0 };
        }
    }
    c
}

/// Unit vector of colatitude `theta` and longitude `phi`.
pub fn direction(theta: f64, phi: f64) -> [f64; 3] {
    [
        theta.sin() * phi.cos(),
        theta.sin() * phi.sin(),
        theta.cos(),
    ]
}

/// Colatitude and longitude of a unit vector (atan2 keeps full precision at the poles).
pub fn angles(v: [f64; 3]) -> (f64, f64) {
    (v[0].hypot(v[1]).atan2(v[2]), v[1].atan2(v[0]))
}

/// `R^T v`, the inverse rotation applied to `v`.
pub fn rotate_inverse(r: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    let mut out = [0.0; 3];
    for (i, o) in out.iter_mut().enumerate() {
        *o = (0..3).map(|k| r[k][i] * v[k]).sum();
    }
    out
}
