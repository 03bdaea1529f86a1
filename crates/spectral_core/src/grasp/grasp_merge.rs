//! Merging near-duplicate grasps: the greedy pass, best first, that drops a
//! grasp within a distance and an angle of a better kept one.
//!
//! Two grasps can only be duplicates if their hand frames are within the
//! angle. The planner's grasps share few frames (those of its approaches), so
//! the frames are linked by that relation first, and the grasps of each
//! connected set of frames are merged on their own, in parallel: grasps of two
//! sets never meet, so the result is that of the one pass over all of them.

use rayon::prelude::*;

use super::grasp_set::{CellMap, Grasp};
use super::vec3::{dot, sub, Vec3};

/// Cosine of the rotation angle between two hand frames, taking the jaw
/// symmetry into account (a turn of pi about the approach axis swaps the
/// fingers of the same physical grasp).
fn cos_rotation_angle(a: &[Vec3; 3], b: &[Vec3; 3]) -> f64 {
    let d = |i: usize| a[i][0] * b[i][0] + a[i][1] * b[i][1] + a[i][2] * b[i][2];
    let (dx, dy, dz) = (d(0), d(1), d(2));
    // trace(A^T B) = 1 + 2 cos(angle); the swapped frame has x and y negated.
    let direct = dx + dy + dz;
    let swapped = -dx - dy + dz;
    (0.5 * (direct.max(swapped) - 1.0)).clamp(-1.0, 1.0)
}

/// When two hand frames count as one orientation.
#[derive(Clone, Copy)]
struct Closeness {
    cos_limit: f64,
    /// Frames within the angle have approach axes within it: a cheap first
    /// test (with slack for rounding).
    cos_approach: f64,
}

impl Closeness {
    fn new(angle: f64) -> Self {
        let cos_limit = angle.cos();
        Self {
            cos_limit,
            cos_approach: cos_limit - 1e-9,
        }
    }

    #[inline]
    fn close(&self, a: &[Vec3; 3], b: &[Vec3; 3]) -> bool {
        dot(a[2], b[2]) > self.cos_approach && cos_rotation_angle(a, b) > self.cos_limit
    }
}

/// Sorts `grasps` by decreasing score (stable: equal scores keep their order)
/// and drops every grasp whose TCP lies within `distance` of a better kept
/// grasp's and whose orientation is within `angle` (radians) of it.
pub fn merge_and_sort(grasps: Vec<Grasp>, distance: f64, angle: f64) -> Vec<Grasp> {
    // Sort indices, not the grasps themselves (they are large), in parallel.
    let mut ranked: Vec<(f64, u32)> = grasps
        .iter()
        .enumerate()
        .map(|(i, g)| (g.score, i as u32))
        .collect();
    ranked.par_sort_by(|a, b| b.0.total_cmp(&a.0));
    let order: Vec<u32> = ranked.into_iter().map(|(_, i)| i).collect();
    if distance <= 0.0 {
        return order.iter().map(|&i| grasps[i as usize].clone()).collect();
    }
    let closeness = Closeness::new(angle);
    let (frame_of, frames) = distinct_frames(&grasps);
    let (component, count) = frame_components(&frames, angle, closeness);
    // Each component's grasps by rank (counting sort over the ranked order).
    let mut start = vec![0u32; count + 1];
    for &i in &order {
        start[component[frame_of[i as usize] as usize] as usize + 1] += 1;
    }
    for c in 0..count {
        start[c + 1] += start[c];
    }
    let mut by_component = vec![0u32; order.len()];
    let mut next = start.clone();
    for (rank, &i) in order.iter().enumerate() {
        let c = component[frame_of[i as usize] as usize] as usize;
        by_component[next[c] as usize] = rank as u32;
        next[c] += 1;
    }
    let mut kept: Vec<u32> = (0..count)
        .into_par_iter()
        .flat_map_iter(|c| {
            let ranks = &by_component[start[c] as usize..start[c + 1] as usize];
            greedy(ranks, &order, &grasps, distance, closeness)
        })
        .collect();
    kept.par_sort_unstable();
    kept.iter()
        .map(|&rank| grasps[order[rank as usize] as usize].clone())
        .collect()
}

