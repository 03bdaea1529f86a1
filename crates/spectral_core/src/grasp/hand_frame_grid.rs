//! Scene points in the hand frame of one orientation, binned on a grid
//! across the approach axis with the nearest and farthest point of each bin
//! along it: the fast answer to the collision questions of
//! [`super::grasp_collision`] and to the pad and palm queries of the planner
//! for many grasps of one hand orientation at once.

use super::axis_binning::{AxisPoints, Binning};
use super::grasp_collision::{Part, PointKind, Regions};
use super::gripper::HandBox;
use super::vec3::{to_frame, Vec3};

/// Scene points in the hand frame of one orientation, binned across the
/// approach axis: a grid over hand `(x, y)` whose cells list their points with
/// the smallest and largest hand `z` of the cell.
#[derive(Debug, Clone)]
pub struct HandFrameGrid {
    cell: f64,
    inverse_cell: f64,
    /// See [`HandFrameGrid::set_mirrored`].
    mirrored: bool,
    origin: [f64; 2],
    nx: usize,
    ny: usize,
    /// Hand-frame points grouped by cell, with their index in the scene.
    points: Vec<Vec3>,
    index: Vec<u32>,
    /// Per point what it is, and per cell the nearest z of the foreign
    /// points (unseen space included) and of the unseen space (empty when
    /// the scene has none of them).
    kinds: Vec<PointKind>,
    start: Vec<u32>,
    min_z: Vec<f64>,
    max_z: Vec<f64>,
    min_z_foreign: Vec<f64>,
    min_z_occluded: Vec<f64>,
    /// Per block of `BLOCK` x `BLOCK` cells (`block_nx` to a row), the
    /// smallest and largest z of its points: a palm's footprint covers
    /// hundreds of cells, most of them answered a block at a time.
    block_nx: usize,
    block_min_z: Vec<f64>,
    block_max_z: Vec<f64>,
    /// Each kept point's scene index and cell, while rebuilding.
    scratch_kept: Vec<(u32, u32)>,
    /// Each scene point's cell (`nx * ny`: outside the window), while rebuilding about an axis.
    scratch_cells: Vec<u32>,
}

impl HandFrameGrid {
    /// An empty grid of cell edge `cell` (m); fill it with [`HandFrameGrid::rebuild`].
    pub fn new(cell: f64) -> Self {
        Self {
            cell,
            inverse_cell: 1.0 / cell,
            mirrored: false,
            origin: [0.0; 2],
            nx: 0,
            ny: 0,
            points: Vec::new(),
            index: Vec::new(),
            kinds: Vec::new(),
            start: Vec::new(),
            min_z: Vec::new(),
            max_z: Vec::new(),
            min_z_foreign: Vec::new(),
            min_z_occluded: Vec::new(),
            block_nx: 0,
            block_min_z: Vec::new(),
            block_max_z: Vec::new(),
            scratch_kept: Vec::new(),
            scratch_cells: Vec::new(),
        }
    }

    /// Re-bins `scene` (world frame) for the hand axes `axes`; `kinds` as in
    /// [`super::grasp_collision::check_grasp`] (empty: all the object's). Only
    /// points whose hand `(x, y, z)` lie in `window` (lower and upper corners)
    /// are kept: the caller promises that no query depends on the others.
    pub fn rebuild(
        &mut self,
        scene: &[Vec3],
        kinds: &[PointKind],
        axes: &[Vec3; 3],
        window: ([f64; 3], [f64; 3]),
    ) {
        self.rebuild_from(scene.len(), kinds, window, |i| to_frame(axes, scene[i]));
    }

