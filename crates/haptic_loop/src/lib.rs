//! haptic_loop: the 1 kHz loop of spectele, the part that runs while the
//! operator moves.
//!
//! - [`pose`]: poses, twists, wrenches and their conversions.
//! - [`coupling`]: the bilateral spring-damper coupling (eq. teleop).
//! - [`path`], [`guidance`]: the reference path and the guidance wrench (eq. traj_force).
//! - [`hybrid`]: how the wrenches reach robot and device (eqs. teleop, teleop_2).
//! - [`saturation`]: force, torque and velocity limits.
//! - [`passivity`]: the time-domain passivity observer and controller.
//! - [`kdtree`], [`rerank`]: the grasp set and its re-ranking (eqs. dq_error, re_ranking).
//! - [`workspace`]: device coordinates to the robot's world frame.
//! - [`controller`]: one tick of all of the above as a function of plain data.
//! - [`device`]: the `HapticDevice` and `Robot` traits; [`sim`]: simulated backends.
//! - [`watchdog`]: the safe state on stale inputs; [`handoff`]: lock-free updates.
//! - [`engine`]: one real-time tick (read, judge, control, command).
//! - [`protocol`]: the binary messages of the UDP backends ([`udp`]);
//!   [`shm`]: the shared-memory backends (versioned layout, seqlocks).
//! - [`scheduler`]: the absolute-time periodic clock and real-time set-up;
//!   [`stats`]: per-tick statistics readable live; [`runner`]: the loop on its own thread.
//! - [`config`], [`files`]: the binary's TOML configuration, grasp and path files.
//!
//! Pure Rust; the Python layer lives in the `spectele_py` crate.

pub mod config;
pub mod controller;
pub mod coupling;
pub mod device;
pub mod engine;
pub mod error;
pub mod files;
pub mod guidance;
pub mod handoff;
pub mod hybrid;
pub mod kdtree;
pub mod passivity;
pub mod path;
pub mod pose;
pub mod protocol;
pub mod rerank;
pub mod runner;
pub mod saturation;
pub mod scheduler;
pub mod shm;
pub mod sim;
pub mod stats;
pub mod udp;
pub mod watchdog;
pub mod workspace;

pub use error::{HapticError, Result};
