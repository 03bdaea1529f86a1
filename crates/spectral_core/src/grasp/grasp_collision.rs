//! Collision of a grasp with the scene: palm and fingers against every scene
//! point and against the table plane.
//!
//! What a grasp at TCP pose `(R, t)` and jaw width `w` occupies, in the hand
//! frame (see [`super::gripper`]), with the jaws opened to the pre-grasp
//! opening `o = min(w + 2 margin, max_opening)` while the hand approaches along
//! `+z` from `approach_distance` back:
//!
//! - the palm and its approach corridor: the palm box swept back along `-z` by
//!   the approach distance;
//! - each finger: its pad at opening `o` swept back along the approach, and
//!   the closing sweep from `o` in to the contact, which stops `contact_tolerance`
//!   short of the contact plane (the surface may rise that much under the pad);
//!   against points of other objects the finger keeps `foreign_clearance`
//!   more room across, outwards and beyond its tip: a scan puts a surface up
//!   to about a voxel off, and a finger that grazes a neighbour's scanned
//!   surface touches the neighbour; against samples of unseen space it keeps
//!   `occluded_clearance`, which also covers the grid cell each sample stands for;
//! - optionally, points of other objects between the closed pads (a second
//!   object caught in the grasp);
//! - the table: the palm and fingers at the grasp and at the pre-grasp pose
//!   stay on the upper side of the plane.
//!
//! The union of a finger's approach and closing sweeps is not a box, but its
//! bounding box adds only space inside the palm corridor, so each part is one
//! box and the union is exact. [`check_grasp`] tests one grasp against all
//! points (the reference); [`HandFrameGrid`] (in [`super::hand_frame_grid`])
//! answers the same questions for many grasps of one hand orientation at once.

use parry3d_f64::math::{Matrix, Pose, Rotation, Vector};
use parry3d_f64::query::details::intersection_test_support_map_halfspace;
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::{Cuboid, HalfSpace};

use super::gripper::{HandBox, ParallelJawGripper};
use super::vec3::{dot, from_frame, norm, scale, sub, to_frame, Vec3};
use crate::error::{Result, SpectralError};

pub use super::hand_frame_grid::HandFrameGrid;

/// What a scene point is to a grasp, in order of the room the fingers keep
/// from it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord)]
#[repr(u8)]
pub enum PointKind {
    /// A point of the object grasped (the pads touch it).
    #[default]
    Object = 0,
    /// A point of another object.
    Foreign = 1,
    /// A sample of space the cameras did not see through (a foreign point
    /// that stands for the grid cell around it).
    Occluded = 2,
}

/// The table top: points `p` with `normal . p >= offset` are above it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TablePlane {
    /// Unit normal pointing up, out of the table.
    pub normal: Vec3,
    pub offset: f64,
}

impl TablePlane {
    /// The plane of unit-normalised `normal` at signed height `offset` along it.
    pub fn new(normal: Vec3, offset: f64) -> Result<Self> {
        let length = norm(normal);
        if !(length.is_finite() && length > 1e-12 && offset.is_finite()) {
            return Err(SpectralError::OutOfRange {
                what: "table plane",
                accepted: "a finite non-zero normal and a finite offset".into(),
                got: format!("normal {normal:?}, offset {offset}"),
            });
        }
        Ok(Self {
            normal: scale(normal, 1.0 / length),
            offset,
        })
    }
}

/// The gripper with the motion around a grasp that must be collision-free.
#[derive(Debug, Clone, Copy)]
pub struct CollisionModel {
    pub gripper: ParallelJawGripper,
    /// How far the surface may rise above the contact plane under a pad (m).
    pub contact_tolerance: f64,
    /// Extra opening on each side while approaching (m), where the gripper opens that far.
    pub pregrasp_margin: f64,
    /// The least room on each side while approaching (m): objects up to
    /// `max_opening - 2 min_pregrasp_margin` wide are grasped with the jaws
    /// fully open, the margin shrinking to what the opening leaves.
    pub min_pregrasp_margin: f64,
    /// Length of the straight approach along `+z` to the grasp (m).
    pub approach_distance: f64,
    /// Room the fingers keep from other objects' points (m).
    pub foreign_clearance: f64,
    /// Room the fingers keep from samples of unseen space (m).
    pub occluded_clearance: f64,
    pub table: Option<TablePlane>,
}

