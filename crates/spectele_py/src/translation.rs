//! Bindings of the R^3 translation search: voxel grids and phase correlation.

use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray2, PyReadonlyArray3,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use spectral_core::phase_correlation::{phase_correlate, TranslationPeak, VoxelSpectrum};
use spectral_core::pose_search::PlacedCandidate;
use spectral_core::voxel::{voxelize as core_voxelize, VoxelGridSpec};

use crate::convert::triples;
use crate::errors::run_released;

/// (shift_voxels, translation, delta_max, index) of a peak.
type PeakTuple = ([f64; 3], [f64; 3], f64, [usize; 3]);

fn peak_tuple(peak: TranslationPeak) -> PeakTuple {
    (
        peak.shift_voxels,
        peak.translation,
        peak.delta_max,
        peak.index,
    )
}

fn grid_shape(array: &PyReadonlyArray3<'_, f64>) -> [usize; 3] {
    let s = array.shape();
    [s[0], s[1], s[2]]
}

/// The FFT-friendly grid (origin, shape) at `resolution` that holds `points`
/// with `padding_voxels` empty cells on every side.
#[pyfunction]
pub fn voxel_grid_covering(
    py: Python<'_>,
    points: PyReadonlyArray2<'_, f64>,
    resolution: f64,
    padding_voxels: usize,
) -> PyResult<([f64; 3], [usize; 3])> {
    let points = triples(py, &points, "points")?;
    let spec = run_released(py, || {
        VoxelGridSpec::covering_fft(&points, resolution, padding_voxels)
    })?;
    Ok((spec.origin, spec.shape))
}

/// Occupancy grid of `points` (eq. voxel_value) and the number of points outside it.
#[pyfunction]
pub fn voxelize<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    origin: [f64; 3],
    resolution: f64,
    shape: [usize; 3],
) -> PyResult<(Bound<'py, PyArray3<f64>>, usize)> {
    let points = triples(py, &points, "points")?;
    let grid = run_released(py, || {
        let spec = VoxelGridSpec::new(origin, resolution, shape)?;
        core_voxelize(&points, &spec)
    })?;
    Ok((grid.values.into_pyarray(py).reshape(shape)?, grid.dropped))
}

/// Phase correlation of two grids of the same shape.
#[pyfunction]
pub fn phase_correlation(
    py: Python<'_>,
    f: PyReadonlyArray3<'_, f64>,
    g: PyReadonlyArray3<'_, f64>,
    resolution: f64,
) -> PyResult<PeakTuple> {
    let (shape_f, shape_g) = (grid_shape(&f), grid_shape(&g));
    let (f, g) = (f.as_slice()?, g.as_slice()?);
    let peak = run_released(py, || {
        let spec_f = VoxelGridSpec::new([0.0; 3], resolution, shape_f)?;
        let spec_g = VoxelGridSpec::new([0.0; 3], resolution, shape_g)?;
        phase_correlate(
            &VoxelSpectrum::<f64>::from_values(spec_f, f)?,
            &VoxelSpectrum::from_values(spec_g, g)?,
        )
    })?;
    Ok(peak_tuple(peak))
}

/// A scene grid transformed once, correlated against many model grids.
#[pyclass(module = "spectele._core", frozen)]
pub struct PhaseCorrelator {
    scene: VoxelSpectrum,
}

#[pymethods]
impl PhaseCorrelator {
    #[new]
    fn new(py: Python<'_>, scene: PyReadonlyArray3<'_, f64>, resolution: f64) -> PyResult<Self> {
        let shape = grid_shape(&scene);
        let values = scene.as_slice()?;
        let scene = run_released(py, || {
            VoxelSpectrum::from_values(VoxelGridSpec::new([0.0; 3], resolution, shape)?, values)
        })?;
        Ok(Self { scene })
    }

    /// The peak of the scene against `model` (same shape).
    fn correlate(&self, py: Python<'_>, model: PyReadonlyArray3<'_, f64>) -> PyResult<PeakTuple> {
        let shape = grid_shape(&model);
        let values = model.as_slice()?;
        let spec = *self.scene.spec();
        let peak = run_released(py, || {
            let model = VoxelSpectrum::from_values(
                VoxelGridSpec::new(spec.origin, spec.resolution, shape)?,
                values,
            )?;
            phase_correlate(&self.scene, &model)
        })?;
        Ok(peak_tuple(peak))
    }

