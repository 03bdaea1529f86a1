//! SpectGRASP: all collision-free, force-closure parallel-jaw grasps of an
//! object region, ranked by LoCoMo.
//!
//! 1. Hand orientations from the SO(3) correlation of the BEGIs of object and
//!    gripper ([`super::grasp_candidates`]).
//! 2. Per closing axis (in parallel): the object points under each finger's
//!    normal cell are the contact candidates; in each orientation about the
//!    axis, each candidate of one finger is paired with the most directly
//!    opposite candidate of the other that fits between the jaws and on the
//!    pads and is in force closure ([`super::force_closure`]). Only the pad
//!    fit changes as the hand turns about the axis, so the partners are
//!    found once per axis (`partners`).
//! 3. Wrist poses per pair: the pads slide along the approach axis over the
//!    range that keeps both contacts on them (deepest first), centred across
//!    them; poses that fall in the same small cell of the hand frame are one
//!    candidate, the best by LoCoMo ([`super::locomo`]).
//! 4. Each candidate is checked against the whole scene and the table
//!    ([`super::grasp_collision`]).
//! 5. Near-duplicates are merged and the set is sorted by score.

use rayon::prelude::*;

use super::axis_binning::AxisPoints;
use super::force_closure::FrictionCone;
use super::grasp_candidates::{
    approach_angle, cell_direction, closing_basis, closing_cell_pairs, finger_candidates,
    frame_about,
};
use super::grasp_collision::{CollisionModel, HandFrameGrid, PointKind, TablePlane};
use std::hash::BuildHasherDefault;

use super::grasp_merge::merge_and_sort;
use super::grasp_set::{CellHasher, CellMap, Grasp};
use super::gripper::ParallelJawGripper;
use super::locomo::{LazySurfaceShifts, PadShifts};
use super::vec3::{from_frame, Vec3};
mod approach_pair;
mod options;
mod palm_stop;
mod partners;
mod seeds;
mod seen_contact;
mod settle;
mod stability;

use options::check_options;
pub use options::GraspOptions;
use partners::Partners;
use stability::Stability;

use crate::egi::Begi;
use crate::error::{Result, SpectralError};
use crate::kdtree::{check_finite, KdTree};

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
    /// Merged grasps with a contact on the scanned surface (see [`GraspOptions::seen_contact`]).
    pub seen_contact: usize,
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
    plan_grasps_among(
        object_points,
        object_normals,
        scene_points,
        &[],
        gripper,
        options,
    )
}

