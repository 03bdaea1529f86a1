//! The spherical harmonic transform on the grid of [`crate::s2_grid`] (eq.
//! harmonic_coeffs of the paper): `f_l^m = int_{S^2} f(w) conj(Y_l^m(w)) dw`,
//! exact for functions band-limited to `l < B`.
//!
//! Orthonormal harmonics with the Condon-Shortley phase, written through the
//! Wigner functions so that every part of the crate shares one convention:
//! `Y_l^m(theta, phi) = sqrt((2l+1)/4pi) d^l_{m0}(theta) e^{i m phi}`.
//! Coefficients are stored flat, `f_l^m` at index `l(l+1) + m` (`B^2` values).
//! Grids are real, so coefficients satisfy `f_l^-m = (-1)^m conj(f_l^m)`.

use std::f64::consts::PI;

use num_complex::Complex64;
use realfft::RealFftPlanner;

use crate::error::{Result, SpectralError};
use crate::s2_grid::{quadrature_weights, validate_bandwidth};
use crate::wigner::{self, pair_index};

/// Flat index of `f_l^m`.
pub fn coefficient_index(l: usize, m: i64) -> usize {
    ((l * (l + 1)) as i64 + m) as usize
}

/// The bandwidth `B` of a set of `B^2` coefficients.
pub fn bandwidth_of_coefficients(len: usize) -> Result<usize> {
    let bandwidth = (len as f64).sqrt().round() as usize;
    if bandwidth * bandwidth != len {
        return Err(SpectralError::ShapeMismatch {
            what: "harmonic coefficients",
            expected: "B^2 values for a power-of-two bandwidth B (4, 16, 64, ..., 16384)".into(),
            got: format!("{len} values"),
        });
    }
    validate_bandwidth(bandwidth)?;
    Ok(bandwidth)
}

/// Checks that `coefficients` (bandwidth `B`) are finite and describe a real
/// function, to a tolerance relative to their largest magnitude.
pub fn check_real_function(coefficients: &[Complex64]) -> Result<usize> {
    let bandwidth = bandwidth_of_coefficients(coefficients.len())?;
    if let Some(index) = coefficients
        .iter()
        .position(|c| !c.re.is_finite() || !c.im.is_finite())
    {
        return Err(SpectralError::NonFinite {
            what: "harmonic coefficients",
            index,
        });
    }
    let scale = coefficients.iter().map(|c| c.norm()).fold(0.0, f64::max);
    let tolerance = 1e-9 * scale.max(f64::MIN_POSITIVE);
    for l in 0..bandwidth {
        for m in 0..=l as i64 {
            let positive = coefficients[coefficient_index(l, m)];
            let negative = coefficients[coefficient_index(l, -m)];
            let mirror = positive.conj() * if m % 2 == 0 { 1.0 } else { -1.0 };
            let deviation = (negative - mirror).norm();
            if deviation > tolerance {
                return Err(SpectralError::NotRealFunction { l, m, deviation });
            }
        }
    }
    Ok(bandwidth)
}

/// `sqrt((2l+1) / 4pi)`, the factor between `Y_l^m` and `d^l_{m0}`.
fn harmonic_norm(l: usize) -> f64 {
    ((2 * l + 1) as f64 / (4.0 * PI)).sqrt()
}

/// Forward transform of a real grid `[j][k]` (`(2B)^2` values) into its `B^2`
/// harmonic coefficients.
pub fn forward(grid: &[f64], bandwidth: usize) -> Result<Vec<Complex64>> {
    validate_bandwidth(bandwidth)?;
    let n = 2 * bandwidth;
    if grid.len() != n * n {
        return Err(SpectralError::ShapeMismatch {
            what: "grid",
            expected: format!("({n}, {n}) values for bandwidth {bandwidth}"),
            got: format!("{} values", grid.len()),
        });
    }
    if let Some(index) = grid.iter().position(|v| !v.is_finite()) {
        return Err(SpectralError::NonFinite {
            what: "grid",
            index,
        });
    }
    let table = wigner::table(bandwidth)?;
    let weights = quadrature_weights(bandwidth);
    // Row spectra F_j(m) = sum_k f_jk e^{-i m phi_k} for m = 0..B, scaled by the
    // quadrature weight of the row and the longitude step 2pi / 2B.
    let fft = RealFftPlanner::<f64>::new().plan_fft_forward(n);
    let mut row = fft.make_input_vec();
    let mut spectrum = fft.make_output_vec();
    let mut weighted = vec![Complex64::new(0.0, 0.0); n * (bandwidth + 1)]; // [m][j]
    for j in 0..n {
        row.copy_from_slice(&grid[j * n..(j + 1) * n]);
        fft.process(&mut row, &mut spectrum)
            .expect("buffer sizes come from the plan");
        let scale = weights[j] * 2.0 * PI / n as f64;
        for m in 0..=bandwidth {
            weighted[m * n + j] = spectrum[m] * scale;
        }
    }
    let mut coefficients = vec![Complex64::new(0.0, 0.0); bandwidth * bandwidth];
    let chunk_len = table.chunk_len();
    let mut sums = vec![Complex64::new(0.0, 0.0); bandwidth];
    for m in 0..bandwidth {
        // f_l^m = N_l sum_j d^l_{m0}(theta_j) F_j(m), walking the table's beta chunks.
        let row_spectrum = &weighted[m * n..(m + 1) * n];
        let sums = &mut sums[..bandwidth - m];
        sums.fill(Complex64::new(0.0, 0.0));
        for (chunk, values) in row_spectrum.chunks_exact(chunk_len).enumerate() {
            let block = table.chunk_block(chunk, pair_index(m, 0));
            for (sum, d_row) in sums.iter_mut().zip(block.chunks_exact(chunk_len)) {
                *sum += values
                    .iter()
                    .zip(d_row)
                    .map(|(v, &d)| v * d)
                    .sum::<Complex64>();
            }
        }
        let sign = if m % 2 == 0 { 1.0 } else { -1.0 };
        for (offset, sum) in sums.iter().enumerate() {
            let l = m + offset;
            let coefficient = sum * harmonic_norm(l);
            coefficients[coefficient_index(l, m as i64)] = coefficient;
            coefficients[coefficient_index(l, -(m as i64))] = coefficient.conj() * sign;
        }
    }
    Ok(coefficients)
}

