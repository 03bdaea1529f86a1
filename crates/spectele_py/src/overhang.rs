//! Binding of the overhang test: reverse evidence against a pose (scene
//! surface going on past the posed model's edge).

use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::prelude::*;
use spectral_core::pose_overhang::{
    surface_overhang, ModelSurface as CoreModelSurface, OverhangTest,
};

use crate::convert::triples;
use crate::errors::run_released;
use crate::pose::{matrix4_list, SceneIndex};

/// (overhanging (K,), explained (K,)) scene point counts of K poses, and the
/// mean reach (K, 3) of the overhanging points past the model's edge.
type OverhangArrays<'py> = (
    Bound<'py, PyArray1<u64>>,
    Bound<'py, PyArray1<u64>>,
    Bound<'py, PyArray2<f64>>,
);

/// A model's surface indexed once in its own frame.
#[pyclass(name = "ModelSurface", module = "spectele._core", frozen)]
pub struct ModelSurface {
    inner: CoreModelSurface,
}

#[pymethods]
impl ModelSurface {
    #[new]
    fn new(
        py: Python<'_>,
        points: PyReadonlyArray2<'_, f64>,
        normals: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<Self> {
        let points = triples(py, &points, "points")?;
        let normals = triples(py, &normals, "normals")?;
        let inner = run_released(py, || CoreModelSurface::new(&points, &normals))?;
        Ok(Self { inner })
    }

    /// For each of `transforms` (K, 4, 4; T_scene_model): the scene points
    /// that go on past the model's edge (outside the model by at least the
    /// band's inner distance, within `plane_tolerance` of the tangent plane of
    /// the nearest model point whose normal agrees, cosine above `normal_cos`,
    /// within the band's outer distance), those the model explains (within
    /// `explained_distance`, agreeing normal), and the mean offset (scene
    /// frame) of the overhanging points from the model's edge along its faces.
    /// The model must go on flat `face_depth` behind that point, away from the
    /// scene point (within `plane_tolerance` of its plane, normal agreeing).
    #[pyo3(signature = (scene, transforms, explained_distance, band, plane_tolerance, normal_cos, face_depth))]
    #[allow(clippy::too_many_arguments)]
    fn overhang<'py>(
        &self,
        py: Python<'py>,
        scene: &SceneIndex,
        transforms: PyReadonlyArray3<'py, f64>,
        explained_distance: f64,
        band: (f64, f64),
        plane_tolerance: f64,
        normal_cos: f64,
        face_depth: f64,
    ) -> PyResult<OverhangArrays<'py>> {
        let poses = matrix4_list(py, &transforms, "transforms")?;
        let test = OverhangTest {
            explained_distance,
            band,
            plane_tolerance,
            normal_cos,
            face_depth,
        };
        let counts = run_released(py, || {
            surface_overhang(&scene.inner, &self.inner, &poses, &test)
        })?;
        let over: Vec<u64> = counts.iter().map(|c| c.overhanging as u64).collect();
        let explained: Vec<u64> = counts.iter().map(|c| c.explained as u64).collect();
        let reach: Vec<f64> = counts.iter().flat_map(|c| c.reach).collect();
        Ok((
            over.into_pyarray(py),
            explained.into_pyarray(py),
            reach.into_pyarray(py).reshape([counts.len(), 3])?,
        ))
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }
}
