//! Voxel-grid downsampling of a point cloud: one point per occupied cube.
//!
//! Point `p` falls into the voxel with integer key `floor(p / voxel)` (per
//! axis; the grid is anchored at the origin). Each occupied voxel yields the
//! centroid of its points; if normals are given, their average, renormalised;
//! if view indices are given, the view index of the voxel's point nearest the
//! centroid (the first such point in input order on a tie). The output is
//! sorted by voxel key (x, then y, then z), so it depends only on the input,
//! never on hashing or threads.

use std::collections::HashMap;

use crate::error::{Result, SpectralError};
use crate::kdtree::check_finite;

/// Largest `|p / voxel|` accepted, so that voxel keys are exact integers.
pub const MAX_VOXEL_COORDINATE: f64 = 1e15;

/// Normals whose sum is shorter than this fraction of the sum of their
/// lengths (opposed normals cancelling) are replaced by the normal of the point
/// nearest the centroid.
const CANCELLED_NORMALS: f64 = 1e-9;

/// The downsampled cloud, one entry per occupied voxel in voxel-key order.
#[derive(Debug, Clone, PartialEq)]
pub struct Downsampled {
    /// Centroid of each voxel's points.
    pub points: Vec<[f64; 3]>,
    /// Unit average normal per voxel, if normals were given.
    pub normals: Option<Vec<[f64; 3]>>,
    /// View index of the point nearest each centroid, if view indices were given.
    pub view_index: Option<Vec<usize>>,
    /// Number of input points in each voxel.
    pub counts: Vec<usize>,
    /// Index (into the input) of the point nearest each centroid.
    pub representative: Vec<usize>,
}

/// Running sums of one voxel.
struct Cell {
    key: [i64; 3],
    /// First point of the voxel; sums are taken relative to it for precision.
    anchor: [f64; 3],
    offset_sum: [f64; 3],
    normal_sum: [f64; 3],
    /// Sum of the lengths of the normals added to `normal_sum`.
    normal_length_sum: f64,
    count: usize,
}