/// The id of each grasp's hand frame, and the distinct frames. Runs of
/// grasps with one frame (as the planner returns them) are looked up once.
fn distinct_frames(grasps: &[Grasp]) -> (Vec<u32>, Vec<[Vec3; 3]>) {
    let bits = |axes: &[Vec3; 3]| axes.map(|a| a.map(f64::to_bits));
    let mut ids: CellMap<[[u64; 3]; 3], u32> = CellMap::default();
    let mut frames: Vec<[Vec3; 3]> = Vec::new();
    let mut frame_of = Vec::with_capacity(grasps.len());
    let mut previous: Option<([[u64; 3]; 3], u32)> = None;
    for g in grasps {
        let key = bits(&g.axes);
        let id = match previous {
            Some((k, id)) if k == key => id,
            _ => *ids.entry(key).or_insert_with(|| {
                frames.push(g.axes);
                (frames.len() - 1) as u32
            }),
        };
        previous = Some((key, id));
        frame_of.push(id);
    }
    (frame_of, frames)
}

/// The connected set of each frame under [`Closeness`], as a dense index,
/// and the number of sets.
fn frame_components(frames: &[[Vec3; 3]], angle: f64, closeness: Closeness) -> (Vec<u32>, usize) {
    // Frames are bucketed by their approach axis in cells as large as the
    // chord of the angle: a close frame's axis lies at most one cell off
    // along each component.
    let chord = (2.0 * (0.5 * angle).sin()).max(1e-6);
    let cell = |a: Vec3| a.map(|v| (v / chord).floor() as i32);
    let mut cells: CellMap<[i32; 3], Vec<u32>> = CellMap::default();
    for (i, f) in frames.iter().enumerate() {
        cells.entry(cell(f[2])).or_default().push(i as u32);
    }
    let mut parent: Vec<u32> = (0..frames.len() as u32).collect();
    fn root(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            parent[x as usize] = parent[parent[x as usize] as usize];
            x = parent[x as usize];
        }
        x
    }
    for (i, f) in frames.iter().enumerate() {
        let c = cell(f[2]);
        for d in 0..27 {
            let near = [c[0] + d % 3 - 1, c[1] + d / 3 % 3 - 1, c[2] + d / 9 - 1];
            for &j in cells.get(&near).map_or(&[][..], |v| &v[..]) {
                if (j as usize) > i && closeness.close(f, &frames[j as usize]) {
                    let (a, b) = (root(&mut parent, i as u32), root(&mut parent, j));
                    parent[a as usize] = b;
                }
            }
        }
    }
    let mut dense: CellMap<u32, u32> = CellMap::default();
    let ids = (0..frames.len() as u32)
        .map(|i| {
            let r = root(&mut parent, i);
            let n = dense.len() as u32;
            *dense.entry(r).or_insert(n)
        })
        .collect();
    (ids, dense.len())
}

