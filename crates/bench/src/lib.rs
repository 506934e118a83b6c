//! Criterion benchmarks of the pantors cores; the benchmarks are in `benches/`:
//!
//! - `cargo bench -p pantors-bench --bench ancf_core`: the ANCF element kernel, the wire
//!   assembly and the two LU paths of `ancf::sparse::SparseLu`;
//! - `cargo bench -p pantors-bench --bench paper_case`: whole runs of the paper case in the
//!   nonlinear and the linearized mode.
//!
//! This library is empty; it exists so that the benchmarks' dependency (criterion) is not
//! a dev-dependency of the core crates and stays out of their test build.
