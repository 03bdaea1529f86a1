//! The one error type of the spectral core. Every fallible public function
//! returns it; the Python layer maps each variant to an exception in one place.

use thiserror::Error;

/// Everything that can go wrong in `spectral_core`, with a message that names
/// what was wrong and what is accepted.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SpectralError {
    /// A bandwidth that is not a power of two in the supported range.
    #[error("bandwidth must be a power of two between {min} and {max}, got {got}")]
    InvalidBandwidth { got: usize, min: usize, max: usize },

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
    #[error("{what} is empty; at least one {unit} is needed")]
    Empty {
        what: &'static str,
        unit: &'static str,
    },

    /// A normal vector that cannot be turned into a direction.
    #[error(
        "normal {index} has length {length:.3e}; normals must be non-zero (they are normalised)"
    )]
    ZeroNormal { index: usize, length: f64 },

    /// A value outside the range the function accepts.
    #[error("{what} must be {accepted}, got {got}")]
    OutOfRange {
        what: &'static str,
        accepted: String,
        got: String,
    },

    /// Harmonic coefficients that do not describe a real-valued function.
    #[error("coefficients do not describe a real function: f_l^-m must equal (-1)^m conj(f_l^m), but at l={l}, m={m} they differ by {deviation:.3e}")]
    NotRealFunction { l: usize, m: i64, deviation: f64 },

    /// A request whose working memory would exceed what the machine has.
    #[error("{what} would need {needed_bytes} bytes of memory, more than the {limit_bytes} bytes available; use a coarser resolution or a smaller extent")]
    TooLarge {
        what: &'static str,
        needed_bytes: u64,
        limit_bytes: u64,
    },
}

/// Result type of the spectral core.
pub type Result<T> = std::result::Result<T, SpectralError>;
