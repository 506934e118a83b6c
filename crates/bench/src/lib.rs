//! Criterion benchmarks of the pantors cores; the benchmarks are in `benches/`:
//!
//! - `cargo bench -p pantors-bench --bench ancf_core`: the ANCF element kernel, the wire
//!   assembly and the two LU paths of `ancf::sparse::SparseLu`;
//! - `cargo bench -p pantors-bench --bench paper_case`: whole runs of the paper case in the
//!   nonlinear and the linearized mode;
//! - `cargo bench -p pantors-bench --bench en50318`: whole runs of the EN 50318 reference
//!   catenary (preset `en50318`) at 300 km/h in both modes.
//!
//! The library holds what the whole-case benchmarks share ([`bench_cases`]); it exists also
//! so that the benchmarks' dependency (criterion) is not a dev-dependency of the core crates
//! and stays out of their test build.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, SamplingMode};
use panto::config::CaseConfig;
use panto::simulation::{run_case, RunStats, Simulation};

/// One untimed-by-criterion run, split into preparation (`Simulation::new`: model,
/// static solves, integrator set-up) and time stepping.
pub struct Calibration {
    /// Wall time of `Simulation::new`, s.
    pub setup: f64,
    /// Wall time of the time stepping, s.
    pub stepping: f64,
    /// Simulated time, s.
    pub simulated: f64,
    /// The solver counters.
    pub stats: RunStats,
    /// Mean contact force of the first pantograph, N.
    pub mean_force: f64,
    /// The run's warnings.
    pub warnings: Vec<String>,
}

/// Runs `cfg` once, timing the preparation and the stepping apart.
pub fn calibrate(cfg: &CaseConfig) -> Calibration {
    let t0 = Instant::now();
    let sim = Simulation::new(cfg).expect("case prepares");
    let setup = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let out = sim.run().expect("case runs");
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

/// The median (NaN for no values).
pub fn median(mut xs: Vec<f64>) -> f64 {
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

/// The criterion settings of the whole-case benchmarks: ten samples, a short warm-up, the
/// command line's options on top.
pub fn criterion() -> Criterion {
    Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .configure_from_args()
}

/// Benchmarks each of `cases` (name, configuration) as whole runs of
/// `panto::simulation::run_case` in the criterion group `group`, ten samples of one run
/// each, then prints under `title` the real-time factor of the timed runs and the solver
/// counters of one calibration run (split into set-up and time stepping).
pub fn bench_cases(c: &mut Criterion, group: &str, title: &str, cases: &[(&str, CaseConfig)]) {
    let calibrations: Vec<Calibration> = cases.iter().map(|(_, cfg)| calibrate(cfg)).collect();
    let mut runs: Vec<Runs> = cases.iter().map(|_| Runs::default()).collect();

    {
        let mut g = c.benchmark_group(group);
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
                        let out = run_case(black_box(cfg)).expect("case runs");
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

    eprintln!();
    eprintln!("=== {title} ===");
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
