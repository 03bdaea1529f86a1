//! Space the cameras never saw through, sampled as points: obstacles for a
//! grasp planner that must not send the fingers where a scan could not look.
//!
//! A scan only says where surfaces are along the rays that hit them; the
//! space behind and under the seen surfaces may hold more of the same
//! objects. Points of a regular grid over a region are kept when they are in
//! some camera view's field of view and no view saw through them
//! ([`DepthMaps::hidden`]; space outside every view is outside the scan, not
//! hidden in it). The object to be
//! grasped is known better than that (its model at the estimated pose), so
//! grid points inside it or within a margin of its surface are dropped: its
//! own unseen back is not an obstacle to grasping it. Nor, near it, is the
//! shadow it casts itself (where the fingers wrap it: under a bowl's rim,
//! beside a box's far side): optionally, points within a reach of its surface
//! count as seen through when they are not hidden in the views of the scene
//! without the target. That trusts the target's model up to its far side and
//! assumes no neighbour hides only behind the target within that reach.
//! Optionally, farther out, the target's shadow is free too where no seen
//! neighbour comes within a clearance: a neighbour hidden behind the target
//! is seen in part, and its unseen part adjoins what was seen of it (the
//! space in front of the mouth of a pitcher lying on its side, shadowed by
//! the pitcher alone, is not an obstacle to a grasp on its rim).
//! Neither rule frees the hidden space beneath the underside of a target
//! that does not rest on the table alone, near the neighbours seen: what
//! holds it up is there, unseen (in the grasp-success bench a finger hit a
//! tuna can under a tilted sugar box and a mug under a bottle lying on it; a
//! palm hit the bottle that a screwdriver leaned on). Optionally, near the
//! target, space that lies in front of every nearby seen neighbour surface
//! is free, beneath it too: a neighbour's unseen part lies behind what was
//! seen of it, so the crevice between the target and a neighbour's seen side
//! holds neither.

use rayon::prelude::*;

use crate::error::{Result, SpectralError};
use crate::kdtree::KdTree;
use crate::rigid::{dot, norm, sub};
use crate::surface_distance::SampledSurface;
use crate::table_rest::rests_on_table;
use crate::visibility::DepthMaps;

/// The object to be grasped: its surface (with outward normals, any length
/// but zero) and the margin (m) around it that is not an obstacle.
#[derive(Debug, Clone, Copy)]
pub struct Target<'a> {
    pub points: &'a [[f64; 3]],
    pub normals: &'a [[f64; 3]],
    pub margin: f64,
    /// Within this distance (m) of its surface the target casts no shadow
    /// (0: it does): only `others` decide there.
    pub shadow_reach: f64,
    /// Depth maps of the scene without the target (None: nothing else was seen).
    pub others: Option<&'a DepthMaps>,
    /// The scene points of the neighbours (those `others` was made of), and
    /// their outward normals (empty: unknown).
    pub other_points: &'a [[f64; 3]],
    pub other_normals: &'a [[f64; 3]],
    /// Beyond `shadow_reach`, the target's own shadow is free where no
    /// neighbour point is within this distance (m); None: it is an obstacle.
    pub neighbour_clearance: Option<f64>,
    /// Within this distance (m) of its surface, space in front of every
    /// nearby seen neighbour surface is free, before the support rule (see
    /// [`FRONT_NEIGHBOURS`]); None, or no neighbour normals: off.
    pub front_reach: Option<f64>,
    /// The table it may rest on; None: unknown, the shadow rules hold everywhere.
    pub support: Option<TableSupport>,
}

/// The table under the target (world z up): a target that does not rest on
/// it alone ([`crate::table_rest::rests_on_table`]: its centroid over its
/// points within `gap` of `height`) rests on neighbours too.
#[derive(Debug, Clone, Copy)]
pub struct TableSupport {
    pub height: f64,
    pub gap: f64,
}

/// Side (m) of the columns over which a point counts as beneath the target:
/// a few of the posed model's sample spacings, so its samples leave no holes.
const BENEATH_CELL: f64 = 0.004;

/// How far (m) the target's centroid may be off the patch where it touches
/// the table and still rest on it alone: the posed model's error.
const OFF_PATCH: f64 = 0.004;

/// Where and how finely to sample.
#[derive(Debug, Clone, Copy)]
pub struct Sampling {
    /// Lower and upper corners of the region (world frame, m).
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    /// Grid spacing (m).
    pub spacing: f64,
    /// A point counts as seen through when the surface behind it is farther
    /// than this (m): scan noise must not open holes in front of surfaces.
    pub tolerance: f64,
}

