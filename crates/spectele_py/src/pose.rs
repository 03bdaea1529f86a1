//! Bindings of the pose refinement: a scene indexed once, point-to-plane ICP
//! against it, and the visible-surface fitness of a pose.

use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray2, PyReadonlyArray3,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use spectral_core::icp::{IcpOptions, IcpResult, SceneIndex as CoreSceneIndex};
use spectral_core::icp_seen::icp_seen_batch;
use spectral_core::pose_score::{
    explained_points, visible_surface_fitness, visible_surface_fitness_batch,
    visible_surface_scores,
};
use spectral_core::rigid::Transform;
use spectral_core::SpectralError;

use crate::convert::triples;
use crate::errors::{run_released, to_py_err};
use crate::visibility::DepthMaps;

/// (T (K, 4, 4), rmse (K,)) of K ICP runs.
type IcpBatch<'py> = (Bound<'py, PyArray3<f64>>, Bound<'py, PyArray1<f64>>);

/// (score (K,), explained_share (K,)) of K poses.
type Scores<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// (T (4, 4), rmse, inlier_fraction, iterations) of an ICP run.
type IcpTuple<'py> = (Bound<'py, PyArray2<f64>>, f64, f64, usize);

/// The ICP settings the batch bindings take; the convergence thresholds keep
/// their defaults.
fn batch_options(max_iterations: usize, max_distance: f64, shrink: bool) -> IcpOptions {
    IcpOptions {
        max_iterations,
        max_correspondence_distance: max_distance,
        shrink,
        ..IcpOptions::default()
    }
}

/// The poses and residuals of ICP runs as arrays.
fn icp_batch_arrays<'py>(py: Python<'py>, runs: &[IcpResult]) -> PyResult<IcpBatch<'py>> {
    let flat: Vec<f64> = runs
        .iter()
        .flat_map(|r| r.transform.into_iter().flatten())
        .collect();
    let rmse: Vec<f64> = runs.iter().map(|r| r.rmse).collect();
    Ok((
        flat.into_pyarray(py).reshape([runs.len(), 4, 4])?,
        rmse.into_pyarray(py),
    ))
}

/// A (4, 4) array as a row-major matrix.
fn matrix4(
    py: Python<'_>,
    array: &PyReadonlyArray2<'_, f64>,
    what: &'static str,
) -> PyResult<Transform> {
    let shape = array.shape();
    if shape != [4, 4] {
        return Err(to_py_err(
            py,
            SpectralError::ShapeMismatch {
                what,
                expected: "(4, 4)".into(),
                got: format!("{shape:?}"),
            },
        ));
    }
    let view = array.as_array();
    let mut m = [[0.0; 4]; 4];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = view[[i, j]];
        }
    }
    Ok(m)
}

/// A (K, 4, 4) array as row-major matrices.
pub(crate) fn matrix4_list(
    py: Python<'_>,
    array: &PyReadonlyArray3<'_, f64>,
    what: &'static str,
) -> PyResult<Vec<Transform>> {
    let shape = array.shape();
    if shape[1] != 4 || shape[2] != 4 {
        return Err(to_py_err(
            py,
            SpectralError::ShapeMismatch {
                what,
                expected: "(K, 4, 4)".into(),
                got: format!("{shape:?}"),
            },
        ));
    }
    Ok(array
        .as_array()
        .outer_iter()
        .map(|m| std::array::from_fn(|i| std::array::from_fn(|j| m[[i, j]])))
        .collect())
}

/// A scene's points, unit normals and kd-tree, built once and shared by many
/// ICP runs and fitness scores.
#[pyclass(name = "SceneIndex", module = "spectele._core", frozen)]
pub struct SceneIndex {
    pub(crate) inner: CoreSceneIndex,
}

