//! Force closure of a two-finger grasp (Nguyen 1988): two frictional point
//! contacts hold an object against any disturbance when the line through the
//! contacts lies inside both friction cones. With the parallel jaws the
//! squeezing force also acts along the closing axis, so that axis must lie in
//! the cones too.

use super::vec3::{dot, norm, scale, sub, Vec3};
use crate::error::{Result, SpectralError};

/// The friction cone of coefficient `mu`: forces within `atan(mu)` of the normal.
#[derive(Debug, Clone, Copy)]
pub struct FrictionCone {
    cos_half_angle: f64,
}

impl FrictionCone {
    /// Cone of the Coulomb coefficient `mu` (finite, > 0).
    pub fn new(mu: f64) -> Result<Self> {
        if !(mu.is_finite() && mu > 0.0) {
            return Err(SpectralError::OutOfRange {
                what: "friction coefficient",
                accepted: "a finite number > 0".into(),
                got: mu.to_string(),
            });
        }
        Ok(Self {
            cos_half_angle: 1.0 / (1.0 + mu * mu).sqrt(),
        })
    }

    /// Half-angle of the cone (radians).
    pub fn half_angle(&self) -> f64 {
        self.cos_half_angle.acos()
    }

    /// Whether unit vector `direction` lies within the cone around unit `axis`.
    #[inline]
    pub fn contains(&self, axis: Vec3, direction: Vec3) -> bool {
        dot(axis, direction) >= self.cos_half_angle
    }
}

/// Whether contacts `p0` (touched by finger 0 on `+closing`) and `p1` (by
/// finger 1) with outward unit normals `n0`, `n1` are in force closure for jaws
/// that close along unit `closing` (from finger 1 towards finger 0): the contact
/// line `u = (p0 - p1) / |p0 - p1|` must point out of the object at `p0` and
/// into it at `p1` within the cone, and so must the closing axis.
#[inline]
pub fn antipodal(
    cone: &FrictionCone,
    p0: Vec3,
    n0: Vec3,
    p1: Vec3,
    n1: Vec3,
    closing: Vec3,
) -> bool {
    let d = sub(p0, p1);
    let length = norm(d);
    if length <= 0.0 {
        return false;
    }
    let u = scale(d, 1.0 / length);
    let minus = |v: Vec3| [-v[0], -v[1], -v[2]];
    cone.contains(n0, u)
        && cone.contains(minus(n1), u)
        && cone.contains(n0, closing)
        && cone.contains(minus(n1), closing)
        && dot(u, closing) >= cone.cos_half_angle
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn opposite_faces_of_a_box_are_in_closure() {
        let cone = FrictionCone::new(0.5).unwrap();
        let y = [0.0, 1.0, 0.0];
        assert!(antipodal(
            &cone,
            [0.0, 0.02, 0.0],
            y,
            [0.003, -0.02, 0.001],
            [0.0, -1.0, 0.0],
            y
        ));
    }

    #[test]
    fn contact_line_outside_the_cone_fails() {
        let cone = FrictionCone::new(0.5).unwrap();
        let y = [0.0, 1.0, 0.0];
        // Offset 0.03 over a 0.04 width: the line leans 37 deg > atan(0.5) = 26.6 deg.
        assert!(!antipodal(
            &cone,
            [0.0, 0.02, 0.0],
            y,
            [0.03, -0.02, 0.0],
            [0.0, -1.0, 0.0],
            y
        ));
        // More friction admits it.
        let grippy = FrictionCone::new(1.0).unwrap();
        assert!(antipodal(
            &grippy,
            [0.0, 0.02, 0.0],
            y,
            [0.03, -0.02, 0.0],
            [0.0, -1.0, 0.0],
            y
        ));
    }

    #[test]
    fn normals_that_do_not_oppose_fail() {
        let cone = FrictionCone::new(0.5).unwrap();
        let y = [0.0, 1.0, 0.0];
        // Both normals along +y: pushing on the back of a surface.
        assert!(!antipodal(
            &cone,
            [0.0, 0.02, 0.0],
            y,
            [0.0, -0.02, 0.0],
            y,
            y
        ));
        assert!(FrictionCone::new(0.0).is_err());
        assert!(FrictionCone::new(f64::NAN).is_err());
        assert!(
            (FrictionCone::new(1.0).unwrap().half_angle() - std::f64::consts::FRAC_PI_4).abs()
                < 1e-12
        );
    }
}