    /// As [`HandFrameGrid::rebuild`], with the hand-frame coordinates of scene
    /// point `i` given by `hand(i)` (e.g. from projections shared by several
    /// orientations). Queries are then asked in the binned frame (not mirrored).
    pub fn rebuild_from(
        &mut self,
        count: usize,
        kinds: &[PointKind],
        window: ([f64; 3], [f64; 3]),
        hand: impl Fn(usize) -> Vec3,
    ) {
        let (wlo, whi) = window;
        self.mirrored = false;
        let inside = |q: Vec3| {
            let across = (q[0] >= wlo[0]) & (q[0] <= whi[0]) & (q[1] >= wlo[1]) & (q[1] <= whi[1]);
            across & (q[2] >= wlo[2]) & (q[2] <= whi[2])
        };
        // Each point is binned as it is first seen where the grid can span
        // the window; else over the kept points' extent, found by a first pass.
        if !self.lay_over_window(count, window) {
            let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            for q in (0..count).map(&hand).filter(|&q| inside(q)) {
                for k in 0..2 {
                    lo[k] = smaller(lo[k], q[k]);
                    hi[k] = larger(hi[k], q[k]);
                }
            }
            if lo[0] > hi[0] {
                (lo, hi) = ([0.0; 2], [0.0; 2]);
            }
            self.lay_out(lo, hi);
        }
        let (lo, nx, ny) = (self.origin, self.nx, self.ny);
        let (mut start, mut kept) = self.take_counts();
        for i in 0..count {
            let q = hand(i);
            if !inside(q) {
                continue;
            }
            let ix = self.cell_along(q[0] - lo[0]).min(nx - 1);
            let iy = self.cell_along(q[1] - lo[1]).min(ny - 1);
            let c = iy * nx + ix;
            kept.push((i as u32, c as u32));
            start[c + 1] += 1;
        }
        self.fill(start, kept, kinds, hand);
    }

    /// Lays the grid over the window across the approach axis, its lower
    /// corner the origin, where the window is bounded there and not much
    /// larger than `count` points need (the planner's are); false, with the
    /// layout untouched, where it is not.
    fn lay_over_window(&mut self, count: usize, (wlo, whi): ([f64; 3], [f64; 3])) -> bool {
        let (lo, hi) = ([wlo[0], wlo[1]], [whi[0], whi[1]]);
        let span = |k: usize| (hi[k] - lo[k]) * self.inverse_cell + 1.0;
        let bounded = lo.iter().chain(&hi).all(|v| v.is_finite());
        if !(bounded && span(0) * span(1) <= (4 * count + 4096) as f64) {
            return false;
        }
        self.lay_out(lo, hi);
        true
    }

    /// Sets the grid's origin `lo` and the cells to cover `hi` (hand `x`, `y`).
    fn lay_out(&mut self, lo: [f64; 2], hi: [f64; 2]) {
        self.origin = lo;
        self.nx = self.cell_along(hi[0] - lo[0]) + 1;
        self.ny = self.cell_along(hi[1] - lo[1]) + 1;
    }

    /// The cell starts, zeroed for the layout set, and the list of kept
    /// points, emptied (both taken from the grid: the loops keep local
    /// vectors in registers).
    fn take_counts(&mut self) -> (Vec<u32>, Vec<(u32, u32)>) {
        let mut start = std::mem::take(&mut self.start);
        start.clear();
        start.resize(self.nx * self.ny + 1, 0);
        let mut kept = std::mem::take(&mut self.scratch_kept);
        kept.clear();
        (start, kept)
    }

