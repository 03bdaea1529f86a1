//! The contact pairs of a closing axis, for every approach about it at once.
//!
//! A pair's width, its offset across the closing axis and its force closure
//! do not change as the hand turns about that axis; only whether the offset
//! fits the pads (within the pad's width along hand `x` and its length along
//! `z`) does. So each finger candidate's partners are found once per axis,
//! nearest across the axis first, and each approach takes the first that
//! fits its pads: the pair the search of every approach would have found.

use super::{Context, HandPoint};
use crate::grasp::force_closure::{antipodal, FrictionCone};
use crate::grasp::grasp_candidates::axis_to_hand;
use crate::grasp::vec3::{dot, Vec3};
use crate::kdtree::KdTree;

/// A finger candidate in the coordinates `(u, v, y)` of a closing axis's
/// basis (`first`, `second`, closing), point and unit normal.
#[derive(Clone, Copy)]
struct AxisPoint {
    index: usize,
    p: Vec3,
    n: Vec3,
}

/// Per candidate of one finger, its partners among the other's: the index,
/// and the offset `(du, dv)` of the candidate from the partner.
#[derive(Default)]
struct PartnerLists {
    start: Vec<u32>,
    partners: Vec<(u32, f64, f64)>,
}

impl PartnerLists {
    fn of(&self, i: usize) -> &[(u32, f64, f64)] {
        &self.partners[self.start[i] as usize..self.start[i + 1] as usize]
    }
}

/// The two fingers' candidates of one closing axis with their partners.
pub(super) struct Partners {
    a: Vec<AxisPoint>,
    b: Vec<AxisPoint>,
    of_a: PartnerLists,
    of_b: PartnerLists,
    /// How far across the axis a pair may be offset along hand `x` and `z`.
    max_dx: f64,
    max_dz: f64,
}

impl Context<'_> {
    /// The partners of finger 0's candidates `finger0` and finger 1's
    /// `finger1` (object point indices) about the closing axis of basis
    /// `(first, second, closing)` (see [`Partners::new`]).
    pub(super) fn partners(
        &self,
        (first, second, closing): (Vec3, Vec3, Vec3),
        finger0: &[usize],
        finger1: &[usize],
    ) -> Partners {
        let to_axis = |&i: &usize| {
            let (p, n) = (self.object_points[i], self.normals[i]);
            AxisPoint {
                index: i,
                p: [dot(p, first), dot(p, second), dot(p, closing)],
                n: [dot(n, first), dot(n, second), dot(n, closing)],
            }
        };
        let g = self.gripper;
        let m = self.options.pad_margin;
        Partners::new(
            finger0.iter().map(to_axis).collect(),
            finger1.iter().map(to_axis).collect(),
            self.cone,
            self.width_range,
            (g.pad_width - 2.0 * m, g.pad_length - 2.0 * m),
        )
    }
}

