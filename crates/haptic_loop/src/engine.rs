//! The body of one real-time tick, independent of the clock: read the device
//! and the robot, let the watchdog judge the samples, run the controller (or
//! command the safe state), and command both sides. The scheduler calls
//! [`Engine::tick`] once per period; tests call it with a virtual clock.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use nalgebra::Isometry3;

use crate::controller::{Controller, Mode, TickOutput};
use crate::device::{CommandMode, HapticDevice, Robot, RobotCommand};
use crate::error::Result;
use crate::handoff::Mailbox;
use crate::path::ReferencePath;
use crate::pose::Wrench;
use crate::rerank::GraspSet;
use crate::watchdog::{Verdict, Watchdog};

/// What ordinary threads may change while the loop runs.
#[derive(Default)]
pub struct Inputs {
    /// `None` inside clears the grasp set. Shared, so that the poster may
    /// keep it; the loop's reference is always released on the poster's side.
    pub grasps: Mailbox<Option<Arc<GraspSet>>>,
    /// `None` inside clears the path.
    pub path: Mailbox<Option<ReferencePath>>,
    pub guidance: AtomicBool,
}

/// The loop state.
pub struct Engine {
    pub controller: Controller,
    pub watchdog: Watchdog,
    inputs: Arc<Inputs>,
    grasps: Option<Box<Option<Arc<GraspSet>>>>,
    path: Option<Box<Option<ReferencePath>>>,
    hold: Option<Isometry3<f64>>,
    last_robot_pose: Isometry3<f64>,
}

/// What a tick did, for statistics and logs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickReport {
    pub output: Option<TickOutput>,
    pub verdict: Verdict,
    pub mode: Mode,
    pub grasps_changed: bool,
    pub path_changed: bool,
}

impl Engine {
    pub fn new(controller: Controller, watchdog: Watchdog, inputs: Arc<Inputs>) -> Self {
        Self {
            controller,
            watchdog,
            inputs,
            grasps: None,
            path: None,
            hold: None,
            last_robot_pose: Isometry3::identity(),
        }
    }

    /// An engine with its own inputs, for direct use.
    pub fn standalone(controller: Controller, watchdog: Watchdog) -> Result<Self> {
        Ok(Self::new(controller, watchdog, Arc::new(Inputs::default())))
    }

    pub fn inputs(&self) -> &Arc<Inputs> {
        &self.inputs
    }

    pub fn grasps(&self) -> Option<&GraspSet> {
        self.grasps.as_deref().and_then(|g| g.as_deref())
    }

    pub fn path(&self) -> Option<&ReferencePath> {
        self.path.as_deref().and_then(|p| p.as_ref())
    }

    /// Runs the data-heavy parts of a tick (re-ranking, closest path point)
    /// for the last robot pose and discards the result, so that the next
    /// tick finds grasp and path data in the caches. Allocation-free.
    pub fn warm_caches(&mut self) {
        let pose = self.last_robot_pose;
        if let Some(g) = self.grasps.as_deref().and_then(|g| g.as_deref()) {
            std::hint::black_box(self.controller.ranked_for(g, &pose).first());
        }
        if let Some(p) = self.path.as_deref().and_then(|p| p.as_ref()) {
            std::hint::black_box(p.closest(&pose.translation.vector));
        }
    }

    /// Commands the safe state (zero device force, robot holding its last
    /// known pose), e.g. when the loop stops.
    pub fn command_safe_state(
        &mut self,
        now_ns: u64,
        device: &mut dyn HapticDevice,
        robot: &mut dyn Robot,
    ) {
        let hold = *self.hold.get_or_insert(self.last_robot_pose);
        device.command(&Wrench::ZERO, now_ns);
        robot.command(&RobotCommand::HoldPose(hold), now_ns);
    }

    /// One tick at `now_ns` (see the module documentation).
    pub fn tick(
        &mut self,
        now_ns: u64,
        device: &mut dyn HapticDevice,
        robot: &mut dyn Robot,
    ) -> TickReport {
        let grasps_changed = self.inputs.grasps.exchange(&mut self.grasps);
        let path_changed = self.inputs.path.exchange(&mut self.path);
        self.controller
            .set_guidance(self.inputs.guidance.load(Ordering::Relaxed));
        let d = device.read(now_ns);
        let r = robot.read(now_ns);
        if r.stamp_ns != 0 {
            self.last_robot_pose = r.pose;
        }
        let verdict = self.watchdog.check(now_ns, d.stamp_ns, r.stamp_ns);
        let output = match verdict {
            Verdict::Tripped(_) | Verdict::Safe(_) => {
                let hold = *self.hold.get_or_insert(self.last_robot_pose);
                device.command(&Wrench::ZERO, now_ns);
                robot.command(&RobotCommand::HoldPose(hold), now_ns);
                None
            }
            Verdict::Run | Verdict::Rearmed => {
                if self.hold.take().is_some() {
                    self.controller.reset();
                }
                let grasps = self.grasps.as_deref().and_then(|g| g.as_deref());
                let path = self.path.as_deref().and_then(|p| p.as_ref());
                let out = self.controller.step(&d, &r, grasps, path);
                device.command(&out.device_wrench, now_ns);
                let command = match robot.command_mode() {
                    CommandMode::Wrench => RobotCommand::Wrench(out.robot_wrench),
                    CommandMode::JointTorque => {
                        RobotCommand::JointTorques(r.jacobian.transpose_times(&out.robot_wrench))
                    }
                };
                robot.command(&command, now_ns);
                Some(out)
            }
        };
        TickReport {
            mode: output.map(|o| o.mode).unwrap_or(Mode::Safe),
            output,
            verdict,
            grasps_changed,
            path_changed,
        }
    }
}
