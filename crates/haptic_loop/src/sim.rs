//! Simulated device and robot: rigid bodies under the commanded wrench, with
//! viscous friction, integrated by semi-implicit Euler. The device can be
//! held by a model of the operator's hand (a spring-damper to a hand target
//! that may move). Used by tests, by the built-in simulation of the binary,
//! and as stand-ins where no hardware is attached.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::coupling::SpringDamper;
use crate::device::{
    CommandMode, DeviceSample, HapticDevice, Jacobian, Robot, RobotCommand, RobotSample,
};
use crate::pose::{Twist, Wrench};

/// Longest step the sims take from one read to the next; longer gaps
/// (start-up, a pause) are not integrated.
const MAX_STEP_S: f64 = 0.01;

/// A free rigid body with isotropic inertia and viscous friction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBody {
    pub pose: Isometry3<f64>,
    pub twist: Twist,
    /// kg.
    pub mass: f64,
    /// kg m^2 (isotropic).
    pub inertia: f64,
    /// N s/m and N m s/rad.
    pub friction_linear: f64,
    pub friction_angular: f64,
}

impl RigidBody {
    pub fn new(pose: Isometry3<f64>, mass: f64, inertia: f64) -> Self {
        Self {
            pose,
            twist: Twist::ZERO,
            mass,
            inertia,
            friction_linear: 0.5,
            friction_angular: 0.005,
        }
    }

    /// Advances by `dt` under `wrench` (world frame).
    pub fn step(&mut self, wrench: &Wrench, dt: f64) {
        let f = wrench.force - self.twist.linear * self.friction_linear;
        let t = wrench.torque - self.twist.angular * self.friction_angular;
        self.twist.linear += f * (dt / self.mass);
        self.twist.angular += t * (dt / self.inertia);
        let p = self.pose.translation.vector + self.twist.linear * dt;
        let r = UnitQuaternion::from_scaled_axis(self.twist.angular * dt) * self.pose.rotation;
        self.pose = Isometry3::from_parts(Translation3::from(p), r);
    }

    /// Kinetic energy (J).
    pub fn kinetic_energy(&self) -> f64 {
        0.5 * (self.mass * self.twist.linear.norm_squared()
            + self.inertia * self.twist.angular.norm_squared())
    }
}

/// What the simulated operator does with the handle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Operator {
    /// Hands off: the handle moves only under the device force.
    Released,
    /// Holds the handle towards a fixed target pose.
    Hold(Isometry3<f64>),
    /// Moves the hand target around `centre` on an ellipse of semi-axes
    /// `amplitude` (x and y of the device base) at `frequency` Hz.
    Circle {
        centre: Isometry3<f64>,
        amplitude: Vector3<f64>,
        frequency: f64,
    },
}

/// A simulated haptic device (see the module documentation).
#[derive(Debug, Clone)]
pub struct SimDevice {
    pub body: RigidBody,
    pub operator: Operator,
    /// The hand's grip: stiffness and damping towards the hand target.
    pub hand: SpringDamper,
    pub buttons: u32,
    command: Wrench,
    time_s: f64,
    last_ns: u64,
}

impl SimDevice {
    pub fn new(pose: Isometry3<f64>, operator: Operator) -> Self {
        Self {
            body: RigidBody::new(pose, 0.4, 2e-3),
            operator,
            hand: SpringDamper {
                kp_linear: 300.0,
                kp_angular: 1.0,
                kd_linear: 6.0,
                kd_angular: 0.02,
            },
            buttons: 0,
            command: Wrench::ZERO,
            time_s: 0.0,
            last_ns: 0,
        }
    }

    /// The hand target at the simulated time, if the operator holds the handle.
    pub fn hand_target(&self) -> Option<Isometry3<f64>> {
        match self.operator {
            Operator::Released => None,
            Operator::Hold(p) => Some(p),
            Operator::Circle {
                centre,
                amplitude,
                frequency,
            } => {
                let phase = 2.0 * std::f64::consts::PI * frequency * self.time_s;
                let offset = Vector3::new(
                    amplitude.x * phase.cos() - amplitude.x,
                    amplitude.y * phase.sin(),
                    amplitude.z * (2.0 * phase).sin(),
                );
                Some(Isometry3::from_parts(
                    Translation3::from(centre.translation.vector + offset),
                    centre.rotation,
                ))
            }
        }
    }

