//! SpectGRASP: all collision-free, force-closure parallel-jaw grasps of an
//! object region, ranked by LoCoMo.
//!
//! 1. Hand orientations from the SO(3) correlation of the BEGIs of object and
//!    gripper ([`super::grasp_candidates`]).
//! 2. Per orientation (in parallel): the object points under each finger's
//!    normal cell are the contact candidates; each candidate of one finger is
//!    paired with the most directly opposite candidate of the other that
//!    fits between the jaws and on the pads and is in force closure
//!    ([`super::force_closure`]).
//! 3. Wrist poses per pair: the pads slide along the approach axis over the
//!    range that keeps both contacts on them (deepest first), centred across
//!    them; poses that fall in the same small cell of the hand frame are one
//!    candidate, the best by LoCoMo ([`super::locomo`]).
//! 4. Each candidate is checked against the whole scene and the table
//!    ([`super::grasp_collision`]).
//! 5. Near-duplicates are merged and the set is sorted by score.

use rayon::prelude::*;

use super::force_closure::{antipodal, FrictionCone};
use super::grasp_candidates::{
    approach_angle, cell_direction, closing_basis, closing_cell_pairs, frame_about,
};
use super::grasp_collision::{CollisionModel, HandFrameGrid, TablePlane};
use std::hash::BuildHasherDefault;

use super::grasp_set::{merge_and_sort, CellHasher, CellMap, Grasp};
use super::gripper::HandBox;
use super::gripper::ParallelJawGripper;
use super::locomo::{surface_shifts, PadShifts};
use super::vec3::{from_frame, scale, to_frame, Vec3};
use crate::egi::Begi;
use crate::error::{Result, SpectralError};
use crate::kdtree::{check_finite, KdTree};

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
    /// See [`CollisionModel`].
    pub contact_tolerance: f64,
    pub pregrasp_margin: f64,
    pub approach_distance: f64,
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
            slide_step: 0.005,
            max_slides: 10,
            max_side_slides: 3,
            pad_margin: 0.002,
            palm_clearance: 0.005,
            contact_tolerance: 0.001,
            pregrasp_margin: 0.01,
            approach_distance: 0.10,
            table: None,
            table_clearance: 0.005,
            reject_foreign_between_pads: true,
            object_tolerance: 0.002,
            locomo_radius: 0.008,
            locomo_sigma: 0.3,
            merge_distance: 0.002,
            merge_angle: 5f64.to_radians(),
            collision_cell: 0.004,
            max_grasps: 0,
        }
    }
}

/// Counts along the pipeline, to see where candidates went.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct PlanStats {
    pub scene_points: usize,
    pub cell_pairs: usize,
    pub orientations: usize,
    pub contact_pairs: usize,
    pub candidates: usize,
    pub collision_free: usize,
    pub merged: usize,
    /// Candidates rejected by the table, a finger, the palm, another object between the pads.
    pub rejected: [usize; 4],
    /// Settled poses dropped: no contact under a pad, width out of range, a
    /// contact patch on another object (or with cancelling normals), no force closure.
    pub unsettled: [usize; 4],
}

/// The planner's answer: grasps best first, and why there are none when empty.
#[derive(Debug, Clone)]
pub struct GraspPlan {
    pub grasps: Vec<Grasp>,
    pub reason: Option<String>,
    pub stats: PlanStats,
}

/// Why a seed pose did not settle into a candidate (the discriminant counts them).
#[derive(Debug, Clone, Copy)]
enum Settle {
    NoContact = 0,
    Width = 1,
    Patch = 2,
    ForceClosure = 3,
}

/// One wrist pose before the collision check: the contacts are indices of
/// the seed pair (before settling) or of scene points (after).
#[derive(Debug, Clone, Copy)]
struct Candidate {
    key: [i64; 3],
    tcp_hand: Vec3,
    width: f64,
    score: f64,
    contacts: [usize; 2],
    /// Settled contact points and normals (hand frame).
    points: [Vec3; 2],
    normals: [Vec3; 2],
}

