//! The watchdog: when the device or the robot sample is older than
//! `stale_periods` periods (or missing), the loop goes to the safe state
//! (zero device force, robot holding the pose it had at the trip) and says
//! which input was stale. With `stale_periods` below 3 it trips at the first
//! tick more than `stale_periods` periods after the last fresh sample, so
//! within 3 periods. It re-arms after `rearm_ticks` consecutive fresh ticks.

use crate::error::{HapticError, Result};

/// Which inputs were stale at a trip (bit mask).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Stale(pub u8);

impl Stale {
    pub const DEVICE: u8 = 1;
    pub const ROBOT: u8 = 2;

    pub fn device(&self) -> bool {
        self.0 & Self::DEVICE != 0
    }

    pub fn robot(&self) -> bool {
        self.0 & Self::ROBOT != 0
    }

    /// A short sentence naming the stale inputs.
    pub fn describe(&self) -> &'static str {
        match (self.device(), self.robot()) {
            (true, true) => "device and robot inputs stale",
            (true, false) => "device input stale",
            (false, true) => "robot input stale",
            (false, false) => "inputs fresh",
        }
    }
}

/// What the watchdog decided at a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    Run,
    /// Safe state entered at this tick.
    Tripped(Stale),
    /// Safe state continues.
    Safe(Stale),
    /// Safe state left at this tick.
    Rearmed,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Watchdog {
    stale_after_ns: u64,
    rearm_ticks: u32,
    fresh_run: u32,
    safe: Option<Stale>,
    trips: u64,
}

impl Watchdog {
    /// A watchdog for a loop of `period_ns`, tripping on samples older than
    /// `stale_periods` periods (in [1, 3)), re-arming after `rearm_ticks`.
    pub fn new(period_ns: u64, stale_periods: f64, rearm_ticks: u32) -> Result<Self> {
        if !(1.0..3.0).contains(&stale_periods) || period_ns == 0 {
            return Err(HapticError::OutOfRange {
                what: "watchdog stale_periods",
                accepted: "a number of periods in [1, 3) and a positive period".into(),
                got: format!("{stale_periods} periods of {period_ns} ns"),
            });
        }
        Ok(Self {
            stale_after_ns: (stale_periods * period_ns as f64) as u64,
            rearm_ticks,
            fresh_run: 0,
            // starts safe until the inputs have been fresh for rearm_ticks
            safe: Some(Stale(Stale::DEVICE | Stale::ROBOT)),
            trips: 0,
        })
    }

    pub fn is_safe(&self) -> bool {
        self.safe.is_some()
    }

    /// Trips so far (the initial safe state before the first samples is not one).
    pub fn trips(&self) -> u64 {
        self.trips
    }

    fn stale(&self, now_ns: u64, stamp_ns: u64) -> bool {
        stamp_ns == 0 || now_ns.saturating_sub(stamp_ns) > self.stale_after_ns
    }

    /// The verdict for a tick at `now_ns` with samples stamped as given.
    pub fn check(&mut self, now_ns: u64, device_stamp_ns: u64, robot_stamp_ns: u64) -> Verdict {
        let mut stale = 0;
        if self.stale(now_ns, device_stamp_ns) {
            stale |= Stale::DEVICE;
        }
        if self.stale(now_ns, robot_stamp_ns) {
            stale |= Stale::ROBOT;
        }
        match (self.safe, stale) {
            (None, 0) => Verdict::Run,
            (None, s) => {
                self.safe = Some(Stale(s));
                self.fresh_run = 0;
                self.trips += 1;
                Verdict::Tripped(Stale(s))
            }
            (Some(reason), 0) => {
                self.fresh_run += 1;
                if self.fresh_run >= self.rearm_ticks {
                    self.safe = None;
                    Verdict::Rearmed
                } else {
                    Verdict::Safe(reason)
                }
            }
            (Some(_), s) => {
                self.fresh_run = 0;
                self.safe = Some(Stale(s));
                Verdict::Safe(Stale(s))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: u64 = 1_000_000;

    #[test]
    fn trips_within_three_periods_and_rearms() {
        let mut w = Watchdog::new(P, 2.0, 5).unwrap();
        let mut t = 0;
        for _ in 0..5 {
            t += P;
            w.check(t, t, t);
        }
        assert!(!w.is_safe());
        let last = t;
        let mut tripped_at = None;
        for _ in 0..10 {
            t += P;
            if let Verdict::Tripped(s) = w.check(t, last, t) {
                assert!(s.device() && !s.robot());
                tripped_at = Some(t);
                break;
            }
        }
        let at = tripped_at.expect("the watchdog trips");
        assert!(at - last <= 3 * P);
        assert_eq!(w.trips(), 1);
        for i in 0..5 {
            t += P;
            let v = w.check(t, t, t);
            assert_eq!(v == Verdict::Rearmed, i == 4);
        }
        assert!(!w.is_safe());
    }

    #[test]
    fn bad_thresholds_are_rejected() {
        assert!(Watchdog::new(P, 3.0, 1).is_err());
        assert!(Watchdog::new(P, 0.5, 1).is_err());
        assert!(Watchdog::new(0, 2.0, 1).is_err());
    }
}
