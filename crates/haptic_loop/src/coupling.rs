//! Bilateral spring-damper coupling between the haptic device and the robot
//! (eq. teleop):
//!
//! `F_r = K_p (X_h - X_r) + K_d (dX_h - dX_r)`, `tau_r = J_r^T F_r`,
//! `tau_h = -J_h^T F_r`.
//!
//! Poses are 6-D here: the position difference is a vector, the orientation
//! difference the rotation vector that turns the robot's orientation into the
//! device's (world frame). `X_h` is the device pose already mapped into the
//! robot's world frame (see [`crate::workspace::Workspace`]).

use nalgebra::Isometry3;

use crate::error::{HapticError, Result};
use crate::pose::{rotation_error, Twist, Wrench};

/// Stiffness and damping of a 6-D spring-damper, isotropic in force and in torque.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpringDamper {
    /// N/m.
    pub kp_linear: f64,
    /// N m/rad.
    pub kp_angular: f64,
    /// N s/m.
    pub kd_linear: f64,
    /// N m s/rad.
    pub kd_angular: f64,
}

impl SpringDamper {
    /// Checks that every gain is finite and non-negative.
    pub fn validated(self, what: &'static str) -> Result<Self> {
        for g in [
            self.kp_linear,
            self.kp_angular,
            self.kd_linear,
            self.kd_angular,
        ] {
            if !(g.is_finite() && g >= 0.0) {
                return Err(HapticError::OutOfRange {
                    what,
                    accepted: "finite, non-negative gains".into(),
                    got: format!("{self:?}"),
                });
            }
        }
        Ok(self)
    }

    /// The wrench that pulls a body at `pose` moving with `twist` towards
    /// `target` moving with `target_twist`.
    pub fn wrench(
        &self,
        target: &Isometry3<f64>,
        target_twist: &Twist,
        pose: &Isometry3<f64>,
        twist: &Twist,
    ) -> Wrench {
        let dp = target.translation.vector - pose.translation.vector;
        let dr = rotation_error(&target.rotation, &pose.rotation);
        Wrench::new(
            dp * self.kp_linear + (target_twist.linear - twist.linear) * self.kd_linear,
            dr * self.kp_angular + (target_twist.angular - twist.angular) * self.kd_angular,
        )
    }

    /// Potential energy stored in the spring between `a` and `b` (J).
    pub fn potential(&self, a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
        let dp = a.translation.vector - b.translation.vector;
        let dr = rotation_error(&a.rotation, &b.rotation);
        0.5 * (self.kp_linear * dp.norm_squared() + self.kp_angular * dr.norm_squared())
    }
}

/// `F_r` of eq. teleop: the wrench on the robot from the device (`T_world_device`
/// and its twist, in the robot's world frame) and the robot's end effector.
pub fn coupling_wrench(
    gains: &SpringDamper,
    device_pose: &Isometry3<f64>,
    device_twist: &Twist,
    robot_pose: &Isometry3<f64>,
    robot_twist: &Twist,
) -> Wrench {
    gains.wrench(device_pose, device_twist, robot_pose, robot_twist)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    const GAINS: SpringDamper = SpringDamper {
        kp_linear: 300.0,
        kp_angular: 3.0,
        kd_linear: 10.0,
        kd_angular: 0.1,
    };

    #[test]
    fn spring_pulls_the_robot_towards_the_device() {
        let device = Isometry3::new(Vector3::new(0.1, 0.0, 0.0), Vector3::new(0.0, 0.0, 0.2));
        let robot = Isometry3::identity();
        let f = coupling_wrench(&GAINS, &device, &Twist::ZERO, &robot, &Twist::ZERO);
        assert!((f.force - Vector3::new(30.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((f.torque - Vector3::new(0.0, 0.0, 0.6)).norm() < 1e-12);
    }

    #[test]
    fn damper_opposes_relative_velocity_and_potential_is_the_springs_integral() {
        let pose = Isometry3::identity();
        let robot_twist = Twist::new(Vector3::new(1.0, 0.0, 0.0), Vector3::new(0.0, 2.0, 0.0));
        let f = coupling_wrench(&GAINS, &pose, &Twist::ZERO, &pose, &robot_twist);
        assert!(f.power(&robot_twist) < 0.0);
        // dV/dx along x by finite differences equals the spring force magnitude.
        let h = 1e-6;
        let at = |x: f64| Isometry3::translation(x, 0.0, 0.0);
        let dv = (GAINS.potential(&at(0.05 + h), &pose) - GAINS.potential(&at(0.05 - h), &pose))
            / (2.0 * h);
        assert!((dv - GAINS.kp_linear * 0.05).abs() < 1e-6);
    }

    #[test]
    fn negative_gains_are_rejected() {
        let bad = SpringDamper {
            kd_linear: -1.0,
            ..GAINS
        };
        assert!(bad.validated("coupling gains").is_err());
    }
}