/// Most grid points one call may test.
const MAX_GRID_POINTS: u64 = 200_000_000;

/// The grid points of `sampling` hidden in the views of `maps`, less
/// those of `target` (inside it or within its margin), in grid order.
///
/// Errors: a region that is not finite or has `hi < lo`, a spacing that is
/// not finite and positive, a grid of more than 2e8 points, a tolerance or
/// margin that is not finite and non-negative, an empty or non-finite
/// target, or target normals that do not match its points.
pub fn unobserved_points(
    maps: &DepthMaps,
    sampling: &Sampling,
    target: Option<&Target<'_>>,
) -> Result<Vec<[f64; 3]>> {
    let counts = grid_counts(sampling)?;
    let inside = target.map(TargetTest::new).transpose()?;
    let [nx, ny, nz] = counts;
    let at = |i: usize, j: usize, k: usize| {
        let index = [i, j, k];
        std::array::from_fn(|a| sampling.lo[a] + index[a] as f64 * sampling.spacing)
    };
    let per_slice: Vec<Vec<[f64; 3]>> = (0..nz)
        .into_par_iter()
        .map(|k| {
            let mut kept = Vec::new();
            for j in 0..ny {
                for i in 0..nx {
                    let p = at(i, j, k);
                    let tolerance = sampling.tolerance;
                    // Hidden first: the target's tests are the dearer ones.
                    if maps.hidden(p, tolerance)
                        && !inside.as_ref().is_some_and(|t| t.excluded(p, tolerance))
                    {
                        kept.push(p);
                    }
                }
            }
            kept
        })
        .collect();
    Ok(per_slice.concat())
}

/// Grid points along x, y, z, after checking the sampling.
fn grid_counts(s: &Sampling) -> Result<[usize; 3]> {
    let finite = s.lo.iter().chain(&s.hi).all(|v| v.is_finite());
    if !finite || (0..3).any(|a| s.hi[a] < s.lo[a]) {
        return Err(SpectralError::OutOfRange {
            what: "unobserved-space region",
            accepted: "finite corners with lo <= hi on every axis".into(),
            got: format!("lo {:?}, hi {:?}", s.lo, s.hi),
        });
    }
    if !(s.spacing.is_finite() && s.spacing > 0.0) {
        return Err(SpectralError::OutOfRange {
            what: "unobserved-space spacing",
            accepted: "a finite length > 0 (m)".into(),
            got: s.spacing.to_string(),
        });
    }
    if !(s.tolerance.is_finite() && s.tolerance >= 0.0) {
        return Err(SpectralError::OutOfRange {
            what: "unobserved-space tolerance",
            accepted: "a finite length >= 0 (m)".into(),
            got: s.tolerance.to_string(),
        });
    }
    let along = |a: usize| ((s.hi[a] - s.lo[a]) / s.spacing).floor() + 1.0;
    let total = along(0) * along(1) * along(2);
    if total > MAX_GRID_POINTS as f64 {
        return Err(SpectralError::OutOfRange {
            what: "unobserved-space grid",
            accepted: format!(
                "at most {MAX_GRID_POINTS} points (a coarser spacing or a smaller region)"
            ),
            got: format!("{total:.0} points"),
        });
    }
    Ok(std::array::from_fn(|a| along(a) as usize))
}

/// Whether a point is inside the target or within its margin.
struct TargetTest<'a> {
    target: &'a Target<'a>,
    surface: SampledSurface,
    /// The neighbours' points, when their clearance is asked for.
    neighbours: Option<KdTree>,
    /// The target's bounding box grown by the margin: nothing outside is inside.
    lo: [f64; 3],
    hi: [f64; 3],
    /// When the target rests on neighbours: its underside over each column.
    held_up: Option<Columns>,
}

/// The highest point of the target's underside over each [`BENEATH_CELL`]
/// column of the plane: its points that face down, which is where what holds
/// it up touches it. (Beside a wall, under its top edge, is not beneath it.)
struct Columns {
    top: std::collections::HashMap<[i64; 2], f64>,
}

/// How far (m) from the neighbours' scanned points the space beneath a
/// held-up target stays hidden. What holds it up is a neighbour, seen in part
/// beside it, and its unseen part under the target adjoins what was seen:
/// a can under a box's edge, a bottle under a lying box. Farther from every
/// neighbour the shadow rules decide, as around the rest of the target. In
/// the grasp-success bench (16 heaps) the whole underside kept hidden left
/// lying boxes only grasps that failed; 10 cm kept most of them, 6 cm
/// freed three and still kept the finger off the tuna can under a sugar box.
const SUPPORT_REACH: f64 = 0.06;

