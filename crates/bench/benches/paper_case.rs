//! Benchmark of a whole paper case: the 2 × 50 m trolley wire (0.25 m elements) with the
//! paper's pantograph at 300 km/h, random-sine car-body vibration (3 mm, 0.5–16 Hz, seed 1),
//! default solver settings (dt = 0.2 ms), once without control and once with vibration
//! cancellation (`vc`); without control at issue 7's acceptance setting dt = 0.1 ms; and in
//! the linearized mode (`solver.linearized`) at 0.2 ms and 0.1 ms. Each iteration is one `panto::simulation::run_case`: model
//! build, static solves and 6 000 (12 000) time steps.
//!
//! `cargo bench -p pantors-bench --bench paper_case`
//!
//! After the benchmarks the real-time factor (simulated seconds per wall second) of the
//! timed runs and the solver counters of one run are printed on stderr.

use panto::body_vibration::BodyVibrationSpec;
use panto::config::CaseConfig;
use panto::controller::ControlSpec;
use pantors_bench::{bench_cases, criterion};

fn linearized(dt: f64) -> CaseConfig {
    let mut cfg = with_dt(paper_case(false), dt);
    cfg.solver.linearized = true;
    cfg
}

fn paper_case(vc: bool) -> CaseConfig {
    let mut cfg = CaseConfig::paper2013(300.0);
    cfg.body_vibration = BodyVibrationSpec::paper2013();
    if vc {
        cfg.control = ControlSpec::Vc {
            actuator_bandwidth_hz: None,
            saturation: None,
        };
    }
    cfg
}

/// `cfg` with the time step `dt`, s (issue 7's acceptance case uses 1e-4 s).
fn with_dt(mut cfg: CaseConfig, dt: f64) -> CaseConfig {
    cfg.solver.dt = dt;
    cfg
}

fn main() {
    let mut c = criterion();

    let cases = [
        ("control_none", paper_case(false)),
        ("vc", paper_case(true)),
        ("control_none_dt1e-4", with_dt(paper_case(false), 1e-4)),
        ("linearized", linearized(2e-4)),
        ("linearized_dt1e-4", linearized(1e-4)),
    ];
    bench_cases(
        &mut c,
        "paper_case_300kmh",
        "paper case at 300 km/h, 0.25 m elements, dt = 0.2 ms (cases *_dt1e-4: 0.1 ms)",
        &cases,
    );
    c.final_summary();
}
