//! Occupancy voxel grids of point sets, the input of the R^3 translation
//! search (the paper's voxel_index / voxel_value equations).
//!
//! A point `x` falls in cell `i = floor((x - origin) / resolution)` per axis;
//! a cell is 1.0 when at least one point falls in it and 0.0 otherwise.

use crate::error::{Result, SpectralError};
use crate::memory::ensure_fits;

/// Placement and size of a regular voxel grid: cell `[i, j, k]` spans
/// `origin + [i, j, k] * resolution` to `origin + [i+1, j+1, k+1] * resolution`.
///
/// Fields are public for construction convenience; every consumer calls
/// [`VoxelGridSpec::validate`] before using a spec.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VoxelGridSpec {
    /// World position of the corner of cell `[0, 0, 0]` (metres).
    pub origin: [f64; 3],
    /// Edge length of one cubic cell (metres); finite and > 0.
    pub resolution: f64,
    /// Number of cells along x, y, z; each at least 1.
    pub shape: [usize; 3],
}

impl VoxelGridSpec {
    /// A validated spec (see [`VoxelGridSpec::validate`]).
    pub fn new(origin: [f64; 3], resolution: f64, shape: [usize; 3]) -> Result<Self> {
        let spec = Self {
            origin,
            resolution,
            shape,
        };
        spec.validate()?;
        Ok(spec)
    }

    /// Checks that the resolution is finite and positive, the origin finite,
    /// every extent at least 1, and that a grid of this size fits in memory.
    pub fn validate(&self) -> Result<()> {
        if !(self.resolution.is_finite() && self.resolution > 0.0) {
            return Err(SpectralError::OutOfRange {
                what: "voxel resolution",
                accepted: "a finite number > 0".into(),
                got: format!("{}", self.resolution),
            });
        }
        if let Some(index) = self.origin.iter().position(|v| !v.is_finite()) {
            return Err(SpectralError::NonFinite {
                what: "voxel grid origin",
                index,
            });
        }
        if self.shape.contains(&0) {
            return Err(SpectralError::OutOfRange {
                what: "voxel grid shape",
                accepted: "at least 1 cell along every axis".into(),
                got: format!("{:?}", self.shape),
            });
        }
        let bytes = self
            .checked_len()
            .and_then(|n| n.checked_mul(std::mem::size_of::<f64>()))
            .map_or(u64::MAX, |b| b as u64);
        ensure_fits("voxel grid", bytes)
    }

    /// Number of cells, `nx * ny * nz` (valid specs never overflow).
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }

    /// True when some extent is 0 (never for a validated spec).
    pub fn is_empty(&self) -> bool {
        self.shape.contains(&0)
    }

    fn checked_len(&self) -> Option<usize> {
        self.shape[0]
            .checked_mul(self.shape[1])
            .and_then(|v| v.checked_mul(self.shape[2]))
    }

    /// Row-major position of cell `[i, j, k]` (z fastest) in a grid's values.
    pub fn linear_index(&self, [i, j, k]: [usize; 3]) -> usize {
        (i * self.shape[1] + j) * self.shape[2] + k
    }

    /// Cell holding world point `p`, or `None` when it is outside the grid
    /// (or `p` is not finite).
    pub fn cell_of(&self, p: [f64; 3]) -> Option<[usize; 3]> {
        let mut cell = [0usize; 3];
        for axis in 0..3 {
            let f = ((p[axis] - self.origin[axis]) / self.resolution).floor();
            // The negated test also drops NaN.
            if !(f >= 0.0 && f < self.shape[axis] as f64) {
                return None;
            }
            cell[axis] = f as usize;
        }
        Some(cell)
    }

    /// The smallest grid at `resolution` whose cells hold every point, with
    /// `padding_voxels` empty cells added on each side of every axis.
    /// Padding matters for phase correlation: the FFT treats the grid as
    /// periodic, and the padding keeps shifted content from wrapping onto itself.
    /// Errors: no points (`Empty`), non-finite points (`NonFinite`), bad
    /// resolution (`OutOfRange`), a grid too large for memory (`TooLarge`).
    pub fn covering(points: &[[f64; 3]], resolution: f64, padding_voxels: usize) -> Result<Self> {
        if points.is_empty() {
            return Err(SpectralError::Empty {
                what: "point set",
                unit: "point",
            });
        }
        if !(resolution.is_finite() && resolution > 0.0) {
            return Err(SpectralError::OutOfRange {
                what: "voxel resolution",
                accepted: "a finite number > 0".into(),
                got: format!("{resolution}"),
            });
        }
        check_points(points)?;
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in points {
            for axis in 0..3 {
                lo[axis] = lo[axis].min(p[axis]);
                hi[axis] = hi[axis].max(p[axis]);
            }
        }
        let pad = padding_voxels as f64;
        let mut origin = [0.0; 3];
        let mut shape = [0usize; 3];
        for axis in 0..3 {
            origin[axis] = lo[axis] - pad * resolution;
            // Extent from the same formula voxelize uses, so the extreme
            // point lands inside despite rounding.
            let top = ((hi[axis] - origin[axis]) / resolution).floor() + 1.0 + pad;
            if !(top.is_finite() && top < (1u64 << 40) as f64) {
                return Err(too_large(u64::MAX));
            }
            shape[axis] = top as usize;
        }
        Self::new(origin, resolution, shape)
    }

    /// As [`VoxelGridSpec::covering`], then grown to FFT-friendly extents
    /// (see [`VoxelGridSpec::fft_friendly`]).
    pub fn covering_fft(
        points: &[[f64; 3]],
        resolution: f64,
        padding_voxels: usize,
    ) -> Result<Self> {
        Self::covering(points, resolution, padding_voxels)?.fft_friendly()
    }

    /// The same origin and resolution with every extent grown to the next
    /// product of 2, 3 and 5, even along z (the real-to-complex axis): such
    /// sizes transform several times faster than sizes with large prime factors.
    /// The added cells lie at the high end of each axis.
    pub fn fft_friendly(&self) -> Result<Self> {
        self.validate()?;
        let shape = [
            fft_friendly_size(self.shape[0], false),
            fft_friendly_size(self.shape[1], false),
            fft_friendly_size(self.shape[2], true),
        ];
        Self::new(self.origin, self.resolution, shape)
    }
}

