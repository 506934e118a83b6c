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

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, SamplingMode};
use panto::body_vibration::BodyVibrationSpec;
use panto::config::CaseConfig;
use panto::controller::ControlSpec;
use panto::simulation::{run_case, RunStats, Simulation};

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

/// One untimed-by-criterion run, split into preparation (`Simulation::new`: model,
/// static solves, integrator set-up) and time stepping.
struct Calibration {
    setup: f64,
    stepping: f64,
    simulated: f64,
    stats: RunStats,
    mean_force: f64,
    warnings: Vec<String>,
}

fn calibrate(cfg: &CaseConfig) -> Calibration {
    let t0 = Instant::now();
    let sim = Simulation::new(cfg).expect("paper case prepares");
    let setup = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let out = sim.run().expect("paper case runs");
    let stepping = t1.elapsed().as_secs_f64();
    let n = out.first.contact_force.len().max(1) as f64;
    Calibration {
        setup,
        stepping,
        simulated: out.time.last().copied().unwrap_or(0.0),
        stats: out.stats,
        mean_force: out.first.contact_force.iter().sum::<f64>() / n,
        warnings: out.warnings,
    }
}

/// Wall time and simulated time of every run criterion timed.
#[derive(Default)]
struct Runs {
    wall: Vec<f64>,
    simulated: f64,
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        xs[n / 2]
    } else {
        0.5 * (xs[n / 2 - 1] + xs[n / 2])
    }
}

fn main() {
    let mut c = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .configure_from_args();

    let cases = [
        ("control_none", paper_case(false)),
        ("vc", paper_case(true)),
        ("control_none_dt1e-4", with_dt(paper_case(false), 1e-4)),
        ("linearized", linearized(2e-4)),
        ("linearized_dt1e-4", linearized(1e-4)),
    ];
    let calibrations: Vec<Calibration> = cases.iter().map(|(_, cfg)| calibrate(cfg)).collect();
    let mut runs: Vec<Runs> = cases.iter().map(|_| Runs::default()).collect();

    {
        let mut g = c.benchmark_group("paper_case_300kmh");
        g.sampling_mode(SamplingMode::Flat);
        // Ten samples of exactly one run each: a target below 10 runs makes criterion's flat
        // sampling take one iteration per sample (it then warns that 10 samples do not fit
        // in the target time, which is expected here).
        let shortest = calibrations
            .iter()
            .map(|k| k.setup + k.stepping)
            .fold(f64::INFINITY, f64::min);
        g.measurement_time(Duration::from_secs_f64((8.0 * shortest).max(0.1)));
        for ((name, cfg), record) in cases.iter().zip(runs.iter_mut()) {
            g.bench_function(*name, |b| {
                b.iter_custom(|iters| {
                    let mut total = Duration::ZERO;
                    for _ in 0..iters {
                        let t0 = Instant::now();
                        let out = run_case(black_box(cfg)).expect("paper case runs");
                        let dt = t0.elapsed();
                        total += dt;
                        record.wall.push(dt.as_secs_f64());
                        record.simulated = out.time.last().copied().unwrap_or(0.0);
                        black_box(&out);
                    }
                    total
                })
            });
        }
        g.finish();
    }
    c.final_summary();

    eprintln!();
    eprintln!(
        "=== paper case at 300 km/h, 0.25 m elements, dt = 0.2 ms (cases *_dt1e-4: 0.1 ms) ==="
    );
    for (((name, _), cal), record) in cases.iter().zip(&calibrations).zip(&runs) {
        let wall = median(record.wall.clone());
        eprintln!("[{name}]");
        eprintln!(
            "  timed runs: {} (warm-up included), median wall {:.3} s for {:.3} s simulated: real-time factor {:.3}",
            record.wall.len(),
            wall,
            record.simulated,
            record.simulated / wall
        );
        eprintln!(
            "  one run split: setup (build + static solves) {:.3} s, time stepping {:.3} s; \
             real-time factor {:.3} overall, {:.3} for the stepping alone",
            cal.setup,
            cal.stepping,
            cal.simulated / (cal.setup + cal.stepping),
            cal.simulated / cal.stepping
        );
        let s = &cal.stats;
        eprintln!(
            "  solver stats: n_dofs {}, steps {}, Newton iterations {} ({:.3} per step, max {}), \
             residuals {}, Jacobians {}, numeric factorizations {} (static {}), \
             back-substitutions {}, symbolic analyses {}, static iterations {}",
            s.n_dofs,
            s.steps,
            s.newton_iterations,
            s.newton_iterations as f64 / s.steps.max(1) as f64,
            s.max_iterations_in_step,
            s.residual_evaluations,
            s.jacobian_evaluations,
            s.factorizations,
            s.static_factorizations,
            s.back_substitutions,
            s.symbolic_analyses,
            s.static_iterations
        );
        eprintln!(
            "  mean contact force {:.3} N; warnings {:?}",
            cal.mean_force, cal.warnings
        );
    }
}
