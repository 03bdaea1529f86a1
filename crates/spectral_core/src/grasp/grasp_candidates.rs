//! Hand orientations from the SO(3) correlation of the BEGIs of object and
//! gripper (eq. rotation_candidates), and the contact candidates under each
//! finger (the point-set map `P_jk`).
//!
//! The gripper's BEGI holds the directions the object's normals must have
//! where the pads touch it: `+y` under finger 0 and `-y` under finger 1 (the
//! pad normals, reversed). `C(R)` is then large where the rotated hand finds
//! object normals under both fingers at once. A parallel jaw's pad normals do
//! not depend on the opening (the paper's remark), and `C(R)` depends on `R`
//! only through the closing axis `R e_y`: each rotation above the threshold
//! names the BEGI cell of that axis, and the cell with its antipode is one
//! pair of contact candidate sets. The hand orientations of a pair are the
//! closing axis through the cell centre with the approach turned about it in
//! equal steps.

use super::gripper::ParallelJawGripper;
use super::vec3::{cross, normalize, Vec3};
use crate::egi::{begi, egi_of_cells, normal_cells, Begi};
use crate::error::{Result, SpectralError};
use crate::s2_grid::{phi, theta};
use crate::sht::forward;
use crate::so3_correlation::so3_correlation;
use num_complex::Complex64;
use rayon::prelude::*;

/// A BEGI cell that the fingers of a rotated hand fall in: finger 0's
/// candidates are the object points whose normal lies in the cell, finger
/// 1's those whose reversed normal does (the BEGI of the reversed normals),
/// so the two sets are opposite by construction, cell borders included.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellPair {
    /// The cell (of the closing axis direction).
    pub cell: usize,
    /// The largest correlation of a rotation that named this pair, relative to
    /// the largest over SO(3).
    pub correlation: f64,
}

/// The BEGIs of the object's normals and of their reversals, and the cells
/// named by rotations whose correlation is above `threshold` times the largest
/// (eq. rotation_candidates) where both fingers find points, ordered by cell
/// index. Of a cell and its antipode (the same grasps with the fingers
/// swapped) only the one facing a fixed generic direction is kept.
///
/// The correlation is taken twice: with the BEGI (the paper's) and with the
/// EGI's density. The BEGI's occupancy favours curved walls, whose normals
/// fill bands of cells, over flat faces, whose normals all fall in one: a
/// can's end faces never reached the threshold beside its side wall, so a can
/// wider than the opening had no grasp at all. The density favours flat faces;
/// a cell named by either is kept.
pub fn closing_cell_pairs(
    object_normals: &[Vec3],
    gripper: &ParallelJawGripper,
    bandwidth: usize,
    threshold: f64,
) -> Result<(Begi, Begi, Vec<CellPair>)> {
    if !(threshold.is_finite() && (0.0..1.0).contains(&threshold)) {
        return Err(SpectralError::OutOfRange {
            what: "correlation_threshold",
            accepted: "a fraction of the largest correlation in [0, 1)".into(),
            got: threshold.to_string(),
        });
    }
    let object = begi(object_normals, bandwidth)?;
    let reversed: Vec<Vec3> = object_normals
        .iter()
        .map(|n| [-n[0], -n[1], -n[2]])
        .collect();
    let opposite = begi(&reversed, bandwidth)?;
    // The gripper's contact normals, reversed: the object normals it wants.
    let (_, pad_normals) =
        gripper.contact_surfaces(0.5 * gripper.max_opening, 0.25 * gripper.pad_width)?;
    let wanted: Vec<Vec3> = pad_normals.iter().map(|n| [-n[0], -n[1], -n[2]]).collect();
    let hand = forward(&begi(&wanted, bandwidth)?.occupancy, bandwidth)?;
    let n = 2 * bandwidth;
    let mut best = vec![f64::NEG_INFINITY; n * n];
    // The grid's cells shrink towards its poles, so a thin band of normals
    // (a curved wall) that crosses a pole fills little area there and its
    // axes fall under the threshold: no closing axis near the vertical was
    // ever named. Correlating once more with the pole turned level covers them.
    // The four correlations (two turns, two grids each) are independent:
    // they run side by side, and their axes are taken in a fixed order.
    let grids = [IDENTITY, POLE_LEVEL]
        .into_par_iter()
        .map(|turn| {
            let turned: Vec<Vec3> = object_normals.iter().map(|v| apply(&turn, *v)).collect();
            let cells = normal_cells(&turned, bandwidth)?;
            let mut occupancy = vec![0.0; n * n];
            for &c in &cells {
                occupancy[c] = 1.0;
            }
            Ok([(turn, occupancy), (turn, egi_of_cells(cells, bandwidth))])
        })
        .collect::<Result<Vec<_>>>()?;
    let named = grids
        .into_par_iter()
        .flatten()
        .map(|(turn, grid)| {
            let (axes, values) = named_axes(&grid, &hand, bandwidth, threshold)?;
            let back: Vec<Vec3> = axes.iter().map(|a| apply_transposed(&turn, *a)).collect();
            let cells = if back.is_empty() {
                Vec::new()
            } else {
                normal_cells(&back, bandwidth)?
            };
            Ok((cells, values))
        })
        .collect::<Result<Vec<_>>>()?;
    for (cells, values) in named {
        for (cell, value) in cells.into_iter().zip(values) {
            // A polar row is one pair, named by its first cell: see finger_candidates.
            let row = cell / n;
            let named = if row == 0 || row == n - 1 {
                row * n
            } else {
                cell
            };
            best[named] = best[named].max(value);
        }
    }
    let n_cells = n * n;
    let occupied = |map: &Begi, c: usize| !finger_candidates(map, c).is_empty();
    let generic = normalize([0.31, 0.53, 0.79]);
    let pairs = (0..n_cells)
        .filter(|&c| best[c] > f64::NEG_INFINITY)
        .filter(|&c| super::vec3::dot(cell_direction(c, bandwidth), generic) >= 0.0)
        .filter(|&c| occupied(&object, c) && occupied(&opposite, c))
        .map(|c| CellPair {
            cell: c,
            correlation: best[c],
        })
        .collect();
    Ok((object, opposite, pairs))
}