/// The hand-frame boxes of one grasp (relative to its TCP).
#[derive(Debug, Clone, Copy)]
pub struct Regions {
    /// Palm and its approach corridor.
    pub palm: HandBox,
    /// Finger 0 (`+y`) and finger 1 (`-y`): approach and closing sweeps.
    pub fingers: [HandBox; 2],
    /// The same grown by the foreign clearance (but not towards the other
    /// finger): only other objects' points count.
    pub fingers_clear: [HandBox; 2],
    /// The same grown by the occluded clearance: only unseen space counts.
    pub fingers_occluded: [HandBox; 2],
    /// Between the closed pads: only other objects' points count.
    pub between: HandBox,
}

/// A part of the grasp's motion that can collide (the discriminant counts rejections).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    Table = 0,
    Finger = 1,
    Palm = 2,
    ForeignBetweenPads = 3,
}

/// Which parts of a grasp collide.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CollisionReport {
    pub palm: bool,
    pub fingers: [bool; 2],
    pub foreign_between_pads: bool,
    pub table: bool,
}

impl CollisionReport {
    /// Whether anything collides.
    pub fn any(&self) -> bool {
        self.palm || self.fingers[0] || self.fingers[1] || self.foreign_between_pads || self.table
    }
}

impl CollisionModel {
    /// Checks the parameters (the gripper itself included).
    pub fn validate(&self) -> Result<()> {
        self.gripper.validate()?;
        for (what, value) in [
            ("contact_tolerance", self.contact_tolerance),
            ("pregrasp_margin", self.pregrasp_margin),
            ("min_pregrasp_margin", self.min_pregrasp_margin),
            ("approach_distance", self.approach_distance),
            ("foreign_clearance", self.foreign_clearance),
            ("occluded_clearance", self.occluded_clearance),
        ] {
            if !(value.is_finite() && (0.0..10.0).contains(&value)) {
                return Err(SpectralError::OutOfRange {
                    what,
                    accepted: "a length in [0, 10) m".into(),
                    got: value.to_string(),
                });
            }
        }
        if self.min_pregrasp_margin > self.pregrasp_margin {
            return Err(SpectralError::OutOfRange {
                what: "min_pregrasp_margin",
                accepted: format!(
                    "a length up to pregrasp_margin ({} m)",
                    self.pregrasp_margin
                ),
                got: self.min_pregrasp_margin.to_string(),
            });
        }
        if self.contact_tolerance >= 0.5 * self.gripper.pad_thickness.max(1e-3) + 0.01 {
            return Err(SpectralError::OutOfRange {
                what: "contact_tolerance",
                accepted: "at most 10 mm more than half the pad thickness".into(),
                got: self.contact_tolerance.to_string(),
            });
        }
        Ok(())
    }

    /// Jaw opening while approaching a grasp of width `width`.
    pub fn pregrasp_opening(&self, width: f64) -> f64 {
        (width + 2.0 * self.pregrasp_margin).min(self.gripper.max_opening)
    }

    /// The widest jaw width a grasp may have: the jaws approach with at least
    /// the least pre-grasp margin (and the contact tolerance) of room on each side.
    pub fn max_width(&self) -> f64 {
        self.gripper.max_opening - 2.0 * self.contact_tolerance.max(self.min_pregrasp_margin)
    }

    /// The boxes of a grasp of width `width`, relative to its TCP.
    pub fn regions(&self, width: f64) -> Regions {
        let g = &self.gripper;
        let d = self.approach_distance;
        let half_len = 0.5 * g.pad_length;
        let half_w = 0.5 * g.pad_width;
        let mut palm = g.palm_box();
        palm.lo[2] -= d;
        let inner = 0.5 * width + self.contact_tolerance;
        let outer = 0.5 * self.pregrasp_opening(width) + g.pad_thickness;
        let finger = |sign: f64| {
            let (y0, y1) = if sign > 0.0 {
                (inner, outer)
            } else {
                (-outer, -inner)
            };
            HandBox {
                lo: [-half_w, y0, -half_len - d],
                hi: [half_w, y1, half_len],
            }
        };
        let clear = |sign: f64, c: f64| {
            let HandBox { mut lo, mut hi } = finger(sign);
            lo[0] -= c;
            hi[0] += c;
            hi[2] += c;
            if sign > 0.0 {
                hi[1] += c;
            } else {
                lo[1] -= c;
            }
            HandBox { lo, hi }
        };
        Regions {
            palm,
            fingers: [finger(1.0), finger(-1.0)],
            fingers_clear: [1.0, -1.0].map(|sign| clear(sign, self.foreign_clearance)),
            fingers_occluded: [1.0, -1.0].map(|sign| clear(sign, self.occluded_clearance)),
            between: HandBox {
                lo: [-half_w, -inner, -half_len],
                hi: [half_w, inner, half_len],
            },
        }
    }