/// How many of the neighbours' scanned points nearest to a hidden point it
/// must lie in front of (on the side their outward normals point to, by more
/// than [`FRONT_MARGIN`]) to count as free near the target. A neighbour's unseen
/// part lies behind the surface seen of it: the crevice between the target
/// and a neighbour's side, hidden from every view by the two of them, lies in
/// front of what was seen of that side. At an edge the nearest points span
/// both faces, and a point beside the unseen face is behind the seen one: it
/// stays hidden. In the grasp-success bench (heaps 0-15) this space beside
/// the faces the pads press on, most of it beneath targets held up by
/// neighbours, blocked the top grasps of three sugar boxes and two bottles
/// that lift on the true scene; freed, they lift, the sugar box over a tuna
/// can among them. Off to the side of what was seen, over the face's unseen
/// part, another object may lie on it: see [`FRONT_SPREAD`].
const FRONT_NEIGHBOURS: usize = 8;

/// How far (m) in front of the seen neighbour points a hidden point must lie
/// to be free by [`FRONT_NEIGHBOURS`]: the scanned surface can be a few
/// millimetres off the true one, and the fingers keep their clearance from
/// what is hidden. In the grasp-success bench (32 heaps), 3 mm let a pad
/// graze the top of a sugar box the scan put 3.5 mm lower; 6 mm kept every
/// grasp the rule had gained.
const FRONT_MARGIN: f64 = 0.006;

/// A hidden point freed by [`FRONT_NEIGHBOURS`] lies no farther from the
/// nearest seen neighbour point than this many times its height in front of
/// them: the seen surface vouches for the space before it, not for the space
/// beside it, over its unseen continuation, where another object may lie on
/// it. In the grasp-success bench (heap 27) a pad grazed a sugar box lying on
/// a cracker box, at points 12 mm over the cracker box's top and 2-5 cm
/// aside from where it was seen.
const FRONT_SPREAD: f64 = 2.0;

/// A target point is on its underside where its unit normal's z is below this.
const FACING_DOWN: f64 = -0.5;

impl Columns {
    fn new(points: &[[f64; 3]], normals: &[[f64; 3]]) -> Self {
        let mut top = std::collections::HashMap::new();
        for (p, n) in points.iter().zip(normals) {
            if n[2] < FACING_DOWN * norm(*n) {
                let z = top.entry(Self::column(p)).or_insert(f64::NEG_INFINITY);
                *z = p[2].max(*z);
            }
        }
        Self { top }
    }

    fn column(p: &[f64; 3]) -> [i64; 2] {
        [0, 1].map(|a| (p[a] / BENEATH_CELL).floor() as i64)
    }

    /// Whether some point of the underside is above `p`, over its column or the eight around it.
    fn beneath(&self, p: [f64; 3]) -> bool {
        let [i, j] = Self::column(&p);
        (-1..=1)
            .any(|di| (-1..=1).any(|dj| self.top.get(&[i + di, j + dj]).is_some_and(|&z| z > p[2])))
    }
}

