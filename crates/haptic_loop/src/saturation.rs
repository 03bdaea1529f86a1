//! Force, torque and velocity saturation. Norms are limited by scaling, so a
//! saturated wrench keeps its direction.

use nalgebra::Vector3;

use crate::error::{HapticError, Result};
use crate::pose::{Twist, Wrench};

/// Limits on what the loop commands and on the velocities it trusts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Largest force norm commanded to the robot and to the device (N).
    pub max_force: f64,
    /// Largest torque norm commanded (N m).
    pub max_torque: f64,
    /// Largest linear speed fed to the dampers, and above which the robot is
    /// not pushed further in its direction of motion (m/s).
    pub max_linear_speed: f64,
    /// The same for angular speed (rad/s).
    pub max_angular_speed: f64,
}

impl Limits {
    pub fn validated(self) -> Result<Self> {
        for v in [
            self.max_force,
            self.max_torque,
            self.max_linear_speed,
            self.max_angular_speed,
        ] {
            if v.is_nan() || v <= 0.0 {
                return Err(HapticError::OutOfRange {
                    what: "limits",
                    accepted: "positive values (infinity for none)".into(),
                    got: format!("{self:?}"),
                });
            }
        }
        Ok(self)
    }
}

/// `v` scaled down to norm `max` when longer (NaN entries become zero).
pub fn clamp_norm(v: &Vector3<f64>, max: f64) -> Vector3<f64> {
    if !v.iter().all(|x| x.is_finite()) {
        return Vector3::zeros();
    }
    let n = v.norm();
    if n > max {
        v * (max / n)
    } else {
        *v
    }
}

/// A wrench with force and torque norms limited.
pub fn saturate_wrench(w: &Wrench, limits: &Limits) -> Wrench {
    Wrench::new(
        clamp_norm(&w.force, limits.max_force),
        clamp_norm(&w.torque, limits.max_torque),
    )
}

/// A twist with linear and angular speeds limited.
pub fn saturate_twist(t: &Twist, limits: &Limits) -> Twist {
    Twist::new(
        clamp_norm(&t.linear, limits.max_linear_speed),
        clamp_norm(&t.angular, limits.max_angular_speed),
    )
}

fn no_push_along(f: &Vector3<f64>, v: &Vector3<f64>, max_speed: f64) -> Vector3<f64> {
    let speed = v.norm();
    if speed <= max_speed {
        return *f;
    }
    let dir = v / speed;
    let along = f.dot(&dir);
    if along > 0.0 {
        f - dir * along
    } else {
        *f
    }
}

/// The wrench without its component along the motion of a body that moves
/// faster than the limits: a body over speed is never pushed faster.
pub fn limit_speed(w: &Wrench, twist: &Twist, limits: &Limits) -> Wrench {
    Wrench::new(
        no_push_along(&w.force, &twist.linear, limits.max_linear_speed),
        no_push_along(&w.torque, &twist.angular, limits.max_angular_speed),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIMITS: Limits = Limits {
        max_force: 10.0,
        max_torque: 1.0,
        max_linear_speed: 0.5,
        max_angular_speed: 2.0,
    };

    #[test]
    fn saturation_keeps_direction_and_bounds_norms() {
        let w = Wrench::new(Vector3::new(30.0, 40.0, 0.0), Vector3::new(0.0, 0.0, 0.5));
        let s = saturate_wrench(&w, &LIMITS);
        assert!((s.force.norm() - 10.0).abs() < 1e-12);
        assert!((s.force.normalize() - w.force.normalize()).norm() < 1e-12);
        assert_eq!(s.torque, w.torque);
        let nan = Wrench::new(Vector3::new(f64::NAN, 0.0, 0.0), Vector3::zeros());
        assert_eq!(saturate_wrench(&nan, &LIMITS).force, Vector3::zeros());
        let t = saturate_twist(&Twist::new(Vector3::x() * 3.0, Vector3::y() * 3.0), &LIMITS);
        assert!((t.linear.norm() - 0.5).abs() < 1e-12 && (t.angular.norm() - 2.0).abs() < 1e-12);
    }

    #[test]
    fn over_speed_body_is_not_pushed_faster_but_can_be_braked() {
        let fast = Twist::new(Vector3::x() * 1.0, Vector3::zeros());
        let push = Wrench::new(Vector3::new(5.0, 1.0, 0.0), Vector3::zeros());
        assert_eq!(
            limit_speed(&push, &fast, &LIMITS).force,
            Vector3::new(0.0, 1.0, 0.0)
        );
        let brake = Wrench::new(Vector3::new(-5.0, 0.0, 0.0), Vector3::zeros());
        assert_eq!(limit_speed(&brake, &fast, &LIMITS).force, brake.force);
        let slow = Twist::new(Vector3::x() * 0.1, Vector3::zeros());
        assert_eq!(limit_speed(&push, &slow, &LIMITS), push);
    }
}
