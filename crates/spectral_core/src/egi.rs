//! Extended Gaussian Images (eq. egi of the paper) and Binary EGIs with their
//! point-set maps (eq. begi_representation) on the grid of [`crate::s2_grid`].
//!
//! A normal `n = (sin t cos p, sin t sin p, cos t)` falls in the cell `(j, k)`
//! of the grid node nearest to it: row `j = floor(t 2B / pi)` (rows are
//! centred on `theta_j`) and column `k = round(p B / pi) mod 2B`. Cells are
//! numbered `j * 2B + k`, the layout of the grid arrays.

use crate::error::{Result, SpectralError};
use crate::s2_grid::{cell_area, validate_bandwidth};
use rayon::prelude::*;

/// Normals shorter than this cannot give a direction.
const MIN_NORMAL_LENGTH: f64 = 1e-12;

/// The grid cell of every normal (normals need not be unit; they are normalised).
pub fn normal_cells(normals: &[[f64; 3]], bandwidth: usize) -> Result<Vec<usize>> {
    validate_bandwidth(bandwidth)?;
    if normals.is_empty() {
        return Err(SpectralError::Empty {
            what: "normals",
            unit: "normal",
        });
    }
    let n = 2 * bandwidth;
    let rows_per_radian = n as f64 / std::f64::consts::PI;
    let columns_per_radian = bandwidth as f64 / std::f64::consts::PI;
    // Checked in order first, so that the first bad normal is the one named.
    for (index, v) in normals.iter().enumerate() {
        if !v.iter().all(|x| x.is_finite()) {
            return Err(SpectralError::NonFinite {
                what: "normals",
                index,
            });
        }
        let length = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if length < MIN_NORMAL_LENGTH {
            return Err(SpectralError::ZeroNormal { index, length });
        }
    }
    let cell = |v: &[f64; 3]| {
        let theta = v[0].hypot(v[1]).atan2(v[2]);
        let phi = v[1].atan2(v[0]);
        let j = ((theta * rows_per_radian) as usize).min(n - 1);
        let k = ((phi * columns_per_radian).round() as i64).rem_euclid(n as i64) as usize;
        j * n + k
    };
    // Two arc tangents per normal: large sets are split over the threads.
    Ok(if normals.len() >= 4096 {
        normals.par_iter().map(cell).collect()
    } else {
        normals.iter().map(cell).collect()
    })
}

/// The EGI of `normals` as a density on the sphere: the count of each cell
/// divided by the cell's solid angle and by the number of normals, so that it
/// integrates to one and does not depend on how densely the surface was sampled.
/// A `(2B)^2` grid `[j][k]`.
pub fn egi(normals: &[[f64; 3]], bandwidth: usize) -> Result<Vec<f64>> {
    Ok(egi_of_cells(normal_cells(normals, bandwidth)?, bandwidth))
}

/// [`egi`] from the grid cells of the normals ([`normal_cells`] at
/// `bandwidth`): many subsets of one cloud (scene regions) bin their normals
/// once. At least one cell.
pub fn egi_of_cells(cells: impl IntoIterator<Item = usize>, bandwidth: usize) -> Vec<f64> {
    let n = 2 * bandwidth;
    let mut grid = vec![0.0; n * n];
    let mut total = 0usize;
    for cell in cells {
        grid[cell] += 1.0;
        total += 1;
    }
    let total = total.max(1) as f64;
    for (j, row) in grid.chunks_exact_mut(n).enumerate() {
        let scale = 1.0 / (total * cell_area(j, bandwidth));
        row.iter_mut().for_each(|v| *v *= scale);
    }
    grid
}

/// A Binary EGI and its point-set map: which cells hold a normal, and which points.
#[derive(Debug, Clone)]
pub struct Begi {
    pub bandwidth: usize,
    /// 1 where a cell holds at least one normal, 0 elsewhere; `(2B)^2` values `[j][k]`.
    pub occupancy: Vec<f64>,
    /// Points of cell `c` are `point_indices[cell_start[c]..cell_start[c + 1]]`.
    pub cell_start: Vec<usize>,
    /// Point indices grouped by cell, ascending within each cell.
    pub point_indices: Vec<usize>,
}

impl Begi {
    /// Indices of the points whose normals fall in cell `(j, k)` (the set `P_jk`).
    pub fn cell_points(&self, j: usize, k: usize) -> &[usize] {
        let cell = j * 2 * self.bandwidth + k;
        &self.point_indices[self.cell_start[cell]..self.cell_start[cell + 1]]
    }
}