/// The smallest `m >= n` (and `m >= 1`) whose prime factors are all 2, 3 or
/// 5, and even when `even` is set.
pub fn fft_friendly_size(n: usize, even: bool) -> usize {
    let mut m = n.max(1);
    loop {
        if (!even || m.is_multiple_of(2)) && is_5_smooth(m) {
            return m;
        }
        m += 1;
    }
}

fn is_5_smooth(mut m: usize) -> bool {
    for p in [2, 3, 5] {
        while m.is_multiple_of(p) {
            m /= p;
        }
    }
    m == 1
}

fn too_large(needed_bytes: u64) -> SpectralError {
    SpectralError::TooLarge {
        what: "voxel grid",
        needed_bytes,
        limit_bytes: crate::memory::available_bytes() / 2,
    }
}

/// Index of the first point with a NaN or infinite coordinate, as an error.
fn check_points(points: &[[f64; 3]]) -> Result<()> {
    match points.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
        Some(index) => Err(SpectralError::NonFinite {
            what: "points",
            index,
        }),
        None => Ok(()),
    }
}

/// An occupancy grid: `values` is row-major `[x][y][z]` (z fastest) with
/// `spec.len()` entries, 1.0 in occupied cells and 0.0 elsewhere.
#[derive(Clone, Debug, PartialEq)]
pub struct VoxelGrid {
    /// Where the grid lies and how large it is.
    pub spec: VoxelGridSpec,
    /// Cell values, row-major `[x][y][z]`.
    pub values: Vec<f64>,
    /// Number of input points that fell outside the grid and were dropped.
    pub dropped: usize,
}

/// Voxelizes `points` on `spec`: every cell holding at least one point is
/// 1.0, others 0.0; points outside the grid are dropped and counted.
/// Errors: an invalid spec, or a point with a NaN/inf coordinate
/// (`NonFinite` with the point's index).
pub fn voxelize(points: &[[f64; 3]], spec: &VoxelGridSpec) -> Result<VoxelGrid> {
    spec.validate()?;
    check_points(points)?;
    let mut values = vec![0.0; spec.len()];
    let mut dropped = 0;
    for &p in points {
        match spec.cell_of(p) {
            Some(cell) => values[spec.linear_index(cell)] = 1.0,
            None => dropped += 1,
        }
    }
    Ok(VoxelGrid {
        spec: *spec,
        values,
        dropped,
    })
}

