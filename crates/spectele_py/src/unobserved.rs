//! Binding of the unobserved space: grid points no camera saw through.

use numpy::{IntoPyArray, PyArray2, PyArrayMethods, PyReadonlyArray2};
use pyo3::prelude::*;
use spectral_core::unobserved::{
    unobserved_points as core_unobserved, Sampling, TableSupport, Target,
};
use spectral_core::SpectralError;

use crate::convert::triples;
use crate::errors::{run_released, to_py_err};
use crate::visibility::DepthMaps;

/// The grid points (M, 3) of the box `lo`..`hi` at `spacing` that no view of
/// `maps` saw through, less those inside the target surface (points and
/// outward normals) or within `target_margin` of it, and those within
/// `shadow_reach` of it that are not hidden in `others` (maps of the scene
/// without the target; None: nothing else was seen), and beyond that reach
/// those not hidden in `others` farther than `neighbour_clearance` from every
/// point of `other_points` (the scene points `others` was made of; None: off).
/// With `front_reach`, within that distance of the target also those in
/// front of the nearest `other_points` (their outward normals `other_normals`).
/// With `table_height` and `support_gap`: when the target does not rest on
/// the table alone (its centroid not over its points within the gap of the
/// table), neither rule frees the space beneath its underside.
#[pyfunction]
#[pyo3(signature = (
    maps, lo, hi, spacing, tolerance, target_points=None, target_normals=None, target_margin=0.0,
    shadow_reach=0.0, others=None, other_points=None, neighbour_clearance=None,
    table_height=None, support_gap=None, other_normals=None, front_reach=None
))]
#[allow(clippy::too_many_arguments)]
pub fn unobserved_points<'py>(
    py: Python<'py>,
    maps: &DepthMaps,
    lo: (f64, f64, f64),
    hi: (f64, f64, f64),
    spacing: f64,
    tolerance: f64,
    target_points: Option<PyReadonlyArray2<'py, f64>>,
    target_normals: Option<PyReadonlyArray2<'py, f64>>,
    target_margin: f64,
    shadow_reach: f64,
    others: Option<PyRef<'py, DepthMaps>>,
    other_points: Option<PyReadonlyArray2<'py, f64>>,
    neighbour_clearance: Option<f64>,
    table_height: Option<f64>,
    support_gap: Option<f64>,
    other_normals: Option<PyReadonlyArray2<'py, f64>>,
    front_reach: Option<f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let target = match (&target_points, &target_normals) {
        (Some(p), Some(n)) => Some((
            triples(py, p, "target points")?,
            triples(py, n, "target normals")?,
        )),
        (None, None) => None,
        _ => {
            return Err(to_py_err(
                py,
                SpectralError::ShapeMismatch {
                    what: "target",
                    expected: "both target points and target normals, or neither".into(),
                    got: "only one of them".into(),
                },
            ))
        }
    };
    let sampling = Sampling {
        lo: [lo.0, lo.1, lo.2],
        hi: [hi.0, hi.1, hi.2],
        spacing,
        tolerance,
    };
    let others = others.as_ref().map(|m| &m.inner);
    let other_points = match &other_points {
        Some(p) => triples(py, p, "other points")?,
        None => Vec::new(),
    };
    let other_normals = match &other_normals {
        Some(n) => triples(py, n, "other normals")?,
        None => Vec::new(),
    };
    let points = run_released(py, || {
        let target = target.as_ref().map(|(points, normals)| Target {
            points,
            normals,
            margin: target_margin,
            shadow_reach,
            others,
            other_points: &other_points,
            other_normals: &other_normals,
            neighbour_clearance,
            front_reach,
            support: table_height
                .zip(support_gap)
                .map(|(height, gap)| TableSupport { height, gap }),
        });
        core_unobserved(&maps.inner, &sampling, target.as_ref())
    })?;
    let n = points.len();
    let flat: Vec<f64> = points.into_iter().flatten().collect();
    flat.into_pyarray(py).reshape([n, 3])
}
