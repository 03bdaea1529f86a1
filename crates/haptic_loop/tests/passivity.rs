//! With communication delay a stiff coupling becomes active (it feeds energy
//! into the operator's hand); the passivity controller keeps the device port
//! passive.

use std::collections::VecDeque;

use haptic_loop::controller::{Controller, ControllerConfig};
use haptic_loop::coupling::SpringDamper;
use haptic_loop::device::RobotCommand;
use haptic_loop::sim::{Operator, SimDevice, SimRobot};
use nalgebra::Isometry3;

/// Runs the coupled pair with the robot's state reaching the controller
/// `delay` ticks late; returns the largest kinetic energy of the handle over
/// the last second and the energy the controller took from the device port.
fn run(passivity: Option<f64>, delay: usize) -> (f64, f64) {
    let config = ControllerConfig {
        coupling: SpringDamper {
            kp_linear: 1500.0,
            kp_angular: 5.0,
            kd_linear: 1.0,
            kd_angular: 0.01,
        },
        passivity_max_damping: passivity,
        ..ControllerConfig::default()
    };
    let mut controller = Controller::new(config).unwrap();
    let mut device = SimDevice::new(Isometry3::translation(0.02, 0.0, 0.0), Operator::Released);
    device.body.friction_linear = 0.05;
    let mut robot = SimRobot::new(Isometry3::identity());
    let mut late = VecDeque::from(vec![robot.sample(1); delay]);
    let dt = 1e-3;
    let mut taken = 0.0;
    let mut peak: f64 = 0.0;
    for i in 0..4000 {
        late.push_back(robot.sample(1));
        let seen = late.pop_front().unwrap();
        let d = device.sample(1);
        let out = controller.step(&d, &seen, None, None);
        taken -= out.device_wrench.power(&d.twist) * dt;
        device.set_command(&out.device_wrench);
        robot.set_command(&RobotCommand::Wrench(out.robot_wrench));
        device.step(dt);
        robot.step(dt);
        if i >= 3000 {
            peak = peak.max(device.body.kinetic_energy());
        }
    }
    (peak, taken)
}

#[test]
fn passivity_controller_keeps_a_delayed_stiff_coupling_passive() {
    let (active_peak, active_taken) = run(None, 25);
    let (passive_peak, passive_taken) = run(Some(200.0), 25);
    // without it the coupling pumps energy into the handle
    assert!(
        active_taken < 0.0,
        "energy taken from the port {active_taken}"
    );
    // with it the port never gives out more than it received
    assert!(
        passive_taken >= -1e-9,
        "energy taken from the port {passive_taken}"
    );
    assert!(
        passive_peak < 0.1 * active_peak,
        "{passive_peak} vs {active_peak}"
    );
}
