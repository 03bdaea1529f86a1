//! Conversions shared by the binding modules.

use numpy::{PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use spectral_core::SpectralError;

use crate::errors::to_py_err;

/// Rows of an (N, 3) array as fixed-size triples.
pub fn triples(
    py: Python<'_>,
    array: &PyReadonlyArray2<'_, f64>,
    what: &'static str,
) -> PyResult<Vec<[f64; 3]>> {
    let shape = array.shape();
    if shape[1] != 3 {
        return Err(to_py_err(
            py,
            SpectralError::ShapeMismatch {
                what,
                expected: "(N, 3)".into(),
                got: format!("{shape:?}"),
            },
        ));
    }
    let view = array.as_array();
    Ok(view
        .rows()
        .into_iter()
        .map(|r| [r[0], r[1], r[2]])
        .collect())
}

/// As [`triples`] for an optional array (None stays None).
pub fn optional_triples(
    py: Python<'_>,
    array: Option<&PyReadonlyArray2<'_, f64>>,
    what: &'static str,
) -> PyResult<Option<Vec<[f64; 3]>>> {
    array.map(|a| triples(py, a, what)).transpose()
}
