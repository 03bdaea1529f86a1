//! The controller closed around the simulated device and robot.

use haptic_loop::controller::{Controller, ControllerConfig, Mode};
use haptic_loop::device::{HapticDevice, Robot, RobotCommand};
use haptic_loop::engine::Engine;
use haptic_loop::path::ReferencePath;
use haptic_loop::pose::{rotation_error, Wrench};
use haptic_loop::sim::{Operator, SimDevice, SimRobot};
use haptic_loop::watchdog::{Verdict, Watchdog};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const DT: f64 = 1e-3;

/// Steps controller and sims in lockstep for `ticks`, calling `each` after every tick.
fn run(
    controller: &mut Controller,
    device: &mut SimDevice,
    robot: &mut SimRobot,
    path: Option<&ReferencePath>,
    ticks: usize,
    mut each: impl FnMut(usize, &SimDevice, &SimRobot, Mode),
) {
    for i in 0..ticks {
        let out = controller.step(&device.sample(1), &robot.sample(1), None, path);
        device.set_command(&out.device_wrench);
        robot.set_command(&RobotCommand::Wrench(out.robot_wrench));
        device.step(DT);
        robot.step(DT);
        each(i, device, robot, out.mode);
    }
}

fn total_energy(config: &ControllerConfig, device: &SimDevice, robot: &SimRobot) -> f64 {
    device.body.kinetic_energy()
        + robot.body.kinetic_energy()
        + config
            .coupling
            .potential(&device.body.pose, &robot.body.pose)
}

#[test]
fn coupled_device_and_robot_converge_and_energy_decays() {
    let config = ControllerConfig::default();
    let mut controller = Controller::new(config).unwrap();
    let mut device = SimDevice::new(
        Isometry3::new(
            Vector3::new(0.05, -0.03, 0.02),
            Vector3::new(0.0, 0.2, -0.1),
        ),
        Operator::Released,
    );
    let mut robot = SimRobot::new(Isometry3::identity());
    let e0 = total_energy(&config, &device, &robot);
    assert!(e0 > 0.1);
    let mut checkpoints = vec![e0];
    run(
        &mut controller,
        &mut device,
        &mut robot,
        None,
        3000,
        |i, d, r, mode| {
            assert_eq!(mode, Mode::Bilateral);
            if (i + 1) % 100 == 0 {
                checkpoints.push(total_energy(&config, d, r));
            }
        },
    );
    for w in checkpoints.windows(2) {
        assert!(w[1] <= w[0] * (1.0 + 1e-9), "energy grew: {checkpoints:?}");
    }
    let e_end = *checkpoints.last().unwrap();
    assert!(e_end < 1e-3 * e0, "energy {e_end} of {e0}");
    let dp = device.body.pose.translation.vector - robot.body.pose.translation.vector;
    assert!(dp.norm() < 1e-3);
    assert!(
        device
            .body
            .pose
            .rotation
            .angle_to(&robot.body.pose.rotation)
            < 1e-2
    );
}

fn l_path() -> ReferencePath {
    let turn = |a: f64| Vector3::new(0.0, 0.0, a);
    ReferencePath::new(&[
        Isometry3::new(Vector3::new(0.0, 0.0, 0.0), turn(0.0)),
        Isometry3::new(
            Vector3::new(0.2, 0.0, 0.0),
            turn(std::f64::consts::FRAC_PI_2),
        ),
    ])
    .unwrap()
}

#[test]
fn guidance_pulls_a_displaced_handle_back_to_the_path() {
    let path = l_path();
    let mut controller = Controller::new(ControllerConfig::default()).unwrap();
    controller.set_guidance(true);
    let start = Isometry3::translation(0.08, 0.05, -0.03);
    let mut device = SimDevice::new(start, Operator::Released);
    let mut robot = SimRobot::new(start);
    let d0 = (path
        .closest(&start.translation.vector)
        .pose
        .translation
        .vector
        - start.translation.vector)
        .norm();
    run(
        &mut controller,
        &mut device,
        &mut robot,
        Some(&path),
        4000,
        |_, _, _, mode| {
            assert_eq!(mode, Mode::Assisted);
        },
    );
    let p = device.body.pose.translation.vector;
    let d_end = (path.closest(&p).pose.translation.vector - p).norm();
    assert!(d_end < 0.05 * d0, "distance to the path {d_end} from {d0}");
}