/// As [`plan_grasps`], with `obstacles`: points (world frame) that palm and
/// fingers must avoid as they avoid other objects, but that are never
/// contacts, whatever their distance to the object region (e.g. the space
/// the cameras did not observe, from [`crate::unobserved`]).
pub fn plan_grasps_among(
    object_points: &[Vec3],
    object_normals: &[Vec3],
    scene_points: Option<&[Vec3]>,
    obstacles: &[Vec3],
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
        min_pregrasp_margin: options.min_pregrasp_margin,
        approach_distance: options.approach_distance,
        foreign_clearance: options.foreign_clearance,
        occluded_clearance: options.occluded_clearance,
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

    // The scene near the object: nothing farther can touch the gripper. The
    // object region is part of the scene even where the scan missed it (a
    // region from a model at an estimated pose has the far sides a scan does
    // not see): the pads settle on it and the hand must clear it. Obstacles
    // come last.
    check_finite(obstacles, "obstacle points")?;
    let scene: Vec<Vec3> = match scene_points {
        Some(s) => {
            check_finite(s, "scene points")?;
            s.iter()
                .chain(object_points)
                .chain(obstacles)
                .copied()
                .collect()
        }
        None => object_points.iter().chain(obstacles).copied().collect(),
    };
    let first_obstacle = scene.len() - obstacles.len();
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
    // The scanned points among them (the scene given comes first), for the
    // seen-contact ranking: a contact on scanned surface has them within reach.
    let scanned = scene_points
        .filter(|_| options.seen_contact.is_some())
        .map(|s| {
            near.iter()
                .zip(&scene)
                .filter(|(&i, _)| i < s.len())
                .map(|(_, &p)| p)
                .collect::<Vec<Vec3>>()
        });
    stats.scene_points = scene.len();
    let object_tree = KdTree::build(object_points)?;
    // Which object point each scene point is (none: another object's, or an obstacle).
    let limit = options.object_tolerance;
    let scene_object: Vec<Option<usize>> = near
        .par_iter()
        .zip(&scene)
        .map(|(&i, &p)| match scene_points {
            _ if i >= first_obstacle => None,
            Some(_) => object_tree.nearest_within(p, limit).map(|nb| nb.index),
            None => Some(i),
        })
        .collect();
    let kinds: Vec<PointKind> = near
        .iter()
        .zip(&scene_object)
        .map(|(&i, o)| match o {
            _ if i >= first_obstacle => PointKind::Occluded,
            None => PointKind::Foreign,
            Some(_) => PointKind::Object,
        })
        .collect();
    let any_foreign = scene_object.iter().any(|o| o.is_none());
    let check_foreign = options.reject_foreign_between_pads && any_foreign;

    // LoCoMo shifts of the object points (a settled contact can be any), each
    // when first needed.
    let shifts =
        LazySurfaceShifts::new(&object_tree, object_points, &normals, options.locomo_radius);

    stats.orientations = pairs.len() * options.rotations_about_axis;

    let width_range = (gripper.min_opening.max(1e-4), model.max_width());
    let centroid = super::vec3::scale(
        object_points
            .iter()
            .fold([0.0; 3], |acc, &p| super::vec3::add(acc, p)),
        1.0 / object_points.len() as f64,
    );
    let stability = Stability {
        centroid,
        up: options.table.map(|t| t.normal),
        com_sigma: options.com_sigma,
        approach_weight: options.approach_weight,
        centring_weight: options.centring_weight,
        half_pad: [0.5 * gripper.pad_width, 0.5 * gripper.pad_length],
    };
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
        // Foreign points matter only to the check between the pads and to
        // the fingers' clearances.
        kinds: if check_foreign
            || (any_foreign
                && (options.foreign_clearance > 0.0 || options.occluded_clearance > 0.0))
        {
            &kinds
        } else {
            &[]
        },
        check_foreign,
        stability,
    };
    // Per cell pair (in parallel): the scene projected once on the closing
    // axis and its perpendicular basis, then each approach about the axis.
    // Approaches half a turn apart (hand x and z negated) share one binning
    // of the scene: the second is approach k's frame with the cosine and sine
    // negated, and the grid answers its queries mirrored.
    let steps = options.rotations_about_axis;
    let half = if steps.is_multiple_of(2) {
        steps / 2
    } else {
        0
    };
    let per_orientation: Vec<OrientationGrasps> = pairs
        .par_iter()
        .map_init(
            || {
                (
                    HandFrameGrid::new(options.collision_cell),
                    AxisPoints::default(),
                    0,
                )
            },
            |(grid, projected, witness), p| {
                let closing = closing_axis(&begi, &opposite, &normals, p.cell, options.bandwidth);
                let (first, second) = closing_basis(closing);
                let mut projection = Projection {
                    closing,
                    first,
                    second,
                    points: projected,
                    across: ([0.0; 2], [0.0; 2]),
                    ready: false,
                };
                let (finger0, finger1) = seeds::a_width_apart(
                    object_points,
                    closing,
                    width_range,
                    finger_candidates(&begi, p.cell),
                    finger_candidates(&opposite, p.cell),
                );
                let mut out: Vec<OrientationGrasps> = vec![(Vec::new(), 0, 0, [0; 8]); steps];
                if finger0.is_empty() {
                    return out;
                }
                let partners = context.partners((first, second, closing), &finger0, &finger1);
                if !partners.any() {
                    return out;
                }
                for k in 0..(if half > 0 { half } else { steps }) {
                    let (s, c) = approach_angle(k, steps).sin_cos();
                    let direct = context.approach(
                        frame_about(closing, first, second, c, s),
                        &partners,
                        (c, s),
                    );
                    let turned = (half > 0)
                        .then(|| {
                            context.approach(
                                frame_about(closing, first, second, -c, -s),
                                &partners,
                                (-c, -s),
                            )
                        })
                        .flatten();
                    if direct.is_none() && turned.is_none() {
                        continue;
                    }
                    projection.fill(context.scene);
                    let [d, t] = context.grasps_of_pair(
                        grid,
                        witness,
                        (&projection, (c, s)),
                        direct,
                        turned,
                    );
                    out[k] = d;
                    if half > 0 {
                        out[k + half] = t;
                    }
                }
                out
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
    if let (Some(reach), Some(seen)) = (options.seen_contact, &scanned) {
        stats.seen_contact = seen_contact::seen_first(&mut grasps, seen, reach)?;
    }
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
    } else if stats.candidates == 0 {
        let [no_contact, width, patch, closure] = stats.unsettled;
        Some(format!(
            "{} contact pairs, but no wrist pose settled into a candidate grasp when the jaws closed: {no_contact} found nothing under a pad, {width} closed to a width out of range, {patch} pressed a pad on another object, unseen space or normals that cancel, {closure} were not in force closure",
            stats.contact_pairs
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
    shifts: &'a LazySurfaceShifts<'a>,
    gripper: &'a ParallelJawGripper,
    options: &'a GraspOptions,
    model: &'a CollisionModel,
    cone: &'a FrictionCone,
    pads: &'a PadShifts,
    width_range: (f64, f64),
    scene: &'a [Vec3],
    scene_object: &'a [Option<usize>],
    /// What each scene point is; empty when no check reads it.
    kinds: &'a [PointKind],
    check_foreign: bool,
    stability: Stability,
}

/// The scene projected on a closing axis's basis: `(first, second, closing)`
/// coordinates of every point, filled on first use.
struct Projection<'a> {
    closing: Vec3,
    first: Vec3,
    second: Vec3,
    points: &'a mut AxisPoints,
    /// Bounds of hand `x` and `y` of every point in any approach about the
    /// axis (lower and upper corners).
    across: ([f64; 2], [f64; 2]),
    ready: bool,
}

impl Projection<'_> {
    fn fill(&mut self, scene: &[Vec3]) {
        if self.ready {
            return;
        }
        self.points
            .project(scene, (self.first, self.second, self.closing));
        let (mut radius2, mut lo, mut hi) = (0.0f64, f64::INFINITY, f64::NEG_INFINITY);
        let p = &*self.points;
        for ((&u, &v), &y) in p.u.iter().zip(&p.v).zip(&p.y) {
            radius2 = radius2.max(u * u + v * v);
            lo = lo.min(y);
            hi = hi.max(y);
        }
        // Rounding may put a turned point a little past the radius.
        let r = radius2.sqrt() * (1.0 + 1e-9) + 1e-12;
        self.across = ([-r, lo], [r, hi]);
        self.ready = true;
    }
}

/// The grasps of one orientation, its contact pairs and candidates, and the
/// counts of rejected candidates (by [`Part`](super::grasp_collision::Part))
/// and unsettled seeds (by `settle::Settle`).
type OrientationGrasps = (Vec<Grasp>, usize, usize, [usize; 8]);

/// One orientation's work before the scene is binned in its frame.
struct Approach {
    axes: [Vec3; 3],
    a: Vec<HandPoint>,
    b: Vec<HandPoint>,
    n_pairs: usize,
    seeds: Vec<(Candidate, f64)>,
    /// Hand coordinates (lower and upper corners) its queries reach.
    window: ([f64; 3], [f64; 3]),
}

/// A contact candidate in the hand frame.
#[derive(Clone, Copy)]
struct HandPoint {
    index: usize,
    p: Vec3,
    n: Vec3,
}

impl Context<'_> {
    /// The contact candidates, contact pairs and wrist pose seeds of one hand
    /// orientation, with the window of hand coordinates its queries reach;
    /// None without a contact pair.
    fn approach(&self, axes: [Vec3; 3], partners: &Partners, turn: (f64, f64)) -> Option<Approach> {
        let pairs = partners.pairs(turn);
        if pairs.is_empty() {
            return None;
        }
        let (a, b) = partners.hand_points(turn);
        let seeds = self.wrist_poses(&a, &b, &pairs, &axes);
        // Only scene points across the approach axis from some seed can touch
        // the hand, and along it only those from the back of the approach
        // corridor of the shallowest pose to the fingertips of the deepest
        // (beyond them, a point cannot move the palm's stop either: it would
        // stop the palm deeper than the deepest pose).
        let [px, py, pz] = self.gripper.palm_size;
        let half_len = 0.5 * self.gripper.pad_length;
        let reach_y = 0.5 * (py + self.gripper.max_opening) + self.gripper.pad_thickness;
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for (seed, z_lo) in &seeds {
            for k in 0..3 {
                lo[k] = lo[k].min(seed.tcp_hand[k]);
                hi[k] = hi[k].max(seed.tcp_hand[k]);
            }
            lo[2] = lo[2].min(*z_lo);
        }
        let slack = 1e-6;
        let window = (
            [
                lo[0] - 0.5 * px,
                lo[1] - reach_y,
                lo[2] - half_len - pz - self.options.approach_distance - slack,
            ],
            [
                hi[0] + 0.5 * px,
                hi[1] + reach_y,
                hi[2] + half_len + self.options.palm_clearance + slack,
            ],
        );
        Some(Approach {
            axes,
            a,
            b,
            n_pairs: pairs.len(),
            seeds,
            window,
        })
    }

    /// The collision-free grasps of one hand orientation (its queries answered
    /// by `grid`, binned in that orientation's frame or mirrored to it), with
    /// the number of contact pairs and of candidates checked.
    fn grasps_of(&self, grid: &HandFrameGrid, approach: &Approach) -> OrientationGrasps {
        let Approach {
            axes,
            a,
            b,
            n_pairs,
            seeds,
            ..
        } = approach;
        let (a, b) = (&a[..], &b[..]);
        let mut settled: CellMap<[i64; 3], Candidate> = CellMap::default();
        let mut unsettled = [0usize; 4];
        let cell = self.options.merge_distance.max(1e-4);
        let mut tried: std::collections::HashSet<[i64; 3], BuildHasherDefault<CellHasher>> =
            Default::default();
        let mut patches = settle::Patches::default();
        for (seed, z_lo) in seeds.iter() {
            // From the deepest pose the palm allows to the shallowest that keeps
            // the seed on the pads, evenly, at least a slide step apart.
            let top = self.deepest(grid, seed);
            let slides = self.options.max_slides;
            let step = if slides > 1 {
                self.options
                    .slide_step
                    .max((top - z_lo) / (slides - 1) as f64)
            } else {
                0.0
            };
            for s in 0..slides {
                let z = top - s as f64 * step;
                if z < palm_stop::shallowest(*z_lo) {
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
                let c = match self.settle(grid, &slid, a, b, axes, &mut patches) {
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
        (out, *n_pairs, n_candidates, counts)
    }

    /// The object point of scene point `s` (settled contacts are object points).
    fn object_index(&self, s: usize) -> usize {
        self.scene_object[s].expect("settled contacts lie on the object")
    }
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
        for &i in finger_candidates(map, cell) {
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
