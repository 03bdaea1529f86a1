//! Distance from points to a surface known only by random samples with
//! normals (a model sampled uniformly over its area).
//!
//! The distance to the nearest sample overstates how far a point of the
//! surface itself is from it: random samples leave gaps, and a scanned point
//! in a gap is farther from every sample than the scan noise. Each sample is
//! taken as a small disc in its tangent plane instead (a surfel), of a radius
//! that covers the gaps, and the distance to the surface is the distance to
//! the nearest of those discs: off the surface along the normal, it counts in
//! full; along the surface, only past the disc's rim.

use rayon::prelude::*;

use crate::error::{Result, SpectralError};
use crate::icp::validate_cloud;
use crate::kdtree::{check_finite, KdTree, Neighbour};
use crate::rigid::{dot, sub};

/// Disc radius per median nearest-sample spacing: for samples spread at
/// random over the area, discs this large leave about 1% of it uncovered
/// (the chance of no sample within `r` is `exp(-density pi r^2)`, and the
/// median spacing is `0.47 / sqrt(density)`).
pub const COVERAGE_PER_SPACING: f64 = 2.5;

/// Discs tried per query: the nearest samples by plain distance.
const DISCS_TRIED: usize = 8;

/// A sampled surface, indexed for distance queries.
#[derive(Debug, Clone)]
pub struct SampledSurface {
    tree: KdTree,
    points: Vec<[f64; 3]>,
    /// Unit normals.
    normals: Vec<[f64; 3]>,
    radius: f64,
}

impl SampledSurface {
    /// The surface of `points` with `normals` (any length but zero), each a
    /// disc of `radius` (m; None: [`COVERAGE_PER_SPACING`] times the median
    /// distance from a sample to its nearest other sample).
    ///
    /// Errors: empty or non-finite points, normals that do not match them, a
    /// zero or non-finite normal, a radius that is not finite and >= 0.
    pub fn new(points: &[[f64; 3]], normals: &[[f64; 3]], radius: Option<f64>) -> Result<Self> {
        let normals = validate_cloud(points, normals, "surface points", "surface normals")?;
        if let Some(r) = radius {
            if !(r.is_finite() && r >= 0.0) {
                return Err(SpectralError::OutOfRange {
                    what: "surfel radius",
                    accepted: "a finite length >= 0 (m)".into(),
                    got: r.to_string(),
                });
            }
        }
        let tree = KdTree::build(points)?;
        let radius = radius.unwrap_or_else(|| COVERAGE_PER_SPACING * median_spacing(&tree, points));
        Ok(Self {
            tree,
            points: points.to_vec(),
            normals,
            radius,
        })
    }

    /// The disc radius (m).
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// The distance (m) from `p` to the surface and the sample whose disc is nearest.
    pub fn distance(&self, p: [f64; 3]) -> (f64, usize) {
        let mut near: Vec<Neighbour> = Vec::with_capacity(DISCS_TRIED);
        self.tree.knn_into(p, DISCS_TRIED, &mut near);
        near.iter()
            .map(|nb| (self.disc_distance(p, nb.index), nb.index))
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
            .expect("the surface has samples")
    }

    /// The normal (unit, outward) of sample `i`.
    pub fn normal(&self, i: usize) -> [f64; 3] {
        self.normals[i]
    }

    /// The sample `i` itself.
    pub fn point(&self, i: usize) -> [f64; 3] {
        self.points[i]
    }

    fn disc_distance(&self, p: [f64; 3], i: usize) -> f64 {
        let d = sub(p, self.points[i]);
        let along = dot(d, self.normals[i]);
        let across = (dot(d, d) - along * along).max(0.0).sqrt();
        let past_rim = (across - self.radius).max(0.0);
        (along * along + past_rim * past_rim).sqrt()
    }
}

/// The median distance from a sample to its nearest other sample (0 for one sample).
fn median_spacing(tree: &KdTree, points: &[[f64; 3]]) -> f64 {
    let mut spacing: Vec<f64> = points
        .par_iter()
        .map(|&p| {
            let mut near = Vec::with_capacity(2);
            tree.knn_into(p, 2, &mut near);
            near.get(1).map_or(0.0, |nb| nb.dist_sq.sqrt())
        })
        .collect();
    let mid = spacing.len() / 2;
    *spacing.select_nth_unstable_by(mid, f64::total_cmp).1
}

/// Distance (m) from each of `query` to the surface sampled by `points` and
/// `normals` (see [`SampledSurface::new`] for `radius`), in parallel.
pub fn surface_distances(
    query: &[[f64; 3]],
    points: &[[f64; 3]],
    normals: &[[f64; 3]],
    radius: Option<f64>,
) -> Result<Vec<f64>> {
    check_finite(query, "query")?;
    let surface = SampledSurface::new(points, normals, radius)?;
    Ok(query
        .par_iter()
        .with_min_len(256)
        .map(|&q| surface.distance(q).0)
        .collect())
}
