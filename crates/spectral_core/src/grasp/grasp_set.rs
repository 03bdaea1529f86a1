//! Grasps as the planner returns them, and the merging of near-duplicates.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use super::vec3::{sub, Vec3};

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
pub fn merge_and_sort(mut grasps: Vec<Grasp>, distance: f64, angle: f64) -> Vec<Grasp> {
    grasps.sort_by(|a, b| b.score.total_cmp(&a.score));
    if distance <= 0.0 {
        return grasps;
    }
    let cos_limit = angle.cos();
    // Buckets of twice the distance: a ball of that radius meets at most two
    // buckets along each axis, the point's own and the nearer neighbour.
    let size = 2.0 * distance;
    let mut buckets: CellMap<[i64; 3], Vec<usize>> = CellMap::default();
    let mut kept: Vec<Grasp> = Vec::with_capacity(grasps.len());
    let d2 = distance * distance;
    for g in grasps {
        let scaled = g.tcp.map(|v| v / size);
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
                for &i in list {
                    let o = &kept[i];
                    let e = sub(o.tcp, g.tcp);
                    if e[0] * e[0] + e[1] * e[1] + e[2] * e[2] < d2
                        && cos_rotation_angle(&o.axes, &g.axes) > cos_limit
                    {
                        duplicate = true;
                        break 'search;
                    }
                }
            }
        }
        if !duplicate {
            buckets.entry(k).or_default().push(kept.len());
            kept.push(g);
        }
    }
    kept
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
