//! Bindings of the S^2 / SO(3) part of `spectral_core`: convert in, call
//! (without the GIL), convert out, map errors.

use numpy::{
    Complex64, IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1,
    PyReadonlyArray2, PyReadonlyArray3, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use spectral_core::so3_correlation::so3_correlation as core_so3_correlation;
use spectral_core::so3_correlation::So3Grid;
use spectral_core::so3_peaks::{rotation_peaks as core_rotation_peaks, PeakOptions};
use spectral_core::{egi as core_egi, sht, wigner, SpectralError};

use crate::convert::triples;
use crate::errors::{run_released, to_py_err};

fn square_grid(py: Python<'_>, grid: &PyReadonlyArray2<'_, f64>) -> PyResult<(usize, Vec<f64>)> {
    let shape = grid.shape();
    if shape[0] != shape[1] || shape[0] % 2 != 0 {
        return Err(to_py_err(
            py,
            SpectralError::ShapeMismatch {
                what: "grid",
                expected: "(2B, 2B) for a power-of-two bandwidth B".into(),
                got: format!("{shape:?}"),
            },
        ));
    }
    Ok((shape[0] / 2, grid.as_array().iter().copied().collect()))
}

#[pyfunction]
pub fn sh_coefficients<'py>(
    py: Python<'py>,
    grid: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<Complex64>>> {
    let (bandwidth, values) = square_grid(py, &grid)?;
    let coefficients = run_released(py, || sht::forward(&values, bandwidth))?;
    Ok(coefficients.into_pyarray(py))
}

#[pyfunction]
pub fn sh_synthesis<'py>(
    py: Python<'py>,
    coefficients: PyReadonlyArray1<'py, Complex64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let c = coefficients.as_array().to_vec();
    let grid = run_released(py, || sht::inverse(&c))?;
    let n = (grid.len() as f64).sqrt() as usize;
    grid.into_pyarray(py).reshape([n, n])
}

#[pyfunction]
pub fn so3_correlation<'py>(
    py: Python<'py>,
    f_lm: PyReadonlyArray1<'py, Complex64>,
    g_lm: PyReadonlyArray1<'py, Complex64>,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let (f, g) = (f_lm.as_array().to_vec(), g_lm.as_array().to_vec());
    let grid = run_released(py, || core_so3_correlation(&f, &g))?;
    let n = grid.side();
    grid.values.into_pyarray(py).reshape([n, n, n])
}

#[pyfunction]
pub fn wigner_d<'py>(py: Python<'py>, l: usize, beta: f64) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let matrix = run_released(py, || wigner::wigner_d_matrix(l, beta))?;
    matrix.into_pyarray(py).reshape([2 * l + 1, 2 * l + 1])
}

#[pyfunction]
pub fn egi<'py>(
    py: Python<'py>,
    normals: PyReadonlyArray2<'py, f64>,
    bandwidth: usize,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let normals = triples(py, &normals, "normals")?;
    let grid = run_released(py, || core_egi::egi(&normals, bandwidth))?;
    grid.into_pyarray(py)
        .reshape([2 * bandwidth, 2 * bandwidth])
}

/// (occupancy (2B, 2B), cell_start (4B^2 + 1,), point_indices (N,)).
type BegiArrays<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i64>>,
);

#[pyfunction]
pub fn begi<'py>(
    py: Python<'py>,
    normals: PyReadonlyArray2<'py, f64>,
    bandwidth: usize,
) -> PyResult<BegiArrays<'py>> {
    let normals = triples(py, &normals, "normals")?;
    let map = run_released(py, || core_egi::begi(&normals, bandwidth))?;
    let to_i64 = |v: Vec<usize>| v.into_iter().map(|x| x as i64).collect::<Vec<i64>>();
    Ok((
        map.occupancy
            .into_pyarray(py)
            .reshape([2 * bandwidth, 2 * bandwidth])?,
        to_i64(map.cell_start).into_pyarray(py),
        to_i64(map.point_indices).into_pyarray(py),
    ))
}

/// (rotations (K, 3, 3), euler (K, 3), values (K,), indices (K, 3)).
type PeakArrays<'py> = (
    Bound<'py, PyArray3<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray2<i64>>,
);

#[pyfunction]
#[pyo3(signature = (correlation, threshold, max_peaks, min_separation, refine))]
pub fn rotation_peaks<'py>(
    py: Python<'py>,
    correlation: PyReadonlyArray3<'py, f64>,
    threshold: f64,
    max_peaks: usize,
    min_separation: f64,
    refine: bool,
) -> PyResult<PeakArrays<'py>> {
    let shape = correlation.shape();
    let n = shape[0];
    if shape[1] != n || shape[2] != n || n % 2 != 0 {
        return Err(to_py_err(
            py,
            SpectralError::ShapeMismatch {
                what: "correlation",
                expected: "(2B, 2B, 2B) for a power-of-two bandwidth B".into(),
                got: format!("{shape:?}"),
            },
        ));
    }
    spectral_core::s2_grid::validate_bandwidth(n / 2).map_err(|e| to_py_err(py, e))?;
    let grid = So3Grid {
        bandwidth: n / 2,
        values: correlation.as_array().iter().copied().collect(),
    };
    let options = PeakOptions {
        threshold,
        max_peaks,
        min_separation,
        refine,
    };
    let peaks = run_released(py, || core_rotation_peaks(&grid, &options))?;
    let k = peaks.len();
    let rotations: Vec<f64> = peaks
        .iter()
        .flat_map(|p| p.rotation.iter().flatten().copied().collect::<Vec<_>>())
        .collect();
    let euler: Vec<f64> = peaks
        .iter()
        .flat_map(|p| [p.alpha, p.beta, p.gamma])
        .collect();
    let values: Vec<f64> = peaks.iter().map(|p| p.value).collect();
    let indices: Vec<i64> = peaks
        .iter()
        .flat_map(|p| p.index.map(|i| i as i64))
        .collect();
    Ok((
        rotations.into_pyarray(py).reshape([k, 3, 3])?,
        euler.into_pyarray(py).reshape([k, 3])?,
        values.into_pyarray(py),
        indices.into_pyarray(py).reshape([k, 3])?,
    ))
}

#[pyfunction]
pub fn wigner_d_grid<'py>(
    py: Python<'py>,
    l: usize,
    bandwidth: usize,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let values = run_released(py, || {
        let table = wigner::table(bandwidth)?;
        if l >= bandwidth {
            return Err(SpectralError::OutOfRange {
                what: "degree l",
                accepted: format!("below the bandwidth ({bandwidth})"),
                got: l.to_string(),
            });
        }
        let li = l as i64;
        let n = 2 * bandwidth;
        let mut values = Vec::with_capacity(n * (2 * l + 1) * (2 * l + 1));
        for j in 0..n {
            for m in -li..=li {
                for mp in -li..=li {
                    values.push(table.value(l, m, mp, j));
                }
            }
        }
        Ok(values)
    })?;
    values
        .into_pyarray(py)
        .reshape([2 * bandwidth, 2 * l + 1, 2 * l + 1])
}