    /// Shape of the scene grid.
    #[getter]
    fn shape(&self) -> [usize; 3] {
        self.scene.spec().shape
    }
}

/// The scene gridded and transformed once; rotated models placed against it.
#[pyclass(module = "spectele._core", frozen)]
pub struct TranslationSearch {
    search: spectral_core::pose_search::TranslationSearch,
}

/// (translations (K, 3), delta_max (K,)) of K rotation candidates.
type Placements<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>);

#[pymethods]
impl TranslationSearch {
    #[new]
    fn new(
        py: Python<'_>,
        scene_points: PyReadonlyArray2<'_, f64>,
        resolution: f64,
        model_radius: f64,
    ) -> PyResult<Self> {
        let points = triples(py, &scene_points, "scene points")?;
        let search = run_released(py, || {
            spectral_core::pose_search::TranslationSearch::new(&points, resolution, model_radius)
        })?;
        Ok(Self { search })
    }

    /// Best translation and delta_max for each rotation (K, 3, 3) of the model.
    fn place<'py>(
        &self,
        py: Python<'py>,
        model_points: PyReadonlyArray2<'py, f64>,
        rotations: PyReadonlyArray3<'py, f64>,
    ) -> PyResult<Placements<'py>> {
        let points = triples(py, &model_points, "model points")?;
        let matrices = rotation_list(py, &rotations)?;
        let placed = run_released(py, || self.search.place(&points, &matrices))?;
        let (_, translations, deltas) = placements(py, &placed)?;
        Ok((translations, deltas))
    }

    /// Up to `peaks` translations per rotation, each at least `min_separation`
    /// voxels from the better ones: (rotation_index (M,), translations (M, 3),
    /// delta_max (M,)), rotation by rotation, best peak first.
    #[pyo3(signature = (model_points, rotations, peaks=2, min_separation=3))]
    fn place_peaks<'py>(
        &self,
        py: Python<'py>,
        model_points: PyReadonlyArray2<'py, f64>,
        rotations: PyReadonlyArray3<'py, f64>,
        peaks: usize,
        min_separation: usize,
    ) -> PyResult<PeakPlacements<'py>> {
        let points = triples(py, &model_points, "model points")?;
        let matrices = rotation_list(py, &rotations)?;
        let placed = run_released(py, || {
            self.search
                .place_peaks(&points, &matrices, peaks, min_separation)
        })?;
        placements(py, &placed)
    }

    /// Grid origin (3,), resolution and shape (3,) of the scene grid.
    #[getter]
    fn grid(&self) -> ([f64; 3], f64, [usize; 3]) {
        let spec = self.search.spec();
        (spec.origin, spec.resolution, spec.shape)
    }
}

/// (rotation_index, translations, delta_max) of placed candidates.
type PeakPlacements<'py> = (
    Bound<'py, PyArray1<usize>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<f64>>,
);

fn placements<'py>(py: Python<'py>, placed: &[PlacedCandidate]) -> PyResult<PeakPlacements<'py>> {
    let indices: Vec<usize> = placed.iter().map(|p| p.rotation_index).collect();
    let translations: Vec<f64> = placed.iter().flat_map(|p| p.translation).collect();
    let deltas: Vec<f64> = placed.iter().map(|p| p.delta_max).collect();
    Ok((
        indices.into_pyarray(py),
        translations.into_pyarray(py).reshape([placed.len(), 3])?,
        deltas.into_pyarray(py),
    ))
}

/// A (K, 3, 3) array as rotation matrices.
fn rotation_list(
    py: Python<'_>,
    rotations: &PyReadonlyArray3<'_, f64>,
) -> PyResult<Vec<[[f64; 3]; 3]>> {
    let view = rotations.as_array();
    let shape = view.shape();
    if shape[1] != 3 || shape[2] != 3 {
        return Err(crate::errors::to_py_err(
            py,
            spectral_core::SpectralError::ShapeMismatch {
                what: "rotations",
                expected: "(K, 3, 3)".into(),
                got: format!("{shape:?}"),
            },
        ));
    }
    Ok((0..shape[0])
        .map(|k| std::array::from_fn(|i| std::array::from_fn(|j| view[[k, i, j]])))
        .collect())
}