/// The cells of `spec` that [`voxelize`] would set to 1.0, as sorted,
/// distinct linear indices (what [`crate::fft3::Fft3Plan::forward_ones`]
/// transforms); points outside the grid are dropped.
/// Errors: as [`voxelize`].
pub fn occupied_cells(points: &[[f64; 3]], spec: &VoxelGridSpec) -> Result<Vec<usize>> {
    spec.validate()?;
    check_points(points)?;
    let mut cells: Vec<usize> = points
        .iter()
        .filter_map(|&p| spec.cell_of(p).map(|c| spec.linear_index(c)))
        .collect();
    cells.sort_unstable();
    cells.dedup();
    Ok(cells)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn occupied_cells_are_the_ones_of_the_voxel_grid() {
        let spec = VoxelGridSpec::new([-0.1, 0.0, 0.2], 0.01, [7, 5, 6]).unwrap();
        let points: Vec<[f64; 3]> = (0..300)
            .map(|i| {
                let t = i as f64 * 0.37;
                [
                    -0.12 + 0.09 * t.sin().abs(),
                    0.055 * t.cos().abs(),
                    0.2 + 0.07 * (0.3 * t).sin().abs(),
                ]
            })
            .collect();
        let grid = voxelize(&points, &spec).unwrap();
        assert!(grid.dropped > 0);
        let ones: Vec<usize> = (0..spec.len()).filter(|&i| grid.values[i] == 1.0).collect();
        assert!(ones.len() > 10);
        assert_eq!(occupied_cells(&points, &spec).unwrap(), ones);
        assert!(occupied_cells(&[[f64::NAN; 3]], &spec).is_err());
    }

    #[test]
    fn points_land_in_their_cells() {
        let spec = VoxelGridSpec::new([-1.0, 0.0, 2.0], 0.5, [4, 3, 2]).unwrap();
        let points = [
            [-1.0, 0.0, 2.0],   // corner -> [0,0,0]
            [0.74, 1.49, 2.51], // -> [3,2,1]
            [0.74, 1.40, 2.60], // same cell again
            [1.0, 0.0, 2.0],    // x = 1.0 is the upper edge: outside
            [-1.01, 0.5, 2.5],  // below origin: outside
            [-0.5, 0.6, 2.2],   // -> [1,1,0]
        ];
        let grid = voxelize(&points, &spec).unwrap();
        assert_eq!(grid.dropped, 2);
        assert_eq!(grid.values.len(), 24);
        let ones: Vec<usize> = (0..24).filter(|&i| grid.values[i] == 1.0).collect();
        let want = vec![
            spec.linear_index([0, 0, 0]),
            spec.linear_index([1, 1, 0]),
            spec.linear_index([3, 2, 1]),
        ];
        let mut want = want;
        want.sort();
        assert_eq!(ones, want);
    }

    #[test]
    fn rejects_non_finite_points_and_bad_specs() {
        let spec = VoxelGridSpec::new([0.0; 3], 1.0, [2, 2, 2]).unwrap();
        assert_eq!(
            voxelize(&[[0.0; 3], [0.0, f64::NAN, 0.0]], &spec),
            Err(SpectralError::NonFinite {
                what: "points",
                index: 1
            })
        );
        for res in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                VoxelGridSpec::new([0.0; 3], res, [2, 2, 2]),
                Err(SpectralError::OutOfRange { .. })
            ));
        }
        assert!(matches!(
            VoxelGridSpec::new([0.0; 3], 1.0, [2, 0, 2]),
            Err(SpectralError::OutOfRange { .. })
        ));
        assert!(matches!(
            VoxelGridSpec::new([f64::NAN, 0.0, 0.0], 1.0, [2, 2, 2]),
            Err(SpectralError::NonFinite { index: 0, .. })
        ));
        assert!(matches!(
            VoxelGridSpec::new([0.0; 3], 1.0, [100_000, 100_000, 100_000]),
            Err(SpectralError::TooLarge { .. })
        ));
        assert!(matches!(
            VoxelGridSpec::new([0.0; 3], 1.0, [usize::MAX, 2, 2]),
            Err(SpectralError::TooLarge { .. })
        ));
    }

    #[test]
    fn covering_holds_every_point() {
        let points = [[0.1, -2.0, 3.0], [1.9, 0.0, 3.0], [1.0, -1.0, 4.35]];
        let spec = VoxelGridSpec::covering(&points, 0.1, 3).unwrap();
        let grid = voxelize(&points, &spec).unwrap();
        assert_eq!(grid.dropped, 0);
        assert_eq!(grid.values.iter().sum::<f64>(), 3.0);
        // The padding cells at the low end are empty.
        assert_eq!(spec.cell_of(points[0]).unwrap()[0], 3);
        assert!(matches!(
            VoxelGridSpec::covering(&[], 0.1, 0),
            Err(SpectralError::Empty { .. })
        ));
        assert!(matches!(
            VoxelGridSpec::covering(&[[0.0; 3], [1.0; 3]], 1e-9, 0),
            Err(SpectralError::TooLarge { .. })
        ));
        assert!(matches!(
            VoxelGridSpec::covering(&[[0.0; 3], [f64::INFINITY, 0.0, 0.0]], 0.1, 0),
            Err(SpectralError::NonFinite { index: 1, .. })
        ));
    }

    #[test]
    fn fft_friendly_sizes() {
        assert_eq!(fft_friendly_size(0, false), 1);
        assert_eq!(fft_friendly_size(7, false), 8);
        assert_eq!(fft_friendly_size(11, false), 12);
        assert_eq!(fft_friendly_size(13, true), 16);
        assert_eq!(fft_friendly_size(15, true), 16);
        assert_eq!(fft_friendly_size(97, false), 100);
        assert_eq!(fft_friendly_size(1, true), 2);
        let points = [[0.0; 3], [1.3, 0.7, 2.9]];
        let spec = VoxelGridSpec::covering_fft(&points, 0.1, 2).unwrap();
        assert!(spec.shape.iter().all(|&n| is_5_smooth(n)));
        assert_eq!(spec.shape[2] % 2, 0);
        assert_eq!(voxelize(&points, &spec).unwrap().dropped, 0);
    }
}