/// The points of `map` that are finger candidates for the pair of cell
/// `cell`: those of the cell, or at a pole those of its whole row. The cells
/// of a polar row all touch the pole, and their normals differ by less than a
/// cell's height whatever their column, while a flat face across the pole
/// scatters its normals over the columns at random, and its partners on the
/// opposite face over other columns: per cell, few points would meet theirs.
pub fn finger_candidates(map: &Begi, cell: usize) -> &[usize] {
    let n = 2 * map.bandwidth;
    let row = cell / n;
    let cells = if row == 0 || row == n - 1 {
        row * n..(row + 1) * n
    } else {
        cell..cell + 1
    };
    &map.point_indices[map.cell_start[cells.start]..map.cell_start[cells.end]]
}

/// No turn.
const IDENTITY: [Vec3; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// A turn (rows of a rotation matrix) that lays the grid's pole level: z to x.
const POLE_LEVEL: [Vec3; 3] = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]];

fn apply(m: &[Vec3; 3], v: Vec3) -> Vec3 {
    m.map(|row| row[0] * v[0] + row[1] * v[1] + row[2] * v[2])
}

fn apply_transposed(m: &[Vec3; 3], v: Vec3) -> Vec3 {
    [0, 1, 2].map(|i| m[0][i] * v[0] + m[1][i] * v[1] + m[2][i] * v[2])
}

/// The closing axes (in the frame of the normals binned in `grid`, their BEGI
/// or EGI on the `(2B)^2` grid) of the rotations whose correlation of `grid`
/// with the hand's BEGI (`hand`, its spherical harmonic coefficients) exceeds
/// `threshold` times the largest, with their correlation relative to the largest.
fn named_axes(
    grid: &[f64],
    hand: &[Complex64],
    bandwidth: usize,
    threshold: f64,
) -> Result<(Vec<Vec3>, Vec<f64>)> {
    let f = forward(grid, bandwidth)?;
    let correlation = so3_correlation(&f, hand)?;
    let peak = correlation
        .values
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let (mut axes, mut values) = (Vec::new(), Vec::new());
    if peak <= 0.0 {
        return Ok((axes, values));
    }
    let n = correlation.side();
    let cut = threshold * peak;
    for a in 0..n {
        for j in 0..n {
            for c in 0..n {
                let value = correlation.at(a, j, c);
                if value > cut {
                    let r = correlation.rotation(a, j, c);
                    axes.push([r[0][1], r[1][1], r[2][1]]);
                    values.push(value / peak);
                }
            }
        }
    }
    Ok((axes, values))
}

/// The cell of the direction opposite to cell `cell`'s centre.
pub fn antipode(cell: usize, bandwidth: usize) -> usize {
    let n = 2 * bandwidth;
    let (j, k) = (cell / n, cell % n);
    (n - 1 - j) * n + (k + bandwidth) % n
}

/// Unit direction of the centre `(theta_j, phi_k)` of cell `cell`.
pub fn cell_direction(cell: usize, bandwidth: usize) -> Vec3 {
    let n = 2 * bandwidth;
    let (t, p) = (theta(cell / n, bandwidth), phi(cell % n, bandwidth));
    [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()]
}

/// Hand axes `[x, y, z]` with closing axis `y = closing` (unit) and the
/// approach `z` turned about it through `steps` equal angles.
pub fn orientations_about(closing: Vec3, steps: usize) -> Vec<[Vec3; 3]> {
    let (first, second) = closing_basis(closing);
    (0..steps)
        .map(|k| {
            let (s, c) = approach_angle(k, steps).sin_cos();
            frame_about(closing, first, second, c, s)
        })
        .collect()
}