#[pymethods]
impl SceneIndex {
    #[new]
    fn new(
        py: Python<'_>,
        points: PyReadonlyArray2<'_, f64>,
        normals: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<Self> {
        let points = triples(py, &points, "points")?;
        let normals = triples(py, &normals, "normals")?;
        let inner = run_released(py, || CoreSceneIndex::new(&points, &normals))?;
        Ok(Self { inner })
    }

    /// Point-to-plane ICP of the model from `initial` (T_scene_model).
    #[pyo3(signature = (
        model_points, model_normals, initial, max_iterations=30, max_distance=0.01,
        shrink=false, convergence_translation=1e-5, convergence_rotation=1e-5
    ))]
    #[allow(clippy::too_many_arguments)]
    fn icp<'py>(
        &self,
        py: Python<'py>,
        model_points: PyReadonlyArray2<'py, f64>,
        model_normals: PyReadonlyArray2<'py, f64>,
        initial: PyReadonlyArray2<'py, f64>,
        max_iterations: usize,
        max_distance: f64,
        shrink: bool,
        convergence_translation: f64,
        convergence_rotation: f64,
    ) -> PyResult<IcpTuple<'py>> {
        let points = triples(py, &model_points, "model_points")?;
        let normals = triples(py, &model_normals, "model_normals")?;
        let initial = matrix4(py, &initial, "initial")?;
        let options = IcpOptions {
            max_iterations,
            max_correspondence_distance: max_distance,
            shrink,
            convergence_translation,
            convergence_rotation,
        };
        let out = run_released(py, || self.inner.icp(&points, &normals, initial, &options))?;
        let flat: Vec<f64> = out.transform.into_iter().flatten().collect();
        Ok((
            flat.into_pyarray(py).reshape([4, 4])?,
            out.rmse,
            out.inlier_fraction,
            out.iterations,
        ))
    }

    /// Visible-surface fitness of `transform` (T_scene_model): (fitness, facing, explained).
    #[pyo3(signature = (
        model_points, model_normals, transform, viewpoints, inlier_distance=0.005,
        normal_cos=0.7
    ))]
    #[allow(clippy::too_many_arguments)]
    fn fitness(
        &self,
        py: Python<'_>,
        model_points: PyReadonlyArray2<'_, f64>,
        model_normals: PyReadonlyArray2<'_, f64>,
        transform: PyReadonlyArray2<'_, f64>,
        viewpoints: PyReadonlyArray2<'_, f64>,
        inlier_distance: f64,
        normal_cos: f64,
    ) -> PyResult<(f64, usize, usize)> {
        let points = triples(py, &model_points, "model_points")?;
        let normals = triples(py, &model_normals, "model_normals")?;
        let transform = matrix4(py, &transform, "transform")?;
        let viewpoints = triples(py, &viewpoints, "viewpoints")?;
        let out = run_released(py, || {
            visible_surface_fitness(
                &self.inner,
                &points,
                &normals,
                transform,
                &viewpoints,
                inlier_distance,
                normal_cos,
            )
        })?;
        Ok((out.fitness, out.facing, out.explained))
    }

    /// Visible-surface fitness of each of `transforms` (K, 4, 4): (K,) values.
    #[pyo3(signature = (
        model_points, model_normals, transforms, viewpoints, inlier_distance=0.005, normal_cos=0.7
    ))]
    #[allow(clippy::too_many_arguments)]
    fn fitness_batch<'py>(
        &self,
        py: Python<'py>,
        model_points: PyReadonlyArray2<'py, f64>,
        model_normals: PyReadonlyArray2<'py, f64>,
        transforms: PyReadonlyArray3<'py, f64>,
        viewpoints: PyReadonlyArray2<'py, f64>,
        inlier_distance: f64,
        normal_cos: f64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let points = triples(py, &model_points, "model_points")?;
        let normals = triples(py, &model_normals, "model_normals")?;
        let viewpoints = triples(py, &viewpoints, "viewpoints")?;
        let poses = matrix4_list(py, &transforms, "transforms")?;
        let out = run_released(py, || {
            visible_surface_fitness_batch(
                &self.inner,
                &points,
                &normals,
                &poses,
                &viewpoints,
                inlier_distance,
                normal_cos,
            )
        })?;
        let values: Vec<f64> = out.iter().map(|f| f.fitness).collect();
        Ok(values.into_pyarray(py))
    }

    /// [`Self::icp`] from each of `initials` (K, 4, 4), in parallel.
    #[pyo3(signature = (model_points, model_normals, initials, max_iterations=30, max_distance=0.01, shrink=false))]
    #[allow(clippy::too_many_arguments)]
    fn icp_batch<'py>(
        &self,
        py: Python<'py>,
        model_points: PyReadonlyArray2<'py, f64>,
        model_normals: PyReadonlyArray2<'py, f64>,
        initials: PyReadonlyArray3<'py, f64>,
        max_iterations: usize,
        max_distance: f64,
        shrink: bool,
    ) -> PyResult<IcpBatch<'py>> {
        let points = triples(py, &model_points, "model_points")?;
        let normals = triples(py, &model_normals, "model_normals")?;
        let initials = matrix4_list(py, &initials, "initials")?;
        let options = batch_options(max_iterations, max_distance, shrink);
        let out = run_released(py, || {
            self.inner.icp_batch(&points, &normals, &initials, &options)
        })?;
        icp_batch_arrays(py, &out)
    }

    /// As [`Self::icp_batch`], each run with only the model points that
    /// `maps` say the cameras could see from its start (`depth_tolerance`: the
    /// visibility test's slack, m); see `spectral_core::icp_seen`.
    #[pyo3(signature = (
        model_points, model_normals, initials, maps, depth_tolerance,
        max_iterations=30, max_distance=0.01, shrink=false
    ))]
    #[allow(clippy::too_many_arguments)]
    fn icp_batch_seen<'py>(
        &self,
        py: Python<'py>,
        model_points: PyReadonlyArray2<'py, f64>,
        model_normals: PyReadonlyArray2<'py, f64>,
        initials: PyReadonlyArray3<'py, f64>,
        maps: &DepthMaps,
        depth_tolerance: f64,
        max_iterations: usize,
        max_distance: f64,
        shrink: bool,
    ) -> PyResult<IcpBatch<'py>> {
        let points = triples(py, &model_points, "model_points")?;
        let normals = triples(py, &model_normals, "model_normals")?;
        let initials = matrix4_list(py, &initials, "initials")?;
        let options = batch_options(max_iterations, max_distance, shrink);
        let out = run_released(py, || {
            icp_seen_batch(
                &self.inner,
                &maps.inner,
                &points,
                &normals,
                &initials,
                depth_tolerance,
                &options,
            )
        })?;
        icp_batch_arrays(py, &out)
    }

    /// The estimator's score of each of `transforms` (K, 4, 4): the explained
    /// share of the model points `maps` say were seen or that are explained,
    /// and the explained share of all points.
    #[pyo3(signature = (
        model_points, model_normals, transforms, maps, inlier_distance, normal_cos, depth_tolerance
    ))]
    #[allow(clippy::too_many_arguments)]
    fn scores<'py>(
        &self,
        py: Python<'py>,
        model_points: PyReadonlyArray2<'py, f64>,
        model_normals: PyReadonlyArray2<'py, f64>,
        transforms: PyReadonlyArray3<'py, f64>,
        maps: &DepthMaps,
        inlier_distance: f64,
        normal_cos: f64,
        depth_tolerance: f64,
    ) -> PyResult<Scores<'py>> {
        let points = triples(py, &model_points, "model_points")?;
        let normals = triples(py, &model_normals, "model_normals")?;
        let poses = matrix4_list(py, &transforms, "transforms")?;
        let out = run_released(py, || {
            visible_surface_scores(
                &self.inner,
                &maps.inner,
                &points,
                &normals,
                &poses,
                inlier_distance,
                normal_cos,
                depth_tolerance,
            )
        })?;
        let scores: Vec<f64> = out.iter().map(|s| s.score).collect();
        let shares: Vec<f64> = out.iter().map(|s| s.explained_share).collect();
        Ok((scores.into_pyarray(py), shares.into_pyarray(py)))
    }

    /// Per model point under `transform`: whether a scene point within
    /// `inlier_distance` has a normal agreeing with it (cosine above `normal_cos`).
    #[pyo3(signature = (model_points, model_normals, transform, inlier_distance=0.005, normal_cos=0.7))]
    fn explained<'py>(
        &self,
        py: Python<'py>,
        model_points: PyReadonlyArray2<'py, f64>,
        model_normals: PyReadonlyArray2<'py, f64>,
        transform: PyReadonlyArray2<'py, f64>,
        inlier_distance: f64,
        normal_cos: f64,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let points = triples(py, &model_points, "model_points")?;
        let normals = triples(py, &model_normals, "model_normals")?;
        let transform = matrix4(py, &transform, "transform")?;
        let mask = run_released(py, || {
            explained_points(
                &self.inner,
                &points,
                &normals,
                transform,
                inlier_distance,
                normal_cos,
            )
        })?;
        Ok(mask.into_pyarray(py))
    }

    /// Number of scene points.
    fn __len__(&self) -> usize {
        self.inner.len()
    }
}