impl Partners {
    /// For each candidate of finger 0 (`a`) and of finger 1 (`b`), the other
    /// finger's candidates a jaw width in `widths` from it in force closure
    /// in `cone`, nearest across the axis first (ties: the smaller index), up
    /// to the first near enough to fit pads of reach `(max_dx, max_dz)`
    /// however the hand turns.
    fn new(
        a: Vec<AxisPoint>,
        b: Vec<AxisPoint>,
        cone: &FrictionCone,
        (w_lo, w_hi): (f64, f64),
        (max_dx, max_dz): (f64, f64),
    ) -> Self {
        let axis = [0.0, 0.0, 1.0];
        // An offset within `sure` fits the pads however the hand turns; force
        // closure keeps it within the friction cone of the closing axis, at
        // most friction times the width across it.
        let sure = max_dx.min(max_dz);
        let reach = (max_dx * max_dx + max_dz * max_dz)
            .sqrt()
            .min(cone.half_angle().tan() * w_hi + 1e-9);
        let lists = |from: &[AxisPoint], to: &[AxisPoint], from_is_a: bool| {
            let mut lists = PartnerLists::default();
            lists.start.push(0);
            let across: Vec<Vec3> = to.iter().map(|q| [q.p[0], q.p[1], 0.0]).collect();
            let tree = KdTree::build(&across).ok();
            let mut near = Vec::new();
            // Finger 1's normals face against the closing axis.
            let sign = if from_is_a { 1.0 } else { -1.0 };
            for pf in from {
                // The closing axis in the candidate's own cone: else no pair.
                let faces = cone.contains(pf.n.map(|c| sign * c), axis);
                if let (Some(tree), true) = (&tree, faces) {
                    let query = [pf.p[0], pf.p[1], 0.0];
                    let pairs = |ib: usize| {
                        let pt = &to[ib];
                        let (pa, pb) = if from_is_a { (pf, pt) } else { (pt, pf) };
                        let w = pa.p[2] - pb.p[2];
                        w >= w_lo && w <= w_hi && antipodal(cone, pa.p, pa.n, pb.p, pb.n, axis)
                    };
                    let mut push = |ib: usize| {
                        let pt = &to[ib];
                        lists
                            .partners
                            .push((ib as u32, pf.p[0] - pt.p[0], pf.p[1] - pt.p[1]));
                    };
                    // The nearest partner within `sure` is the only one any
                    // approach takes; without one, every partner within reach
                    // beyond it, nearest first.
                    if let Some(nb) = tree.first_within_where(query, sure, pairs) {
                        push(nb.index);
                    } else if reach > sure {
                        // Those that pair, nearest first (ties: the smaller index).
                        tree.within_radius_unordered(query, reach, &mut near);
                        near.retain(|nb| nb.dist_sq > sure * sure && pairs(nb.index));
                        near.sort_unstable_by(|a, b| {
                            a.dist_sq.total_cmp(&b.dist_sq).then(a.index.cmp(&b.index))
                        });
                        for nb in &near {
                            push(nb.index);
                        }
                    }
                }
                lists.start.push(lists.partners.len() as u32);
            }
            lists
        };
        let of_a = lists(&a, &b, true);
        let of_b = lists(&b, &a, false);
        Self {
            a,
            b,
            of_a,
            of_b,
            max_dx,
            max_dz,
        }
    }

    /// Whether any candidate has a partner at all.
    pub fn any(&self) -> bool {
        !self.of_a.partners.is_empty() || !self.of_b.partners.is_empty()
    }

    /// The candidates of both fingers in the hand frame of the approach of
    /// cosine and sine `(c, s)` about the axis (see
    /// [`crate::grasp::grasp_candidates::frame_about`]).
    pub fn hand_points(&self, turn: (f64, f64)) -> (Vec<HandPoint>, Vec<HandPoint>) {
        let hand = |q: &AxisPoint| HandPoint {
            index: q.index,
            p: axis_to_hand(turn, q.p),
            n: axis_to_hand(turn, q.n),
        };
        (
            self.a.iter().map(hand).collect(),
            self.b.iter().map(hand).collect(),
        )
    }