/// The BEGI of `normals` with its point-set map.
pub fn begi(normals: &[[f64; 3]], bandwidth: usize) -> Result<Begi> {
    let cells = normal_cells(normals, bandwidth)?;
    let n_cells = 4 * bandwidth * bandwidth;
    // Counting sort of the points by cell.
    let mut cell_start = vec![0usize; n_cells + 1];
    for &cell in &cells {
        cell_start[cell + 1] += 1;
    }
    for c in 0..n_cells {
        cell_start[c + 1] += cell_start[c];
    }
    let mut fill = cell_start.clone();
    let mut point_indices = vec![0usize; cells.len()];
    for (point, &cell) in cells.iter().enumerate() {
        point_indices[fill[cell]] = point;
        fill[cell] += 1;
    }
    let occupancy = (0..n_cells)
        .map(|c| {
            if cell_start[c + 1] > cell_start[c] {
                1.0
            } else {
                0.0
            }
        })
        .collect();
    Ok(Begi {
        bandwidth,
        occupancy,
        cell_start,
        point_indices,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_unit_vectors(count: usize, seed: u64) -> Vec<[f64; 3]> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..count)
            .map(|_| {
                let z: f64 = rng.gen_range(-1.0..1.0);
                let p: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
                let r = (1.0 - z * z).sqrt();
                [r * p.cos(), r * p.sin(), z]
            })
            .collect()
    }

    #[test]
    fn sphere_is_uniform_up_to_sampling_noise() {
        let bandwidth = 8;
        let count = 2_000_000;
        let grid = egi(&random_unit_vectors(count, 3), bandwidth).unwrap();
        let uniform = 1.0 / (4.0 * std::f64::consts::PI);
        let n = 2 * bandwidth;
        for (cell, &value) in grid.iter().enumerate() {
            // Poisson noise of the cell's expected count, 6 sigma.
            let expected = count as f64 * cell_area(cell / n, bandwidth) * uniform;
            let sigma = uniform / expected.sqrt();
            assert!(
                (value - uniform).abs() < 6.0 * sigma,
                "cell {cell}: {value} vs {uniform}"
            );
        }
    }

    #[test]
    fn cube_has_six_peaks() {
        let bandwidth = 16;
        let n = 2 * bandwidth;
        let faces = [
            [1.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
        ];
        let normals: Vec<[f64; 3]> = faces
            .iter()
            .flat_map(|f| std::iter::repeat_n(*f, 100))
            .collect();
        let grid = egi(&normals, bandwidth).unwrap();
        let occupied: Vec<usize> = (0..n * n).filter(|&c| grid[c] > 0.0).collect();
        assert_eq!(occupied.len(), 6);
        let expected_cells = [
            n * bandwidth,
            n * bandwidth + bandwidth,
            n * bandwidth + bandwidth / 2,
            n * bandwidth + 3 * bandwidth / 2,
            0,
            (n - 1) * n,
        ];
        for cell in expected_cells {
            assert!(occupied.contains(&cell), "cell {cell}");
            let mass = grid[cell] * cell_area(cell / n, bandwidth);
            assert!((mass - 1.0 / 6.0).abs() < 1e-12);
        }
    }

    #[test]
    fn begi_maps_cells_to_their_points() {
        let bandwidth = 4;
        let normals = random_unit_vectors(500, 9);
        let cells = normal_cells(&normals, bandwidth).unwrap();
        let map = begi(&normals, bandwidth).unwrap();
        let n = 2 * bandwidth;
        let mut total = 0;
        for j in 0..n {
            for k in 0..n {
                let points = map.cell_points(j, k);
                total += points.len();
                assert_eq!(map.occupancy[j * n + k] > 0.0, !points.is_empty());
                assert!(points.iter().all(|&p| cells[p] == j * n + k));
            }
        }
        assert_eq!(total, normals.len());
    }

    #[test]
    fn rejects_bad_normals() {
        assert!(matches!(egi(&[], 4), Err(SpectralError::Empty { .. })));
        assert!(matches!(
            egi(&[[0.0, 0.0, 0.0]], 4),
            Err(SpectralError::ZeroNormal { index: 0, .. })
        ));
        assert!(matches!(
            egi(&[[1.0, 0.0, 0.0], [f64::NAN, 0.0, 1.0]], 4),
            Err(SpectralError::NonFinite { index: 1, .. })
        ));
        assert!(egi(&[[1.0, 0.0, 0.0]], 5).is_err());
    }
}
