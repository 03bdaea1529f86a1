//! Shared-memory backends, for a simulation in another process on the same
//! machine (the MuJoCo cell in Python). One file (e.g. under `/dev/shm`) is
//! mapped by both sides; each direction has its own slot guarded by a seqlock.
//!
//! Layout, version 1, little-endian, 2048 bytes:
//!
//! | offset | content |
//! |-------:|---------|
//! | 0 | magic `b"SPHLSHM\0"` |
//! | 8 | u32 layout version, [`LAYOUT_VERSION`] |
//! | 12 | u32 total size in bytes, [`REGION_LEN`] |
//! | 16 .. 64 | zero |
//! | 64 | slot: device state, 14 f64: position xyz, quaternion wxyz, linear velocity, angular velocity, buttons |
//! | 256 | slot: device command, 6 f64: force xyz, torque xyz (device base frame) |
//! | 512 | slot: robot state, 56 f64: position, quaternion wxyz, linear and angular velocity (world frame), dof, then the 6x7 Jacobian column by column |
//! | 1024 | slot: robot command, 9 f64: mode (0 wrench, 1 joint torques, 2 hold pose), dof, 7 values (as in [`crate::protocol`]) |
//!
//! Every slot starts with a u64 sequence and a u64 timestamp (ns, the
//! writer's CLOCK_MONOTONIC, e.g. Python's `time.monotonic_ns()`), then the
//! values. A writer makes the sequence odd, writes timestamp and values, then
//! makes it even (one higher again). A reader copies the slot and keeps the
//! copy only if the sequence was even and unchanged across the copy; after a
//! few failed tries it keeps its previous sample for this tick. A sample is
//! new when its sequence differs from the last one read; the watchdog judges
//! freshness by its timestamp.

use std::fs::OpenOptions;
use std::os::fd::AsRawFd;
use std::path::Path;
use std::ptr::{self, NonNull};
use std::sync::atomic::{fence, AtomicU64, Ordering};
use std::sync::Arc;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

use crate::device::{
    CommandMode, DeviceSample, HapticDevice, Jacobian, JointTorques, Robot, RobotCommand,
    RobotSample, MAX_DOF,
};
use crate::error::{HapticError, Result};
use crate::pose::{Twist, Wrench};

pub const MAGIC: [u8; 8] = *b"SPHLSHM\0";
pub const LAYOUT_VERSION: u32 = 1;
pub const REGION_LEN: usize = 2048;

/// A slot: byte offset and number of f64 values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Slot {
    pub offset: usize,
    pub values: usize,
}

pub const DEVICE_STATE: Slot = Slot {
    offset: 64,
    values: 14,
};
pub const DEVICE_COMMAND: Slot = Slot {
    offset: 256,
    values: 6,
};
pub const ROBOT_STATE: Slot = Slot {
    offset: 512,
    values: 56,
};
pub const ROBOT_COMMAND: Slot = Slot {
    offset: 1024,
    values: 9,
};

/// Tries of a seqlock read before giving up for this tick.
const READ_TRIES: usize = 4;

/// A mapped region (see the module documentation).
pub struct SharedRegion {
    base: NonNull<u8>,
}

// The region is plain memory shared through seqlocks; access is by raw pointers.
unsafe impl Send for SharedRegion {}
unsafe impl Sync for SharedRegion {}

