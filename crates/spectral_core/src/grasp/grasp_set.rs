//! Grasps as the planner returns them, and the merging of near-duplicates.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use rayon::prelude::*;

use super::vec3::{dot, sub, Vec3};

/// One parallel-jaw grasp.
#[derive(Debug, Clone, PartialEq)]
pub struct Grasp {
    /// Hand axes `[x, y, z]` in the world (the columns of `R_world_tcp`).
    pub axes: [Vec3; 3],
    /// TCP position in the world.
    pub tcp: Vec3,
    /// Jaw width at the contacts (m).
    pub width: f64,
    /// LoCoMo score in `[0, 1]`.
    pub score: f64,
    /// Contact points of finger 0 (`+y`) and finger 1.
    pub contacts: [Vec3; 2],
    /// Outward object normals at the contacts.
    pub normals: [Vec3; 2],
}

impl Grasp {
    /// `T_world_tcp` as a row-major 4x4 matrix.
    pub fn pose(&self) -> [[f64; 4]; 4] {
        let mut t = [[0.0; 4]; 4];
        for r in 0..3 {
            for c in 0..3 {
                t[r][c] = self.axes[c][r];
            }
            t[r][3] = self.tcp[r];
        }
        t[3][3] = 1.0;
        t
    }
}

/// A fast hasher for small integer keys (grid cells): each 64-bit word is
/// mixed in by a multiply-rotate, and the sum is finished with the splitmix64
/// avalanche, so that the low bits the table indexes by depend on every key bit.
#[derive(Default, Clone, Copy)]
pub struct CellHasher(u64);

impl Hasher for CellHasher {
    fn finish(&self) -> u64 {
        let mut x = self.0;
        x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        x ^ (x >> 31)
    }

    fn write(&mut self, bytes: &[u8]) {
        // Integer arrays arrive as their bytes: one word per 8 of them.
        for chunk in bytes.chunks(8) {
            let mut word = [0u8; 8];
            word[..chunk.len()].copy_from_slice(chunk);
            self.write_u64(u64::from_le_bytes(word));
        }
    }

    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }

    fn write_i64(&mut self, v: i64) {
        self.write_u64(v as u64);
    }

    fn write_usize(&mut self, v: usize) {
        self.write_u64(v as u64);
    }
}

/// A map keyed by grid cells.
pub type CellMap<K, V> = HashMap<K, V, BuildHasherDefault<CellHasher>>;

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
    let pick = |kept: &[u32]| kept.iter().map(|&i| grasps[i as usize].clone()).collect();
    if distance <= 0.0 {
        return pick(&order);
    }
    let cos_limit = angle.cos();
    // Frames within the angle have approach axes within it: a cheap first test
    // (with slack for rounding).
    let cos_approach = cos_limit - 1e-9;
    let d2 = distance * distance;
    // Buckets of twice the distance: a ball of that radius meets at most two
    // buckets along each axis, the point's own and the nearer neighbour.
    let size = 2.0 * distance;
    // Within a bucket the kept grasps are grouped by a cell of their approach
    // axis as large as the chord of the angle: a duplicate's axis lies in a
    // group at most one cell off along each component, so the others are
    // skipped whole. Each group holds what the comparisons read, side by
    // side. (Whole buckets, read by rank from one array, took 0.7 s for the
    // 300000 grasps of a screwdriver, all about its thin shaft; 0.4-0.5 s so.)
    let chord = (2.0 * (0.5 * angle).sin()).max(1e-6);
    let axis_cell = |a: Vec3| a.map(|v| (v / chord).floor() as i32);
    type Group = ([i32; 3], Vec<(Vec3, [Vec3; 3])>);
    let mut buckets: CellMap<[i64; 3], Vec<Group>> = CellMap::default();
    let mut kept: Vec<u32> = Vec::with_capacity(order.len());
    for &i in &order {
        let (tcp, axes) = (grasps[i as usize].tcp, grasps[i as usize].axes);
        let scaled = tcp.map(|v| v / size);
        let k = scaled.map(|v| v.floor() as i64);
        let side = [0, 1, 2].map(|i| {
            if scaled[i] - (k[i] as f64) < 0.5 {
                -1
            } else {
                1
            }
        });
        let a = axis_cell(axes[2]);
        let near = |g: &[i32; 3]| (0..3).all(|i| (g[i] - a[i]).abs() <= 1);
        let duplicate = (0..8).any(|corner| {
            let cell = [0, 1, 2].map(|i| k[i] + if corner >> i & 1 == 1 { side[i] } else { 0 });
            buckets.get(&cell).is_some_and(|groups| {
                groups.iter().filter(|(g, _)| near(g)).any(|(_, list)| {
                    list.iter().any(|(o_tcp, o_axes)| {
                        let e = sub(*o_tcp, tcp);
                        e[0] * e[0] + e[1] * e[1] + e[2] * e[2] < d2
                            && dot(o_axes[2], axes[2]) > cos_approach
                            && cos_rotation_angle(o_axes, &axes) > cos_limit
                    })
                })
            })
        });
        if !duplicate {
            let groups = buckets.entry(k).or_default();
            match groups.iter_mut().find(|(g, _)| *g == a) {
                Some((_, list)) => list.push((tcp, axes)),
                None => groups.push((a, vec![(tcp, axes)])),
            }
            kept.push(i);
        }
    }
    pick(&kept)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grasp(tcp: Vec3, turn: f64, score: f64) -> Grasp {
        let (s, c) = turn.sin_cos();
        Grasp {
            axes: [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]],
            tcp,
            width: 0.03,
            score,
            contacts: [[0.0; 3]; 2],
            normals: [[0.0; 3]; 2],
        }
    }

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
        // repeated scores (ties keep their order).
        let mut set = Vec::new();
        for _ in 0..300 {
            let centre = [0, 1, 2].map(|_| rng.gen_range(-0.02..0.02));
            let base = turned(
                grasp([0.0; 3], 0.0, 0.0).axes,
                [0, 1, 2].map(|_| rng.gen_range(-2.0..2.0)),
            );
            for _ in 0..8 {
                let mut g = grasp(
                    [0, 1, 2].map(|i| centre[i] + rng.gen_range(-0.003..0.003)),
                    0.0,
                    (rng.gen_range(0.0..1.0f64) * 20.0).round() / 20.0,
                );
                g.axes = turned(base, [0, 1, 2].map(|_| rng.gen_range(-0.08..0.08)));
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
    fn pose_holds_axes_as_columns() {
        let g = grasp([0.1, 0.2, 0.3], 0.3, 1.0);
        let t = g.pose();
        assert_eq!(t[0][1], g.axes[1][0]);
        assert_eq!(t[2][3], 0.3);
        assert_eq!(t[3], [0.0, 0.0, 0.0, 1.0]);
    }
}
