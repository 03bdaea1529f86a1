//! The fast SO(3) correlation against a brute-force evaluation of its integral.

mod common;

use common::{angles, direction, evaluate, random_real_coefficients, rotate_inverse};
use spectral_core::s2_grid::{phi, quadrature_weights, theta};
use spectral_core::sht;
use spectral_core::so3_correlation::so3_correlation;

/// `C(R) = int f(x) g(R^-1 x) dx` by the grid's quadrature, rotating `g` explicitly.
fn brute_force(
    f_grid: &[f64],
    g: &[num_complex::Complex64],
    bandwidth: usize,
    r: &[[f64; 3]; 3],
) -> f64 {
    let n = 2 * bandwidth;
    let weights = quadrature_weights(bandwidth);
    let mut total = 0.0;
    for j in 0..n {
        for k in 0..n {
            let x = direction(theta(j, bandwidth), phi(k, bandwidth));
            let (t, p) = angles(rotate_inverse(r, x));
            total += weights[j] * f_grid[j * n + k] * evaluate(g, bandwidth, t, p);
        }
    }
    total * 2.0 * std::f64::consts::PI / n as f64
}

#[test]
fn fast_correlation_equals_the_integral_on_the_whole_grid() {
    for bandwidth in [4, 8] {
        let f = random_real_coefficients(bandwidth, 11);
        let g = random_real_coefficients(bandwidth, 12);
        let f_grid = sht::inverse(&f).unwrap();
        let fast = so3_correlation(&f, &g).unwrap();
        let n = 2 * bandwidth;
        let scale = fast.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let mut worst = 0.0f64;
        for a in 0..n {
            for j in 0..n {
                for c in 0..n {
                    let exact = brute_force(&f_grid, &g, bandwidth, &fast.rotation(a, j, c));
                    worst = worst.max((fast.at(a, j, c) - exact).abs());
                }
            }
        }
        assert!(
            worst < 1e-9 * scale,
            "B={bandwidth}: worst error {worst:e}, scale {scale:e}"
        );
    }
}

#[test]
fn correlation_with_a_rotated_copy_peaks_at_that_rotation() {
    let bandwidth = 8;
    let n = 2 * bandwidth;
    let g = random_real_coefficients(bandwidth, 5);
    for (a0, j0, c0) in [(3, 5, 11), (0, 0, 7), (15, 9, 2), (8, 15, 0)] {
        let r0 = spectral_core::euler::zyz_to_matrix(
            spectral_core::euler::grid_alpha(a0, bandwidth),
            spectral_core::euler::grid_beta(j0, bandwidth),
            spectral_core::euler::grid_alpha(c0, bandwidth),
        );
        // f(x) = g(R0^-1 x), sampled on the grid and transformed.
        let mut f_grid = vec![0.0; n * n];
        for j in 0..n {
            for k in 0..n {
                let x = direction(theta(j, bandwidth), phi(k, bandwidth));
                let (t, p) = angles(rotate_inverse(&r0, x));
                f_grid[j * n + k] = evaluate(&g, bandwidth, t, p);
            }
        }
        let f = sht::forward(&f_grid, bandwidth).unwrap();
        let c = so3_correlation(&f, &g).unwrap();
        let best = (0..c.values.len())
            .max_by(|&x, &y| c.values[x].total_cmp(&c.values[y]))
            .unwrap();
        assert_eq!(best, (a0 * n + j0) * n + c0);
        // The peak is the energy of g: int g^2 = sum |g_l^m|^2.
        let energy: f64 = g.iter().map(|v| v.norm_sqr()).sum();
        assert!((c.values[best] - energy).abs() < 1e-10 * energy);
    }
}

#[test]
fn mismatched_or_non_real_coefficients_are_rejected() {
    let f = random_real_coefficients(8, 1);
    let g = random_real_coefficients(4, 2);
    assert!(so3_correlation(&f, &g).is_err());
    let mut bad = f.clone();
    bad[0].im = 1.0;
    assert!(so3_correlation(&bad, &f).is_err());
}
