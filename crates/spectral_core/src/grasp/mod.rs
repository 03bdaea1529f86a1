//! SpectGRASP grasp planning for parallel-jaw grippers (the paper's "Grasp
//! generation"; Adjigble et al. 2021, ranked by LoCoMo, Adjigble et al. 2018).
//!
//! - [`gripper`]: dimensions, boxes and finger contact surfaces of the gripper.
//! - [`grasp_candidates`]: hand orientations from the SO(3) correlation of BEGIs.
//! - [`force_closure`]: two-contact force closure in friction cones.
//! - [`locomo`]: the local contact moment match of object and pads.
//! - [`grasp_collision`]: palm, fingers and their sweeps against scene and table.
//! - [`hand_frame_grid`]: the scene binned in the hand frame for the fast queries.
//! - [`grasp_set`]: grasps as the planner returns them.
//! - [`grasp_merge`]: the merging of near-duplicate grasps.
//! - [`planner`]: the pipeline, [`planner::plan_grasps`].

// Small fixed-size loops over coordinates read best with indices.
#![allow(clippy::needless_range_loop)]

pub mod axis_binning;
pub mod force_closure;
pub mod grasp_candidates;
pub mod grasp_collision;
pub mod grasp_merge;
pub mod grasp_set;
pub mod gripper;
pub mod hand_frame_grid;
pub mod locomo;
pub mod planner;
pub mod vec3;

pub use grasp_collision::{check_grasp, CollisionModel, CollisionReport, PointKind, TablePlane};
pub use grasp_set::Grasp;
pub use gripper::ParallelJawGripper;
pub use planner::{plan_grasps, plan_grasps_among, GraspOptions, GraspPlan, PlanStats};