#[test]
fn robot_orientation_follows_the_path_parameter() {
    let path = l_path();
    let mut controller = Controller::new(ControllerConfig::default()).unwrap();
    controller.set_guidance(true);
    let start = path.at(0.0).pose;
    let mut device = SimDevice::new(start, Operator::Hold(start));
    let mut robot = SimRobot::new(start);
    // the operator drags the handle slowly along the path; the handle's own
    // orientation stays fixed: only the guidance turns the gripper
    let ticks = 6000;
    let mut worst_late: f64 = 0.0;
    for i in 0..ticks {
        let s = path.length() * (i as f64 / (ticks as f64 * 0.8)).min(1.0);
        let target = path.at(s).pose.translation;
        device.operator = Operator::Hold(Isometry3::from_parts(target, start.rotation));
        let out = controller.step(&device.sample(1), &robot.sample(1), None, Some(&path));
        assert_eq!(out.device_wrench.torque, Vector3::zeros());
        device.set_command(&out.device_wrench);
        robot.set_command(&RobotCommand::Wrench(out.robot_wrench));
        device.step(DT);
        robot.step(DT);
        if i > ticks / 4 {
            let here = path.closest(&robot.body.pose.translation.vector);
            worst_late = worst_late.max(here.pose.rotation.angle_to(&robot.body.pose.rotation));
        }
    }
    let end = path.at(path.length()).pose;
    assert!((robot.body.pose.translation.vector - end.translation.vector).norm() < 0.01);
    assert!(robot.body.pose.rotation.angle_to(&end.rotation) < 0.02);
    assert!(
        worst_late < 0.1,
        "orientation lagged the path by {worst_late} rad"
    );
    // the handle was not turned
    assert!(device.body.pose.rotation.angle_to(&start.rotation) < 1e-9);
}

#[test]
fn assisted_mode_feeds_back_forces_only() {
    let path = l_path();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut controller = Controller::new(ControllerConfig::default()).unwrap();
    controller.set_guidance(true);
    for _ in 0..200 {
        let mut rv = |s: f64| Vector3::new(rng.gen(), rng.gen(), rng.gen()) * s;
        let dev = SimDevice::new(Isometry3::new(rv(0.3), rv(2.0)), Operator::Released);
        let mut rob = SimRobot::new(Isometry3::new(rv(0.3), rv(2.0)));
        rob.body.twist.linear = rv(0.2);
        rob.body.twist.angular = rv(1.0);
        let sample = dev.sample(1);
        let out = controller.step(&sample, &rob.sample(1), None, Some(&path));
        assert_eq!(out.mode, Mode::Assisted);
        assert_eq!(out.device_wrench.torque, Vector3::zeros());
        // turning the handle changes nothing the operator feels
        let mut turned = sample;
        turned.pose.rotation = UnitQuaternion::from_scaled_axis(rv(3.0)) * sample.pose.rotation;
        let again = controller.step(&turned, &rob.sample(1), None, Some(&path));
        assert!((again.device_wrench.force - out.device_wrench.force).norm() < 1e-12);
        // and the robot's torque is the guidance torque, whatever the handle's orientation
        assert!((again.robot_wrench.torque - out.robot_wrench.torque).norm() < 1e-12);
    }
    // without guidance the operator feels torques too (eq. teleop)
    controller.set_guidance(false);
    let dev = SimDevice::new(
        Isometry3::new(Vector3::zeros(), Vector3::x()),
        Operator::Released,
    );
    let rob = SimRobot::new(Isometry3::identity());
    let out = controller.step(&dev.sample(1), &rob.sample(1), None, Some(&path));
    assert_eq!(out.mode, Mode::Bilateral);
    assert!(out.device_wrench.torque.norm() > 0.0);
    let expect = rotation_error(&rob.body.pose.rotation, &dev.body.pose.rotation);
    assert!(out.device_wrench.torque.dot(&expect) > 0.0);
}