impl SharedRegion {
    /// Opens (creating if needed) and maps the region at `path`. A new or
    /// empty file is initialised; an existing one must have the right magic,
    /// version and size.
    pub fn open(path: &Path) -> Result<Arc<Self>> {
        let what = || format!("opening shared memory {}", path.display());
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(path)
            .map_err(|e| HapticError::io(what(), &e))?;
        let len = file
            .metadata()
            .map_err(|e| HapticError::io(what(), &e))?
            .len();
        let fresh = len == 0;
        if fresh {
            file.set_len(REGION_LEN as u64)
                .map_err(|e| HapticError::io(what(), &e))?;
        } else if len != REGION_LEN as u64 {
            return Err(HapticError::Io {
                what: what(),
                message: format!(
                    "the file is {len} bytes, a layout-{LAYOUT_VERSION} region is {REGION_LEN}"
                ),
            });
        }
        // SAFETY: mapping a file we opened read-write, of the length checked above.
        let p = unsafe {
            libc::mmap(
                ptr::null_mut(),
                REGION_LEN,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                file.as_raw_fd(),
                0,
            )
        };
        if p == libc::MAP_FAILED {
            return Err(HapticError::io(what(), &std::io::Error::last_os_error()));
        }
        let region = Self {
            base: NonNull::new(p as *mut u8)
                .ok_or_else(|| HapticError::State("mmap returned null".into()))?,
        };
        // SAFETY: the header lies within the mapping.
        unsafe {
            let header = region.base.as_ptr();
            if fresh {
                ptr::copy_nonoverlapping(MAGIC.as_ptr(), header, 8);
                ptr::write_unaligned(header.add(8) as *mut u32, LAYOUT_VERSION.to_le());
                ptr::write_unaligned(header.add(12) as *mut u32, (REGION_LEN as u32).to_le());
            } else {
                let mut magic = [0u8; 8];
                ptr::copy_nonoverlapping(header, magic.as_mut_ptr(), 8);
                let version = u32::from_le(ptr::read_unaligned(header.add(8) as *const u32));
                if magic != MAGIC || version != LAYOUT_VERSION {
                    return Err(HapticError::Io {
                        what: what(),
                        message: format!(
                            "not a layout-{LAYOUT_VERSION} spectele haptic region (magic {magic:?}, version {version})"
                        ),
                    });
                }
            }
        }
        Ok(Arc::new(region))
    }

    fn sequence(&self, slot: Slot) -> &AtomicU64 {
        // SAFETY: slot offsets are 8-aligned within the page-aligned mapping,
        // which lives as long as `self`.
        unsafe { &*(self.base.as_ptr().add(slot.offset) as *const AtomicU64) }
    }

    /// Word `i` after the sequence (0: timestamp, 1..: values), accessed as
    /// an atomic so that the racing copy of a seqlock is well defined.
    fn word(&self, slot: Slot, i: usize) -> &AtomicU64 {
        debug_assert!(i <= slot.values);
        // SAFETY: i <= slot.values keeps the 8-aligned word inside its slot,
        // and every slot lies within the mapping, which lives as long as `self`.
        unsafe { &*(self.base.as_ptr().add(slot.offset + 8 + 8 * i) as *const AtomicU64) }
    }

    /// Writes a timestamp and `values` into `slot` under its seqlock.
    pub fn write(&self, slot: Slot, stamp_ns: u64, values: &[f64]) {
        let seq = self.sequence(slot);
        let s = seq.load(Ordering::Relaxed);
        let start = if s.is_multiple_of(2) { s + 1 } else { s + 2 };
        seq.store(start, Ordering::Relaxed);
        fence(Ordering::Release);
        self.word(slot, 0).store(stamp_ns, Ordering::Relaxed);
        for (i, v) in values.iter().take(slot.values).enumerate() {
            self.word(slot, 1 + i).store(v.to_bits(), Ordering::Relaxed);
        }
        seq.store(start + 1, Ordering::Release);
    }

    /// Copies `slot` into `out` if a consistent copy is had within a few
    /// tries: returns (sequence, timestamp).
    pub fn read(&self, slot: Slot, out: &mut [f64]) -> Option<(u64, u64)> {
        let seq = self.sequence(slot);
        for _ in 0..READ_TRIES {
            let before = seq.load(Ordering::Acquire);
            if !before.is_multiple_of(2) {
                std::hint::spin_loop();
                continue;
            }
            let stamp = self.word(slot, 0).load(Ordering::Relaxed);
            for (i, v) in out.iter_mut().take(slot.values).enumerate() {
                *v = f64::from_bits(self.word(slot, 1 + i).load(Ordering::Relaxed));
            }
            fence(Ordering::Acquire);
            if seq.load(Ordering::Relaxed) == before {
                return Some((before, stamp));
            }
        }
        None
    }
}

impl Drop for SharedRegion {
    fn drop(&mut self) {
        // SAFETY: unmapping the mapping made in `open`.
        unsafe {
            libc::munmap(self.base.as_ptr() as *mut libc::c_void, REGION_LEN);
        }
    }
}

fn pose_from(v: &[f64]) -> Option<Isometry3<f64>> {
    let q = Quaternion::new(v[3], v[4], v[5], v[6]);
    let n = q.norm();
    if v[..7].iter().any(|x| !x.is_finite()) || (n - 1.0).abs() >= 1e-3 {
        return None;
    }
    Some(Isometry3::from_parts(
        Translation3::new(v[0], v[1], v[2]),
        UnitQuaternion::from_quaternion(q),
    ))
}

