//! The interfaces between the loop and the hardware: a haptic device and a
//! robot, each read once and commanded once per tick.
//!
//! A sample carries `stamp_ns`, the monotonic time (CLOCK_MONOTONIC, ns) at
//! which it was measured or received; 0 means no sample yet. The watchdog
//! judges freshness from it.

use nalgebra::Isometry3;

use crate::pose::{Twist, Wrench};

/// Most joints a robot Jacobian may have.
pub const MAX_DOF: usize = 7;

/// What the haptic device reports: handle pose and twist in the device's base
/// frame (device coordinates), the buttons as a bit mask.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeviceSample {
    pub pose: Isometry3<f64>,
    pub twist: Twist,
    pub buttons: u32,
    pub stamp_ns: u64,
}

impl Default for DeviceSample {
    fn default() -> Self {
        Self {
            pose: Isometry3::identity(),
            twist: Twist::ZERO,
            buttons: 0,
            stamp_ns: 0,
        }
    }
}

/// A geometric Jacobian, column `j` the end-effector twist `[v; w]` (world
/// frame) per unit velocity of joint `j`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jacobian {
    pub dof: usize,
    pub columns: [[f64; 6]; MAX_DOF],
}

impl Jacobian {
    /// The Jacobian of a free end effector driven directly in Cartesian space
    /// (six "joints": three translations, three rotations).
    pub fn cartesian() -> Self {
        let mut columns = [[0.0; 6]; MAX_DOF];
        for (j, c) in columns.iter_mut().enumerate().take(6) {
            c[j] = 1.0;
        }
        Self { dof: 6, columns }
    }

    /// `J^T F`: the joint torques that produce `wrench` at the end effector.
    pub fn transpose_times(&self, wrench: &Wrench) -> JointTorques {
        let f = [
            wrench.force.x,
            wrench.force.y,
            wrench.force.z,
            wrench.torque.x,
            wrench.torque.y,
            wrench.torque.z,
        ];
        let mut values = [0.0; MAX_DOF];
        for (v, c) in values.iter_mut().zip(&self.columns).take(self.dof) {
            *v = c.iter().zip(&f).map(|(a, b)| a * b).sum();
        }
        JointTorques {
            dof: self.dof,
            values,
        }
    }
}

/// Joint torques (N m), the first `dof` entries used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointTorques {
    pub dof: usize,
    pub values: [f64; MAX_DOF],
}

/// What the robot reports: end-effector pose `T_world_ee`, twist, Jacobian.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotSample {
    pub pose: Isometry3<f64>,
    pub twist: Twist,
    pub jacobian: Jacobian,
    pub stamp_ns: u64,
}

impl Default for RobotSample {
    fn default() -> Self {
        Self {
            pose: Isometry3::identity(),
            twist: Twist::ZERO,
            jacobian: Jacobian::cartesian(),
            stamp_ns: 0,
        }
    }
}

/// How a robot wants to be commanded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandMode {
    /// A Cartesian wrench at the end effector (world frame).
    Wrench,
    /// Joint torques `tau_r = J_r^T F`.
    JointTorque,
}

/// A command for the robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RobotCommand {
    Wrench(Wrench),
    JointTorques(JointTorques),
    /// The safe state: hold this end-effector pose with the robot's own controller.
    HoldPose(Isometry3<f64>),
}

/// A haptic device: read once per tick, then commanded a wrench in its own
/// base frame. Implementations must not block, allocate or take locks.
pub trait HapticDevice: Send {
    fn read(&mut self, now_ns: u64) -> DeviceSample;
    fn command(&mut self, wrench: &Wrench, now_ns: u64);
}

/// A robot: read once per tick, then commanded.
pub trait Robot: Send {
    fn read(&mut self, now_ns: u64) -> RobotSample;
    fn command(&mut self, command: &RobotCommand, now_ns: u64);
    fn command_mode(&self) -> CommandMode;
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn jacobian_transpose_does_virtual_work() {
        let mut j = Jacobian::cartesian();
        j.dof = 7;
        j.columns[6] = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6];
        let w = Wrench::new(Vector3::new(1.0, 2.0, 3.0), Vector3::new(-1.0, 0.0, 1.0));
        let tau = j.transpose_times(&w);
        let qdot = [0.3, -0.2, 0.1, 0.5, 0.0, -0.4, 0.7];
        // tau . qdot == F . (J qdot)
        let mut twist = [0.0; 6];
        for (c, q) in j.columns.iter().zip(qdot) {
            for r in 0..6 {
                twist[r] += c[r] * q;
            }
        }
        let lhs: f64 = tau.values.iter().zip(qdot).map(|(t, q)| t * q).sum();
        let t = Twist::new(
            Vector3::new(twist[0], twist[1], twist[2]),
            Vector3::new(twist[3], twist[4], twist[5]),
        );
        assert!((lhs - w.power(&t)).abs() < 1e-12);
    }
}
