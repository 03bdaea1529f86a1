//! The planner's settings, their defaults and their validation.

use super::TablePlane;
use crate::error::{Result, SpectralError};
use crate::grasp::gripper::ParallelJawGripper;

/// Everything the planner can be told; [`Default`] gives the documented defaults.
#[derive(Debug, Clone)]
pub struct GraspOptions {
    /// Bandwidth of the BEGIs and of the SO(3) correlation (power of two).
    pub bandwidth: usize,
    /// Keep rotations whose correlation exceeds this fraction of the largest (`tc_r`).
    pub correlation_threshold: f64,
    /// Approach directions tried about each closing axis.
    pub rotations_about_axis: usize,
    /// Coulomb friction coefficient at the contacts.
    pub friction: f64,
    /// Smallest step of the pad slide along the approach axis (m); the slides
    /// spread evenly over the whole range the pads allow.
    pub slide_step: f64,
    /// Most slides along the approach axis per contact pair.
    pub max_slides: usize,
    /// Most sideways slides (across the pad width) per contact pair.
    pub max_side_slides: usize,
    /// Contacts stay this far inside the pad borders (m).
    pub pad_margin: f64,
    /// The deepest pose leaves this gap between the palm and the nearest scene point (m).
    pub palm_clearance: f64,
    /// See [`crate::grasp::grasp_collision::CollisionModel`].
    pub contact_tolerance: f64,
    pub pregrasp_margin: f64,
    pub min_pregrasp_margin: f64,
    pub approach_distance: f64,
    pub foreign_clearance: f64,
    pub occluded_clearance: f64,
    pub table: Option<TablePlane>,
    /// Palm and fingers keep this far above the table (m).
    pub table_clearance: f64,
    /// Reject grasps with scene points of other objects between the pads.
    pub reject_foreign_between_pads: bool,
    /// Scene points farther than this from every object point belong to other objects (m).
    pub object_tolerance: f64,
    /// Ball radius (m) and width (fraction of the radius) of the LoCoMo match.
    pub locomo_radius: f64,
    pub locomo_sigma: f64,
    /// Grasps closer than this (m) and this angle (rad) to a better one are merged.
    pub merge_distance: f64,
    pub merge_angle: f64,
    /// Cell edge of the hand-frame collision grid (m).
    pub collision_cell: f64,
    /// Stability factors of the score (see `stability`): width (m) of the
    /// penalty on the lever arm of the object's centroid (infinite: none), the
    /// exponent of the preference for approaches from above (0: none; needs a
    /// table), and that of the preference for contact patches centred on the pads (0: none).
    pub com_sigma: f64,
    pub approach_weight: f64,
    pub centring_weight: f64,
    /// Grasps with a contact within this distance (m) of a scene point rank
    /// before those without (see `seen_contact`); None: by score alone.
    pub seen_contact: Option<f64>,
    /// Return at most this many grasps (0: all).
    pub max_grasps: usize,
}

impl Default for GraspOptions {
    fn default() -> Self {
        Self {
            bandwidth: 16,
            correlation_threshold: 0.5,
            rotations_about_axis: 24,
            friction: 0.5,
            // The merge distance: every distinct pose along the pads is tried.
            slide_step: 0.002,
            max_slides: 20,
            max_side_slides: 3,
            pad_margin: 0.002,
            palm_clearance: 0.005,
            contact_tolerance: 0.001,
            pregrasp_margin: 0.01,
            min_pregrasp_margin: 0.002,
            approach_distance: 0.10,
            foreign_clearance: 0.002,
            // The foreign clearance plus half the 5 mm grid of `unobserved`'s samples.
            occluded_clearance: 0.0045,
            table: None,
            table_clearance: 0.005,
            reject_foreign_between_pads: true,
            object_tolerance: 0.002,
            locomo_radius: 0.008,
            locomo_sigma: 0.3,
            merge_distance: 0.002,
            merge_angle: 5f64.to_radians(),
            collision_cell: 0.004,
            com_sigma: 0.05,
            approach_weight: 1.0,
            centring_weight: 1.0,
            seen_contact: Some(0.004),
            max_grasps: 0,
        }
    }
}

