//! Poses, twists and wrenches: the plain data that every stage of the loop
//! exchanges. A pose `T_a_b` is an `Isometry3` mapping frame b into frame a;
//! twists and wrenches are expressed in the world frame unless a name says
//! otherwise (linear part at the frame origin).

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::error::{HapticError, Result};

/// Largest deviation from orthonormality accepted in a rotation block.
pub const RIGID_TOLERANCE: f64 = 1e-6;

/// Linear and angular velocity (m/s, rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    pub linear: Vector3<f64>,
    pub angular: Vector3<f64>,
}

/// Force and torque (N, N m).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wrench {
    pub force: Vector3<f64>,
    pub torque: Vector3<f64>,
}

impl Twist {
    pub const ZERO: Twist = Twist {
        linear: Vector3::new(0.0, 0.0, 0.0),
        angular: Vector3::new(0.0, 0.0, 0.0),
    };

    pub fn new(linear: Vector3<f64>, angular: Vector3<f64>) -> Self {
        Self { linear, angular }
    }

    /// The same motion seen in a frame rotated by `rotation` (both parts rotated).
    pub fn rotated(&self, rotation: &UnitQuaternion<f64>) -> Twist {
        Twist::new(rotation * self.linear, rotation * self.angular)
    }

    pub fn is_finite(&self) -> bool {
        self.linear
            .iter()
            .chain(self.angular.iter())
            .all(|v| v.is_finite())
    }
}

impl Wrench {
    pub const ZERO: Wrench = Wrench {
        force: Vector3::new(0.0, 0.0, 0.0),
        torque: Vector3::new(0.0, 0.0, 0.0),
    };

    pub fn new(force: Vector3<f64>, torque: Vector3<f64>) -> Self {
        Self { force, torque }
    }

    /// The same wrench seen in a frame rotated by `rotation`.
    pub fn rotated(&self, rotation: &UnitQuaternion<f64>) -> Wrench {
        Wrench::new(rotation * self.force, rotation * self.torque)
    }

    /// Power delivered by this wrench on a body moving with `twist` (W).
    pub fn power(&self, twist: &Twist) -> f64 {
        self.force.dot(&twist.linear) + self.torque.dot(&twist.angular)
    }

    pub fn is_finite(&self) -> bool {
        self.force
            .iter()
            .chain(self.torque.iter())
            .all(|v| v.is_finite())
    }
}

impl std::ops::Add for Wrench {
    type Output = Wrench;
    fn add(self, other: Wrench) -> Wrench {
        Wrench::new(self.force + other.force, self.torque + other.torque)
    }
}

impl std::ops::Neg for Wrench {
    type Output = Wrench;
    fn neg(self) -> Wrench {
        Wrench::new(-self.force, -self.torque)
    }
}

/// Rotation vector (axis times angle, world frame, angle in [0, pi]) that
/// turns `current` into `target`: `exp(e) * current = target`.
pub fn rotation_error(target: &UnitQuaternion<f64>, current: &UnitQuaternion<f64>) -> Vector3<f64> {
    let mut delta = target * current.inverse();
    if delta.w < 0.0 {
        delta = UnitQuaternion::new_unchecked(-delta.into_inner());
    }
    delta.scaled_axis()
}

/// A row-major 4x4 homogeneous matrix as a rigid transform, after checking
/// that it is one (finite, orthonormal rotation with determinant +1, last row
/// 0 0 0 1). `what` and `index` name it in the error.
pub fn isometry_from_matrix(
    m: &[[f64; 4]; 4],
    what: &'static str,
    index: usize,
) -> Result<Isometry3<f64>> {
    if m.iter().flatten().any(|v| !v.is_finite()) {
        return Err(HapticError::NonFinite { what, index });
    }
    let r = Matrix3::new(
        m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2],
    );
    let orthonormality = (r.transpose() * r - Matrix3::identity()).abs().max();
    let last_row = (m[3][0].abs())
        .max(m[3][1].abs())
        .max(m[3][2].abs())
        .max((m[3][3] - 1.0).abs());
    let deviation = orthonormality.max(last_row);
    if deviation > RIGID_TOLERANCE || r.determinant() <= 0.0 {
        return Err(HapticError::NotRigid {
            what,
            index,
            deviation,
        });
    }
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Ok(Isometry3::from_parts(
        Translation3::new(m[0][3], m[1][3], m[2][3]),
        rotation,
    ))
}

/// A rigid transform as a row-major 4x4 homogeneous matrix.
pub fn matrix_from_isometry(pose: &Isometry3<f64>) -> [[f64; 4]; 4] {
    let h = pose.to_homogeneous();
    let mut m = [[0.0; 4]; 4];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = h[(i, j)];
        }
    }
    m
}

/// Poses from a flat row-major buffer of `n * 16` values (n stacked 4x4 matrices).
pub fn isometries_from_flat(flat: &[f64], what: &'static str) -> Result<Vec<Isometry3<f64>>> {
    if !flat.len().is_multiple_of(16) {
        return Err(HapticError::ShapeMismatch {
            what,
            expected: "(N, 4, 4)".into(),
            got: format!("{} values", flat.len()),
        });
    }
    flat.chunks_exact(16)
        .enumerate()
        .map(|(i, c)| {
            let mut m = [[0.0; 4]; 4];
            for (r, row) in m.iter_mut().enumerate() {
                row.copy_from_slice(&c[4 * r..4 * r + 4]);
            }
            isometry_from_matrix(&m, what, i)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matrix_round_trip() {
        let pose = Isometry3::new(Vector3::new(0.1, -0.2, 0.3), Vector3::new(0.4, 0.5, -0.6));
        let back = isometry_from_matrix(&matrix_from_isometry(&pose), "pose", 0).unwrap();
        assert!((back.to_homogeneous() - pose.to_homogeneous()).abs().max() < 1e-12);
    }

    #[test]
    fn rejects_non_rigid_and_non_finite() {
        let mut m = matrix_from_isometry(&Isometry3::identity());
        m[0][0] = 2.0;
        assert!(matches!(
            isometry_from_matrix(&m, "pose", 3),
            Err(HapticError::NotRigid { index: 3, .. })
        ));
        m[0][0] = -1.0; // a reflection: orthonormal but determinant -1
        assert!(isometry_from_matrix(&m, "pose", 0).is_err());
        m[0][0] = f64::NAN;
        assert!(matches!(
            isometry_from_matrix(&m, "pose", 0),
            Err(HapticError::NonFinite { .. })
        ));
    }

    #[test]
    fn rotation_error_turns_current_into_target() {
        let current = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -1.0, 2.0));
        let target = UnitQuaternion::from_scaled_axis(Vector3::new(-0.5, 0.2, 0.1));
        let e = rotation_error(&target, &current);
        assert!(e.norm() <= std::f64::consts::PI + 1e-12);
        let back = UnitQuaternion::from_scaled_axis(e) * current;
        assert!(back.angle_to(&target) < 1e-9);
    }
}
