//! Benchmark of the EN 50318 reference catenary (the preset `en50318`: 10 × 60 m, messenger
//! and contact wire with droppers, 0.5 m elements, the two-mass reference pantograph) at
//! 300 km/h, 400 m (4.8 s simulated), dt = 0.2 ms: the nonlinear mode and the linearized
//! mode (`solver.linearized`). Each iteration is one `panto::simulation::run_case`.
//!
//! `cargo bench -p pantors-bench --bench en50318`
//!
//! After the benchmarks the real-time factor of the timed runs and the solver counters of
//! one run are printed on stderr.

use panto::config::CaseConfig;
use pantors_bench::{bench_cases, criterion};

fn en50318(linearized: bool) -> CaseConfig {
    let mut cfg = CaseConfig::preset("en50318").expect("the en50318 preset parses");
    cfg.speed_kmh = 300.0;
    cfg.solver.linearized = linearized;
    cfg
}

fn main() {
    let mut c = criterion();
    let cases = [("nonlinear", en50318(false)), ("linearized", en50318(true))];
    bench_cases(
        &mut c,
        "en50318_300kmh",
        "EN 50318 catenary at 300 km/h, 0.5 m elements, dt = 0.2 ms, 4.8 s simulated",
        &cases,
    );
    c.final_summary();
}