/// Two unit vectors completing unit `closing` to a right-handed frame: a
/// reference approach `first` (from the world axis least aligned with the
/// closing axis) and `second = closing x first`.
pub fn closing_basis(closing: Vec3) -> (Vec3, Vec3) {
    let least = (0..3)
        .min_by(|&a, &b| closing[a].abs().total_cmp(&closing[b].abs()))
        .unwrap_or(0);
    let mut e = [0.0; 3];
    e[least] = 1.0;
    let first = normalize(cross(closing, e));
    (first, cross(closing, first))
}

/// The angle of approach step `k` of `steps` about the closing axis.
pub fn approach_angle(k: usize, steps: usize) -> f64 {
    std::f64::consts::TAU * k as f64 / steps as f64
}

/// Hand axes with `y = closing` and `z = c first + s second` (`c`, `s` the
/// cosine and sine of the approach angle), so `x = c second - s first`.
pub fn frame_about(closing: Vec3, first: Vec3, second: Vec3, c: f64, s: f64) -> [Vec3; 3] {
    let z = [0, 1, 2].map(|i| c * first[i] + s * second[i]);
    let x = [0, 1, 2].map(|i| c * second[i] - s * first[i]);
    [x, closing, z]
}

/// Coordinates `(u, v, y)` in a closing axis's basis (`first`, `second`,
/// closing) turned into the hand frame of [`frame_about`] with cosine and
/// sine `(c, s)`: `(c v - s u, y, c u + s v)`. The one formula for scene
/// points, candidates and offsets, so that they agree to the bit.
#[inline]
pub fn axis_to_hand((c, s): (f64, f64), [u, v, y]: Vec3) -> Vec3 {
    [c * v - s * u, y, c * u + s * v]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::grasp_collision::is_frame as frame_ok;

    #[test]
    fn antipode_is_an_involution_and_opposite() {
        let bandwidth = 16;
        for cell in [0, 5, 100, 517, 1023] {
            let a = antipode(cell, bandwidth);
            assert_eq!(antipode(a, bandwidth), cell);
            let (d, e) = (
                cell_direction(cell, bandwidth),
                cell_direction(a, bandwidth),
            );
            assert!(
                (d[0] + e[0]).abs() < 1e-12
                    && (d[1] + e[1]).abs() < 1e-12
                    && (d[2] + e[2]).abs() < 1e-12
            );
            assert_eq!(normal_cells(&[e], bandwidth).unwrap()[0], a);
        }
    }

    #[test]
    fn orientations_are_frames_about_the_axis() {
        let axis = normalize([0.3, -0.5, 0.8]);
        let frames = orientations_about(axis, 12);
        assert_eq!(frames.len(), 12);
        for f in &frames {
            assert!(frame_ok(f));
            assert!((f[1][0] - axis[0]).abs() < 1e-15);
        }
    }

    #[test]
    fn a_wide_can_names_its_end_faces_beside_its_wall() {
        // A can 85 mm across and 33 mm tall, axis tilted: its flat ends are the
        // only pair a 70 mm opening can pinch.
        let axis = normalize([0.4, -0.3, 0.87]);
        let (first, second) = closing_basis(axis);
        let mut normals: Vec<Vec3> = Vec::new();
        for k in 0..720 {
            let (s, c) = (std::f64::consts::TAU * k as f64 / 720.0).sin_cos();
            normals.push([0, 1, 2].map(|i| c * first[i] + s * second[i]));
        }
        for sign in [1.0, -1.0] {
            normals.extend(std::iter::repeat_n(axis.map(|v| sign * v), 1400));
        }
        let (_, _, pairs) =
            closing_cell_pairs(&normals, &ParallelJawGripper::pg70(), 16, 0.5).unwrap();
        let along = |p: &CellPair| super::super::vec3::dot(cell_direction(p.cell, 16), axis).abs();
        assert!(pairs.iter().any(|p| along(p) > 0.95), "{pairs:?}");
        // The wall's own pairs are still named.
        assert!(
            pairs.iter().filter(|p| along(p) < 0.1).count() >= 8,
            "{pairs:?}"
        );
    }

    #[test]
    fn a_box_names_its_three_face_pairs() {
        // Normals of the six faces of a box in a generic pose: three antipodal pairs.
        let r = crate::euler::zyz_to_matrix(0.4, 1.1, 0.7);
        let faces: Vec<Vec3> = [
            [1.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
        ]
        .iter()
        .map(|v: &Vec3| [0, 1, 2].map(|i| r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2]))
        .collect();
        let normals: Vec<Vec3> = faces
            .iter()
            .flat_map(|f| std::iter::repeat_n(*f, 50))
            .collect();
        let (_, _, pairs) =
            closing_cell_pairs(&normals, &ParallelJawGripper::pg70(), 16, 0.5).unwrap();
        assert_eq!(pairs.len(), 3, "{pairs:?}");
        // Three faces that meet at a corner: nothing opposite to pinch.
        let corner: Vec<Vec3> = [faces[0], faces[2], faces[4]]
            .iter()
            .flat_map(|f| std::iter::repeat_n(*f, 50))
            .collect();
        let (_, _, none) =
            closing_cell_pairs(&corner, &ParallelJawGripper::pg70(), 16, 0.5).unwrap();
        assert!(none.is_empty(), "{none:?}");
    }
}
