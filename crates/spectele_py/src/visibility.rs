//! Binding of the cameras' depth maps (which points of a posed model they could see).

use numpy::{IntoPyArray, PyArray1, PyReadonlyArray2, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;
use spectral_core::visibility::{Camera, DepthMaps as CoreDepthMaps};
use spectral_core::SpectralError;

use crate::convert::{optional_triples, triples};
use crate::errors::{run_released, to_py_err};

/// Per-camera depth maps of a scene cloud, with pixels of `pixel` radians.
#[pyclass(name = "DepthMaps", module = "spectele._core", frozen)]
pub struct DepthMaps {
    pub(crate) inner: CoreDepthMaps,
}

#[pymethods]
impl DepthMaps {
    /// `cameras` are poses (V, 4, 4) `T_world_camera` of optical frames whose
    /// field of view has the tangents `tan_half_fov` (horizontal, vertical),
    /// or positions (V, 3) that see all around. With `stereo_baseline` > 0
    /// each pose is a stereo camera whose second view sits that far along
    /// its x axis (a point is seen when both views see it). With `crop_band`
    /// `(lo, hi)`, the scan kept no point at world heights (z) in `[lo, hi)`
    /// (from the table top up): no posed model point there is visible, and
    /// every point below it, in the table, is. With `backdrop_points` (what
    /// the cameras saw that the scene leaves out, such as the cropped table)
    /// a pixel with no return hides what lies along its ray, except the
    /// pixels of `removed_points` (left out of the scene on purpose), which
    /// see through (the core's `DepthMaps::with_backdrop`).
    #[new]
    #[pyo3(signature = (scene_points, cameras, pixel, tan_half_fov, stereo_baseline = 0.0, crop_band = None, backdrop_points = None, removed_points = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        scene_points: PyReadonlyArray2<'_, f64>,
        cameras: PyReadonlyArrayDyn<'_, f64>,
        pixel: f64,
        tan_half_fov: (f64, f64),
        stereo_baseline: f64,
        crop_band: Option<(f64, f64)>,
        backdrop_points: Option<PyReadonlyArray2<'_, f64>>,
        removed_points: Option<PyReadonlyArray2<'_, f64>>,
    ) -> PyResult<Self> {
        let points = triples(py, &scene_points, "scene points")?;
        let backdrop = optional_triples(py, backdrop_points.as_ref(), "backdrop points")?;
        let removed =
            optional_triples(py, removed_points.as_ref(), "removed points")?.unwrap_or_default();
        let cameras = camera_list(
            py,
            &cameras,
            [tan_half_fov.0, tan_half_fov.1],
            stereo_baseline,
        )?;
        let inner = run_released(py, || {
            let mut maps = CoreDepthMaps::new(&points, &cameras, pixel)?;
            if let Some(backdrop) = &backdrop {
                maps = maps.with_backdrop(backdrop, &removed)?;
            }
            match crop_band {
                Some((lo, hi)) => maps.with_crop_band(lo, hi),
                None => Ok(maps),
            }
        })?;
        Ok(Self { inner })
    }

    /// Which of the posed model's points (world frame, unit normals) some
    /// camera could see; `tolerance` is the depth slack (m).
    fn visible<'py>(
        &self,
        py: Python<'py>,
        points: PyReadonlyArray2<'py, f64>,
        normals: PyReadonlyArray2<'py, f64>,
        tolerance: f64,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let p = triples(py, &points, "points")?;
        let n = triples(py, &normals, "normals")?;
        if p.len() != n.len() {
            return Err(to_py_err(
                py,
                SpectralError::ShapeMismatch {
                    what: "normals",
                    expected: format!("one per point ({})", p.len()),
                    got: format!("{} normals", n.len()),
                },
            ));
        }
        let mask = run_released(py, || {
            Ok::<_, SpectralError>(self.inner.visible(&p, &n, tolerance))
        })?;
        Ok(mask.into_pyarray(py))
    }
}

fn camera_list(
    py: Python<'_>,
    cameras: &PyReadonlyArrayDyn<'_, f64>,
    tan_half_fov: [f64; 2],
    stereo_baseline: f64,
) -> PyResult<Vec<Camera>> {
    if !(stereo_baseline.is_finite() && stereo_baseline >= 0.0) {
        return Err(to_py_err(
            py,
            SpectralError::OutOfRange {
                what: "stereo_baseline",
                accepted: "a finite length >= 0 (m; 0: single-view cameras)".into(),
                got: stereo_baseline.to_string(),
            },
        ));
    }
    let view = cameras.as_array();
    let shape = cameras.shape();
    let ok = match shape.len() {
        3 => shape[1] == 4 && shape[2] == 4,
        2 => shape[1] == 3,
        _ => false,
    };
    if !ok {
        return Err(to_py_err(
            py,
            SpectralError::ShapeMismatch {
                what: "cameras",
                expected: "poses (V, 4, 4) or positions (V, 3)".into(),
                got: format!("{shape:?}"),
            },
        ));
    }
    if let Some(index) = view.iter().position(|v| !v.is_finite()) {
        return Err(to_py_err(
            py,
            SpectralError::NonFinite {
                what: "cameras",
                index,
            },
        ));
    }
    Ok((0..shape[0])
        .map(|k| {
            if shape.len() == 2 {
                Camera::Position(std::array::from_fn(|a| view[[k, a]]))
            } else {
                let rotation = std::array::from_fn(|i| std::array::from_fn(|j| view[[k, i, j]]));
                let origin = std::array::from_fn(|i| view[[k, i, 3]]);
                if stereo_baseline > 0.0 {
                    Camera::Stereo {
                        rotation,
                        origin,
                        tan_half_fov,
                        baseline: stereo_baseline,
                    }
                } else {
                    Camera::Pose {
                        rotation,
                        origin,
                        tan_half_fov,
                    }
                }
            }
        })
        .collect())
}