fn twist_from(v: &[f64]) -> Option<Twist> {
    let t = Twist::new(
        Vector3::new(v[0], v[1], v[2]),
        Vector3::new(v[3], v[4], v[5]),
    );
    t.is_finite().then_some(t)
}

/// Encodes a device state as the slot's values (for drivers and tests).
pub fn device_state_values(s: &DeviceSample) -> [f64; 14] {
    let p = s.pose.translation.vector;
    let q = s.pose.rotation;
    let (l, a) = (s.twist.linear, s.twist.angular);
    [
        p.x,
        p.y,
        p.z,
        q.w,
        q.i,
        q.j,
        q.k,
        l.x,
        l.y,
        l.z,
        a.x,
        a.y,
        a.z,
        s.buttons as f64,
    ]
}

/// Encodes a robot state as the slot's values.
pub fn robot_state_values(s: &RobotSample) -> [f64; 56] {
    let mut v = [0.0; 56];
    let p = s.pose.translation.vector;
    let q = s.pose.rotation;
    v[..7].copy_from_slice(&[p.x, p.y, p.z, q.w, q.i, q.j, q.k]);
    v[7..10].copy_from_slice(s.twist.linear.as_slice());
    v[10..13].copy_from_slice(s.twist.angular.as_slice());
    v[13] = s.jacobian.dof as f64;
    for (j, c) in s.jacobian.columns.iter().enumerate().take(s.jacobian.dof) {
        v[14 + 6 * j..20 + 6 * j].copy_from_slice(c);
    }
    v
}

/// The device side of a region: reads device states, writes device commands.
pub struct ShmDevice {
    region: Arc<SharedRegion>,
    last_sequence: u64,
    latest: DeviceSample,
    buf: [f64; 14],
}

impl ShmDevice {
    pub fn new(region: Arc<SharedRegion>) -> Self {
        Self {
            region,
            last_sequence: 0,
            latest: DeviceSample::default(),
            buf: [0.0; 14],
        }
    }
}

impl HapticDevice for ShmDevice {
    fn read(&mut self, _now_ns: u64) -> DeviceSample {
        if let Some((seq, stamp)) = self.region.read(DEVICE_STATE, &mut self.buf) {
            if seq != self.last_sequence && seq != 0 {
                let v = &self.buf;
                if let (Some(pose), Some(twist)) = (pose_from(v), twist_from(&v[7..13])) {
                    self.latest = DeviceSample {
                        pose,
                        twist,
                        buttons: v[13] as u32,
                        stamp_ns: stamp,
                    };
                }
                self.last_sequence = seq;
            }
        }
        self.latest
    }

    fn command(&mut self, wrench: &Wrench, now_ns: u64) {
        let f = &wrench.force;
        let t = &wrench.torque;
        self.region
            .write(DEVICE_COMMAND, now_ns, &[f.x, f.y, f.z, t.x, t.y, t.z]);
    }
}

/// The robot side of a region: reads robot states, writes robot commands.
pub struct ShmRobot {
    region: Arc<SharedRegion>,
    mode: CommandMode,
    last_sequence: u64,
    latest: RobotSample,
    buf: [f64; 56],
}

impl ShmRobot {
    pub fn new(region: Arc<SharedRegion>, mode: CommandMode) -> Self {
        Self {
            region,
            mode,
            last_sequence: 0,
            latest: RobotSample::default(),
            buf: [0.0; 56],
        }
    }
}

impl Robot for ShmRobot {
    fn read(&mut self, _now_ns: u64) -> RobotSample {
        if let Some((seq, stamp)) = self.region.read(ROBOT_STATE, &mut self.buf) {
            if seq != self.last_sequence && seq != 0 {
                let v = &self.buf;
                let dof = v[13];
                let dof_ok = dof >= 1.0 && dof <= MAX_DOF as f64 && dof.fract() == 0.0;
                let jac_ok = v[14..].iter().all(|x| x.is_finite());
                if let (Some(pose), Some(twist), true, true) =
                    (pose_from(v), twist_from(&v[7..13]), dof_ok, jac_ok)
                {
                    let mut jacobian = Jacobian {
                        dof: dof as usize,
                        columns: [[0.0; 6]; MAX_DOF],
                    };
                    for (j, c) in jacobian.columns.iter_mut().enumerate().take(dof as usize) {
                        c.copy_from_slice(&v[14 + 6 * j..20 + 6 * j]);
                    }
                    self.latest = RobotSample {
                        pose,
                        twist,
                        jacobian,
                        stamp_ns: stamp,
                    };
                }
                self.last_sequence = seq;
            }
        }
        self.latest
    }

