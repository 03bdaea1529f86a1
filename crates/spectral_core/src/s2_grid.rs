//! The sampling grid of the sphere used throughout spectele (Driscoll and
//! Healy 1994, as in SOFT): for a bandwidth `B = 2^b`,
//! `theta_j = pi (2j + 1) / 4B` and `phi_k = pi k / B`, `0 <= j, k < 2B`.
//! Grids are stored row-major `[j][k]` (theta rows, phi columns).

use std::f64::consts::PI;

use crate::error::{Result, SpectralError};

/// Smallest bandwidth accepted (`B = 2^1`).
pub const MIN_BANDWIDTH: usize = 2;
/// Largest bandwidth accepted: the Wigner table of `B = 128` takes about 0.7 GB,
/// the next power of two would need more than ten times that.
pub const MAX_BANDWIDTH: usize = 128;

/// Checks that `bandwidth` is a power of two in `[MIN_BANDWIDTH, MAX_BANDWIDTH]`.
pub fn validate_bandwidth(bandwidth: usize) -> Result<()> {
    if !bandwidth.is_power_of_two() || !(MIN_BANDWIDTH..=MAX_BANDWIDTH).contains(&bandwidth) {
        return Err(SpectralError::InvalidBandwidth {
            got: bandwidth,
            min: MIN_BANDWIDTH,
            max: MAX_BANDWIDTH,
        });
    }
    Ok(())
}

/// Colatitude of grid row `j`: `pi (2j + 1) / 4B`.
pub fn theta(j: usize, bandwidth: usize) -> f64 {
    PI * (2 * j + 1) as f64 / (4 * bandwidth) as f64
}

/// Longitude of grid column `k`: `pi k / B`.
pub fn phi(k: usize, bandwidth: usize) -> f64 {
    PI * k as f64 / bandwidth as f64
}

/// Quadrature weights `w_j` of the grid rows: for every polynomial `p` in
/// `cos(theta)` of degree below `2B`, `sum_j w_j p(cos theta_j)` equals
/// `int_0^pi p(cos theta) sin(theta) dtheta` (Driscoll and Healy's weights).
/// Together with the uniform longitude sum (step `pi / B`) this integrates
/// products of two functions band-limited to `B` over the sphere exactly.
pub fn quadrature_weights(bandwidth: usize) -> Vec<f64> {
    let b = bandwidth as f64;
    (0..2 * bandwidth)
        .map(|j| {
            let t = theta(j, bandwidth);
            let series: f64 = (0..bandwidth)
                .map(|k| {
                    let odd = (2 * k + 1) as f64;
                    (odd * t).sin() / odd
                })
                .sum();
            (2.0 / b) * t.sin() * series
        })
        .collect()
}

/// Solid angle of the grid cell of row `j` (any column): the band between
/// colatitudes `pi j / 2B` and `pi (j + 1) / 2B`, one `2B`-th of it in longitude.
pub fn cell_area(j: usize, bandwidth: usize) -> f64 {
    let step = PI / (2 * bandwidth) as f64;
    let band = (j as f64 * step).cos() - ((j + 1) as f64 * step).cos();
    band * step * 2.0
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Legendre polynomial P_n(x) by the Bonnet recurrence.
    fn legendre(n: usize, x: f64) -> f64 {
        let (mut p0, mut p1) = (1.0, x);
        if n == 0 {
            return 1.0;
        }
        for k in 1..n {
            let k = k as f64;
            let p2 = ((2.0 * k + 1.0) * x * p1 - k * p0) / (k + 1.0);
            p0 = p1;
            p1 = p2;
        }
        p1
    }

    #[test]
    fn weights_integrate_polynomials_below_2b_exactly() {
        for bandwidth in [2, 4, 8, 32] {
            let w = quadrature_weights(bandwidth);
            for n in 0..2 * bandwidth {
                let sum: f64 = (0..2 * bandwidth)
                    .map(|j| w[j] * legendre(n, theta(j, bandwidth).cos()))
                    .sum();
                let exact = if n == 0 { 2.0 } else { 0.0 };
                assert!((sum - exact).abs() < 1e-13, "B={bandwidth} n={n}: {sum}");
            }
        }
    }

    #[test]
    fn cell_areas_cover_the_sphere() {
        let bandwidth = 16;
        let total: f64 = (0..2 * bandwidth)
            .map(|j| cell_area(j, bandwidth) * (2 * bandwidth) as f64)
            .sum();
        assert!((total - 4.0 * PI).abs() < 1e-12);
    }

    #[test]
    fn bandwidth_validation() {
        assert!(validate_bandwidth(32).is_ok());
        for bad in [0, 1, 3, 48, 256] {
            assert!(validate_bandwidth(bad).is_err(), "{bad}");
        }
    }
}
