//! Errors of the pantograph crate. Every fallible public function of `panto` returns
//! [`PantoError`].

use thiserror::Error;

/// Everything that can go wrong in building the pantograph, the body excitation, the
/// controller or the coupled model.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PantoError {
    /// A parameter lies outside its valid range. `name` is the dotted path of the
    /// parameter as a user writes it, e.g. `pantograph.masses[1]` or
    /// `body_vibration.f_max`.
    #[error("invalid parameter `{name}` = {value}: expected {expected}")]
    InvalidParameter {
        /// Dotted name of the parameter, e.g. `pantograph.masses[1]`.
        name: String,
        /// The offending value, formatted.
        value: String,
        /// The valid range or form, in words.
        expected: String,
    },
    /// A numerical operation failed on valid-looking input (a singular matrix in a
    /// discretisation, an eigenvalue iteration that did not converge, ...).
    #[error("numerical failure in {context}: {detail}")]
    Numerical {
        /// Where it happened, e.g. `control.a (Tustin discretisation)`.
        context: String,
        /// What happened.
        detail: String,
    },
    /// A failure that valid input cannot cause (a bug): an inconsistency between the
    /// core's own parts, e.g. a contact element that the search found but the model lacks.
    #[error("internal error: {0}")]
    Internal(String),
    /// The run was interrupted (Ctrl-C) after `steps` time steps.
    #[error("interrupted after {steps} time steps")]
    Interrupted {
        /// Time steps done.
        steps: usize,
    },
    /// An error of the wire core.
    #[error("wire model: {0}")]
    Wire(#[from] ancf::AncfError),
}

impl PantoError {
    /// Shorthand for [`PantoError::InvalidParameter`].
    pub fn invalid(name: &str, value: impl std::fmt::Display, expected: &str) -> Self {
        PantoError::InvalidParameter {
            name: name.to_string(),
            value: value.to_string(),
            expected: expected.to_string(),
        }
    }

    /// Shorthand for [`PantoError::Numerical`].
    pub fn numerical(context: &str, detail: impl std::fmt::Display) -> Self {
        PantoError::Numerical {
            context: context.to_string(),
            detail: detail.to_string(),
        }
    }

    /// Shorthand for [`PantoError::Internal`].
    pub fn internal(detail: impl std::fmt::Display) -> Self {
        PantoError::Internal(detail.to_string())
    }

    /// Whether this is an internal failure (a bug), from either crate.
    pub fn is_internal(&self) -> bool {
        matches!(
            self,
            PantoError::Internal(_) | PantoError::Wire(ancf::AncfError::Internal(_))
        )
    }
}

/// Result alias of the crate's own modules.
pub type PantoResult<T> = std::result::Result<T, PantoError>;

impl From<ancf::schema::Violation> for PantoError {
    fn from(v: ancf::schema::Violation) -> Self {
        PantoError::InvalidParameter {
            name: v.name,
            value: v.value,
            expected: v.expected,
        }
    }
}