    /// Advances by `dt` under the last command and the operator's hand.
    pub fn step(&mut self, dt: f64) {
        let hand = self
            .hand_target()
            .map(|t| {
                self.hand
                    .wrench(&t, &Twist::ZERO, &self.body.pose, &self.body.twist)
            })
            .unwrap_or(Wrench::ZERO);
        self.body.step(&(self.command + hand), dt);
        self.time_s += dt;
    }

    pub fn sample(&self, stamp_ns: u64) -> DeviceSample {
        DeviceSample {
            pose: self.body.pose,
            twist: self.body.twist,
            buttons: self.buttons,
            stamp_ns,
        }
    }

    pub fn last_command(&self) -> Wrench {
        self.command
    }

    pub fn set_command(&mut self, wrench: &Wrench) {
        self.command = *wrench;
    }
}

fn elapsed(last_ns: &mut u64, now_ns: u64) -> f64 {
    let dt = if *last_ns == 0 {
        0.0
    } else {
        (now_ns.saturating_sub(*last_ns) as f64 * 1e-9).min(MAX_STEP_S)
    };
    *last_ns = now_ns;
    dt
}

impl HapticDevice for SimDevice {
    fn read(&mut self, now_ns: u64) -> DeviceSample {
        let dt = elapsed(&mut self.last_ns, now_ns);
        if dt > 0.0 {
            self.step(dt);
        }
        self.sample(now_ns.max(1))
    }

    fn command(&mut self, wrench: &Wrench, _now_ns: u64) {
        self.set_command(wrench);
    }
}

/// A simulated robot end effector driven in Cartesian space (Jacobian the
/// identity), with gravity compensated. `HoldPose` is rendered by its own
/// stiff spring-damper.
#[derive(Debug, Clone)]
pub struct SimRobot {
    pub body: RigidBody,
    pub mode: CommandMode,
    pub hold: SpringDamper,
    command: RobotCommand,
    last_ns: u64,
}

impl SimRobot {
    pub fn new(pose: Isometry3<f64>) -> Self {
        let mut body = RigidBody::new(pose, 2.0, 0.02);
        body.friction_linear = 2.0;
        body.friction_angular = 0.02;
        Self {
            body,
            mode: CommandMode::Wrench,
            hold: SpringDamper {
                kp_linear: 2000.0,
                kp_angular: 20.0,
                kd_linear: 120.0,
                kd_angular: 1.2,
            },
            command: RobotCommand::Wrench(Wrench::ZERO),
            last_ns: 0,
        }
    }

    pub fn last_command(&self) -> RobotCommand {
        self.command
    }

    pub fn set_command(&mut self, command: &RobotCommand) {
        self.command = *command;
    }

    /// Advances by `dt` under the last command.
    pub fn step(&mut self, dt: f64) {
        let wrench = match self.command {
            RobotCommand::Wrench(w) => w,
            // identity Jacobian: joint torques are the Cartesian wrench
            RobotCommand::JointTorques(t) => Wrench::new(
                Vector3::new(t.values[0], t.values[1], t.values[2]),
                Vector3::new(t.values[3], t.values[4], t.values[5]),
            ),
            RobotCommand::HoldPose(target) => {
                self.hold
                    .wrench(&target, &Twist::ZERO, &self.body.pose, &self.body.twist)
            }
        };
        self.body.step(&wrench, dt);
    }

    pub fn sample(&self, stamp_ns: u64) -> RobotSample {
        RobotSample {
            pose: self.body.pose,
            twist: self.body.twist,
            jacobian: Jacobian::cartesian(),
            stamp_ns,
        }
    }
}

impl Robot for SimRobot {
    fn read(&mut self, now_ns: u64) -> RobotSample {
        let dt = elapsed(&mut self.last_ns, now_ns);
        if dt > 0.0 {
            self.step(dt);
        }
        self.sample(now_ns.max(1))
    }

    fn command(&mut self, command: &RobotCommand, _now_ns: u64) {
        self.set_command(command);
    }

    fn command_mode(&self) -> CommandMode {
        self.mode
    }
}
