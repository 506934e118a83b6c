//! The integration tests of `ancf`, compiled into one test binary (one link instead of
//! one per file: each link of a release test binary costs a thin-LTO pass). Each module
//! is one former test file; run one of them with
//! `cargo test --release -p ancf --test integration <module>::`.

mod common;
mod test_band_ordering;
mod test_catenary;
mod test_eigen;
mod test_element;
mod test_holder_preload;
mod test_irregularity;
mod test_rayleigh;
mod test_solver_counters;
mod test_sparse;
mod test_wire_dynamics;
mod test_wire_statics;