    /// The contact pairs of the approach `(c, s)`: each candidate of either
    /// finger with its nearest partner whose offset fits the pads in that
    /// approach's frame (pairs of indices into finger 0's and finger 1's
    /// candidates, deduplicated, sorted).
    pub fn pairs(&self, turn: (f64, f64)) -> Vec<(u32, u32)> {
        let fits = |&&(_, du, dv): &&(u32, f64, f64)| {
            let [dx, _, dz] = axis_to_hand(turn, [du, dv, 0.0]);
            dx.abs() <= self.max_dx && dz.abs() <= self.max_dz
        };
        let mut pairs = Vec::new();
        for ia in 0..self.a.len() {
            if let Some(&(ib, _, _)) = self.of_a.of(ia).iter().find(fits) {
                pairs.push((ia as u32, ib));
            }
        }
        for ib in 0..self.b.len() {
            if let Some(&(ia, _, _)) = self.of_b.of(ib).iter().find(fits) {
                pairs.push((ia, ib as u32));
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        pairs
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::vec3::normalize;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Finger candidates on two rough facing sheets a few centimetres apart.
    fn sheets(rng: &mut ChaCha8Rng, n: usize) -> (Vec<AxisPoint>, Vec<AxisPoint>) {
        let mut sheet = |y: f64, facing: f64| -> Vec<AxisPoint> {
            (0..n)
                .map(|index| {
                    let p = [
                        rng.gen_range(-0.04..0.04),
                        rng.gen_range(-0.04..0.04),
                        y + rng.gen_range(-0.01..0.01),
                    ];
                    let tilt = [rng.gen_range(-0.5..0.5), rng.gen_range(-0.5..0.5), facing];
                    AxisPoint {
                        index,
                        p,
                        n: normalize(tilt),
                    }
                })
                .collect()
        };
        (sheet(0.02, 1.0), sheet(-0.02, -1.0))
    }

    /// The pairs of one approach by the definition: each candidate with the
    /// nearest (in the hand frame) other-finger candidate that fits the jaws
    /// and pads and closes.
    fn direct_pairs(
        a: &[AxisPoint],
        b: &[AxisPoint],
        cone: &FrictionCone,
        (w_lo, w_hi): (f64, f64),
        (max_dx, max_dz): (f64, f64),
        (c, s): (f64, f64),
    ) -> Vec<(u32, u32)> {
        let hand = |q: &AxisPoint| (axis_to_hand((c, s), q.p), axis_to_hand((c, s), q.n));
        let (ha, hb): (Vec<_>, Vec<_>) =
            (a.iter().map(hand).collect(), b.iter().map(hand).collect());
        let offset = |ia: usize, ib: usize| -> Option<f64> {
            let ((pa, na), (pb, nb)) = (ha[ia], hb[ib]);
            let (w, dx, dz) = (pa[1] - pb[1], pa[0] - pb[0], pa[2] - pb[2]);
            let fits = w >= w_lo && w <= w_hi && dx.abs() <= max_dx && dz.abs() <= max_dz;
            (fits && antipodal(cone, pa, na, pb, nb, [0.0, 1.0, 0.0])).then_some(dx * dx + dz * dz)
        };
        let best = |candidates: &mut dyn Iterator<Item = (usize, f64)>| {
            candidates.min_by(|x, y| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0)))
        };
        let mut pairs = Vec::new();
        for ia in 0..a.len() {
            let found = best(&mut (0..b.len()).filter_map(|ib| offset(ia, ib).map(|d| (ib, d))));
            if let Some((ib, _)) = found {
                pairs.push((ia as u32, ib as u32));
            }
        }
        for ib in 0..b.len() {
            let found = best(&mut (0..a.len()).filter_map(|ia| offset(ia, ib).map(|d| (ia, d))));
            if let Some((ia, _)) = found {
                pairs.push((ia as u32, ib as u32));
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        pairs
    }

    #[test]
    fn every_approach_gets_the_pairs_its_own_search_finds() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let cone = FrictionCone::new(0.5).unwrap();
        let widths = (0.0, 0.05);
        for reach in [(0.016, 0.056), (0.03, 0.01)] {
            let (a, b) = sheets(&mut rng, 300);
            let partners = Partners::new(a.clone(), b.clone(), &cone, widths, reach);
            assert!(partners.any());
            let mut total = 0;
            for k in 0..24 {
                let (s, c) = (std::f64::consts::TAU * k as f64 / 24.0).sin_cos();
                let pairs = partners.pairs((c, s));
                assert_eq!(pairs, direct_pairs(&a, &b, &cone, widths, reach, (c, s)));
                total += pairs.len();
            }
            assert!(total > 24 * 50, "the sheets pair: {total}");
        }
    }

    #[test]
    fn candidates_too_far_apart_or_facing_away_have_no_partner() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let cone = FrictionCone::new(0.5).unwrap();
        let (a, b) = sheets(&mut rng, 50);
        // The sheets lie 3 to 5 cm apart: jaws that open 2 cm find nothing.
        assert!(!Partners::new(a.clone(), b.clone(), &cone, (0.0, 0.02), (0.016, 0.056)).any());
        // Normals turned to face away from the other sheet.
        let away = |set: &[AxisPoint]| -> Vec<AxisPoint> {
            set.iter()
                .map(|q| AxisPoint {
                    n: q.n.map(|c| -c),
                    ..*q
                })
                .collect()
        };
        assert!(!Partners::new(away(&a), away(&b), &cone, (0.0, 0.05), (0.016, 0.056)).any());
    }
}
