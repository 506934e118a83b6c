//! The integration tests of `panto`, compiled into one test binary (one link instead of
//! one per file: each link of a release test binary costs a thin-LTO pass). Each module
//! is one former test file; run one of them with
//! `cargo test --release -p panto --test integration <module>::`.

mod test_body_vibration;
mod test_controller;
mod test_coupled;
mod test_linearized;
mod test_modal;
mod test_pantograph;
mod test_schema;
mod test_solver_reporting;
mod test_transfer;
