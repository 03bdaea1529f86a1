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

/// A fast hasher for small integer keys (grid cells): multiply-rotate mixing.
#[derive(Default, Clone, Copy)]
pub struct CellHasher(u64);

impl Hasher for CellHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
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
    // What the comparisons read, best first and side by side; buckets hold
    // the kept grasps' ranks.
    let frames: Vec<(Vec3, [Vec3; 3])> = order
        .iter()
        .map(|&i| (grasps[i as usize].tcp, grasps[i as usize].axes))
        .collect();
    let mut buckets: CellMap<[i64; 3], Vec<u32>> = CellMap::default();
    let mut kept: Vec<u32> = Vec::with_capacity(frames.len());
    for (r, (tcp, axes)) in frames.iter().enumerate() {
        let scaled = tcp.map(|v| v / size);
        let k = scaled.map(|v| v.floor() as i64);
        let side = [0, 1, 2].map(|i| {
            if scaled[i] - (k[i] as f64) < 0.5 {
                -1
            } else {
                1
            }
        });
        let mut duplicate = false;
        'search: for corner in 0..8 {
            let cell = [0, 1, 2].map(|i| k[i] + if corner >> i & 1 == 1 { side[i] } else { 0 });
            if let Some(list) = buckets.get(&cell) {
                for &j in list {
                    let (o_tcp, o_axes) = &frames[j as usize];
                    let e = sub(*o_tcp, *tcp);
                    if e[0] * e[0] + e[1] * e[1] + e[2] * e[2] < d2
                        && dot(o_axes[2], axes[2]) > cos_approach
                        && cos_rotation_angle(o_axes, axes) > cos_limit
                    {
                        duplicate = true;
                        break 'search;
                    }
                }
            }
        }
        if !duplicate {
            buckets.entry(k).or_default().push(r as u32);
            kept.push(order[r]);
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
    fn pose_holds_axes_as_columns() {
        let g = grasp([0.1, 0.2, 0.3], 0.3, 1.0);
        let t = g.pose();
        assert_eq!(t[0][1], g.axes[1][0]);
        assert_eq!(t[2][3], 0.3);
        assert_eq!(t[3], [0.0, 0.0, 0.0, 1.0]);
    }
}