pub(super) fn check_options(o: &GraspOptions, gripper: &ParallelJawGripper) -> Result<()> {
    let positive = |what: &'static str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(SpectralError::OutOfRange {
                what,
                accepted: "a finite number > 0".into(),
                got: v.to_string(),
            })
        }
    };
    positive("slide_step", o.slide_step)?;
    positive("object_tolerance", o.object_tolerance)?;
    positive("collision_cell", o.collision_cell)?;
    if o.com_sigma.is_nan() || o.com_sigma <= 0.0 {
        return Err(SpectralError::OutOfRange {
            what: "com_sigma",
            accepted: "a length > 0 (m), or infinity for no centre-of-mass term".into(),
            got: o.com_sigma.to_string(),
        });
    }
    for (what, v) in [
        ("approach_weight", o.approach_weight),
        ("centring_weight", o.centring_weight),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(SpectralError::OutOfRange {
                what,
                accepted: "a finite number >= 0 (0: the term is off)".into(),
                got: v.to_string(),
            });
        }
    }
    if !(o.table_clearance.is_finite() && (0.0..0.1).contains(&o.table_clearance)) {
        return Err(SpectralError::OutOfRange {
            what: "table_clearance",
            accepted: "a length in [0, 0.1) m".into(),
            got: o.table_clearance.to_string(),
        });
    }
    if !(o.palm_clearance.is_finite() && (0.0..0.1).contains(&o.palm_clearance)) {
        return Err(SpectralError::OutOfRange {
            what: "palm_clearance",
            accepted: "a length in [0, 0.1) m".into(),
            got: o.palm_clearance.to_string(),
        });
    }
    if o.collision_cell < 5e-4 {
        return Err(SpectralError::OutOfRange {
            what: "collision_cell",
            accepted: "at least 0.0005 m".into(),
            got: o.collision_cell.to_string(),
        });
    }
    if let Some(d) = o.seen_contact {
        if !(d.is_finite() && d >= 0.0) {
            return Err(SpectralError::OutOfRange {
                what: "seen_contact",
                accepted: "a finite distance >= 0 (m), or none".into(),
                got: d.to_string(),
            });
        }
    }
    if !(o.merge_distance.is_finite() && o.merge_distance >= 0.0) {
        return Err(SpectralError::OutOfRange {
            what: "merge_distance",
            accepted: "a length >= 0 (m)".into(),
            got: o.merge_distance.to_string(),
        });
    }
    if !(o.merge_angle.is_finite() && (0.0..=std::f64::consts::PI).contains(&o.merge_angle)) {
        return Err(SpectralError::OutOfRange {
            what: "merge_angle",
            accepted: "an angle in [0, pi] (rad)".into(),
            got: o.merge_angle.to_string(),
        });
    }
    if o.rotations_about_axis == 0 || o.rotations_about_axis > 360 {
        return Err(SpectralError::OutOfRange {
            what: "rotations_about_axis",
            accepted: "an integer in [1, 360]".into(),
            got: o.rotations_about_axis.to_string(),
        });
    }
    if o.max_slides == 0 || o.max_side_slides == 0 {
        return Err(SpectralError::OutOfRange {
            what: "max_slides and max_side_slides",
            accepted: "integers >= 1".into(),
            got: "0".into(),
        });
    }
    let limit = 0.25 * gripper.pad_width.min(gripper.pad_length);
    if !(o.pad_margin.is_finite() && o.pad_margin >= 0.0 && o.pad_margin < limit) {
        return Err(SpectralError::OutOfRange {
            what: "pad_margin",
            accepted: format!("a length in [0, {limit}) m (a quarter of the pad)"),
            got: o.pad_margin.to_string(),
        });
    }
    Ok(())
}