fn check_options(o: &GraspOptions, gripper: &ParallelJawGripper) -> Result<()> {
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

/// Plans the grasps of the object region `object_points` / `object_normals`
/// (outward normals, any length but zero) in `scene_points` (the whole scene,
/// world frame; `None`: the object alone).
pub fn plan_grasps(
    object_points: &[Vec3],
    object_normals: &[Vec3],
    scene_points: Option<&[Vec3]>,
    gripper: &ParallelJawGripper,
    options: &GraspOptions,
) -> Result<GraspPlan> {
    if object_points.is_empty() {
        return Err(SpectralError::Empty {
            what: "object region",
            unit: "point",
        });
    }
    if object_normals.len() != object_points.len() {
        return Err(SpectralError::ShapeMismatch {
            what: "object normals",
            expected: format!("{} normals (one per point)", object_points.len()),
            got: format!("{} normals", object_normals.len()),
        });
    }
    check_finite(object_points, "object points")?;
    let model = CollisionModel {
        gripper: *gripper,
        contact_tolerance: options.contact_tolerance,
        pregrasp_margin: options.pregrasp_margin,
        approach_distance: options.approach_distance,
        table: options.table.map(|t| TablePlane {
            offset: t.offset + options.table_clearance,
            ..t
        }),
    };
    model.validate()?;
    check_options(options, gripper)?;
    let cone = FrictionCone::new(options.friction)?;
    let pads = PadShifts::new(gripper, options.locomo_radius, options.locomo_sigma)?;
    let (begi, opposite, pairs) = closing_cell_pairs(
        object_normals,
        gripper,
        options.bandwidth,
        options.correlation_threshold,
    )?;
    // closing_cell_pairs has checked the normals: none is zero or non-finite.
    let normals: Vec<Vec3> = object_normals
        .iter()
        .map(|n| super::vec3::normalize(*n))
        .collect();

    let mut stats = PlanStats {
        cell_pairs: pairs.len(),
        ..Default::default()
    };
    let empty = |stats: PlanStats, reason: String| GraspPlan {
        grasps: Vec::new(),
        reason: Some(reason),
        stats,
    };
    if pairs.is_empty() {
        return Ok(empty(
            stats,
            "no two opposite surface directions of the object (no antipodal BEGI cells above the correlation threshold)".into(),
        ));
    }

    // The scene near the object: nothing farther can touch the gripper.
    let scene: Vec<Vec3> = match scene_points {
        Some(s) => {
            check_finite(s, "scene points")?;
            s.to_vec()
        }
        None => object_points.to_vec(),
    };
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in object_points {
        for i in 0..3 {
            lo[i] = lo[i].min(p[i]);
            hi[i] = hi[i].max(p[i]);
        }
    }
    let [px, py, pz] = gripper.palm_size;
    let reach = (0.25 * (px * px + py * py)).sqrt()
        + 0.5 * gripper.pad_length
        + pz
        + options.approach_distance
        + 0.5 * gripper.max_opening;
    let near: Vec<usize> = (0..scene.len())
        .filter(|&i| (0..3).all(|k| scene[i][k] >= lo[k] - reach && scene[i][k] <= hi[k] + reach))
        .collect();
    let scene: Vec<Vec3> = near.iter().map(|&i| scene[i]).collect();
    stats.scene_points = scene.len();
    let object_tree = KdTree::build(object_points)?;
    // Which object point each scene point is (none: another object's).
    let scene_object: Vec<Option<usize>> = match scene_points {
        Some(_) => {
            let limit = options.object_tolerance;
            scene
                .par_iter()
                .map(|&p| object_tree.nearest_within(p, limit).map(|nb| nb.index))
                .collect()
        }
        None => near.iter().map(|&i| Some(i)).collect(),
    };
    let foreign: Vec<bool> = scene_object.iter().map(|o| o.is_none()).collect();
    let check_foreign = options.reject_foreign_between_pads && foreign.iter().any(|&f| f);

    // LoCoMo shifts of every object point (a settled contact can be any).
    let all: Vec<usize> = (0..object_points.len()).collect();
    let shifts = surface_shifts(
        &object_tree,
        object_points,
        &normals,
        &all,
        options.locomo_radius,
    );

    stats.orientations = pairs.len() * options.rotations_about_axis;

    let width_range = (gripper.min_opening.max(1e-4), model.max_width());
    let context = Context {
        object_points,
        normals: &normals,
        shifts: &shifts,
        gripper,
        options,
        model: &model,
        cone: &cone,
        pads: &pads,
        width_range,
        scene: &scene,
        scene_object: &scene_object,
        foreign: &foreign,
        check_foreign,
    };
    // Per cell pair (in parallel): the scene projected once on the closing
    // axis and its perpendicular basis, then each approach about the axis.
    let steps = options.rotations_about_axis;
    let per_orientation: Vec<(Vec<Grasp>, usize, usize, [usize; 8])> = pairs
        .par_iter()
        .map_init(
            || (HandFrameGrid::new(options.collision_cell), Vec::new()),
            |(grid, projected), p| {
                fn points(m: &Begi, c: usize) -> &[usize] {
                    &m.point_indices[m.cell_start[c]..m.cell_start[c + 1]]
                }
                let closing = closing_axis(&begi, &opposite, &normals, p.cell, options.bandwidth);
                let (first, second) = closing_basis(closing);
                let mut projection = Projection {
                    closing,
                    first,
                    second,
                    values: projected,
                    ready: false,
                };
                (0..steps)
                    .map(|k| {
                        let (s, c) = approach_angle(k, steps).sin_cos();
                        let axes = frame_about(closing, first, second, c, s);
                        context.orientation(
                            grid,
                            &mut projection,
                            (&axes, c, s),
                            points(&begi, p.cell),
                            points(&opposite, p.cell),
                        )
                    })
                    .collect::<Vec<_>>()
            },
        )
        .flatten_iter()
        .collect();
    let mut grasps = Vec::new();
    for (list, n_pairs, n_candidates, rejected) in per_orientation {
        for k in 0..4 {
            stats.rejected[k] += rejected[k];
            stats.unsettled[k] += rejected[4 + k];
        }
        stats.contact_pairs += n_pairs;
        stats.candidates += n_candidates;
        stats.collision_free += list.len();
        grasps.extend(list);
    }
    let mut grasps = merge_and_sort(grasps, options.merge_distance, options.merge_angle);
    stats.merged = grasps.len();
    if options.max_grasps > 0 {
        grasps.truncate(options.max_grasps);
    }
    let reason = if !grasps.is_empty() {
        None
    } else if stats.contact_pairs == 0 {
        Some(format!(
            "no pair of opposite contacts fits between the jaws (width up to {:.3} m) in force closure (friction {}): the object is wider than the gripper opens wherever its surfaces face each other",
            width_range.1, options.friction
        ))
    } else {
        Some(format!(
            "all {} candidate grasps collide with the scene or the table",
            stats.candidates
        ))
    };
    Ok(GraspPlan {
        grasps,
        reason,
        stats,
    })
}

/// What every orientation's work reads.
struct Context<'a> {
    object_points: &'a [Vec3],
    normals: &'a [Vec3],
    shifts: &'a [Vec3],
    gripper: &'a ParallelJawGripper,
    options: &'a GraspOptions,
    model: &'a CollisionModel,
    cone: &'a FrictionCone,
    pads: &'a PadShifts,
    width_range: (f64, f64),
    scene: &'a [Vec3],
    scene_object: &'a [Option<usize>],
    foreign: &'a [bool],
    check_foreign: bool,
}

