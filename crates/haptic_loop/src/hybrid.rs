//! How the coupling wrench `F_r` and the guidance wrench `F_r^*` reach the
//! robot and the device.
//!
//! Without guidance (eq. teleop) the robot gets `F_r` and the device `-F_r`.
//! In assisted mode (eq. teleop_2) the robot's position is driven by the
//! operator alone (`F_r^F`) and its orientation by the guidance torque
//! (`F_r^{*T}`); the device gets force components only, so its orientation is
//! left free. On the device the guidance force is applied in the direction
//! that pulls the handle back to the path: `-F_r^F + F_r^{*F}`. (Read
//! literally, `-(F_r^F + F_r^{*F})` in eq. teleop_2 would push the operator
//! away from the path, against the text's stated intent; `F_r^*` points from
//! the robot to the path, and the handle follows the robot.)

use crate::pose::{Wrench, Wrench as W};
use nalgebra::Vector3;

/// The wrench for the robot (world frame) and for the device (world frame;
/// the workspace mapping turns it into device coordinates).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SplitWrenches {
    pub robot: Wrench,
    pub device: Wrench,
}

/// Plain bilateral teleoperation (eq. teleop).
pub fn bilateral(coupling: &Wrench) -> SplitWrenches {
    SplitWrenches {
        robot: *coupling,
        device: -*coupling,
    }
}

/// Assisted mode (eq. teleop_2; see the module documentation for the sign).
pub fn assisted(coupling: &Wrench, guidance: &Wrench) -> SplitWrenches {
    SplitWrenches {
        robot: W::new(coupling.force, guidance.torque),
        device: W::new(guidance.force - coupling.force, Vector3::zeros()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn assisted_mode_sends_forces_only_to_the_device() {
        let fr = Wrench::new(Vector3::new(1.0, 2.0, 3.0), Vector3::new(4.0, 5.0, 6.0));
        let fs = Wrench::new(Vector3::new(-1.0, 0.5, 0.0), Vector3::new(0.1, 0.2, 0.3));
        let split = assisted(&fr, &fs);
        assert_eq!(split.device.torque, Vector3::zeros());
        assert_eq!(split.robot.force, fr.force);
        assert_eq!(split.robot.torque, fs.torque);
        assert_eq!(split.device.force, fs.force - fr.force);
        let plain = bilateral(&fr);
        assert_eq!(plain.device, -fr);
    }
}
