//! Errors of the ANCF core. Every fallible public function returns [`AncfError`].

use thiserror::Error;

/// Everything that can go wrong in building or solving a wire model.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum AncfError {
    /// A parameter lies outside its valid range.
    #[error("invalid parameter `{name}` = {value}: expected {expected}")]
    InvalidParameter {
        /// Dotted name of the parameter, e.g. `wire.tension`.
        name: String,
        /// The offending value, formatted.
        value: String,
        /// The valid range or form, in words.
        expected: String,
    },
    /// The model's topology is inconsistent (a link to a missing wire, an empty wire, ...).
    #[error("invalid model: {0}")]
    InvalidModel(String),
    /// Newton's method did not reach the tolerance.
    #[error("Newton iteration did not converge at t = {time} s (step {step}): residual {residual:.3e} after {iterations} iterations")]
    Divergence {
        /// Simulated time of the failed step, s.
        time: f64,
        /// Index of the failed step (0 for a static solve).
        step: usize,
        /// Scaled residual norm when the iteration stopped.
        residual: f64,
        /// Iterations performed.
        iterations: usize,
    },
    /// The iteration matrix could not be factorized.
    #[error("singular iteration matrix at t = {time} s (step {step}): {detail}")]
    SingularMatrix {
        /// Simulated time, s.
        time: f64,
        /// Step index.
        step: usize,
        /// Solver message.
        detail: String,
    },
    /// A large allocation failed: the machine has less memory than the model needs (the
    /// configuration's estimate was within its limit, but the memory is not available).
    /// Never reported as a singular matrix.
    #[error("out of memory: could not allocate {bytes} bytes for {what}")]
    OutOfMemory {
        /// What was being allocated, e.g. `the sparsity pattern`.
        what: String,
        /// Size of the failed request, bytes.
        bytes: usize,
    },
    /// A non-finite number appeared in the state or the residual.
    #[error("non-finite state at t = {time} s (step {step}): residual {residual}")]
    NonFinite {
        /// Simulated time, s.
        time: f64,
        /// Step index.
        step: usize,
        /// The residual norm (NaN or inf).
        residual: f64,
    },
    /// A failure that valid input cannot cause: an inconsistency inside the solver or the
    /// model (an element the contact search found but the model lacks, a buffer of the
    /// wrong length passed between the core's own parts, ...). It is a bug; the message
    /// says where it happened.
    #[error("internal error: {0}")]
    Internal(String),
}

impl AncfError {
    /// Shorthand for [`AncfError::InvalidParameter`].
    pub fn invalid(name: &str, value: impl std::fmt::Display, expected: &str) -> Self {
        AncfError::InvalidParameter {
            name: name.to_string(),
            value: value.to_string(),
            expected: expected.to_string(),
        }
    }

    /// Shorthand for [`AncfError::Internal`].
    pub fn internal(detail: impl std::fmt::Display) -> Self {
        AncfError::Internal(detail.to_string())
    }
}

/// `vec![value; len]` that reports allocation failure as [`AncfError::OutOfMemory`] instead
/// of aborting the process.
pub fn try_filled<T: Clone>(len: usize, value: T, what: &str) -> Result<Vec<T>> {
    let mut v = try_with_capacity(len, what)?;
    v.resize(len, value);
    Ok(v)
}

/// `Vec::with_capacity(len)` that reports allocation failure as [`AncfError::OutOfMemory`]
/// instead of aborting the process.
pub fn try_with_capacity<T>(len: usize, what: &str) -> Result<Vec<T>> {
    let mut v = Vec::new();
    v.try_reserve_exact(len)
        .map_err(|_| AncfError::OutOfMemory {
            what: what.to_string(),
            bytes: len.saturating_mul(std::mem::size_of::<T>()),
        })?;
    Ok(v)
}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, AncfError>;

impl From<crate::schema::Violation> for AncfError {
    fn from(v: crate::schema::Violation) -> Self {
        AncfError::InvalidParameter {
            name: v.name,
            value: v.value,
            expected: v.expected,
        }
    }
}
