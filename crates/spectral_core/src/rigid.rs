//! Rigid transforms as row-major 4x4 matrices and the small vector and
//! matrix arithmetic of the pose code (ICP, scoring, visibility).

use crate::error::{Result, SpectralError};

/// A rigid transform as a row-major 4x4 matrix, `[R t; 0 0 0 1]`.
pub type Transform = [[f64; 4]; 4];

/// Largest deviation of `R^T R` from the identity (and of the last row from
/// `0 0 0 1`) accepted for an input transform; within it the rotation is
/// re-orthonormalised.
pub const RIGID_TOLERANCE: f64 = 1e-6;

/// The rotation (re-orthonormalised) and translation of a rigid transform.
///
/// Errors: NaN or infinite entries; a last row other than `0 0 0 1`, a
/// rotation part off orthonormal, or a reflection (beyond [`RIGID_TOLERANCE`]).
pub fn rigid_parts(transform: &Transform, what: &'static str) -> Result<([[f64; 3]; 3], [f64; 3])> {
    if let Some(index) = transform.iter().flatten().position(|v| !v.is_finite()) {
        return Err(SpectralError::NonFinite { what, index });
    }
    let not_rigid = |detail: String| SpectralError::OutOfRange {
        what,
        accepted: "a rigid transform [R t; 0 0 0 1] with R orthonormal and det(R) = +1".into(),
        got: detail,
    };
    let last = transform[3];
    let last_dev = [last[0], last[1], last[2], last[3] - 1.0]
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    if last_dev > RIGID_TOLERANCE {
        return Err(not_rigid(format!("last row {last:?}")));
    }
    let r = [
        [transform[0][0], transform[0][1], transform[0][2]],
        [transform[1][0], transform[1][1], transform[1][2]],
        [transform[2][0], transform[2][1], transform[2][2]],
    ];
    let mut dev = 0.0f64;
    for i in 0..3 {
        for j in 0..3 {
            let rtr: f64 = (0..3).map(|k| r[k][i] * r[k][j]).sum();
            let want = if i == j { 1.0 } else { 0.0 };
            dev = dev.max((rtr - want).abs());
        }
    }
    if dev > RIGID_TOLERANCE {
        return Err(not_rigid(format!(
            "a rotation part with |R^T R - I| = {dev:.3e}"
        )));
    }
    if determinant(&r) < 0.0 {
        return Err(not_rigid("a reflection (det(R) < 0)".into()));
    }
    Ok((
        orthonormalise(r),
        [transform[0][3], transform[1][3], transform[2][3]],
    ))
}

/// `[R t; 0 0 0 1]`.
pub fn compose(rotation: &[[f64; 3]; 3], translation: [f64; 3]) -> Transform {
    let mut t = [[0.0; 4]; 4];
    for i in 0..3 {
        t[i][..3].copy_from_slice(&rotation[i]);
        t[i][3] = translation[i];
    }
    t[3][3] = 1.0;
    t
}

/// The rotation by angle `|w|` about `w / |w|` (Rodrigues' formula).
pub fn rodrigues(w: [f64; 3]) -> [[f64; 3]; 3] {
    let theta = norm(w);
    let k = [[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]];
    // R = I + a K + b K^2, with K = [w]x unnormalised.
    let (a, b) = if theta < 1e-8 {
        (1.0 - theta * theta / 6.0, 0.5 - theta * theta / 24.0)
    } else {
        (theta.sin() / theta, (1.0 - theta.cos()) / (theta * theta))
    };
    let k2 = mat_mul(&k, &k);
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let id = if i == j { 1.0 } else { 0.0 };
            r[i][j] = id + a * k[i][j] + b * k2[i][j];
        }
    }
    r
}

/// The nearest rotation by Gram-Schmidt on the rows (exact for a rotation up
/// to rounding).
pub(crate) fn orthonormalise(r: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let x = scale(r[0], 1.0 / norm(r[0]));
    let y = sub(r[1], scale(x, dot(x, r[1])));
    let y = scale(y, 1.0 / norm(y));
    let z = cross(x, y);
    [x, y, z]
}

pub(crate) fn centroid(points: &[[f64; 3]]) -> [f64; 3] {
    let sum = points.iter().fold([0.0; 3], |acc, p| add(acc, *p));
    scale(sum, 1.0 / points.len() as f64)
}

pub(crate) fn determinant(r: &[[f64; 3]; 3]) -> f64 {
    dot(r[0], cross(r[1], r[2]))
}

#[inline]
pub(crate) fn apply(r: &[[f64; 3]; 3], p: [f64; 3]) -> [f64; 3] {
    [dot(r[0], p), dot(r[1], p), dot(r[2], p)]
}

/// The transpose of `r`: the inverse of a rotation.
pub(crate) fn transpose(r: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|i| [r[0][i], r[1][i], r[2][i]])
}

pub(crate) fn mat_mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

#[inline]
pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
pub(crate) fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[inline]
pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
pub(crate) fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

#[inline]
pub(crate) fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}
