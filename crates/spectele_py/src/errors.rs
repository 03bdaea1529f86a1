//! The one place where core errors become Python exceptions. The exception
//! classes live in `spectele.errors` (Python), so that they can inherit both
//! from `SpecteleError` and from the fitting builtin (`ValueError`, `MemoryError`).

use std::panic::{catch_unwind, AssertUnwindSafe};

use pyo3::prelude::*;
use spectral_core::SpectralError;

/// Name of the `spectele.errors` class for a core error.
fn class_name(error: &SpectralError) -> &'static str {
    match error {
        SpectralError::InvalidBandwidth { .. } => "BandwidthError",
        SpectralError::ShapeMismatch { .. } => "ShapeError",
        SpectralError::NonFinite { .. } => "NonFiniteError",
        SpectralError::Empty { .. } => "EmptyInputError",
        SpectralError::ZeroNormal { .. } => "NormalError",
        SpectralError::OutOfRange { .. } => "OutOfRangeError",
        SpectralError::NotRealFunction { .. } => "NotRealFunctionError",
        SpectralError::TooLarge { .. } => "TooLargeError",
    }
}

/// A Python exception of the class that matches `error`, carrying its message.
pub fn to_py_err(py: Python<'_>, error: SpectralError) -> PyErr {
    raise(py, class_name(&error), error.to_string())
}

fn raise(py: Python<'_>, class: &str, message: String) -> PyErr {
    match py
        .import("spectele.errors")
        .and_then(|module| module.getattr(class))
        .and_then(|cls| cls.call1((message.clone(),)))
    {
        Ok(instance) => PyErr::from_value(instance),
        Err(import_error) => import_error,
    }
}

/// An error of a core crate, with the `spectele.errors` class it maps to.
pub trait CoreError: std::fmt::Display {
    /// Name of the `spectele.errors` class.
    fn class(&self) -> &'static str;
    /// The crate's part of spectele, for the message of a caught panic.
    const PART: &'static str;
}

impl CoreError for SpectralError {
    fn class(&self) -> &'static str {
        class_name(self)
    }
    const PART: &'static str = "core";
}

impl CoreError for haptic_loop::HapticError {
    fn class(&self) -> &'static str {
        haptic_class_name(self)
    }
    const PART: &'static str = "haptic loop";
}

/// Runs `work` without the GIL, turning core errors into exceptions and any
/// panic into `SpecteleError` (a panic must never unwind into Python).
pub fn run_released<T, E, F>(py: Python<'_>, work: F) -> PyResult<T>
where
    F: FnOnce() -> Result<T, E> + Send,
    T: Send,
    E: CoreError + Send,
{
    let outcome = py.allow_threads(|| catch_unwind(AssertUnwindSafe(work)));
    match outcome {
        Ok(Ok(value)) => Ok(value),
        Ok(Err(error)) => Err(raise(py, error.class(), error.to_string())),
        Err(panic) => {
            let detail = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(raise(
                py,
                "SpecteleError",
                format!("internal error in spectele's {}: {detail}", E::PART),
            ))
        }
    }
}

/// Name of the `spectele.errors` class for a haptic-loop error.
fn haptic_class_name(error: &haptic_loop::HapticError) -> &'static str {
    use haptic_loop::HapticError as E;
    match error {
        E::ShapeMismatch { .. } => "ShapeError",
        E::NonFinite { .. } => "NonFiniteError",
        E::Empty { .. } => "EmptyInputError",
        E::OutOfRange { .. } => "OutOfRangeError",
        E::NotRigid { .. } => "NotRigidError",
        E::Config(_) => "ConfigError",
        E::Io { .. } => "DeviceError",
        E::State(_) => "LoopStateError",
    }
}

/// A Python exception of the class that matches a haptic-loop `error`.
pub fn haptic_to_py_err(py: Python<'_>, error: haptic_loop::HapticError) -> PyErr {
    raise(py, haptic_class_name(&error), error.to_string())
}