    /// Fills the cells of the layout set (origin, `nx`, `ny`) with the `kept`
    /// points (scene index and cell, by index), their hand coordinates from
    /// `hand`; `start[c + 1]` holds the number of points of cell `c`.
    fn fill(
        &mut self,
        mut start: Vec<u32>,
        kept: Vec<(u32, u32)>,
        kinds: &[PointKind],
        hand: impl Fn(usize) -> Vec3,
    ) {
        let cells = self.nx * self.ny;
        let n = kept.len();
        for c in 0..cells {
            start[c + 1] += start[c];
        }
        // The fill below writes each of the n slots once, so the lists keep
        // the last rebuild's values instead of being cleared (only growth is
        // written twice).
        let mut points = std::mem::take(&mut self.points);
        points.resize(n, [0.0; 3]);
        let mut index = std::mem::take(&mut self.index);
        index.resize(n, 0);
        let mut min_z = std::mem::take(&mut self.min_z);
        min_z.clear();
        min_z.resize(cells, f64::INFINITY);
        let mut max_z = std::mem::take(&mut self.max_z);
        max_z.clear();
        max_z.resize(cells, f64::NEG_INFINITY);
        let has_foreign = kinds.iter().any(|&k| k >= PointKind::Foreign);
        let has_occluded = kinds.contains(&PointKind::Occluded);
        self.kinds.clear();
        self.min_z_foreign.clear();
        self.min_z_occluded.clear();
        if has_foreign {
            self.kinds.resize(n, PointKind::Object);
            self.min_z_foreign.resize(cells, f64::INFINITY);
        }
        if has_occluded {
            self.min_z_occluded.resize(cells, f64::INFINITY);
        }
        // Fill each cell from its start (start[c] is advanced, then restored);
        // the hand coordinates are computed again rather than kept.
        for &(original, bin) in &kept {
            let q = hand(original as usize);
            let c = bin as usize;
            let slot = start[c] as usize;
            start[c] += 1;
            points[slot] = q;
            index[slot] = original;
            min_z[c] = smaller(min_z[c], q[2]);
            max_z[c] = larger(max_z[c], q[2]);
            if has_foreign {
                let kind = kinds[original as usize];
                self.kinds[slot] = kind;
                if kind >= PointKind::Foreign {
                    self.min_z_foreign[c] = self.min_z_foreign[c].min(q[2]);
                }
                if kind == PointKind::Occluded {
                    self.min_z_occluded[c] = self.min_z_occluded[c].min(q[2]);
                }
            }
        }
        for c in (1..=cells).rev() {
            start[c] = start[c - 1];
        }
        start[0] = 0;
        self.scratch_kept = kept;
        self.start = start;
        self.points = points;
        self.index = index;
        self.min_z = min_z;
        self.max_z = max_z;
        self.fill_blocks();
    }

    /// The blocks' z extremes, from their cells'.
    fn fill_blocks(&mut self) {
        let (nx, ny) = (self.nx, self.ny);
        let block_nx = nx.div_ceil(BLOCK);
        let blocks = block_nx * ny.div_ceil(BLOCK);
        self.block_nx = block_nx;
        self.block_min_z.clear();
        self.block_min_z.resize(blocks, f64::INFINITY);
        self.block_max_z.clear();
        self.block_max_z.resize(blocks, f64::NEG_INFINITY);
        for iy in 0..ny {
            let row = (iy / BLOCK) * block_nx;
            for ix in 0..nx {
                let (c, k) = (iy * nx + ix, row + ix / BLOCK);
                self.block_min_z[k] = smaller(self.block_min_z[k], self.min_z[c]);
                self.block_max_z[k] = larger(self.block_max_z[k], self.max_z[c]);
            }
        }
    }