/// Inverse transform: the real grid `[j][k]` of `f(theta_j, phi_k) = sum f_l^m Y_l^m`.
/// The coefficients must describe a real function.
pub fn inverse(coefficients: &[Complex64]) -> Result<Vec<f64>> {
    let bandwidth = check_real_function(coefficients)?;
    let n = 2 * bandwidth;
    let table = wigner::table(bandwidth)?;
    let fft = RealFftPlanner::<f64>::new().plan_fft_inverse(n);
    let mut spectrum = fft.make_input_vec();
    let mut row = fft.make_output_vec();
    let mut grid = vec![0.0; n * n];
    for j in 0..n {
        spectrum.fill(Complex64::new(0.0, 0.0));
        for (m, bin) in spectrum.iter_mut().enumerate().take(bandwidth) {
            *bin = (m..bandwidth)
                .map(|l| {
                    coefficients[coefficient_index(l, m as i64)]
                        * (harmonic_norm(l) * table.value(l, m as i64, 0, j))
                })
                .sum();
        }
        // The m = 0 bin of a real function is real; drop rounding noise.
        spectrum[0].im = 0.0;
        fft.process(&mut spectrum, &mut row)
            .expect("buffer sizes come from the plan");
        grid[j * n..(j + 1) * n].copy_from_slice(&row);
    }
    Ok(grid)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Random coefficients of a real function band-limited to `bandwidth`.
    pub(crate) fn random_real_coefficients(bandwidth: usize, seed: u64) -> Vec<Complex64> {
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

    #[test]
    fn round_trip_and_parseval() {
        for bandwidth in [2, 4, 8, 32] {
            let coefficients = random_real_coefficients(bandwidth, 7);
            let grid = inverse(&coefficients).unwrap();
            let back = forward(&grid, bandwidth).unwrap();
            for (a, b) in coefficients.iter().zip(&back) {
                assert!((a - b).norm() < 1e-12, "B={bandwidth}");
            }
            // Parseval: int |f|^2 = sum |f_l^m|^2, the integral by the grid's quadrature.
            let weights = quadrature_weights(bandwidth);
            let n = 2 * bandwidth;
            let energy: f64 = (0..n)
                .map(|j| weights[j] * grid[j * n..(j + 1) * n].iter().map(|v| v * v).sum::<f64>())
                .sum::<f64>()
                * 2.0
                * PI
                / n as f64;
            let spectral: f64 = coefficients.iter().map(|c| c.norm_sqr()).sum();
            assert!((energy - spectral).abs() < 1e-11 * spectral);
        }
    }

    #[test]
    fn constant_function_has_only_the_monopole() {
        let bandwidth = 8;
        let grid = vec![1.0; 4 * bandwidth * bandwidth];
        let c = forward(&grid, bandwidth).unwrap();
        assert!((c[0].re - (4.0 * PI).sqrt()).abs() < 1e-13);
        assert!(c[1..].iter().all(|v| v.norm() < 1e-13));
    }

    #[test]
    fn rejects_bad_input() {
        assert!(forward(&[0.0; 10], 4).is_err());
        assert!(forward(&[f64::NAN; 64], 4).is_err());
        assert!(bandwidth_of_coefficients(15).is_err());
        assert!(bandwidth_of_coefficients(9).is_err());
        let mut c = random_real_coefficients(4, 1);
        c[coefficient_index(2, -1)] += Complex64::new(0.5, 0.0);
        assert!(matches!(
            inverse(&c),
            Err(SpectralError::NotRealFunction { l: 2, m: 1, .. })
        ));
    }
}