impl<'a> TargetTest<'a> {
    fn new(target: &'a Target<'a>) -> Result<Self> {
        let surface = SampledSurface::new(target.points, target.normals, None)?;
        let reach = target.shadow_reach;
        let clearance = target.neighbour_clearance.unwrap_or(0.0);
        let front = target.front_reach.unwrap_or(0.0);
        let gap = target.support.map_or(0.0, |s| s.gap);
        for (what, value) in [
            ("target margin", target.margin),
            ("target shadow reach", reach),
            ("neighbour clearance", clearance),
            ("front reach", front),
            ("support gap", gap),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(SpectralError::OutOfRange {
                    what,
                    accepted: "a finite length >= 0 (m)".into(),
                    got: value.to_string(),
                });
            }
        }
        if !target.other_normals.is_empty()
            && target.other_normals.len() != target.other_points.len()
        {
            return Err(SpectralError::ShapeMismatch {
                what: "neighbour normals",
                expected: format!(
                    "{} normals (one per point) or none",
                    target.other_points.len()
                ),
                got: format!("{} normals", target.other_normals.len()),
            });
        }
        let grow = target.margin.max(reach).max(front);
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for p in target.points {
            for a in 0..3 {
                lo[a] = lo[a].min(p[a] - grow);
                hi[a] = hi[a].max(p[a] + grow);
            }
        }
        if let Some(s) = target.support {
            if !s.height.is_finite() {
                return Err(SpectralError::OutOfRange {
                    what: "table height",
                    accepted: "a finite height (m)".into(),
                    got: s.height.to_string(),
                });
            }
        }
        let held_up = target
            .support
            .is_some_and(|s| !rests_on_table(target.points, s.height, s.gap, OFF_PATCH))
            .then(|| Columns::new(target.points, target.normals));
        let asked = target.neighbour_clearance.is_some() || target.front_reach.is_some();
        let neighbours = if asked && !target.other_points.is_empty() {
            Some(KdTree::build(target.other_points)?)
        } else {
            None
        };
        Ok(Self {
            target,
            surface,
            neighbours,
            lo,
            hi,
            held_up,
        })
    }

    /// Part of the target (near its surface, or behind it as seen from its
    /// nearest part: the nearest surface of an outside point faces it), or in
    /// its own shadow within reach and seen past it, or within the front
    /// reach and in front of the neighbours seen. Distances are to the
    /// sampled surface, not to its samples ([`SampledSurface`]). Or, beyond
    /// that reach, in its own shadow away from every neighbour. Never, by
    /// the shadow rules, beneath a target that neighbours hold up, within
    /// [`SUPPORT_REACH`] of them.
    fn excluded(&self, p: [f64; 3], tolerance: f64) -> bool {
        let seen_past = || self.target.others.is_none_or(|m| !m.hidden(p, tolerance));
        // Without the neighbours' points (none seen, or their clearance off),
        // whatever holds the target up may lie anywhere beneath it.
        let near_support = || {
            self.target.neighbour_clearance.is_none()
                || self
                    .neighbours
                    .as_ref()
                    .is_none_or(|t| t.nearest_within(p, SUPPORT_REACH).is_some())
        };
        let beneath = || self.held_up.as_ref().is_some_and(|c| c.beneath(p)) && near_support();
        if (0..3).all(|a| p[a] >= self.lo[a] && p[a] <= self.hi[a]) {
            let (distance, nearest) = self.surface.distance(p);
            let inside = dot(
                sub(p, self.surface.point(nearest)),
                self.surface.normal(nearest),
            ) < 0.0;
            if distance <= self.target.margin || inside {
                return true;
            }
            if self.target.front_reach.is_some_and(|r| distance <= r) && self.before_neighbours(p) {
                return true;
            }
            if beneath() {
                return false;
            }
            if distance <= self.target.shadow_reach {
                return seen_past();
            }
        }
        let Some(clearance) = self.target.neighbour_clearance else {
            return false;
        };
        let alone = self
            .neighbours
            .as_ref()
            .is_none_or(|t| t.nearest_within(p, clearance).is_none());
        alone && seen_past() && !beneath()
    }

    /// Whether `p` lies in front of each of the [`FRONT_NEIGHBOURS`] seen
    /// neighbour points nearest to it (all of them where fewer were seen) by
    /// more than [`FRONT_MARGIN`], and no farther from the nearest than
    /// [`FRONT_SPREAD`] times the least of those heights; false without
    /// neighbour points or normals.
    fn before_neighbours(&self, p: [f64; 3]) -> bool {
        let normals = self.target.other_normals;
        let Some(tree) = self.neighbours.as_ref().filter(|_| !normals.is_empty()) else {
            return false;
        };
        let points = self.target.other_points;
        let nearest = tree.knn(p, FRONT_NEIGHBOURS);
        let height = nearest
            .iter()
            .map(|nb| {
                let n = normals[nb.index];
                dot(sub(p, points[nb.index]), n) / norm(n)
            })
            .fold(f64::INFINITY, f64::min);
        height > FRONT_MARGIN
            && nearest
                .first()
                .is_some_and(|nb| nb.dist_sq.sqrt() <= FRONT_SPREAD * height)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::visibility::Camera;

    /// The top and the four sides of a box of half size `h` at `c`, sampled
    /// every `step` (the scan of a box on a table, bottom unseen).
    fn box_surface(c: [f64; 3], h: [f64; 3], step: f64) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
        let (mut points, mut normals) = (Vec::new(), Vec::new());
        let n = |l: f64| (2.0 * l / step).round() as usize;
        for axis in 0..3 {
            for sign in [-1.0, 1.0] {
                if axis == 2 && sign < 0.0 {
                    continue;
                }
                let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
                for i in 0..=n(h[u]) {
                    for j in 0..=n(h[v]) {
                        let mut p = c;
                        p[axis] += sign * h[axis];
                        p[u] += -h[u] + i as f64 * step;
                        p[v] += -h[v] + j as f64 * step;
                        let mut normal = [0.0; 3];
                        normal[axis] = sign;
                        points.push(p);
                        normals.push(normal);
                    }
                }
            }
        }
        (points, normals)
    }

    /// A camera above and to the side (+x) of the origin looking down at it.
    fn camera_above() -> Camera {
        // Optical z towards the origin from (0.3, 0, 0.5); x along world y.
        let origin = [0.3, 0.0, 0.5];
        let length = (0.3f64 * 0.3 + 0.5 * 0.5).sqrt();
        let z = [-0.3 / length, 0.0, -0.5 / length];
        let x = [0.0, 1.0, 0.0];
        let y = [
            z[1] * x[2] - z[2] * x[1],
            z[2] * x[0] - z[0] * x[2],
            z[0] * x[1] - z[1] * x[0],
        ];
        Camera::Pose {
            rotation: std::array::from_fn(|r| [x[r], y[r], z[r]]),
            origin,
            tan_half_fov: [1.0, 1.0],
        }
    }

    #[test]
    fn space_behind_a_box_is_unobserved_and_space_before_it_is_not() {
        let (scene, _) = box_surface([0.0, 0.0, 0.05], [0.03, 0.03, 0.05], 0.002);
        let maps = DepthMaps::new(&scene, &[camera_above()], 0.004).unwrap();
        // The camera is on the +x side: the far side (-x) and the box's inside are hidden.
        assert!(maps.hidden([-0.045, 0.0, 0.02], 0.003));
        assert!(maps.hidden([0.0, 0.0, 0.05], 0.003));
        assert!(!maps.hidden([0.05, 0.0, 0.05], 0.003));
        assert!(!maps.hidden([0.0, 0.0, 0.13], 0.003));
        // Just in front of the seen surface is within the tolerance: hidden.
        assert!(maps.hidden([0.032, 0.0, 0.05], 0.003));
        // Behind the camera: outside its view, so outside the scan.
        assert!(!maps.hidden([0.6, 0.0, 0.9], 0.003));
    }

    #[test]
    fn the_target_is_not_its_own_obstacle() {
        let (scene, normals) = box_surface([0.0, 0.0, 0.05], [0.03, 0.03, 0.05], 0.002);
        let maps = DepthMaps::new(&scene, &[camera_above()], 0.004).unwrap();
        let sampling = Sampling {
            lo: [-0.08, -0.08, 0.005],
            hi: [0.08, 0.08, 0.12],
            spacing: 0.005,
            tolerance: 0.003,
        };
        let all = unobserved_points(&maps, &sampling, None).unwrap();
        assert!(all.iter().any(|p| p[0].abs() < 0.02 && p[1].abs() < 0.02));
        let target = Target {
            points: &scene,
            normals: &normals,
            margin: 0.006,
            shadow_reach: 0.0,
            others: None,
            other_points: &[],
            other_normals: &[],
            neighbour_clearance: None,
            front_reach: None,
            support: None,
        };
        let others = unobserved_points(&maps, &sampling, Some(&target)).unwrap();
        assert!(others.len() < all.len());
        // What is left lies outside the box and its margin: in its shadow.
        for p in &others {
            let out = (0..3).any(|a| (p[a] - [0.0, 0.0, 0.05][a]).abs() > [0.03, 0.03, 0.05][a]);
            assert!(out, "{p:?} is inside the target");
            assert!(p[0] < 0.0, "{p:?} is on the camera's side");
        }
        assert!(!others.is_empty());
    }

    /// A box target seen from above, a smaller neighbour well behind it (away
    /// from the camera), the depth maps with and without the target, and a
    /// sampling of the space around both.
    struct NeighbourBehind {
        target: Vec<[f64; 3]>,
        normals: Vec<[f64; 3]>,
        neighbour: Vec<[f64; 3]>,
        maps: DepthMaps,
        without: DepthMaps,
        sampling: Sampling,
    }

    fn box_with_neighbour_behind() -> NeighbourBehind {
        let (target, normals) = box_surface([0.0, 0.0, 0.05], [0.03, 0.03, 0.05], 0.002);
        let (neighbour, _) = box_surface([-0.15, 0.0, 0.03], [0.02, 0.02, 0.03], 0.002);
        let scene: Vec<[f64; 3]> = target.iter().chain(&neighbour).copied().collect();
        let maps = DepthMaps::new(&scene, &[camera_above()], 0.004).unwrap();
        let without = DepthMaps::new(&neighbour, &[camera_above()], 0.004).unwrap();
        let sampling = Sampling {
            lo: [-0.2, -0.06, 0.005],
            hi: [0.06, 0.06, 0.1],
            spacing: 0.005,
            tolerance: 0.003,
        };
        NeighbourBehind {
            target,
            normals,
            neighbour,
            maps,
            without,
            sampling,
        }
    }

    #[test]
    fn the_targets_own_shadow_is_free_within_reach() {
        let NeighbourBehind {
            target,
            normals,
            neighbour,
            maps,
            without,
            sampling,
        } = box_with_neighbour_behind();
        let reach = 0.02;
        let target = Target {
            points: &target,
            normals: &normals,
            margin: 0.004,
            shadow_reach: reach,
            others: Some(&without),
            other_points: &neighbour,
            other_normals: &[],
            neighbour_clearance: None,
            front_reach: None,
            support: None,
        };
        let occluded = unobserved_points(&maps, &sampling, Some(&target)).unwrap();
        let gap = |p: &[f64; 3]| -0.03 - p[0];
        // Nothing of the target's shadow within reach of its -x face is left.
        assert!(!occluded
            .iter()
            .any(|p| gap(p) > 0.006 && gap(p) < reach - 0.003 && p[1].abs() < 0.02));
        // Beyond the reach it is, and so is the neighbour's own shadow.
        assert!(occluded
            .iter()
            .any(|p| gap(p) > reach + 0.005 && p[0] > -0.1 && p[2] < 0.03));
        assert!(occluded.iter().any(|p| p[0] < -0.17 && p[2] < 0.03));
    }

    #[test]
    fn beyond_reach_the_targets_shadow_is_free_only_away_from_neighbours() {
        let NeighbourBehind {
            target,
            normals,
            neighbour,
            maps,
            without,
            sampling,
        } = box_with_neighbour_behind();
        // Off the grid spacing, so no point lies at the clearance exactly.
        let clearance = 0.031;
        let with = |neighbour_clearance| Target {
            points: &target,
            normals: &normals,
            margin: 0.004,
            shadow_reach: 0.02,
            others: Some(&without),
            other_points: &neighbour,
            other_normals: &[],
            neighbour_clearance,
            front_reach: None,
            support: None,
        };
        let strict = unobserved_points(&maps, &sampling, Some(&with(None))).unwrap();
        let cleared = unobserved_points(&maps, &sampling, Some(&with(Some(clearance)))).unwrap();
        // Only points are dropped, and some are.
        let key = |p: &[f64; 3]| p.map(|v| (v / sampling.spacing).round() as i64);
        let kept: std::collections::HashSet<_> = strict.iter().map(key).collect();
        assert!(cleared.iter().all(|p| kept.contains(&key(p))));
        assert!(cleared.len() < strict.len());
        // What was dropped is hidden by the target alone, away from the neighbour;
        // what is left in the target's shadow is near the neighbour.
        let near = |p: &[f64; 3]| {
            neighbour.iter().any(|q| {
                let d: f64 = (0..3).map(|a| (p[a] - q[a]).powi(2)).sum();
                d.sqrt() <= clearance
            })
        };
        let left: std::collections::HashSet<_> = cleared.iter().map(key).collect();
        for p in strict.iter().filter(|p| !left.contains(&key(p))) {
            assert!(!without.hidden(*p, sampling.tolerance) && !near(p), "{p:?}");
        }
        for p in &cleared {
            assert!(without.hidden(*p, sampling.tolerance) || near(p), "{p:?}");
        }
        // The neighbour's own shadow stays.
        assert!(cleared.iter().any(|p| p[0] < -0.17 && p[2] < 0.03));
    }

    /// The box centred at `BOX.0` with half extents `BOX.1`, its bottom at
    /// z = 0.05, seen from above: the depth maps of its scan, its closed
    /// model (bottom face too) and a sampling of the space around and under it.
    const BOX: ([f64; 3], [f64; 3]) = ([0.0, 0.0, 0.07], [0.03, 0.03, 0.02]);

    fn box_seen_from_above() -> (DepthMaps, Vec<[f64; 3]>, Vec<[f64; 3]>, Sampling) {
        let (centre, half) = BOX;
        let (scene, _) = box_surface(centre, half, 0.002);
        let maps = DepthMaps::new(&scene, &[camera_above()], 0.004).unwrap();
        let (mut points, mut normals) = box_surface(centre, half, 0.002);
        let (bottom, _) = box_surface([0.0, 0.0, 0.05], [0.03, 0.03, 0.0], 0.002);
        for p in bottom.iter().filter(|p| p[2] > 0.049) {
            points.push(*p);
            normals.push([0.0, 0.0, -1.0]);
        }
        let sampling = Sampling {
            lo: [-0.06, -0.06, 0.005],
            hi: [0.06, 0.06, 0.1],
            spacing: 0.005,
            tolerance: 0.003,
        };
        (maps, points, normals, sampling)
    }

    #[test]
    fn the_space_beneath_a_target_held_up_by_neighbours_stays_hidden() {
        // A box whose bottom is 5 cm over the table: what holds it up is out
        // of sight beneath it.
        let (centre, half) = BOX;
        let (maps, points, normals, sampling) = box_seen_from_above();
        let on = |height: f64| Target {
            points: &points,
            normals: &normals,
            margin: 0.004,
            shadow_reach: 0.03,
            others: None,
            other_points: &[],
            other_normals: &[],
            neighbour_clearance: Some(0.05),
            front_reach: None,
            support: Some(TableSupport { height, gap: 0.005 }),
        };
        let under = |p: &[f64; 3]| p[0].abs() < 0.02 && p[1].abs() < 0.02 && p[2] < 0.04;
        // On a table at its bottom, its shadow beneath is free (no support needed)...
        let resting = unobserved_points(&maps, &sampling, Some(&on(0.05))).unwrap();
        assert!(!resting.iter().any(under));
        // ...over the table 5 cm down, it is hidden space: the neighbours' room.
        let raised = unobserved_points(&maps, &sampling, Some(&on(0.0))).unwrap();
        assert!(raised.iter().filter(|p| under(p)).count() > 50);
        // Beside the target above its bottom, under the edge of its top too,
        // the shadow rules still free it: only its underside holds it up.
        let beside = |p: &[f64; 3]| p[0] < -0.031 && p[2] > 0.055 && p[1].abs() < 0.02;
        assert!(!raised.iter().any(beside));
        assert!(raised.len() > resting.len());
        // Nothing of the target itself is ever an obstacle.
        assert!(!raised
            .iter()
            .any(|p| (0..3).all(|a| (p[a] - centre[a]).abs() < half[a])));
    }

    #[test]
    fn beneath_a_held_up_target_only_the_space_near_a_seen_neighbour_stays_hidden() {
        // The box of the test above, 5 cm over the table, with a neighbour
        // seen just beside its +x face: what holds it up is near there.
        let (maps, points, normals, sampling) = box_seen_from_above();
        let neighbour: Vec<[f64; 3]> = (0..=25).map(|k| [0.045, 0.0, 0.002 * k as f64]).collect();
        let target = Target {
            points: &points,
            normals: &normals,
            margin: 0.004,
            shadow_reach: 0.03,
            others: None,
            other_points: &neighbour,
            other_normals: &[],
            neighbour_clearance: Some(0.05),
            front_reach: None,
            support: Some(TableSupport {
                height: 0.0,
                gap: 0.005,
            }),
        };
        let hidden = unobserved_points(&maps, &sampling, Some(&target)).unwrap();
        let under = |p: &[f64; 3]| p[1].abs() < 0.02 && p[2] < 0.04 && p[0].abs() < 0.03;
        let near = |p: &[f64; 3]| (p[0] - 0.045).hypot(p[1]) < SUPPORT_REACH - 0.005;
        assert!(hidden.iter().filter(|p| under(p) && near(p)).count() > 20);
        // Farther from it than the reach, the shadow rules free the space.
        let far = |p: &[f64; 3]| under(p) && p[0] < 0.045 - SUPPORT_REACH - 0.005;
        assert!(
            points.iter().any(|q| q[0] < -0.02),
            "the box reaches past the reach"
        );
        assert!(!hidden.iter().any(far));
    }

    #[test]
    fn the_crevice_in_front_of_a_neighbours_seen_side_is_free_near_the_target() {
        // A target box, and on its far side from the camera a taller wall 3 cm
        // off whose face towards the target is seen above the target's shadow.
        let (target, normals) = box_surface([0.0, 0.0, 0.05], [0.03, 0.03, 0.05], 0.002);
        let mut wall = Vec::new();
        for i in 0..=30 {
            for j in 0..=20 {
                wall.push([-0.06, -0.03 + 0.002 * i as f64, 0.07 + 0.004 * j as f64]);
            }
        }
        let wall_normals = vec![[1.0, 0.0, 0.0]; wall.len()];
        let scene: Vec<[f64; 3]> = target.iter().chain(&wall).copied().collect();
        let maps = DepthMaps::new(&scene, &[camera_above()], 0.004).unwrap();
        let sampling = Sampling {
            lo: [-0.1, -0.01, 0.005],
            hi: [0.0, 0.01, 0.1],
            spacing: 0.005,
            tolerance: 0.003,
        };
        let hidden_with = |front_reach| {
            let t = Target {
                points: &target,
                normals: &normals,
                margin: 0.003,
                shadow_reach: 0.0,
                others: None,
                other_points: &wall,
                other_normals: &wall_normals,
                neighbour_clearance: None,
                front_reach,
                support: None,
            };
            unobserved_points(&maps, &sampling, Some(&t)).unwrap()
        };
        // The crevice's upper part lies before the face seen above it; its
        // deep part lies beside it, over the face's unseen continuation.
        let crevice = |p: &[f64; 3]| p[0] > -0.043 && p[0] < -0.033 && p[2] >= 0.04 && p[2] < 0.06;
        let deep = |p: &[f64; 3]| p[0] > -0.053 && p[0] < -0.047 && p[2] < 0.02;
        let behind = |p: &[f64; 3]| p[0] < -0.062 && p[2] < 0.06;
        // Off, the crevice is hidden (by the target from the one camera).
        let off = hidden_with(None);
        assert!(off.iter().filter(|p| crevice(p)).count() >= 8, "{off:?}");
        assert!(off.iter().filter(|p| deep(p)).count() >= 8, "{off:?}");
        // On, its upper part is free and its deep part stays hidden, as does
        // the space behind the wall's seen face.
        let on = hidden_with(Some(0.03));
        assert!(!on.iter().any(crevice), "{on:?}");
        assert_eq!(
            on.iter().filter(|p| deep(p)).count(),
            off.iter().filter(|p| deep(p)).count()
        );
        assert_eq!(
            on.iter().filter(|p| behind(p)).count(),
            off.iter().filter(|p| behind(p)).count()
        );
        assert!(on.iter().filter(|p| behind(p)).count() >= 20);
        // Beyond the reach from the target the rule does not hold.
        let short = hidden_with(Some(0.008));
        assert!(
            short.iter().any(|p| crevice(p) && p[0] < -0.038),
            "{short:?}"
        );
        assert!(!short.iter().any(|p| crevice(p) && p[0] > -0.038));
    }

    #[test]
    fn rejects_bad_input() {
        let (scene, normals) = box_surface([0.0, 0.0, 0.05], [0.03, 0.03, 0.05], 0.004);
        let maps = DepthMaps::new(&scene, &[camera_above()], 0.004).unwrap();
        let good = Sampling {
            lo: [-0.05; 3],
            hi: [0.05; 3],
            spacing: 0.01,
            tolerance: 0.003,
        };
        let bad = [
            Sampling {
                hi: [-0.1; 3],
                ..good
            },
            Sampling {
                spacing: 0.0,
                ..good
            },
            Sampling {
                tolerance: f64::NAN,
                ..good
            },
            Sampling {
                spacing: 1e-5,
                ..good
            },
        ];
        for s in &bad {
            let e = unobserved_points(&maps, s, None).unwrap_err();
            assert!(e.to_string().contains("unobserved-space"), "{e}");
        }
        let short = Target {
            points: &scene,
            normals: &normals[1..],
            margin: 0.0,
            shadow_reach: 0.0,
            others: None,
            other_points: &[],
            other_normals: &[],
            neighbour_clearance: None,
            front_reach: None,
            support: None,
        };
        assert!(unobserved_points(&maps, &good, Some(&short)).is_err());
        let negative = Target {
            points: &scene,
            normals: &normals,
            margin: -1.0,
            shadow_reach: 0.0,
            others: None,
            other_points: &[],
            other_normals: &[],
            neighbour_clearance: None,
            front_reach: None,
            support: None,
        };
        assert!(unobserved_points(&maps, &good, Some(&negative)).is_err());
        let sinking = Target {
            margin: 0.0,
            support: Some(TableSupport {
                height: 0.0,
                gap: -0.001,
            }),
            ..negative
        };
        let e = unobserved_points(&maps, &good, Some(&sinking)).unwrap_err();
        assert!(e.to_string().contains("support gap"), "{e}");
    }
}