    /// The blocks over the cells `[ix0, ix1] x [iy0, iy1]`, each as its
    /// index and the part of that range it holds.
    fn blocks_over(
        &self,
        (ix0, ix1): (usize, usize),
        (iy0, iy1): (usize, usize),
    ) -> impl Iterator<Item = (usize, (usize, usize), (usize, usize))> + '_ {
        (iy0 / BLOCK..=iy1 / BLOCK).flat_map(move |by| {
            (ix0 / BLOCK..=ix1 / BLOCK).map(move |bx| {
                let xs = (ix0.max(bx * BLOCK), ix1.min(bx * BLOCK + BLOCK - 1));
                let ys = (iy0.max(by * BLOCK), iy1.min(by * BLOCK + BLOCK - 1));
                (by * self.block_nx + bx, xs, ys)
            })
        })
    }

    /// As [`HandFrameGrid::rebuild_from`] for the hand frame turned by cosine
    /// and sine `turn` about a closing axis, with the scene in that axis's
    /// basis: the same grid, bit for bit, with the points' cells found four
    /// at a time where the CPU can.
    pub fn rebuild_about_axis(
        &mut self,
        points: &AxisPoints,
        turn: (f64, f64),
        kinds: &[PointKind],
        window: ([f64; 3], [f64; 3]),
    ) {
        let count = points.len();
        if !self.lay_over_window(count, window) {
            self.rebuild_from(count, kinds, window, |i| points.hand(turn, i));
            return;
        }
        self.mirrored = false;
        let (nx, ny) = (self.nx, self.ny);
        // Every entry is written below: only growth is cleared.
        let mut cells = std::mem::take(&mut self.scratch_cells);
        cells.resize(count, 0);
        let binning = Binning {
            turn,
            window,
            inverse_cell: self.inverse_cell,
            nx,
            ny,
        };
        binning.cells_of(points, &mut cells);
        let (mut start, mut kept) = self.take_counts();
        let outside = (nx * ny) as u32;
        // Branch-free: every point is written to the list and counted, the
        // list advancing past kept points only; points outside are counted
        // in one extra slot, dropped after.
        start.push(0);
        kept.resize(count, (0, 0));
        let mut n = 0;
        for (i, &c) in cells.iter().enumerate() {
            kept[n] = (i as u32, c);
            n += usize::from(c != outside);
            start[c as usize + 1] += 1;
        }
        start.pop();
        kept.truncate(n);
        self.scratch_cells = cells;
        self.fill(start, kept, kinds, |i| points.hand(turn, i));
    }

    /// Whether the queries are asked in the hand frame turned by pi about the
    /// closing axis from the one binned (hand `x` and `z` negated): one
    /// binning serves the two approaches of opposite directions.
    pub fn set_mirrored(&mut self, mirrored: bool) {
        self.mirrored = mirrored;
    }

    /// Box `b` of the frame the queries are asked in, in the binned frame.
    #[inline]
    fn binned_box(&self, b: &HandBox) -> HandBox {
        if self.mirrored {
            HandBox {
                lo: [-b.hi[0], b.lo[1], -b.hi[2]],
                hi: [-b.lo[0], b.hi[1], -b.lo[2]],
            }
        } else {
            *b
        }
    }

    /// Binned point `q` in the frame the queries are asked in.
    #[inline]
    fn asked_point(&self, q: Vec3) -> Vec3 {
        if self.mirrored {
            [-q[0], q[1], -q[2]]
        } else {
            q
        }
    }

    /// The cell (along either axis) of a point `offset` past the grid origin
    /// (`offset >= 0`); the one formula for binning and for queries.
    #[inline]
    fn cell_along(&self, offset: f64) -> usize {
        cell_index(offset * self.inverse_cell)
    }

    /// A window that keeps every point ([`HandFrameGrid::rebuild`]).
    pub fn everything() -> ([f64; 3], [f64; 3]) {
        ([f64::NEG_INFINITY; 3], [f64::INFINITY; 3])
    }

    /// Cell index range `[first, last]` along axis `axis` covering `[lo, hi]`, if any.
    #[inline]
    fn range(&self, axis: usize, lo: f64, hi: f64) -> Option<(usize, usize)> {
        let count = if axis == 0 { self.nx } else { self.ny };
        let a = (lo - self.origin[axis]) * self.inverse_cell;
        let b = (hi - self.origin[axis]) * self.inverse_cell;
        if b < 0.0 || a >= count as f64 || count == 0 {
            return None;
        }
        Some((cell_index(a.max(0.0)), cell_index(b).min(count - 1)))
    }

    /// Whether any binned point of a kind at least `kind` (in the order of
    /// [`PointKind`]: `Object` counts all) lies in the hand-frame box `b`
    /// (absolute hand coordinates, boundary included).
    pub fn any_in_box(&self, b: &HandBox, kind: PointKind) -> bool {
        let nearest = match kind {
            PointKind::Object => &self.min_z,
            PointKind::Foreign => &self.min_z_foreign,
            PointKind::Occluded => &self.min_z_occluded,
        };
        if nearest.is_empty() {
            return false;
        }
        let b = &self.binned_box(b);
        let Some((ix0, ix1)) = self.range(0, b.lo[0], b.hi[0]) else {
            return false;
        };
        let Some((iy0, iy1)) = self.range(1, b.lo[1], b.hi[1]) else {
            return false;
        };
        // A block none of whose points lies in the box's z range holds none
        // of the kind asked either.
        for (k, (ix0, ix1), (iy0, iy1)) in self.blocks_over((ix0, ix1), (iy0, iy1)) {
            if self.block_min_z[k] > b.hi[2] || self.block_max_z[k] < b.lo[2] {
                continue;
            }
            for iy in iy0..iy1 + 1 {
                let row = iy * self.nx;
                for c in row + ix0..row + ix1 + 1 {
                    if nearest[c] > b.hi[2] || self.max_z[c] < b.lo[2] {
                        continue;
                    }
                    let cell = self.start[c] as usize..self.start[c + 1] as usize;
                    let points = &self.points[cell.clone()];
                    let hit = if kind == PointKind::Object {
                        points.iter().any(|&q| b.contains(q))
                    } else {
                        points
                            .iter()
                            .zip(&self.kinds[cell])
                            .any(|(&q, &k)| k >= kind && b.contains(q))
                    };
                    if hit {
                        return true;
                    }
                }
            }
        }
        false
    }

    /// The smallest hand `z` of the binned points over the footprint
    /// `[lo, hi]` (hand `x`, `y`) that are at least `z_floor`; infinity if none.
    pub fn nearest_z(&self, lo: [f64; 2], hi: [f64; 2], z_floor: f64) -> f64 {
        if self.mirrored {
            // Asked z is minus binned z, over the mirrored footprint.
            self.extreme_z([-hi[0], lo[1]], [-lo[0], hi[1]], z_floor, -1.0)
        } else {
            self.extreme_z(lo, hi, z_floor, 1.0)
        }
    }

    /// The smallest `sign * z` (`sign` 1 or -1) of the binned points over the
    /// footprint `[lo, hi]` (binned `x`, `y`) whose `sign * z` is at least
    /// `floor`; infinity if none.
    fn extreme_z(&self, lo: [f64; 2], hi: [f64; 2], floor: f64, sign: f64) -> f64 {
        let (Some((ix0, ix1)), Some((iy0, iy1))) =
            (self.range(0, lo[0], hi[0]), self.range(1, lo[1], hi[1]))
        else {
            return f64::INFINITY;
        };
        let ((near, far), (block_near, block_far)) = if sign > 0.0 {
            (
                (&self.min_z, &self.max_z),
                (&self.block_min_z, &self.block_max_z),
            )
        } else {
            (
                (&self.max_z, &self.min_z),
                (&self.block_max_z, &self.block_min_z),
            )
        };
        let mut best = f64::INFINITY;
        let h = self.cell;
        // Cells (and blocks) wholly inside the footprint answer from their
        // nearest z alone. A block is inside when its first and last cells are.
        let inside = |i: usize, axis: usize| {
            let a = self.origin[axis] + i as f64 * h;
            a >= lo[axis] && a + h <= hi[axis]
        };
        let whole = |(first, last): (usize, usize), axis: usize, count: usize| {
            let block = first / BLOCK * BLOCK;
            first == block
                && last == (block + BLOCK - 1).min(count - 1)
                && inside(first, axis)
                && inside(last, axis)
        };
        for (k, (ix0, ix1), (iy0, iy1)) in self.blocks_over((ix0, ix1), (iy0, iy1)) {
            let (w_near, w_far) = (sign * block_near[k], sign * block_far[k]);
            if w_far < floor || w_near >= best {
                continue;
            }
            if w_near >= floor && whole((ix0, ix1), 0, self.nx) && whole((iy0, iy1), 1, self.ny) {
                best = w_near;
                continue;
            }
            for iy in iy0..iy1 + 1 {
                let row = iy * self.nx;
                let row_inside = inside(iy, 1);
                for c in row + ix0..row + ix1 + 1 {
                    let (w_near, w_far) = (sign * near[c], sign * far[c]);
                    if w_far < floor || w_near >= best {
                        continue;
                    }
                    if row_inside && w_near >= floor && inside(c - row, 0) {
                        best = w_near;
                        continue;
                    }
                    let cell = self.start[c] as usize..self.start[c + 1] as usize;
                    for q in &self.points[cell] {
                        let w = sign * q[2];
                        if w >= floor
                            && w < best
                            && q[0] >= lo[0]
                            && q[0] <= hi[0]
                            && q[1] >= lo[1]
                            && q[1] <= hi[1]
                        {
                            best = w;
                        }
                    }
                }
            }
        }
        best
    }

    /// Where a pad closing along hand `y` through box `b` first meets the
    /// scene, and its contact patch. The contact is the binned point in `b`
    /// with the largest hand `y` (`largest`: the pad moves towards `-y`) or
    /// the smallest, `(hand-frame point, scene index)`; the patch, into
    /// `patch` (cleared first), every binned point over `b`'s footprint (hand
    /// `x`, `z`) whose `y` lies within `depth` of the contact's behind it
    /// (boundaries included). Rows of the grid are bands of `y`: the contact's
    /// row is scanned once for both, and the patch reaches into the next rows
    /// only as far as `depth` does.
    pub fn pad_contact(
        &self,
        b: &HandBox,
        largest: bool,
        depth: f64,
        patch: &mut Vec<(Vec3, usize)>,
    ) -> Option<(Vec3, usize)> {
        patch.clear();
        let b = &self.binned_box(b);
        let (ix0, ix1) = self.range(0, b.lo[0], b.hi[0])?;
        let (iy0, iy1) = self.range(1, b.lo[1], b.hi[1])?;
        let over =
            |q: &Vec3| q[2] >= b.lo[2] && q[2] <= b.hi[2] && q[0] >= b.lo[0] && q[0] <= b.hi[0];
        // Along the pad's motion, w = sign * y: the contact has the largest w
        // in [near, far], the points of w up to far are patch candidates.
        let sign = if largest { 1.0 } else { -1.0 };
        let (near, far) = if largest {
            (b.lo[1], b.hi[1])
        } else {
            (-b.hi[1], -b.lo[1])
        };
        let (mut best_w, mut best_k) = (f64::NEG_INFINITY, usize::MAX);
        let mut contact_row = 0;
        for step in 0..iy1 - iy0 + 1 {
            let iy = if largest { iy1 - step } else { iy0 + step };
            // The row's points over the footprint short of the box's far end,
            // kept as patch candidates while the contact is looked for.
            patch.clear();
            for c in iy * self.nx + ix0..iy * self.nx + ix1 + 1 {
                if self.min_z[c] > b.hi[2] || self.max_z[c] < b.lo[2] {
                    continue;
                }
                let cell = self.start[c] as usize..self.start[c + 1] as usize;
                for (k, (q, &i)) in cell
                    .clone()
                    .zip(self.points[cell.clone()].iter().zip(&self.index[cell]))
                {
                    let w = sign * q[1];
                    if w > far || !over(q) {
                        continue;
                    }
                    patch.push((*q, i as usize));
                    if w >= near && w > best_w {
                        (best_w, best_k) = (w, k);
                    }
                }
            }
            if best_k != usize::MAX {
                contact_row = iy;
                break;
            }
        }
        if best_k == usize::MAX {
            patch.clear();
            return None;
        }
        let (e, index) = (self.points[best_k], self.index[best_k] as usize);
        // No kept point of the contact's row lies beyond the contact, so the
        // patch there is those within the depth of it.
        let (y_lo, y_hi) = if largest {
            (e[1] - depth, e[1])
        } else {
            (e[1], e[1] + depth)
        };
        patch.retain(|(q, _)| q[1] >= y_lo && q[1] <= y_hi);
        if let Some((r0, r1)) = self.range(1, y_lo, y_hi) {
            for iy in (r0..r1 + 1).filter(|&iy| iy != contact_row) {
                for c in iy * self.nx + ix0..iy * self.nx + ix1 + 1 {
                    if self.min_z[c] > b.hi[2] || self.max_z[c] < b.lo[2] {
                        continue;
                    }
                    let cell = self.start[c] as usize..self.start[c + 1] as usize;
                    for (q, &i) in self.points[cell.clone()].iter().zip(&self.index[cell]) {
                        if q[1] >= y_lo && q[1] <= y_hi && over(q) {
                            patch.push((*q, i as usize));
                        }
                    }
                }
            }
        }
        for p in patch.iter_mut() {
            p.0 = self.asked_point(p.0);
        }
        Some((self.asked_point(e), index))
    }

    /// The first part of a grasp at hand-frame TCP `tcp_hand` that collides
    /// with the binned points, fingers first (the table is checked apart).
    pub fn first_collision(
        &self,
        regions: &Regions,
        tcp_hand: Vec3,
        check_foreign: bool,
    ) -> Option<Part> {
        let finger = |f: usize| {
            self.any_in_box(&regions.fingers[f].shifted(tcp_hand), PointKind::Object)
                || self.any_in_box(
                    &regions.fingers_clear[f].shifted(tcp_hand),
                    PointKind::Foreign,
                )
                || self.any_in_box(
                    &regions.fingers_occluded[f].shifted(tcp_hand),
                    PointKind::Occluded,
                )
        };
        if finger(0) || finger(1) {
            return Some(Part::Finger);
        }
        if self.any_in_box(&regions.palm.shifted(tcp_hand), PointKind::Object) {
            return Some(Part::Palm);
        }
        if check_foreign && self.any_in_box(&regions.between.shifted(tcp_hand), PointKind::Foreign)
        {
            return Some(Part::ForeignBetweenPads);
        }
        None
    }
}