/// The scene projected on a closing axis's basis: `(first, second, closing)`
/// coordinates of every point, filled on first use.
struct Projection<'a> {
    closing: Vec3,
    first: Vec3,
    second: Vec3,
    values: &'a mut Vec<Vec3>,
    ready: bool,
}

impl Projection<'_> {
    fn fill(&mut self, scene: &[Vec3]) {
        if self.ready {
            return;
        }
        let (e1, e2, d) = (self.first, self.second, self.closing);
        self.values.clear();
        self.values.extend(scene.iter().map(|&p| {
            [
                super::vec3::dot(p, e1),
                super::vec3::dot(p, e2),
                super::vec3::dot(p, d),
            ]
        }));
        self.ready = true;
    }
}

/// A contact candidate in the hand frame.
#[derive(Clone, Copy)]
struct HandPoint {
    index: usize,
    p: Vec3,
    n: Vec3,
}

impl Context<'_> {
    /// The collision-free grasps of one hand orientation, with the number of
    /// contact pairs and of candidates checked.
    fn orientation(
        &self,
        grid: &mut HandFrameGrid,
        projection: &mut Projection<'_>,
        (axes, c, s): (&[Vec3; 3], f64, f64),
        finger0: &[usize],
        finger1: &[usize],
    ) -> (Vec<Grasp>, usize, usize, [usize; 8]) {
        let to_hand = |&i: &usize| HandPoint {
            index: i,
            p: to_frame(axes, self.object_points[i]),
            n: to_frame(axes, self.normals[i]),
        };
        let a: Vec<HandPoint> = finger0.iter().map(to_hand).collect();
        let b: Vec<HandPoint> = finger1.iter().map(to_hand).collect();
        let pairs = self.contact_pairs(&a, &b);
        if pairs.is_empty() {
            return (Vec::new(), 0, 0, [0; 8]);
        }
        let seeds = self.wrist_poses(&a, &b, &pairs, axes);
        // Only scene points across the approach axis from some seed can touch the hand.
        let [px, py, _] = self.gripper.palm_size;
        let reach_y = 0.5 * (py + self.gripper.max_opening) + self.gripper.pad_thickness;
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for (seed, _) in &seeds {
            for k in 0..2 {
                lo[k] = lo[k].min(seed.tcp_hand[k]);
                hi[k] = hi[k].max(seed.tcp_hand[k]);
            }
        }
        let window = (
            [lo[0] - 0.5 * px, lo[1] - reach_y],
            [hi[0] + 0.5 * px, hi[1] + reach_y],
        );
        projection.fill(self.scene);
        let values = &projection.values;
        grid.rebuild_from(self.scene.len(), self.foreign, window, |i| {
            let [u, v, y] = values[i];
            [c * v - s * u, y, c * u + s * v]
        });
        let mut settled: CellMap<[i64; 3], Candidate> = CellMap::default();
        let mut unsettled = [0usize; 4];
        let cell = self.options.merge_distance.max(1e-4);
        let mut tried: std::collections::HashSet<[i64; 3], BuildHasherDefault<CellHasher>> =
            Default::default();
        for (seed, z_lo) in &seeds {
            // From the deepest pose the palm allows to the shallowest that keeps
            // the seed on the pads, evenly, at least a slide step apart.
            let top = self.deepest(grid, seed);
            let slides = self.options.max_slides;
            let step = if slides > 1 {
                self.options
                    .slide_step
                    .max((top - z_lo) / (slides - 1) as f64)
            } else {
                f64::INFINITY
            };
            for s in 0..slides {
                let z = top - s as f64 * step;
                if z < z_lo - 1e-12 {
                    break;
                }
                let mut slid = *seed;
                slid.tcp_hand[2] = z;
                // Seeds that put the pads on the same columns settle alike.
                let [x, y, _] = slid.tcp_hand;
                let column = [
                    (x / cell).floor() as i64,
                    (y / (4.0 * cell)).floor() as i64,
                    (z / cell).floor() as i64,
                ];
                if !tried.insert(column) {
                    continue;
                }
                let c = match self.settle(grid, &slid, &a, &b, axes) {
                    Ok(c) => c,
                    Err(why) => {
                        unsettled[why as usize] += 1;
                        continue;
                    }
                };
                settled
                    .entry(c.key)
                    .and_modify(|o| {
                        if c.score > o.score || (c.score == o.score && c.contacts < o.contacts) {
                            *o = c;
                        }
                    })
                    .or_insert(c);
            }
        }
        let mut candidates: Vec<Candidate> = settled.into_values().collect();
        candidates.sort_by_key(|c| c.key);
        let n_candidates = candidates.len();
        let mut out = Vec::new();
        let mut rejected = [0usize; 4];
        for c in candidates {
            let tcp = from_frame(axes, c.tcp_hand);
            if !self.model.clear_of_table(axes, tcp, c.width) {
                rejected[0] += 1;
                continue;
            }
            let regions = self.model.regions(c.width);
            if let Some(part) = grid.first_collision(&regions, c.tcp_hand, self.check_foreign) {
                rejected[part as usize] += 1;
                continue;
            }
            out.push(Grasp {
                axes: *axes,
                tcp,
                width: c.width,
                score: c.score,
                contacts: c.points.map(|q| from_frame(axes, q)),
                normals: c.normals.map(|n| from_frame(axes, n)),
            });
        }
        let mut counts = [0usize; 8];
        counts[..4].copy_from_slice(&rejected);
        counts[4..].copy_from_slice(&unsettled);
        (out, pairs.len(), n_candidates, counts)
    }

    /// The object point of scene point `s` (settled contacts are object points).
    fn object_index(&self, s: usize) -> usize {
        self.scene_object[s].expect("settled contacts lie on the object")
    }

    /// Closes the jaws of a seed pose: each pad stops at the first scene point
    /// in its path (the extreme one across its footprint), the hand centres
    /// on the two contacts, and the pair must lie on the object, fit the jaws
    /// and be in force closure. The settled candidate, scored by LoCoMo.
    fn settle(
        &self,
        grid: &HandFrameGrid,
        seed: &Candidate,
        a: &[HandPoint],
        b: &[HandPoint],
        axes: &[Vec3; 3],
    ) -> std::result::Result<Candidate, Settle> {
        let g = self.gripper;
        let (hw, hl) = (0.5 * g.pad_width, 0.5 * g.pad_length);
        let [x, y, z] = seed.tcp_hand;
        let (sa, sb) = (&a[seed.contacts[0]], &b[seed.contacts[1]]);
        let reach = 0.5 * self.model.pregrasp_opening(seed.width) + g.pad_thickness;
        let column = |y0: f64, y1: f64| HandBox {
            lo: [x - hw, y0, z - hl],
            hi: [x + hw, y1, z + hl],
        };
        let (e0, _) = grid
            .extreme_y(&column(sb.p[1], y + reach), true)
            .ok_or(Settle::NoContact)?;
        let (e1, _) = grid
            .extreme_y(&column(y - reach, sa.p[1]), false)
            .ok_or(Settle::NoContact)?;
        let width = e0[1] - e1[1];
        let (w_lo, w_hi) = self.width_range;
        if width < w_lo || width > w_hi {
            return Err(Settle::Width);
        }
        // The contact patches: what lies within the tolerance of each pad.
        // Force passes between the patches where they face each other most
        // directly: the point of each nearest (across the closing axis) to the other.
        let depth = self.options.contact_tolerance;
        let (mut patch0, mut patch1) = (Vec::new(), Vec::new());
        grid.points_in_box(&column(e0[1] - depth, e0[1]), &mut patch0);
        grid.points_in_box(&column(e1[1], e1[1] + depth), &mut patch1);
        let n0 = self.patch_normal(&patch0, axes).ok_or(Settle::Patch)?;
        let n1 = self.patch_normal(&patch1, axes).ok_or(Settle::Patch)?;
        let centroid1 = scale(
            patch1
                .iter()
                .fold([0.0; 3], |acc, (q, _)| super::vec3::add(acc, *q)),
            1.0 / patch1.len() as f64,
        );
        let (q0, s0) = nearest_across(&patch0, centroid1).ok_or(Settle::Patch)?;
        let (q1, s1) = nearest_across(&patch1, q0).ok_or(Settle::Patch)?;
        if !antipodal(self.cone, q0, n0, q1, n1, [0.0, 1.0, 0.0]) {
            return Err(Settle::ForceClosure);
        }
        let (o0, o1) = (self.object_index(s0), self.object_index(s1));
        let centre = 0.5 * (e0[1] + e1[1]);
        let score = self
            .pads
            .probability(to_frame(axes, self.shifts[o0]), q0[0] - x, q0[2] - z)
            * self
                .pads
                .probability(to_frame(axes, self.shifts[o1]), q1[0] - x, q1[2] - z);
        let tcp_hand = [x, centre, z];
        let cell = self.options.merge_distance.max(1e-4);
        Ok(Candidate {
            key: [0, 1, 2].map(|i| (tcp_hand[i] / cell).floor() as i64),
            tcp_hand,
            width,
            score,
            contacts: [s0, s1],
            points: [q0, q1],
            normals: [n0, n1],
        })
    }

    /// The mean object normal of a contact patch (hand frame); None if a
    /// point of the patch belongs to another object or the normals cancel.
    fn patch_normal(&self, patch: &[(Vec3, usize)], axes: &[Vec3; 3]) -> Option<Vec3> {
        let mut n = [0.0; 3];
        for &(_, s) in patch {
            n = super::vec3::add(n, self.normals[self.scene_object[s]?]);
        }
        let length = super::vec3::norm(n);
        (length > 1e-9).then(|| to_frame(axes, scale(n, 1.0 / length)))
    }

    /// Each candidate of either finger with its most directly opposite partner
    /// that fits the jaws and pads and is in force closure (pairs of indices
    /// into `a` and `b`, deduplicated, sorted).
    fn contact_pairs(&self, a: &[HandPoint], b: &[HandPoint]) -> Vec<(u32, u32)> {
        let g = self.gripper;
        let m = self.options.pad_margin;
        let (max_dx, max_dz) = (g.pad_width - 2.0 * m, g.pad_length - 2.0 * m);
        let (w_lo, w_hi) = self.width_range;
        let closing = [0.0, 1.0, 0.0];
        let fits = |pa: &HandPoint, pb: &HandPoint| -> Option<f64> {
            let w = pa.p[1] - pb.p[1];
            if w < w_lo || w > w_hi {
                return None;
            }
            let dx = pa.p[0] - pb.p[0];
            let dz = pa.p[2] - pb.p[2];
            if dx.abs() > max_dx || dz.abs() > max_dz {
                return None;
            }
            if !antipodal(self.cone, pa.p, pa.n, pb.p, pb.n, closing) {
                return None;
            }
            Some(dx * dx + dz * dz)
        };
        // Partners lie within the pad width across x: search a window of the
        // other finger's candidates sorted by x.
        let by_x = |points: &[HandPoint]| {
            let mut order: Vec<u32> = (0..points.len() as u32).collect();
            order.sort_by(|&i, &j| points[i as usize].p[0].total_cmp(&points[j as usize].p[0]));
            let xs: Vec<f64> = order.iter().map(|&i| points[i as usize].p[0]).collect();
            (order, xs)
        };
        let (order_a, xs_a) = by_x(a);
        let (order_b, xs_b) = by_x(b);
        let window = |xs: &[f64], x: f64| {
            let first = xs.partition_point(|&v| v < x - max_dx);
            let last = xs.partition_point(|&v| v <= x + max_dx);
            first..last
        };
        let mut pairs = Vec::new();
        for (ia, pa) in a.iter().enumerate() {
            let mut best: Option<(f64, u32)> = None;
            for &ib in &order_b[window(&xs_b, pa.p[0])] {
                if let Some(d) = fits(pa, &b[ib as usize]) {
                    if best.is_none_or(|(bd, bi)| d < bd || (d == bd && ib < bi)) {
                        best = Some((d, ib));
                    }
                }
            }
            if let Some((_, ib)) = best {
                pairs.push((ia as u32, ib));
            }
        }
        for (ib, pb) in b.iter().enumerate() {
            let mut best: Option<(f64, u32)> = None;
            for &ia in &order_a[window(&xs_a, pb.p[0])] {
                if let Some(d) = fits(&a[ia as usize], pb) {
                    if best.is_none_or(|(bd, bi)| d < bd || (d == bd && ia < bi)) {
                        best = Some((d, ia));
                    }
                }
            }
            if let Some((_, ia)) = best {
                pairs.push((ia, ib as u32));
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        pairs
    }

    /// Wrist pose seeds of the contact pairs: centred across both contacts,
    /// with the range of approach depths `z` that keeps them on the pads
    /// (`tcp_hand[2]` the deepest, `width` the seed width); one per cell of
    /// the hand frame (the best scored at its deepest), in a fixed order.
    fn wrist_poses(
        &self,
        a: &[HandPoint],
        b: &[HandPoint],
        pairs: &[(u32, u32)],
        axes: &[Vec3; 3],
    ) -> Vec<(Candidate, f64)> {
        let g = self.gripper;
        let m = self.options.pad_margin;
        let (hw, hl) = (0.5 * g.pad_width, 0.5 * g.pad_length);
        let cell = self.options.merge_distance.max(1e-4);
        let mut best: CellMap<[i64; 3], (Candidate, f64)> = CellMap::default();
        let sides = self.options.max_side_slides;
        for &(ia, ib) in pairs {
            let (pa, pb) = (&a[ia as usize], &b[ib as usize]);
            let x_lo = pa.p[0].max(pb.p[0]) - hw + m;
            let x_hi = pa.p[0].min(pb.p[0]) + hw - m;
            let y = 0.5 * (pa.p[1] + pb.p[1]);
            let width = pa.p[1] - pb.p[1];
            let z_lo = pa.p[2].max(pb.p[2]) - hl + m;
            let z_hi = pa.p[2].min(pb.p[2]) + hl - m;
            // Sideways slides: centred, then spread evenly over the range that
            // keeps both contacts on the pads, at least a slide step apart.
            let count = if sides > 1 {
                (((x_hi - x_lo) / self.options.slide_step).floor() as usize + 1).min(sides)
            } else {
                1
            };
            for k in 0..count {
                let x = if count == 1 {
                    0.5 * (x_lo + x_hi)
                } else {
                    x_lo + (x_hi - x_lo) * k as f64 / (count - 1) as f64
                };
                let score = self.pads.probability(
                    to_frame(axes, self.shifts[pa.index]),
                    pa.p[0] - x,
                    pa.p[2] - z_hi,
                ) * self.pads.probability(
                    to_frame(axes, self.shifts[pb.index]),
                    pb.p[0] - x,
                    pb.p[2] - z_hi,
                );
                let tcp_hand = [x, y, z_hi];
                let key = [0, 1, 2].map(|i| (tcp_hand[i] / cell).floor() as i64);
                let candidate = Candidate {
                    key,
                    tcp_hand,
                    width,
                    score,
                    contacts: [ia as usize, ib as usize],
                    points: [pa.p, pb.p],
                    normals: [pa.n, pb.n],
                };
                best.entry(key)
                    .and_modify(|(c, lo)| {
                        if score > c.score || (score == c.score && candidate.contacts < c.contacts)
                        {
                            *c = candidate;
                            *lo = z_lo;
                        }
                    })
                    .or_insert((candidate, z_lo));
            }
        }
        let mut list: Vec<(Candidate, f64)> = best.into_values().collect();
        list.sort_by_key(|c| c.0.key);
        list
    }

    /// The deepest approach of a seed the palm allows: the palm stops the
    /// clearance short of the nearest scene point over its footprint (points already
    /// behind the corridor of the deepest pose do not count).
    fn deepest(&self, grid: &HandFrameGrid, seed: &Candidate) -> f64 {
        let g = self.gripper;
        let [x, y, z_hi] = seed.tcp_hand;
        let [px, py, pz] = g.palm_size;
        let half_len = 0.5 * g.pad_length;
        let floor = z_hi - half_len - pz - self.options.approach_distance;
        let nearest = grid.nearest_z(
            [x - 0.5 * px, y - 0.5 * py],
            [x + 0.5 * px, y + 0.5 * py],
            floor,
        );
        z_hi.min(nearest + half_len - self.options.palm_clearance.max(1e-6))
    }
}

/// The point of `patch` nearest to `target` across the closing axis (in hand
/// `x`, `z`), with its scene index.
fn nearest_across(patch: &[(Vec3, usize)], target: Vec3) -> Option<(Vec3, usize)> {
    let d = |r: &Vec3| (r[0] - target[0]).powi(2) + (r[2] - target[2]).powi(2);
    patch
        .iter()
        .min_by(|p, q| d(&p.0).total_cmp(&d(&q.0)).then(p.1.cmp(&q.1)))
        .copied()
}

/// The closing axis of a cell pair: the mean of finger 0's candidate normals
/// and of finger 1's reversed (so that flat opposite faces meet the pads
/// square), or the cell centre if they cancel.
fn closing_axis(
    begi: &Begi,
    opposite: &Begi,
    normals: &[Vec3],
    cell: usize,
    bandwidth: usize,
) -> Vec3 {
    let mut sum = [0.0; 3];
    for (map, sign) in [(begi, 1.0), (opposite, -1.0)] {
        for &i in &map.point_indices[map.cell_start[cell]..map.cell_start[cell + 1]] {
            for k in 0..3 {
                sum[k] += sign * normals[i][k];
            }
        }
    }
    if super::vec3::norm(sum) > 1e-9 {
        super::vec3::normalize(sum)
    } else {
        cell_direction(cell, bandwidth)
    }
}

/// `p` moved by `distance` back along the approach axis `z`.
pub fn pregrasp_tcp(axes: &[Vec3; 3], tcp: Vec3, distance: f64) -> Vec3 {
    let back = scale(axes[2], -distance);
    [tcp[0] + back[0], tcp[1] + back[1], tcp[2] + back[2]]
}