    /// Whether the palm and fingers stay above the table at the grasp (jaws at
    /// the pre-grasp opening and closed to `width`) and at the pre-grasp pose.
    /// Always true without a table.
    pub fn clear_of_table(&self, axes: &[Vec3; 3], tcp: Vec3, width: f64) -> bool {
        let Some(table) = self.table else {
            return true;
        };
        let g = &self.gripper;
        let plane = HalfSpace::new(Vector::new(
            table.normal[0],
            table.normal[1],
            table.normal[2],
        ));
        let on_plane = scale(table.normal, table.offset);
        let plane_pose = Pose::from_translation(Vector::new(on_plane[0], on_plane[1], on_plane[2]));
        let rotation = Rotation::from_mat3(&Matrix::from_cols(
            Vector::from_array(axes[0]),
            Vector::from_array(axes[1]),
            Vector::from_array(axes[2]),
        ));
        let opening = self.pregrasp_opening(width);
        let boxes = [
            (g.palm_box(), 0.0),
            (g.palm_box(), -self.approach_distance),
            (g.finger_box(0, opening), 0.0),
            (g.finger_box(1, opening), 0.0),
            (g.finger_box(0, opening), -self.approach_distance),
            (g.finger_box(1, opening), -self.approach_distance),
            (g.finger_box(0, width), 0.0),
            (g.finger_box(1, width), 0.0),
        ];
        boxes.iter().all(|(hand_box, back)| {
            let (centre, half) = hand_box.centre_half();
            let centre = [centre[0], centre[1], centre[2] + back];
            let world = from_frame(axes, centre);
            let p = [world[0] + tcp[0], world[1] + tcp[1], world[2] + tcp[2]];
            let box_pose = Pose::from_parts(Vector::new(p[0], p[1], p[2]), rotation);
            let cuboid = Cuboid::new(Vector::from_array(half));
            let pos12 = box_pose.inv_mul(&plane_pose);
            !intersection_test_support_map_halfspace(&pos12, &cuboid, &plane)
        })
    }
}

/// The reference check of one grasp against every scene point (`kinds[i]`:
/// what point `i` is, see [`PointKind`]; `None`: all are the object's).
pub fn check_grasp(
    model: &CollisionModel,
    scene: &[Vec3],
    kinds: Option<&[PointKind]>,
    axes: &[Vec3; 3],
    tcp: Vec3,
    width: f64,
) -> CollisionReport {
    let regions = model.regions(width);
    let as_cuboid = |b: &HandBox| {
        let (centre, half) = b.centre_half();
        (centre, Cuboid::new(Vector::from_array(half)))
    };
    let palm = as_cuboid(&regions.palm);
    let fingers = regions.fingers.map(|b| as_cuboid(&b));
    let between = as_cuboid(&regions.between);
    let clear = regions.fingers_clear.map(|b| as_cuboid(&b));
    let occluded = regions.fingers_occluded.map(|b| as_cuboid(&b));
    let inside = |(centre, cuboid): &(Vec3, Cuboid), q: Vec3| {
        cuboid.contains_local_point(Vector::from_array(sub(q, *centre)))
    };
    let mut report = CollisionReport {
        table: !model.clear_of_table(axes, tcp, width),
        ..Default::default()
    };
    for (i, &p) in scene.iter().enumerate() {
        let q = to_frame(axes, sub(p, tcp));
        report.palm |= inside(&palm, q);
        let kind = kinds.map_or(PointKind::Object, |k| k[i]);
        for f in 0..2 {
            report.fingers[f] |= inside(&fingers[f], q)
                || (kind >= PointKind::Foreign && inside(&clear[f], q))
                || (kind == PointKind::Occluded && inside(&occluded[f], q));
        }
        if kind >= PointKind::Foreign {
            report.foreign_between_pads |= inside(&between, q);
        }
    }
    report
}

/// Whether `axes` is a right-handed orthonormal frame (to 1e-9).
pub fn is_frame(axes: &[Vec3; 3]) -> bool {
    let ok = |a: f64, b: f64| (a - b).abs() < 1e-9;
    (0..3).all(|i| ok(dot(axes[i], axes[i]), 1.0))
        && ok(dot(axes[0], axes[1]), 0.0)
        && ok(dot(axes[1], axes[2]), 0.0)
        && ok(dot(axes[0], axes[2]), 0.0)
        && ok(dot(super::vec3::cross(axes[0], axes[1]), axes[2]), 1.0)
}