/// Cells to a block's side.
const BLOCK: usize = 4;

/// The whole cells in `scaled` (an offset in cells, saturating at 0 below
/// and in `u32` above: a grid has far fewer cells); the cast through `u32` is
/// cheaper than the saturating cast to `usize`.
#[inline]
fn cell_index(scaled: f64) -> usize {
    scaled as u32 as usize
}

/// The smaller of `a` and `b` (`a` if either is NaN) as one select, without
/// the NaN handling of `f64::min` (the values binned are finite).
#[inline]
fn smaller(a: f64, b: f64) -> f64 {
    if b < a {
        b
    } else {
        a
    }
}

/// The larger of `a` and `b`, as [`smaller`].
#[inline]
fn larger(a: f64, b: f64) -> f64 {
    if b > a {
        b
    } else {
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::grasp_candidates::closing_basis;
    use crate::test_shapes::three_boxes;

    /// Everything a query reads, to compare two grids.
    type Contents = (
        [f64; 2],
        usize,
        usize,
        Vec<Vec3>,
        Vec<u32>,
        Vec<PointKind>,
        Vec<u32>,
        Vec<f64>,
        Vec<f64>,
        Vec<f64>,
        Vec<f64>,
    );

    fn contents(g: &HandFrameGrid) -> Contents {
        (
            g.origin,
            g.nx,
            g.ny,
            g.points.clone(),
            g.index.clone(),
            g.kinds.clone(),
            g.start.clone(),
            g.min_z.clone(),
            g.max_z.clone(),
            g.min_z_foreign.clone(),
            g.min_z_occluded.clone(),
        )
    }

    #[test]
    fn the_nearest_z_and_box_queries_agree_with_brute_force() {
        use crate::grasp::vec3::to_frame;
        let (scene, _) = three_boxes(8000, 3);
        let axes = crate::grasp::grasp_candidates::orientations_about(
            crate::grasp::vec3::normalize([0.2, 0.9, -0.4]),
            5,
        )[2];
        let hand: Vec<Vec3> = scene.iter().map(|&p| to_frame(&axes, p)).collect();
        let mut grid = HandFrameGrid::new(0.004);
        grid.rebuild(&scene, &[], &axes, HandFrameGrid::everything());
        assert!(
            grid.nx > 4 * BLOCK && grid.ny > 4 * BLOCK,
            "{} x {}",
            grid.nx,
            grid.ny
        );
        let (mut found, mut hits) = (0, 0);
        for k in 0..400 {
            // Footprints from a cell to most of the scene, floors cutting through it.
            let t = k as f64;
            let centre = [0.05 * (0.37 * t).sin(), 0.05 * (0.91 * t).cos()];
            let half = [
                0.002 + 0.05 * (0.5 + 0.5 * (1.3 * t).sin()),
                0.002 + 0.002 * (k % 30) as f64,
            ];
            let (lo, hi) = (
                [centre[0] - half[0], centre[1] - half[1]],
                [centre[0] + half[0], centre[1] + half[1]],
            );
            let floor = 0.06 * (0.23 * t).sin();
            for mirrored in [false, true] {
                grid.set_mirrored(mirrored);
                let asked = |q: Vec3| if mirrored { [-q[0], q[1], -q[2]] } else { q };
                let over =
                    |q: Vec3| q[0] >= lo[0] && q[0] <= hi[0] && q[1] >= lo[1] && q[1] <= hi[1];
                let brute = hand
                    .iter()
                    .map(|&q| asked(q))
                    .filter(|&q| over(q) && q[2] >= floor)
                    .map(|q| q[2])
                    .fold(f64::INFINITY, f64::min);
                assert_eq!(
                    grid.nearest_z(lo, hi, floor),
                    brute,
                    "query {k}, mirrored {mirrored}"
                );
                found += usize::from(brute.is_finite());
                let b = HandBox {
                    lo: [lo[0], lo[1], floor],
                    hi: [hi[0], hi[1], floor + 0.01],
                };
                let any = hand.iter().any(|&q| b.contains(asked(q)));
                assert_eq!(grid.any_in_box(&b, PointKind::Object), any, "box {k}");
                hits += usize::from(any);
            }
        }
        assert!(found > 200 && found < 750, "{found}");
        assert!(hits > 100 && hits < 700, "{hits}");
    }

    #[test]
    fn binning_about_an_axis_gives_the_grid_of_the_hand_coordinates() {
        let (scene, _) = three_boxes(6000, 7);
        let kinds: Vec<PointKind> = (0..scene.len())
            .map(|i| match i % 7 {
                0 => PointKind::Foreign,
                1 => PointKind::Occluded,
                _ => PointKind::Object,
            })
            .collect();
        let closing = crate::grasp::vec3::normalize([0.3, -0.5, 0.8]);
        let (first, second) = closing_basis(closing);
        let mut points = AxisPoints::default();
        points.project(&scene, (first, second, closing));
        let (mut about, mut from) = (HandFrameGrid::new(0.004), HandFrameGrid::new(0.004));
        for (k, turn) in [0.0f64, 0.7, 2.0, 4.4].iter().enumerate() {
            let (s, c) = turn.sin_cos();
            // Windows that cut the scene, then one that keeps all of it, and
            // one so large that the grid spans only the points kept.
            let windows = [
                ([-0.05, -0.02, -0.08], [0.04, 0.03, 0.02]),
                ([-0.01 * k as f64, -0.1, -0.1], [0.1, 0.0, 0.1]),
                ([-1.0; 3], [1.0; 3]),
                HandFrameGrid::everything(),
            ];
            for window in windows {
                for kinds in [&kinds[..], &[]] {
                    about.rebuild_about_axis(&points, (c, s), kinds, window);
                    from.rebuild_from(scene.len(), kinds, window, |i| points.hand((c, s), i));
                    assert!(!about.points.is_empty());
                    assert_eq!(contents(&about), contents(&from), "turn {turn}, {window:?}");
                }
            }
        }
    }
}
