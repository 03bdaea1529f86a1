//! Grasps as the planner returns them, and the hash of the grid cells the
//! planner keys them by.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use super::vec3::Vec3;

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

/// A grasp for tests: at `tcp`, approaching along world `z`, turned by
/// `turn` (rad) about it, with score `score`.
#[cfg(test)]
pub(crate) fn test_grasp(tcp: Vec3, turn: f64, score: f64) -> Grasp {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_holds_axes_as_columns() {
        let g = test_grasp([0.1, 0.2, 0.3], 0.3, 1.0);
        let t = g.pose();
        assert_eq!(t[0][1], g.axes[1][0]);
        assert_eq!(t[2][3], 0.3);
        assert_eq!(t[3], [0.0, 0.0, 0.0, 1.0]);
    }
}
