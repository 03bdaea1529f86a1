//! `spectele._core`: the native module of the spectele Python package. Each
//! file mirrors one part of the core; the public, documented API is the
//! Python package (`spectele.spectral`), which validates and wraps these.

use pyo3::prelude::*;

mod cloud;
mod convert;
mod errors;
mod grasp;
mod haptic;
mod overhang;
mod pose;
mod pose_regions;
mod spectral;
mod translation;
mod unobserved;
mod visibility;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(spectral::sh_coefficients, m)?)?;
    m.add_function(wrap_pyfunction!(spectral::sh_synthesis, m)?)?;
    m.add_function(wrap_pyfunction!(spectral::so3_correlation, m)?)?;
    m.add_function(wrap_pyfunction!(spectral::wigner_d, m)?)?;
    m.add_function(wrap_pyfunction!(spectral::wigner_d_grid, m)?)?;
    m.add_function(wrap_pyfunction!(spectral::egi, m)?)?;
    m.add_function(wrap_pyfunction!(spectral::begi, m)?)?;
    m.add_function(wrap_pyfunction!(spectral::rotation_peaks, m)?)?;
    m.add_function(wrap_pyfunction!(translation::voxel_grid_covering, m)?)?;
    m.add_function(wrap_pyfunction!(translation::voxelize, m)?)?;
    m.add_function(wrap_pyfunction!(translation::phase_correlation, m)?)?;
    m.add_class::<translation::PhaseCorrelator>()?;
    m.add_class::<translation::TranslationSearch>()?;
    m.add_function(wrap_pyfunction!(cloud::nearest_distances, m)?)?;
    m.add_function(wrap_pyfunction!(cloud::surface_distances, m)?)?;
    m.add_function(wrap_pyfunction!(cloud::estimate_normals, m)?)?;
    m.add_function(wrap_pyfunction!(cloud::voxel_downsample, m)?)?;
    m.add_class::<pose::SceneIndex>()?;
    m.add_class::<overhang::ModelSurface>()?;
    m.add_class::<visibility::DepthMaps>()?;
    m.add_function(wrap_pyfunction!(unobserved::unobserved_points, m)?)?;
    m.add_function(wrap_pyfunction!(pose_regions::regional_candidates, m)?)?;
    m.add_class::<haptic::GraspIndex>()?;
    m.add_class::<haptic::HapticController>()?;
    m.add_class::<haptic::HapticLoop>()?;
    m.add_function(wrap_pyfunction!(grasp::plan_grasps, m)?)?;
    m.add_function(wrap_pyfunction!(grasp::check_grasp, m)?)?;
    Ok(())
}
