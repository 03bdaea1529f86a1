//! Bindings of the point-cloud operations: kd-tree nearest distances,
//! distances to a sampled surface, PCA normals and voxel downsampling.

use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use spectral_core::downsample::voxel_downsample as core_voxel_downsample;
use spectral_core::kdtree::nearest_distances as core_nearest_distances;
use spectral_core::normals::estimate_normals as core_estimate_normals;
use spectral_core::surface_distance::surface_distances as core_surface_distances;
use spectral_core::SpectralError;

use crate::convert::triples;
use crate::errors::run_released;

/// `(N, 3)` float64 array of triples.
type Triples<'py> = Bound<'py, PyArray2<f64>>;

/// (points, normals or None, view_index or None) of a downsampled cloud.
type DownsampledTuple<'py> = (
    Triples<'py>,
    Option<Triples<'py>>,
    Option<Bound<'py, PyArray1<i64>>>,
);

fn to_array<'py>(py: Python<'py>, rows: Vec<[f64; 3]>) -> PyResult<Triples<'py>> {
    let n = rows.len();
    let flat: Vec<f64> = rows.into_iter().flatten().collect();
    flat.into_pyarray(py).reshape([n, 3])
}

/// Indices as `usize`, rejecting negative ones.
fn to_usize(values: &[i64]) -> spectral_core::Result<Vec<usize>> {
    values
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            usize::try_from(v).map_err(|_| SpectralError::OutOfRange {
                what: "view_index",
                accepted: "non-negative indices".into(),
                got: format!("{v} at point {i}"),
            })
        })
        .collect()
}

/// Distance from each query point to its nearest reference point.
#[pyfunction]
pub fn nearest_distances<'py>(
    py: Python<'py>,
    query: PyReadonlyArray2<'py, f64>,
    reference: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let query = triples(py, &query, "query")?;
    let reference = triples(py, &reference, "reference")?;
    let distances = run_released(py, || core_nearest_distances(&query, &reference))?;
    Ok(distances.into_pyarray(py))
}

/// Distance from each query point to the surface sampled by `points` with
/// `normals` (discs of `radius` m around the samples; None: sized to cover
/// the gaps of a random sampling).
#[pyfunction]
#[pyo3(signature = (query, points, normals, radius=None))]
pub fn surface_distances<'py>(
    py: Python<'py>,
    query: PyReadonlyArray2<'py, f64>,
    points: PyReadonlyArray2<'py, f64>,
    normals: PyReadonlyArray2<'py, f64>,
    radius: Option<f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let query = triples(py, &query, "query")?;
    let points = triples(py, &points, "points")?;
    let normals = triples(py, &normals, "normals")?;
    let distances = run_released(py, || {
        core_surface_distances(&query, &points, &normals, radius)
    })?;
    Ok(distances.into_pyarray(py))
}

/// Unit PCA normals over `k` neighbours, each facing `viewpoints[view_index[i]]`.
#[pyfunction]
pub fn estimate_normals<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    k: usize,
    viewpoints: PyReadonlyArray2<'py, f64>,
    view_index: PyReadonlyArray1<'py, i64>,
) -> PyResult<Triples<'py>> {
    let points = triples(py, &points, "points")?;
    let viewpoints = triples(py, &viewpoints, "viewpoints")?;
    let view_index = view_index.as_slice()?;
    let normals = run_released(py, || {
        core_estimate_normals(&points, k, &viewpoints, &to_usize(view_index)?)
    })?;
    to_array(py, normals)
}

/// One point per occupied voxel: centroids, averaged normals, representative view indices.
#[pyfunction]
#[pyo3(signature = (points, voxel, normals=None, view_index=None))]
pub fn voxel_downsample<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    voxel: f64,
    normals: Option<PyReadonlyArray2<'py, f64>>,
    view_index: Option<PyReadonlyArray1<'py, i64>>,
) -> PyResult<DownsampledTuple<'py>> {
    let points = triples(py, &points, "points")?;
    let normals = normals.map(|n| triples(py, &n, "normals")).transpose()?;
    let view_index = view_index.as_ref().map(|v| v.as_slice()).transpose()?;
    let out = run_released(py, || {
        let views = view_index.map(to_usize).transpose()?;
        core_voxel_downsample(&points, normals.as_deref(), views.as_deref(), voxel)
    })?;
    let views = out.view_index.map(|v| {
        v.into_iter()
            .map(|i| i as i64)
            .collect::<Vec<_>>()
            .into_pyarray(py)
    });
    Ok((
        to_array(py, out.points)?,
        out.normals.map(|n| to_array(py, n)).transpose()?,
        views,
    ))
}
