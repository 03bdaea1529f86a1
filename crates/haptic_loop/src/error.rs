//! The one error type of the haptic loop. Every fallible public function
//! returns it; the Python layer maps each variant to an exception in one place.

use thiserror::Error;

/// Everything that can go wrong in `haptic_loop`, with a message that names
/// what was wrong and what is accepted.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum HapticError {
    /// An array whose length or shape does not match what the function needs.
    #[error("{what} has the wrong shape: expected {expected}, got {got}")]
    ShapeMismatch {
        what: &'static str,
        expected: String,
        got: String,
    },

    /// NaN or infinite values where finite numbers are needed.
    #[error("{what} contains NaN or infinite values (at index {index}); only finite values are accepted")]
    NonFinite { what: &'static str, index: usize },

    /// An input that must hold at least one element is empty.
    #[error("{what} is empty; at least {min} {unit} needed")]
    Empty {
        what: &'static str,
        min: usize,
        unit: &'static str,
    },

    /// A value outside the range the function accepts.
    #[error("{what} must be {accepted}, got {got}")]
    OutOfRange {
        what: &'static str,
        accepted: String,
        got: String,
    },

    /// A 4x4 matrix that is not a rigid transform.
    #[error("{what} {index} is not a rigid transform (rotation orthonormal with determinant +1, last row 0 0 0 1): deviation {deviation:.3e}")]
    NotRigid {
        what: &'static str,
        index: usize,
        deviation: f64,
    },

    /// A configuration file or value that cannot be used.
    #[error("configuration error: {0}")]
    Config(String),

    /// An operating-system call that failed (files, sockets, shared memory).
    #[error("{what} failed: {message}")]
    Io { what: String, message: String },

    /// A request that needs the loop in another state (e.g. started twice).
    #[error("{0}")]
    State(String),
}

impl HapticError {
    /// An [`HapticError::Io`] from a `std::io::Error`.
    pub fn io(what: impl Into<String>, error: &std::io::Error) -> Self {
        HapticError::Io {
            what: what.into(),
            message: error.to_string(),
        }
    }
}

/// Result type of the haptic loop.
pub type Result<T> = std::result::Result<T, HapticError>;
