//! The guidance wrench of eq. traj_force:
//! `F_r^* = K_p^* (X_r^* - X_r) + K_d^* (dX_r^* - dX_r)`,
//! with `X_r^*` the pose of the reference path closest to the robot.
//!
//! The path is geometric, so its velocity `dX_r^*` is taken as the robot's
//! motion projected onto the path: `v^* = (t . v_r) t` and `w^* = (t . v_r) r`
//! with `t` the unit tangent and `r` the angular rate per metre of the path.
//! The damper therefore resists motion away from the path and motion whose
//! turning does not match the path, never progress along it.

use nalgebra::Isometry3;

use crate::coupling::SpringDamper;
use crate::path::{PathPoint, ReferencePath};
use crate::pose::{Twist, Wrench};

/// `F_r^*` and the path point it pulls towards.
pub fn guidance_wrench(
    gains: &SpringDamper,
    path: &ReferencePath,
    robot_pose: &Isometry3<f64>,
    robot_twist: &Twist,
) -> (Wrench, PathPoint) {
    let point = path.closest(&robot_pose.translation.vector);
    let progress = point.tangent.dot(&robot_twist.linear);
    let reference_twist = Twist::new(point.tangent * progress, point.angular_rate * progress);
    (
        gains.wrench(&point.pose, &reference_twist, robot_pose, robot_twist),
        point,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn pulls_towards_the_path_and_does_not_resist_progress() {
        let path = ReferencePath::new(&[
            Isometry3::translation(0.0, 0.0, 0.0),
            Isometry3::translation(1.0, 0.0, 0.0),
        ])
        .unwrap();
        let gains = SpringDamper {
            kp_linear: 100.0,
            kp_angular: 1.0,
            kd_linear: 5.0,
            kd_angular: 0.1,
        };
        let robot = Isometry3::translation(0.5, 0.1, 0.0);
        let along = Twist::new(Vector3::new(0.3, 0.0, 0.0), Vector3::zeros());
        let (f, point) = guidance_wrench(&gains, &path, &robot, &along);
        assert!((point.s - 0.5).abs() < 1e-12);
        assert!((f.force - Vector3::new(0.0, -10.0, 0.0)).norm() < 1e-12);
        let across = Twist::new(Vector3::new(0.0, 0.3, 0.0), Vector3::zeros());
        let (g, _) = guidance_wrench(&gains, &path, &robot, &across);
        assert!(
            g.force.y < f.force.y,
            "damping resists motion away from the path"
        );
    }
}