    fn command(&mut self, command: &RobotCommand, now_ns: u64) {
        let mut v = [0.0; 9];
        match command {
            RobotCommand::Wrench(w) => {
                v[1] = 6.0;
                v[2..5].copy_from_slice(w.force.as_slice());
                v[5..8].copy_from_slice(w.torque.as_slice());
            }
            RobotCommand::JointTorques(JointTorques { dof, values }) => {
                v[0] = 1.0;
                v[1] = *dof as f64;
                v[2..9].copy_from_slice(values);
            }
            RobotCommand::HoldPose(p) => {
                let q = p.rotation;
                let t = p.translation.vector;
                v = [2.0, 7.0, t.x, t.y, t.z, q.w, q.i, q.j, q.k];
            }
        }
        self.region.write(ROBOT_COMMAND, now_ns, &v);
    }

    fn command_mode(&self) -> CommandMode {
        self.mode
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_path(name: &str) -> std::path::PathBuf {
        let p =
            std::env::temp_dir().join(format!("spectele-shm-test-{}-{name}", std::process::id()));
        let _ = std::fs::remove_file(&p);
        p
    }

    #[test]
    fn two_mappings_see_each_others_writes() {
        let path = temp_path("pair");
        let sim_side = SharedRegion::open(&path).unwrap();
        let loop_side = SharedRegion::open(&path).unwrap();
        let mut robot = ShmRobot::new(loop_side.clone(), CommandMode::JointTorque);
        assert_eq!(robot.read(0).stamp_ns, 0, "nothing written yet");
        let sample = RobotSample {
            pose: Isometry3::new(Vector3::new(0.4, 0.0, 0.3), Vector3::new(0.0, 1.0, 0.0)),
            twist: Twist::new(Vector3::x(), Vector3::y()),
            jacobian: Jacobian::cartesian(),
            stamp_ns: 77,
        };
        sim_side.write(ROBOT_STATE, 77, &robot_state_values(&sample));
        let got = robot.read(0);
        assert_eq!(got.stamp_ns, 77);
        assert!(
            (got.pose.to_homogeneous() - sample.pose.to_homogeneous())
                .abs()
                .max()
                < 1e-12
        );
        assert_eq!(got.jacobian, sample.jacobian);
        robot.command(&RobotCommand::HoldPose(sample.pose), 80);
        let mut v = [0.0; 9];
        let (_, stamp) = sim_side.read(ROBOT_COMMAND, &mut v).unwrap();
        assert_eq!((stamp, v[0], v[2]), (80, 2.0, 0.4));
        // a file of the wrong size is refused
        let bad = temp_path("bad");
        std::fs::write(&bad, [0u8; 100]).unwrap();
        assert!(SharedRegion::open(&bad).is_err());
        let _ = std::fs::remove_file(&bad);
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn seqlock_never_yields_a_torn_copy() {
        let path = temp_path("torn");
        let writer = SharedRegion::open(&path).unwrap();
        let reader = SharedRegion::open(&path).unwrap();
        let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let w = {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let mut k = 0u64;
                while !stop.load(Ordering::Relaxed) {
                    k += 1;
                    writer.write(ROBOT_STATE, k, &[k as f64; 56]);
                    // leave the slot alone for a moment, as a 1 kHz writer does for long
                    for _ in 0..(k % 64) {
                        std::hint::spin_loop();
                    }
                }
            })
        };
        let mut buf = [0.0; 56];
        let mut consistent = 0;
        let mut tries = 0u64;
        while consistent < 20_000 && tries < 50_000_000 {
            tries += 1;
            if let Some((_, stamp)) = reader.read(ROBOT_STATE, &mut buf) {
                assert!(
                    buf.iter().all(|&v| v == stamp as f64),
                    "torn copy at {stamp}"
                );
                consistent += 1;
            }
        }
        stop.store(true, Ordering::Relaxed);
        w.join().unwrap();
        assert!(consistent > 0, "no consistent copy in {tries} tries");
        let _ = std::fs::remove_file(&path);
    }
}
