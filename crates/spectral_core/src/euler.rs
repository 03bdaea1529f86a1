//! ZYZ Euler angles, `R = Rz(alpha) Ry(beta) Rz(gamma)`, and the SOFT grid of
//! SO(3) for a bandwidth `B`: `alpha_k = gamma_k = 2 pi k / 2B` and
//! `beta_j = pi (2j + 1) / 4B`, `0 <= j, k < 2B`.

use std::f64::consts::PI;

/// A rotation matrix, row-major (`m[row][column]`).
pub type Matrix3 = [[f64; 3]; 3];

/// Below this `sin(beta)` the first and last rotations share an axis and only
/// their sum (or difference) is defined; gamma is then set to zero.
const GIMBAL_EPS: f64 = 1e-12;

/// `Rz(alpha) Ry(beta) Rz(gamma)`.
pub fn zyz_to_matrix(alpha: f64, beta: f64, gamma: f64) -> Matrix3 {
    let (sa, ca) = alpha.sin_cos();
    let (sb, cb) = beta.sin_cos();
    let (sg, cg) = gamma.sin_cos();
    [
        [ca * cb * cg - sa * sg, -ca * cb * sg - sa * cg, ca * sb],
        [sa * cb * cg + ca * sg, -sa * cb * sg + ca * cg, sa * sb],
        [-sb * cg, sb * sg, cb],
    ]
}

/// The ZYZ angles of a rotation matrix: `alpha, gamma` in `[0, 2 pi)`,
/// `beta` in `[0, pi]`; at `beta = 0` or `pi`, `gamma = 0`.
pub fn matrix_to_zyz(r: &Matrix3) -> (f64, f64, f64) {
    // atan2 rather than acos keeps full precision near beta = 0 and pi.
    let beta = r[0][2].hypot(r[1][2]).atan2(r[2][2]);
    let (alpha, gamma) = if beta.sin() > GIMBAL_EPS {
        (r[1][2].atan2(r[0][2]), r[2][1].atan2(-r[2][0]))
    } else if r[2][2] > 0.0 {
        (r[1][0].atan2(r[0][0]), 0.0)
    } else {
        ((-r[1][0]).atan2(-r[0][0]), 0.0)
    };
    (wrap_angle(alpha), beta, wrap_angle(gamma))
}

/// An angle mapped into `[0, 2 pi)`.
pub fn wrap_angle(angle: f64) -> f64 {
    let wrapped = angle.rem_euclid(2.0 * PI);
    if wrapped >= 2.0 * PI {
        0.0
    } else {
        wrapped
    }
}

/// `alpha_k` (and `gamma_k`) of the SO(3) grid.
pub fn grid_alpha(k: usize, bandwidth: usize) -> f64 {
    2.0 * PI * k as f64 / (2 * bandwidth) as f64
}

/// `beta_j` of the SO(3) grid (the same colatitudes as the S^2 grid).
pub fn grid_beta(j: usize, bandwidth: usize) -> f64 {
    crate::s2_grid::theta(j, bandwidth)
}

/// Geodesic distance between two rotations: the angle of `A^T B`, in `[0, pi]`.
pub fn rotation_angle_between(a: &Matrix3, b: &Matrix3) -> f64 {
    let trace: f64 = (0..3)
        .map(|i| (0..3).map(|k| a[k][i] * b[k][i]).sum::<f64>())
        .sum();
    ((trace - 1.0) / 2.0).clamp(-1.0, 1.0).acos()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rz(t: f64) -> Matrix3 {
        let (s, c) = t.sin_cos();
        [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    }
    fn ry(t: f64) -> Matrix3 {
        let (s, c) = t.sin_cos();
        [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
    }
    fn mul(a: &Matrix3, b: &Matrix3) -> Matrix3 {
        let mut out = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                out[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
            }
        }
        out
    }

    #[test]
    fn matrix_is_the_product_of_elementary_rotations() {
        let (a, b, g) = (0.3, 1.2, -2.0);
        let want = mul(&mul(&rz(a), &ry(b)), &rz(g));
        let got = zyz_to_matrix(a, b, g);
        for i in 0..3 {
            for j in 0..3 {
                assert!((got[i][j] - want[i][j]).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn angles_round_trip_including_gimbal_lock() {
        for &(a, b, g) in &[
            (0.3, 1.2, 5.0),
            (6.0, 0.0, 0.0),
            (1.0, 0.0, 2.0),
            (1.0, PI, 2.0),
            (2.0, 3.0, 0.1),
        ] {
            let r = zyz_to_matrix(a, b, g);
            let (a2, b2, g2) = matrix_to_zyz(&r);
            assert!(rotation_angle_between(&r, &zyz_to_matrix(a2, b2, g2)) < 1e-7);
            assert!((0.0..2.0 * PI).contains(&a2) && (0.0..2.0 * PI).contains(&g2));
        }
    }
}