/// Downsamples `points` to one point per occupied voxel of edge `voxel`
/// (see the module documentation).
///
/// Errors: `points` empty or non-finite; `voxel` not finite and positive, or
/// so small that some `|p / voxel|` exceeds [`MAX_VOXEL_COORDINATE`];
/// `normals` or `view_index` not one entry per point; `normals` non-finite or
/// holding a zero vector.
pub fn voxel_downsample(
    points: &[[f64; 3]],
    normals: Option<&[[f64; 3]]>,
    view_index: Option<&[usize]>,
    voxel: f64,
) -> Result<Downsampled> {
    validate(points, normals, view_index, voxel)?;
    let inv = 1.0 / voxel;
    let mut slot_of_key: HashMap<[i64; 3], u32> = HashMap::new();
    let mut cells: Vec<Cell> = Vec::new();
    let mut slot_of_point: Vec<u32> = Vec::with_capacity(points.len());
    for (i, p) in points.iter().enumerate() {
        let key = [
            (p[0] * inv).floor() as i64,
            (p[1] * inv).floor() as i64,
            (p[2] * inv).floor() as i64,
        ];
        let slot = *slot_of_key.entry(key).or_insert_with(|| {
            cells.push(Cell {
                key,
                anchor: *p,
                offset_sum: [0.0; 3],
                normal_sum: [0.0; 3],
                normal_length_sum: 0.0,
                count: 0,
            });
            (cells.len() - 1) as u32
        });
        let cell = &mut cells[slot as usize];
        let anchor = cell.anchor;
        for ((sum, c), a) in cell.offset_sum.iter_mut().zip(p).zip(anchor) {
            *sum += c - a;
        }
        if let Some(normals) = normals {
            let n = normals[i];
            for (sum, c) in cell.normal_sum.iter_mut().zip(n) {
                *sum += c;
            }
            cell.normal_length_sum += (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        }
        cell.count += 1;
        slot_of_point.push(slot);
    }

    let centroids: Vec<[f64; 3]> = cells
        .iter()
        .map(|c| {
            let inv_count = 1.0 / c.count as f64;
            [
                c.anchor[0] + c.offset_sum[0] * inv_count,
                c.anchor[1] + c.offset_sum[1] * inv_count,
                c.anchor[2] + c.offset_sum[2] * inv_count,
            ]
        })
        .collect();
    let mut nearest = vec![(usize::MAX, f64::INFINITY); cells.len()];
    for (i, (p, &slot)) in points.iter().zip(&slot_of_point).enumerate() {
        let c = centroids[slot as usize];
        let d = (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2);
        let best = &mut nearest[slot as usize];
        if d < best.1 {
            *best = (i, d);
        }
    }

    let mut order: Vec<usize> = (0..cells.len()).collect();
    order.sort_unstable_by_key(|&s| cells[s].key);
    let representative: Vec<usize> = order.iter().map(|&s| nearest[s].0).collect();
    let out_normals = normals.map(|normals| {
        order
            .iter()
            .zip(&representative)
            .map(|(&s, &rep)| average_normal(&cells[s], normals[rep]))
            .collect()
    });
    Ok(Downsampled {
        points: order.iter().map(|&s| centroids[s]).collect(),
        normals: out_normals,
        view_index: view_index.map(|v| representative.iter().map(|&r| v[r]).collect()),
        counts: order.iter().map(|&s| cells[s].count).collect(),
        representative,
    })
}

/// The renormalised sum of the cell's normals, or the (renormalised) normal
/// of its representative point when the normals cancel.
fn average_normal(cell: &Cell, fallback: [f64; 3]) -> [f64; 3] {
    let s = cell.normal_sum;
    let len = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt();
    let (v, l) = if len > CANCELLED_NORMALS * cell.normal_length_sum {
        (s, len)
    } else {
        let f = fallback;
        (f, (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt())
    };
    [v[0] / l, v[1] / l, v[2] / l]
}

fn validate(
    points: &[[f64; 3]],
    normals: Option<&[[f64; 3]]>,
    view_index: Option<&[usize]>,
    voxel: f64,
) -> Result<()> {
    if points.is_empty() {
        return Err(SpectralError::Empty {
            what: "points",
            unit: "point",
        });
    }
    check_finite(points, "points")?;
    if !(voxel.is_finite() && voxel > 0.0) {
        return Err(SpectralError::OutOfRange {
            what: "voxel size",
            accepted: "a finite number > 0".into(),
            got: voxel.to_string(),
        });
    }
    let extent = points.iter().flatten().fold(0.0_f64, |m, c| m.max(c.abs()));
    if extent / voxel > MAX_VOXEL_COORDINATE {
        return Err(SpectralError::OutOfRange {
            what: "voxel size",
            accepted: format!(
                "at least {:e} for points reaching {extent:e} (|p / voxel| <= {MAX_VOXEL_COORDINATE:e})",
                extent / MAX_VOXEL_COORDINATE
            ),
            got: voxel.to_string(),
        });
    }
    let same_length = |what: &'static str, len: usize| {
        if len == points.len() {
            Ok(())
        } else {
            Err(SpectralError::ShapeMismatch {
                what,
                expected: format!("{} rows (one per point)", points.len()),
                got: format!("{len} rows"),
            })
        }
    };
    if let Some(normals) = normals {
        same_length("normals", normals.len())?;
        check_finite(normals, "normals")?;
        if let Some(index) = normals.iter().position(|n| n.iter().all(|&c| c == 0.0)) {
            return Err(SpectralError::ZeroNormal { index, length: 0.0 });
        }
    }
    if let Some(view_index) = view_index {
        same_length("view_index", view_index.len())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_points(n: usize, seed: u64) -> Vec<[f64; 3]> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                [
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                ]
            })
            .collect()
    }

    fn key(p: [f64; 3], voxel: f64) -> [i64; 3] {
        [
            (p[0] / voxel).floor() as i64,
            (p[1] / voxel).floor() as i64,
            (p[2] / voxel).floor() as i64,
        ]
    }

    #[test]
    fn one_point_per_voxel_at_the_centroid() {
        let points = random_points(5000, 1);
        let voxel = 0.25;
        let out = voxel_downsample(&points, None, None, voxel).unwrap();
        // Brute force: group by key.
        let mut groups: std::collections::BTreeMap<[i64; 3], Vec<[f64; 3]>> = Default::default();
        for p in &points {
            groups.entry(key(*p, voxel)).or_default().push(*p);
        }
        assert_eq!(out.points.len(), groups.len());
        assert_eq!(out.counts.iter().sum::<usize>(), points.len());
        for ((k, members), (c, &count)) in groups.iter().zip(out.points.iter().zip(&out.counts)) {
            assert_eq!(members.len(), count);
            assert_eq!(key(*c, voxel), *k, "centroid stays in its voxel");
            for a in 0..3 {
                let mean = members.iter().map(|m| m[a]).sum::<f64>() / count as f64;
                assert!((c[a] - mean).abs() < 1e-12);
            }
        }
        assert!(out.normals.is_none() && out.view_index.is_none());
    }

    #[test]
    fn deterministic_under_permutation() {
        let points = random_points(3000, 2);
        let normals = random_points(3000, 3);
        let views: Vec<usize> = (0..3000).map(|i| i % 5).collect();
        let a = voxel_downsample(&points, Some(&normals), Some(&views), 0.3).unwrap();
        let b = voxel_downsample(&points, Some(&normals), Some(&views), 0.3).unwrap();
        assert_eq!(a, b);
        // Reversed input: same voxels, same counts, same centroids up to rounding.
        let rp: Vec<_> = points.iter().rev().copied().collect();
        let c = voxel_downsample(&rp, None, None, 0.3).unwrap();
        assert_eq!(a.counts, c.counts);
        for (x, y) in a.points.iter().zip(&c.points) {
            for i in 0..3 {
                assert!((x[i] - y[i]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn normals_and_view_index() {
        // Three points in one voxel (centroid 0.4, nearest point 1), one in another.
        let points = [
            [0.1, 0.1, 0.1],
            [0.2, 0.2, 0.2],
            [0.9, 0.9, 0.9],
            [1.5, 0.2, 0.2],
        ];
        let normals = [
            [0.0, 0.0, 2.0],
            [0.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [-1.0, 0.0, 0.0],
        ];
        let views = [7, 3, 5, 4];
        let out = voxel_downsample(&points, Some(&normals), Some(&views), 1.0).unwrap();
        assert_eq!(out.counts, vec![3, 1]);
        assert!(out.points[0].iter().all(|c| (c - 0.4).abs() < 1e-15));
        let n = out.normals.as_ref().unwrap();
        let s = 0.5_f64.sqrt();
        assert!(n[0][0] == 0.0 && (n[0][1] - s).abs() < 1e-15 && (n[0][2] - s).abs() < 1e-15);
        assert_eq!(n[1], [-1.0, 0.0, 0.0]);
        assert_eq!(out.view_index, Some(vec![3, 4]));
        assert_eq!(out.representative, vec![1, 3]);
        // Negative coordinates floor towards -inf.
        let out = voxel_downsample(&[[-0.1, 0.0, 0.0], [0.1, 0.0, 0.0]], None, None, 1.0).unwrap();
        assert_eq!(out.counts, vec![1, 1]);
        assert_eq!(out.points[0][0], -0.1);
    }

    #[test]
    fn cancelling_normals_fall_back_to_representative() {
        let points = [[0.1, 0.1, 0.1], [0.2, 0.2, 0.2], [0.9, 0.9, 0.9]];
        let normals = [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]];
        let out = voxel_downsample(&points, Some(&normals), None, 1.0).unwrap();
        // Centroid (0.4, 0.4, 0.4): nearest is point 1.
        assert_eq!(out.normals.unwrap()[0], [1.0, 0.0, 0.0]);
    }

    #[test]
    fn rejects_bad_input() {
        let p = [[0.0; 3], [1.0; 3]];
        assert!(matches!(
            voxel_downsample(&[], None, None, 1.0),
            Err(SpectralError::Empty { .. })
        ));
        assert!(matches!(
            voxel_downsample(&[[f64::NAN; 3]], None, None, 1.0),
            Err(SpectralError::NonFinite { .. })
        ));
        for v in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e-300] {
            assert!(matches!(
                voxel_downsample(&p, None, None, v),
                Err(SpectralError::OutOfRange { .. })
            ));
        }
        assert!(matches!(
            voxel_downsample(&p, Some(&[[0.0, 0.0, 1.0]]), None, 1.0),
            Err(SpectralError::ShapeMismatch { .. })
        ));
        assert!(matches!(
            voxel_downsample(&p, Some(&[[0.0, 0.0, 1.0], [0.0; 3]]), None, 1.0),
            Err(SpectralError::ZeroNormal { index: 1, .. })
        ));
        assert!(matches!(
            voxel_downsample(&p, None, Some(&[0]), 1.0),
            Err(SpectralError::ShapeMismatch { .. })
        ));
    }
}
