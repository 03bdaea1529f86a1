//! The mapping between device coordinates and the robot's world frame: a base
//! transform `T_world_devicebase` and a position scale. Twists map with the
//! same rotation and scale; wrenches map back so that power is preserved
//! (`F_device . v_device = F_world . v_world`).

use nalgebra::{Isometry3, Translation3};

use crate::error::{HapticError, Result};
use crate::pose::{Twist, Wrench};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Workspace {
    pub t_world_devicebase: Isometry3<f64>,
    /// Metres of robot motion per metre of handle motion.
    pub scale: f64,
}

impl Default for Workspace {
    fn default() -> Self {
        Self {
            t_world_devicebase: Isometry3::identity(),
            scale: 1.0,
        }
    }
}

impl Workspace {
    pub fn new(t_world_devicebase: Isometry3<f64>, scale: f64) -> Result<Self> {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(HapticError::OutOfRange {
                what: "workspace scale",
                accepted: "a finite positive number".into(),
                got: scale.to_string(),
            });
        }
        Ok(Self {
            t_world_devicebase,
            scale,
        })
    }

    /// The handle pose in the world frame.
    pub fn pose_to_world(&self, t_base_handle: &Isometry3<f64>) -> Isometry3<f64> {
        let scaled = Isometry3::from_parts(
            Translation3::from(t_base_handle.translation.vector * self.scale),
            t_base_handle.rotation,
        );
        self.t_world_devicebase * scaled
    }

    pub fn twist_to_world(&self, twist: &Twist) -> Twist {
        let r = &self.t_world_devicebase.rotation;
        Twist::new(r * (twist.linear * self.scale), r * twist.angular)
    }

    /// A world-frame wrench on the handle in device coordinates.
    pub fn wrench_to_device(&self, wrench: &Wrench) -> Wrench {
        let r_inv = self.t_world_devicebase.rotation.inverse();
        Wrench::new(r_inv * (wrench.force * self.scale), r_inv * wrench.torque)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn power_is_preserved() {
        let ws = Workspace::new(
            Isometry3::new(Vector3::new(0.5, 0.0, 0.2), Vector3::new(0.0, 0.0, 1.0)),
            2.5,
        )
        .unwrap();
        let v_dev = Twist::new(Vector3::new(0.1, -0.2, 0.3), Vector3::new(1.0, 0.0, -1.0));
        let f_world = Wrench::new(Vector3::new(3.0, 1.0, -2.0), Vector3::new(0.2, 0.1, 0.0));
        let p_world = f_world.power(&ws.twist_to_world(&v_dev));
        let p_dev = ws.wrench_to_device(&f_world).power(&v_dev);
        assert!((p_world - p_dev).abs() < 1e-12);
        assert!(Workspace::new(Isometry3::identity(), 0.0).is_err());
    }
}
