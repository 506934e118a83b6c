//! # ancf
//!
//! Planar absolute-nodal-coordinate (ANCF) cable elements and the wire models of an
//! overhead contact line: tensioned wires, supports, spring-damper links (holders,
//! droppers), assembly into a fixed sparse pattern, and static and implicit dynamic
//! solvers on a reusable sparse LU factorization.
//!
//! Units are SI throughout; `x` runs along the track, `z` is vertical, positive up.

pub mod band;
pub use band::ldl as band_ldl;
pub use band::lu as banded;
pub mod catenary;
pub mod dynamics;
pub mod eigen;
pub mod element;
mod element_batch;
pub mod error;
pub mod irregularity;
pub mod model;
pub mod presets;
pub mod schema;
pub mod sparse;
pub mod statics;
mod substructure;
pub mod system;
pub mod wire_system;

pub use catenary::{Catenary, CatenaryBuildReport, CatenaryParams, WireSectionParams};
pub use dynamics::{AlphaParameters, AlphaStep, DynamicSettings, GeneralizedAlpha};
pub use element::{CableElement, CableSection};
pub use error::{AncfError, Result};
pub use irregularity::Irregularity;
pub use model::{
    rayleigh_coefficients, LinkSpec, LinkTop, Located, Model, WireEnd, WirePoint, WireSpec,
};
pub use presets::{TrolleyWire, TrolleyWireParams};
pub use sparse::{LuKind, SparseLu, SparsityPattern};
pub use statics::{solve_static, StaticReport, StaticSettings, StaticSolver};
pub use system::{DynamicSystem, SolverStats};
pub use wire_system::WireSystem;