/// A device whose driver stops delivering samples at a given time.
struct FailingDevice {
    inner: SimDevice,
    fail_at_ns: u64,
    last_stamp: u64,
    commands: Vec<Wrench>,
}

impl HapticDevice for FailingDevice {
    fn read(&mut self, now_ns: u64) -> haptic_loop::device::DeviceSample {
        if now_ns < self.fail_at_ns {
            self.last_stamp = now_ns;
        }
        self.inner.sample(self.last_stamp)
    }
    fn command(&mut self, wrench: &Wrench, _now_ns: u64) {
        self.commands.push(*wrench);
    }
}

#[test]
fn watchdog_trips_within_three_periods_of_stale_input() {
    let period_ns = 1_000_000u64;
    for stale_periods in [1.0, 2.0, 2.9] {
        let controller = Controller::new(ControllerConfig::default()).unwrap();
        let watchdog = Watchdog::new(period_ns, stale_periods, 10).unwrap();
        let mut engine = Engine::standalone(controller, watchdog).unwrap();
        let fail_at = 500 * period_ns + 1;
        let start = Isometry3::translation(0.01, 0.0, 0.0);
        let mut device = FailingDevice {
            inner: SimDevice::new(start, Operator::Hold(start)),
            fail_at_ns: fail_at,
            last_stamp: 0,
            commands: Vec::new(),
        };
        let mut robot = SimRobot::new(Isometry3::identity());
        let mut tripped = None;
        for i in 1..=600u64 {
            let now = i * period_ns;
            let report = engine.tick(now, &mut device, &mut robot);
            if let Verdict::Tripped(stale) = report.verdict {
                if now > fail_at {
                    assert!(stale.device() && !stale.robot());
                    assert_eq!(stale.describe(), "device input stale");
                    tripped = Some(now);
                }
            }
            if let Some(at) = tripped {
                assert_eq!(report.mode, Mode::Safe);
                assert_eq!(*device.commands.last().unwrap(), Wrench::ZERO);
                match robot.last_command() {
                    RobotCommand::HoldPose(p) => {
                        assert!(
                            now > at
                                || (p.translation.vector - robot.body.pose.translation.vector)
                                    .norm()
                                    < 1e-12
                        )
                    }
                    other => panic!("robot commanded {other:?} in the safe state"),
                }
            }
        }
        let last_fresh = 500 * period_ns;
        let at = tripped.expect("the watchdog tripped");
        assert!(
            at - last_fresh <= 3 * period_ns,
            "tripped {} ns after the last sample",
            at - last_fresh
        );
        assert!(engine.watchdog.trips() >= 1);
    }
}

#[test]
fn engine_takes_new_paths_and_guidance_from_other_threads() {
    let controller = Controller::new(ControllerConfig::default()).unwrap();
    let watchdog = Watchdog::new(1_000_000, 2.0, 1).unwrap();
    let mut engine = Engine::standalone(controller, watchdog).unwrap();
    let inputs = engine.inputs().clone();
    let mut device = SimDevice::new(Isometry3::identity(), Operator::Released);
    let mut robot = SimRobot::new(Isometry3::identity());
    let mut modes = Vec::new();
    let poster = std::thread::spawn(move || {
        inputs.path.post(Some(l_path()));
        inputs
            .guidance
            .store(true, std::sync::atomic::Ordering::Relaxed);
    });
    poster.join().unwrap();
    for i in 1..=5u64 {
        modes.push(engine.tick(i * 1_000_000, &mut device, &mut robot).mode);
    }
    assert!(engine.path().is_some());
    assert_eq!(*modes.last().unwrap(), Mode::Assisted);
    engine.inputs().path.post(None);
    let report = engine.tick(6_000_000, &mut device, &mut robot);
    assert!(report.path_changed && report.mode == Mode::Bilateral);
    // Robot trait object use
    let _: &mut dyn Robot = &mut robot;
}
