//! The scene in the basis of one closing axis, and the hand-frame grid cell
//! of each of its points for one approach about that axis: the first pass of
//! [`super::hand_frame_grid::HandFrameGrid::rebuild_about_axis`], the part of
//! binning that every scene point goes through, four points at a time where
//! the CPU has AVX2.

use super::grasp_candidates::axis_to_hand;
use super::vec3::Vec3;

/// Scene points in the basis `(first, second, closing)` of one closing axis,
/// one array per coordinate (so that they load four at a time).
#[derive(Debug, Clone, Default)]
pub struct AxisPoints {
    pub u: Vec<f64>,
    pub v: Vec<f64>,
    pub y: Vec<f64>,
}

impl AxisPoints {
    /// Projects `points` on the basis `(first, second, closing)`, reusing the arrays.
    pub fn project(&mut self, points: &[Vec3], (first, second, closing): (Vec3, Vec3, Vec3)) {
        let dot = super::vec3::dot;
        self.u.clear();
        self.v.clear();
        self.y.clear();
        self.u.extend(points.iter().map(|&p| dot(p, first)));
        self.v.extend(points.iter().map(|&p| dot(p, second)));
        self.y.extend(points.iter().map(|&p| dot(p, closing)));
    }

    /// Point `i` in the hand frame turned by cosine and sine `turn`, as
    /// [`axis_to_hand`] has it, to the bit.
    #[inline]
    pub fn hand(&self, turn: (f64, f64), i: usize) -> Vec3 {
        axis_to_hand(turn, [self.u[i], self.v[i], self.y[i]])
    }

    pub fn len(&self) -> usize {
        self.u.len()
    }

    pub fn is_empty(&self) -> bool {
        self.u.is_empty()
    }
}

/// A grid layout for one approach: the turn about the axis, the window of
/// hand coordinates kept (lower and upper corners; its lower corner is the
/// grid's origin across the approach) and the cells.
pub(super) struct Binning {
    pub turn: (f64, f64),
    pub window: ([f64; 3], [f64; 3]),
    pub inverse_cell: f64,
    pub nx: usize,
    pub ny: usize,
}

impl Binning {
    /// Writes the cell (`iy * nx + ix`) of every point of `points` into
    /// `cells` (one per point), `nx * ny` for those outside the window: the cells
    /// [`super::hand_frame_grid::HandFrameGrid::rebuild_from`] would give them.
    pub fn cells_of(&self, points: &AxisPoints, cells: &mut [u32]) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, the only feature the function enables.
            unsafe { self.cells_avx2(points, cells) };
            return;
        }
        self.cells_plain(points, cells);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn cells_avx2(&self, points: &AxisPoints, cells: &mut [u32]) {
        self.cells_plain(points, cells);
    }

    /// The loop, branch-free so that it vectorises; inlined into each
    /// caller, so compiled once for AVX2 and once for the baseline.
    #[inline(always)]
    fn cells_plain(&self, points: &AxisPoints, cells: &mut [u32]) {
        let (c, s) = self.turn;
        let (lo, hi) = self.window;
        let inverse = self.inverse_cell;
        // An offset in the window is >= 0, and its cell, truncated and capped
        // at the last, is the one of `HandFrameGrid::cell_along`. Capped
        // before the cast (to the same cell), the value needs no saturating
        // cast, which would not vectorise.
        let (last_x, last_y) = ((self.nx - 1) as f64, (self.ny - 1) as f64);
        let cell_along = |offset: f64, last: f64| {
            // max ignores NaN: the value is in [0, last], far below i32::MAX
            // (a grid has at most a few times as many cells as points).
            let capped = offset.max(0.0).min(last);
            // SAFETY: `capped` is finite and in range of i32.
            unsafe { capped.to_int_unchecked::<i32>() }
        };
        let nx = self.nx as i32;
        let outside = (self.nx * self.ny) as u32;
        for (((cell, &u), &v), &y) in cells
            .iter_mut()
            .zip(&points.u)
            .zip(&points.v)
            .zip(&points.y)
        {
            // `axis_to_hand`'s formula, so that the cells are those of the
            // hand coordinates the grid then stores.
            let x = c * v - s * u;
            let z = c * u + s * v;
            let inside = (x >= lo[0])
                & (x <= hi[0])
                & (y >= lo[1])
                & (y <= hi[1])
                & (z >= lo[2])
                & (z <= hi[2]);
            let ix = cell_along((x - lo[0]) * inverse, last_x);
            let iy = cell_along((y - lo[1]) * inverse, last_y);
            let binned = (iy * nx + ix) as u32;
            *cell = if inside { binned } else { outside };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_vector_loop_bins_as_the_plain_one() {
        let n = 1001;
        let wave = |i: usize, f: f64| 0.2 * (f * i as f64).sin();
        let points = AxisPoints {
            u: (0..n).map(|i| wave(i, 0.37)).collect(),
            v: (0..n).map(|i| wave(i, 1.13)).collect(),
            y: (0..n).map(|i| wave(i, 0.71)).collect(),
        };
        let binning = Binning {
            turn: (0.6, 0.8),
            window: ([-0.1, -0.15, -0.12], [0.13, 0.1, 0.2]),
            inverse_cell: 250.0,
            nx: 58,
            ny: 63,
        };
        let mut plain = vec![0; n];
        binning.cells_plain(&points, &mut plain);
        let outside = (binning.nx * binning.ny) as u32;
        let inside = plain.iter().filter(|&&c| c != outside).count();
        assert!(inside > 100 && inside < n - 100, "{inside}");
        // Each kept cell is the truncated offset, capped at the last cell.
        for (i, &c) in plain.iter().enumerate().filter(|(_, &c)| c != outside) {
            let [x, y, _] = points.hand(binning.turn, i);
            let (lo, _) = binning.window;
            let ix = (((x - lo[0]) * 250.0) as usize).min(57);
            let iy = (((y - lo[1]) * 250.0) as usize).min(62);
            assert_eq!(c as usize, iy * 58 + ix);
        }
        let mut dispatched = vec![0; n];
        binning.cells_of(&points, &mut dispatched);
        assert_eq!(plain, dispatched);
    }
}
