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
//! - optionally, points of other objects between the closed pads (a second
//!   object caught in the grasp);
//! - the table: the palm and fingers at the grasp and at the pre-grasp pose
//!   stay on the upper side of the plane.
//!
//! The union of a finger's approach and closing sweeps is not a box, but its
//! bounding box adds only space inside the palm corridor, so each part is one
//! box and the union is exact. [`check_grasp`] tests one grasp against all
//! points (the reference); [`HandFrameGrid`] answers the same questions for many
//! grasps of one hand orientation at once, from the scene points rotated into
//! the hand frame and binned on a grid across the approach axis with the
//! nearest and farthest point of each bin along it.

use parry3d_f64::math::{Matrix, Pose, Rotation, Vector};
use parry3d_f64::query::details::intersection_test_support_map_halfspace;
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::{Cuboid, HalfSpace};

use super::gripper::{HandBox, ParallelJawGripper};
use super::vec3::{dot, from_frame, norm, scale, sub, to_frame, Vec3};
use crate::error::{Result, SpectralError};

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
    /// Extra opening on each side while approaching (m).
    pub pregrasp_margin: f64,
    /// Length of the straight approach along `+z` to the grasp (m).
    pub approach_distance: f64,
    pub table: Option<TablePlane>,
}

/// The hand-frame boxes of one grasp (relative to its TCP).
#[derive(Debug, Clone, Copy)]
pub struct Regions {
    /// Palm and its approach corridor.
    pub palm: HandBox,
    /// Finger 0 (`+y`) and finger 1 (`-y`): approach and closing sweeps.
    pub fingers: [HandBox; 2],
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
            ("approach_distance", self.approach_distance),
        ] {
            if !(value.is_finite() && (0.0..10.0).contains(&value)) {
                return Err(SpectralError::OutOfRange {
                    what,
                    accepted: "a length in [0, 10) m".into(),
                    got: value.to_string(),
                });
            }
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
    /// half the pre-grasp margin (and the contact tolerance) of room on each side.
    pub fn max_width(&self) -> f64 {
        self.gripper.max_opening - 2.0 * self.contact_tolerance.max(0.5 * self.pregrasp_margin)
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
        Regions {
            palm,
            fingers: [finger(1.0), finger(-1.0)],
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

/// The reference check of one grasp against every scene point (`foreign[i]`:
/// point `i` belongs to another object than the one grasped; `None`: none does).
pub fn check_grasp(
    model: &CollisionModel,
    scene: &[Vec3],
    foreign: Option<&[bool]>,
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
    let fingers = [
        as_cuboid(&regions.fingers[0]),
        as_cuboid(&regions.fingers[1]),
    ];
    let between = as_cuboid(&regions.between);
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
        report.fingers[0] |= inside(&fingers[0], q);
        report.fingers[1] |= inside(&fingers[1], q);
        if foreign.is_some_and(|f| f[i]) {
            report.foreign_between_pads |= inside(&between, q);
        }
    }
    report
}

/// Scene points in the hand frame of one orientation, binned across the
/// approach axis: a grid over hand `(x, y)` whose cells list their points with
/// the smallest and largest hand `z` of the cell.
#[derive(Debug, Clone)]
pub struct HandFrameGrid {
    cell: f64,
    origin: [f64; 2],
    nx: usize,
    ny: usize,
    /// Hand-frame points grouped by cell, with their index in the scene.
    points: Vec<Vec3>,
    index: Vec<u32>,
    foreign: Vec<bool>,
    start: Vec<u32>,
    min_z: Vec<f64>,
    max_z: Vec<f64>,
    min_z_foreign: Vec<f64>,
    /// Scene index of each kept point while rebuilding.
    scratch_cells: Vec<u32>,
    scratch_rotated: Vec<Vec3>,
}

impl HandFrameGrid {
    /// An empty grid of cell edge `cell` (m); fill it with [`HandFrameGrid::rebuild`].
    pub fn new(cell: f64) -> Self {
        Self {
            cell,
            origin: [0.0; 2],
            nx: 0,
            ny: 0,
            points: Vec::new(),
            index: Vec::new(),
            foreign: Vec::new(),
            start: Vec::new(),
            min_z: Vec::new(),
            max_z: Vec::new(),
            min_z_foreign: Vec::new(),
            scratch_cells: Vec::new(),
            scratch_rotated: Vec::new(),
        }
    }

    /// Re-bins `scene` (world frame) for the hand axes `axes`; `foreign` as in
    /// [`check_grasp`] (empty: no foreign points). Only points whose hand
    /// `(x, y)` lie in `window` (lower and upper corners) are kept: the caller
    /// promises that no query reaches outside it.
    pub fn rebuild(
        &mut self,
        scene: &[Vec3],
        foreign: &[bool],
        axes: &[Vec3; 3],
        window: ([f64; 2], [f64; 2]),
    ) {
        self.rebuild_from(scene.len(), foreign, window, |i| to_frame(axes, scene[i]));
    }

    /// As [`HandFrameGrid::rebuild`], with the hand-frame coordinates of scene
    /// point `i` given by `hand(i)` (e.g. from projections shared by several
    /// orientations).
    pub fn rebuild_from(
        &mut self,
        count: usize,
        foreign: &[bool],
        window: ([f64; 2], [f64; 2]),
        hand: impl Fn(usize) -> Vec3,
    ) {
        let (wlo, whi) = window;
        self.scratch_rotated.clear();
        self.scratch_cells.clear();
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for i in 0..count {
            let q = hand(i);
            if q[0] < wlo[0] || q[0] > whi[0] || q[1] < wlo[1] || q[1] > whi[1] {
                continue;
            }
            for k in 0..2 {
                lo[k] = lo[k].min(q[k]);
                hi[k] = hi[k].max(q[k]);
            }
            self.scratch_rotated.push(q);
            self.scratch_cells.push(i as u32);
        }
        let n = self.scratch_rotated.len();
        if n == 0 {
            lo = [0.0; 2];
            hi = [0.0; 2];
        }
        let h = self.cell;
        self.origin = lo;
        self.nx = ((hi[0] - lo[0]) / h) as usize + 1;
        self.ny = ((hi[1] - lo[1]) / h) as usize + 1;
        let cells = self.nx * self.ny;
        self.start.clear();
        self.start.resize(cells + 1, 0);
        let cell_of = |q: &Vec3| {
            let ix = (((q[0] - lo[0]) / h) as usize).min(self.nx - 1);
            let iy = (((q[1] - lo[1]) / h) as usize).min(self.ny - 1);
            iy * self.nx + ix
        };
        for q in &self.scratch_rotated {
            self.start[cell_of(q) + 1] += 1;
        }
        for c in 0..cells {
            self.start[c + 1] += self.start[c];
        }
        self.points.clear();
        self.points.resize(n, [0.0; 3]);
        self.index.clear();
        self.index.resize(n, 0);
        self.foreign.clear();
        self.foreign.resize(n, false);
        self.min_z.clear();
        self.min_z.resize(cells, f64::INFINITY);
        self.max_z.clear();
        self.max_z.resize(cells, f64::NEG_INFINITY);
        self.min_z_foreign.clear();
        self.min_z_foreign.resize(cells, f64::INFINITY);
        // Fill each cell from its start (start[c] is advanced, then restored).
        for (k, q) in self.scratch_rotated.iter().enumerate() {
            let c = cell_of(q);
            let slot = self.start[c] as usize;
            self.start[c] += 1;
            let original = self.scratch_cells[k];
            self.points[slot] = *q;
            self.index[slot] = original;
            let is_foreign = foreign.get(original as usize).copied().unwrap_or(false);
            self.foreign[slot] = is_foreign;
            self.min_z[c] = self.min_z[c].min(q[2]);
            self.max_z[c] = self.max_z[c].max(q[2]);
            if is_foreign {
                self.min_z_foreign[c] = self.min_z_foreign[c].min(q[2]);
            }
        }
        for c in (1..=cells).rev() {
            self.start[c] = self.start[c - 1];
        }
        self.start[0] = 0;
    }

    /// A window that keeps every point ([`HandFrameGrid::rebuild`]).
    pub fn everything() -> ([f64; 2], [f64; 2]) {
        ([f64::NEG_INFINITY; 2], [f64::INFINITY; 2])
    }

    /// Cell index range `[first, last]` along axis `axis` covering `[lo, hi]`, if any.
    #[inline]
    fn range(&self, axis: usize, lo: f64, hi: f64) -> Option<(usize, usize)> {
        let count = if axis == 0 { self.nx } else { self.ny };
        let a = (lo - self.origin[axis]) / self.cell;
        let b = (hi - self.origin[axis]) / self.cell;
        if b < 0.0 || a >= count as f64 || count == 0 {
            return None;
        }
        Some((a.max(0.0) as usize, (b as usize).min(count - 1)))
    }

    /// Whether any binned point (any foreign point, if `foreign_only`) lies in
    /// the hand-frame box `b` (absolute hand coordinates, boundary included).
    pub fn any_in_box(&self, b: &HandBox, foreign_only: bool) -> bool {
        let Some((ix0, ix1)) = self.range(0, b.lo[0], b.hi[0]) else {
            return false;
        };
        let Some((iy0, iy1)) = self.range(1, b.lo[1], b.hi[1]) else {
            return false;
        };
        let nearest = if foreign_only {
            &self.min_z_foreign
        } else {
            &self.min_z
        };
        for iy in iy0..=iy1 {
            let row = iy * self.nx;
            for c in row + ix0..=row + ix1 {
                if nearest[c] > b.hi[2] || self.max_z[c] < b.lo[2] {
                    continue;
                }
                let (s, e) = (self.start[c] as usize, self.start[c + 1] as usize);
                for k in s..e {
                    if (!foreign_only || self.foreign[k]) && b.contains(self.points[k]) {
                        return true;
                    }
                }
            }
        }
        false
    }

    /// The smallest hand `z` of the binned points over the footprint
    /// `[lo, hi]` (hand `x`, `y`) that are at least `z_floor`; infinity if none.
    pub fn nearest_z(&self, lo: [f64; 2], hi: [f64; 2], z_floor: f64) -> f64 {
        let (Some((ix0, ix1)), Some((iy0, iy1))) =
            (self.range(0, lo[0], hi[0]), self.range(1, lo[1], hi[1]))
        else {
            return f64::INFINITY;
        };
        let mut best = f64::INFINITY;
        let h = self.cell;
        // Cells wholly inside the footprint answer from their nearest z alone.
        let inside = |i: usize, axis: usize| {
            let a = self.origin[axis] + i as f64 * h;
            a >= lo[axis] && a + h <= hi[axis]
        };
        for iy in iy0..=iy1 {
            let row = iy * self.nx;
            let row_inside = inside(iy, 1);
            for (ix, c) in (ix0..=ix1).zip(row + ix0..=row + ix1) {
                if self.max_z[c] < z_floor || self.min_z[c] >= best {
                    continue;
                }
                if row_inside && self.min_z[c] >= z_floor && inside(ix, 0) {
                    best = self.min_z[c];
                    continue;
                }
                for k in self.start[c] as usize..self.start[c + 1] as usize {
                    let q = self.points[k];
                    if q[2] >= z_floor
                        && q[2] < best
                        && q[0] >= lo[0]
                        && q[0] <= hi[0]
                        && q[1] >= lo[1]
                        && q[1] <= hi[1]
                    {
                        best = q[2];
                    }
                }
            }
        }
        best
    }

    /// The binned point in box `b` with the largest hand `y` (`largest`) or the
    /// smallest: `(hand-frame point, scene index)`.
    pub fn extreme_y(&self, b: &HandBox, largest: bool) -> Option<(Vec3, usize)> {
        let (ix0, ix1) = self.range(0, b.lo[0], b.hi[0])?;
        let (iy0, iy1) = self.range(1, b.lo[1], b.hi[1])?;
        let mut best: Option<(Vec3, usize)> = None;
        let rows: Box<dyn Iterator<Item = usize>> = if largest {
            Box::new((iy0..=iy1).rev())
        } else {
            Box::new(iy0..=iy1)
        };
        for iy in rows {
            let row = iy * self.nx;
            for c in row + ix0..=row + ix1 {
                if self.min_z[c] > b.hi[2] || self.max_z[c] < b.lo[2] {
                    continue;
                }
                for k in self.start[c] as usize..self.start[c + 1] as usize {
                    let q = self.points[k];
                    if b.contains(q)
                        && best.is_none_or(|(p, _)| if largest { q[1] > p[1] } else { q[1] < p[1] })
                    {
                        best = Some((q, self.index[k] as usize));
                    }
                }
            }
            // Rows are bands of y: nothing in a later row beats a point of this one.
            if best.is_some() {
                break;
            }
        }
        best
    }

    /// Every binned point in box `b` (with its scene index) into `out` (cleared first).
    pub fn points_in_box(&self, b: &HandBox, out: &mut Vec<(Vec3, usize)>) {
        out.clear();
        let (Some((ix0, ix1)), Some((iy0, iy1))) = (
            self.range(0, b.lo[0], b.hi[0]),
            self.range(1, b.lo[1], b.hi[1]),
        ) else {
            return;
        };
        for iy in iy0..=iy1 {
            let row = iy * self.nx;
            for c in row + ix0..=row + ix1 {
                if self.min_z[c] > b.hi[2] || self.max_z[c] < b.lo[2] {
                    continue;
                }
                for k in self.start[c] as usize..self.start[c + 1] as usize {
                    if b.contains(self.points[k]) {
                        out.push((self.points[k], self.index[k] as usize));
                    }
                }
            }
        }
    }

    /// The first part of a grasp at hand-frame TCP `tcp_hand` that collides
    /// with the binned points, fingers first (the table is checked apart).
    pub fn first_collision(
        &self,
        regions: &Regions,
        tcp_hand: Vec3,
        check_foreign: bool,
    ) -> Option<Part> {
        if self.any_in_box(&regions.fingers[0].shifted(tcp_hand), false)
            || self.any_in_box(&regions.fingers[1].shifted(tcp_hand), false)
        {
            return Some(Part::Finger);
        }
        if self.any_in_box(&regions.palm.shifted(tcp_hand), false) {
            return Some(Part::Palm);
        }
        if check_foreign && self.any_in_box(&regions.between.shifted(tcp_hand), true) {
            return Some(Part::ForeignBetweenPads);
        }
        None
    }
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
