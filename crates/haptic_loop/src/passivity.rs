//! Time-domain passivity observer and controller (Hannaford and Ryu 2002) at
//! the device port.
//!
//! The observer integrates the energy that flows from the operator into the
//! controller, `E(n) = E(n-1) - dt F(n) . v(n)`, with `F` the wrench the
//! controller applies to the handle and `v` the handle's twist. A passive
//! controller keeps `E >= 0`. When a step would leave `E < 0` (the controller
//! has produced energy, e.g. stiff guidance with delay), the passivity
//! controller adds a damper `alpha` along the motion, with
//! `alpha = -E / (dt |v|^2)`, exactly dissipating the excess; `alpha` is capped
//! so that the damper itself stays within what the device can render.

use crate::pose::{Twist, Wrench};

/// Observer state and the largest damping it may add.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PassivityController {
    energy: f64,
    /// Largest added damping, N s/m (also used, in N m s/rad, for rotation).
    pub max_damping: f64,
    last_damping: f64,
}

impl PassivityController {
    pub fn new(max_damping: f64) -> Self {
        Self {
            energy: 0.0,
            max_damping,
            last_damping: 0.0,
        }
    }

    /// Energy observed so far (J): positive while the port is passive.
    pub fn energy(&self) -> f64 {
        self.energy
    }

    /// Damping added at the last step.
    pub fn last_damping(&self) -> f64 {
        self.last_damping
    }

    pub fn reset(&mut self) {
        self.energy = 0.0;
        self.last_damping = 0.0;
    }

    /// The wrench to apply to the handle instead of `wrench`, keeping the port
    /// passive, after a step of `dt` seconds with the handle at `twist`.
    pub fn apply(&mut self, wrench: &Wrench, twist: &Twist, dt: f64) -> Wrench {
        let power_out = wrench.power(twist);
        let energy = self.energy - dt * power_out;
        let v2 = twist.linear.norm_squared() + twist.angular.norm_squared();
        if energy >= 0.0 || v2 <= f64::MIN_POSITIVE || dt <= 0.0 {
            self.energy = energy;
            self.last_damping = 0.0;
            return *wrench;
        }
        let alpha = (-energy / (dt * v2)).min(self.max_damping);
        self.last_damping = alpha;
        let out = Wrench::new(
            wrench.force - twist.linear * alpha,
            wrench.torque - twist.angular * alpha,
        );
        self.energy = energy + dt * alpha * v2;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn an_active_wrench_is_damped_back_to_zero_energy() {
        let mut pc = PassivityController::new(1e6);
        let twist = Twist::new(Vector3::new(0.2, 0.0, 0.0), Vector3::zeros());
        // a wrench pushing along the motion injects energy
        let push = Wrench::new(Vector3::new(5.0, 0.0, 0.0), Vector3::zeros());
        let out = pc.apply(&push, &twist, 1e-3);
        assert!(out.force.x < push.force.x);
        assert!(pc.energy().abs() < 1e-12);
        // a wrench against the motion is left alone and stores energy
        let brake = Wrench::new(Vector3::new(-5.0, 0.0, 0.0), Vector3::zeros());
        assert_eq!(pc.apply(&brake, &twist, 1e-3), brake);
        assert!(pc.energy() > 0.0);
    }

    #[test]
    fn stored_energy_pays_for_later_activity() {
        let mut pc = PassivityController::new(1e6);
        let twist = Twist::new(Vector3::new(0.1, 0.0, 0.0), Vector3::zeros());
        let f = Wrench::new(Vector3::x() * 2.0, Vector3::zeros());
        pc.apply(&-f, &twist, 1e-3);
        assert_eq!(pc.apply(&f, &twist, 1e-3), f);
        assert!(pc.energy().abs() < 1e-15);
    }
}