/// The greedy pass over one component's grasps, `ranks` (positions in
/// `order`, ascending): the ranks kept.
fn greedy(
    ranks: &[u32],
    order: &[u32],
    grasps: &[Grasp],
    distance: f64,
    closeness: Closeness,
) -> Vec<u32> {
    let d2 = distance * distance;
    // Buckets of twice the distance: a ball of that radius meets at most two
    // buckets along each axis, the point's own and the nearer neighbour.
    let size = 2.0 * distance;
    let mut buckets: CellMap<[i64; 3], Vec<u32>> = CellMap::default();
    let mut kept = Vec::new();
    for &rank in ranks {
        let g = &grasps[order[rank as usize] as usize];
        let scaled = g.tcp.map(|v| v / size);
        let k = scaled.map(|v| v.floor() as i64);
        let side = [0, 1, 2].map(|i| {
            if scaled[i] - (k[i] as f64) < 0.5 {
                -1
            } else {
                1
            }
        });
        let duplicate = (0..8).any(|corner| {
            let cell = [0, 1, 2].map(|i| k[i] + if corner >> i & 1 == 1 { side[i] } else { 0 });
            buckets.get(&cell).is_some_and(|list| {
                list.iter().any(|&o| {
                    let other = &grasps[o as usize];
                    let e = sub(other.tcp, g.tcp);
                    dot(e, e) < d2 && closeness.close(&other.axes, &g.axes)
                })
            })
        });
        if !duplicate {
            buckets.entry(k).or_default().push(order[rank as usize]);
            kept.push(rank);
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::grasp_set::test_grasp as grasp;

    #[test]
    fn merges_close_grasps_and_keeps_the_best() {
        let set = vec![
            grasp([0.0, 0.0, 0.0], 0.0, 0.5),
            grasp([0.001, 0.0, 0.0], 0.02, 0.9),
            grasp([0.05, 0.0, 0.0], 0.0, 0.7),
            grasp([0.0, 0.0, 0.0], 0.5, 0.6),
            // The same grasp with the fingers swapped (turned by pi about z).
            grasp([0.0005, 0.0, 0.0], std::f64::consts::PI, 0.4),
        ];
        let merged = merge_and_sort(set, 0.003, 5f64.to_radians());
        let scores: Vec<f64> = merged.iter().map(|g| g.score).collect();
        assert_eq!(scores, vec![0.9, 0.7, 0.6]);
    }

    #[test]
    fn merging_agrees_with_the_greedy_pass_over_all_pairs() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        // A frame turned by the rotation vector `w` (Rodrigues).
        let turned = |axes: [Vec3; 3], w: Vec3| {
            let t = dot(w, w).sqrt().max(1e-12);
            let k = w.map(|v| v / t);
            axes.map(|a| {
                let kxa = crate::grasp::vec3::cross(k, a);
                let ka = dot(k, a);
                [0, 1, 2].map(|i| a[i] * t.cos() + kxa[i] * t.sin() + k[i] * ka * (1.0 - t.cos()))
            })
        };
        // Clusters of grasps a little apart in position and orientation, with
        // repeated scores (ties keep their order). Each cluster's grasps share
        // a few frames, as the planner's approaches do, and some clusters
        // share a place, so that frames of several clusters meet.
        let mut set = Vec::new();
        let mut centres: Vec<Vec3> = Vec::new();
        for c in 0..300 {
            let centre = if c % 3 == 2 {
                centres[c - 1]
            } else {
                [0, 1, 2].map(|_| rng.gen_range(-0.02..0.02))
            };
            centres.push(centre);
            let base = turned(
                grasp([0.0; 3], 0.0, 0.0).axes,
                [0, 1, 2].map(|_| rng.gen_range(-2.0..2.0)),
            );
            let frames: Vec<[Vec3; 3]> = (0..3)
                .map(|_| turned(base, [0, 1, 2].map(|_| rng.gen_range(-0.08..0.08))))
                .collect();
            for _ in 0..8 {
                let mut g = grasp(
                    [0, 1, 2].map(|i| centre[i] + rng.gen_range(-0.003..0.003)),
                    0.0,
                    (rng.gen_range(0.0..1.0f64) * 20.0).round() / 20.0,
                );
                g.axes = frames[rng.gen_range(0..3)];
                set.push(g);
            }
        }
        let (distance, angle) = (0.002, 5f64.to_radians());
        let mut order: Vec<usize> = (0..set.len()).collect();
        order.sort_by(|&a, &b| set[b].score.total_cmp(&set[a].score));
        let mut kept: Vec<usize> = Vec::new();
        for &i in &order {
            let close = |j: &usize| {
                let e = sub(set[*j].tcp, set[i].tcp);
                dot(e, e) < distance * distance
                    && cos_rotation_angle(&set[*j].axes, &set[i].axes) > angle.cos()
            };
            if !kept.iter().any(close) {
                kept.push(i);
            }
        }
        let expected: Vec<Grasp> = kept.iter().map(|&i| set[i].clone()).collect();
        let merged = merge_and_sort(set, distance, angle);
        // Many merged, many kept: the comparison means something.
        assert!(
            merged.len() < 2300 && merged.len() > 1000,
            "{}",
            merged.len()
        );
        assert_eq!(merged, expected);
    }

    #[test]
    fn frames_within_the_angle_are_one_component_and_chains_join() {
        let frame = |turn: f64| grasp([0.0; 3], turn, 0.0).axes;
        let degrees = |d: f64| d.to_radians();
        // 0 and 4 degrees are close, 4 and 8 too (so 0 and 8 are joined), 20 is alone.
        let frames = [
            frame(0.0),
            frame(degrees(4.0)),
            frame(degrees(8.0)),
            frame(degrees(20.0)),
        ];
        let (c, _) = frame_components(&frames, degrees(5.0), Closeness::new(degrees(5.0)));
        assert_eq!(c[0], c[1]);
        assert_eq!(c[1], c[2]);
        assert_ne!(c[2], c[3]);
    }
}
