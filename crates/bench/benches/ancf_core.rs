//! Benchmarks of the ANCF core on the paper's wire (2 spans × 50 m, 0.25 m elements,
//! 10 holders per span): one element's internal force and Jacobian, the assembly of the
//! wire's residual and Jacobian, the numeric LU refactorization and solve on the
//! iteration matrix, one static solve, and generalized-α steps.
//!
//! `cargo bench -p pantors-bench --bench ancf_core`
//!
//! The group `lu_band_vs_faer` compares the two paths of `SparseLu` (the bordered banded
//! LU and faer's pivoting simplicial LU, forced with `SparseLu::new_faer`) on the paper-case
//! coupled pattern: the wire plus 3 pantograph DOFs coupled to every wire coordinate
//! (n = 1607), as built by `panto::coupled`:
//! `cargo bench -p pantors-bench --bench ancf_core -- lu_band_vs_faer`.
//!
//! After the benchmarks a short report (on stderr) shows that the symbolic LU analysis is
//! done once and reused by every numeric factorization, and compares the time of
//! `SparseLu::new` (symbolic analysis) with one `SparseLu::factorize` (numeric only).

use std::hint::black_box;
use std::time::{Duration, Instant};

use ancf::element::{Mat8, Vec8};
use ancf::sparse::{LuKind, LuStats};
use ancf::{
    solve_static, CableElement, DynamicSettings, DynamicSystem, GeneralizedAlpha, SolverStats,
    SparseLu, SparsityPattern, StaticSettings, TrolleyWireParams, WireSystem,
};
use criterion::Criterion;

/// `(β', γ')` of the iteration matrix `β'·M + γ'·C + K` for `settings`.
fn iteration_coefficients(settings: &DynamicSettings) -> (f64, f64) {
    ancf::AlphaParameters::new(settings.rho_inf).iteration_coefficients(settings.dt)
}

/// Zeroes the rows and columns of the fixed coordinates and puts 1 on their diagonal, as
/// the solvers do before factorizing.
fn apply_fixed(pattern: &SparsityPattern, fixed: &[usize], values: &mut [f64]) {
    let mut is_fixed = vec![false; pattern.n()];
    for &j in fixed {
        is_fixed[j] = true;
    }
    let col_ptr = pattern.col_ptr();
    let row_idx = pattern.row_idx();
    for col in 0..pattern.n() {
        for k in col_ptr[col]..col_ptr[col + 1] {
            if is_fixed[col] || is_fixed[row_idx[k]] {
                values[k] = 0.0;
            }
        }
    }
    for &j in fixed {
        let k = pattern.find(j, j).expect("diagonal entry in the pattern");
        values[k] = 1.0;
    }
}

/// The paper's wire, its straight initial state and its static state.
struct Fixture {
    system: WireSystem,
    q_initial: Vec<f64>,
    q_static: Vec<f64>,
    zero: Vec<f64>,
    /// A vertical velocity field (a half-sine bump of 0.1 m/s over the first span) used to
    /// exercise the damping terms and to give the dynamic steps some work.
    v_disturbed: Vec<f64>,
    settings: DynamicSettings,
    /// `β'·M + γ'·C + K` at the static state, with the fixed coordinates filtered.
    iteration_matrix: Vec<f64>,
    rhs: Vec<f64>,
}

impl Fixture {
    fn new() -> Self {
        let wire = TrolleyWireParams::default()
            .build()
            .expect("paper wire builds");
        let mut system = WireSystem::new(wire.model).expect("wire system builds");
        let n = system.n_dofs();
        let q_initial = system.model.initial_coordinates().to_vec();
        let mut q_static = q_initial.clone();
        solve_static(&mut system, &mut q_static, &StaticSettings::default())
            .expect("static solve converges");
        let zero = vec![0.0; n];

        // Vertical DOFs are at 4·node + 1; x of the node is q[4·node].
        let mut v_disturbed = zero.clone();
        for node in 0..n / 4 {
            let x = q_static[4 * node];
            if (0.0..=50.0).contains(&x) {
                v_disturbed[4 * node + 1] = 0.1 * (std::f64::consts::PI * x / 50.0).sin();
            }
        }
        for &j in system.fixed_dofs() {
            v_disturbed[j] = 0.0;
        }

        let settings = DynamicSettings::default();
        let (beta_p, gamma_p) = iteration_coefficients(&settings);
        let mut iteration_matrix: Vec<f64> =
            system.mass_values().iter().map(|m| beta_p * m).collect();
        system
            .add_force_jacobian(
                0.0,
                &q_static,
                &v_disturbed,
                1.0,
                gamma_p,
                &mut iteration_matrix,
            )
            .expect("Jacobian assembles");
        apply_fixed(system.pattern(), system.fixed_dofs(), &mut iteration_matrix);
        let mut rhs = vec![0.0; n];
        system
            .force(0.0, &q_static, &v_disturbed, &mut rhs)
            .expect("force evaluates");
        for &j in system.fixed_dofs() {
            rhs[j] = 0.0;
        }
        Self {
            system,
            q_initial,
            q_static,
            zero,
            v_disturbed,
            settings,
            iteration_matrix,
            rhs,
        }
    }
}

fn bench_element(c: &mut Criterion) {
    let params = TrolleyWireParams::default();
    let section = params.section();
    let strain0 = params.tension / section.axial_stiffness;
    let el = CableElement::new(params.element_length / (1.0 + strain0)).expect("element");
    // A stretched (axial strain ≈ 2e-3) element bent into an arc of radius ≈ 12.5 m, moving.
    let s = 1.0 + 1.0e-3;
    let (t1, t2) = (0.01_f64, -0.01_f64);
    let e = Vec8::from_column_slice(&[
        0.0,
        0.0,
        s * t1.cos(),
        s * t1.sin(),
        0.25 * s,
        0.0,
        s * t2.cos(),
        s * t2.sin(),
    ]);
    let ed = Vec8::from_column_slice(&[0.0, 0.05, 0.0, 0.01, 0.0, -0.03, 0.0, 0.02]);
    let mut f = Vec8::zeros();
    let mut k = Mat8::zeros();
    let mut cm = Mat8::zeros();

    let mut g = c.benchmark_group("element");
    g.bench_function("internal_force", |b| {
        b.iter(|| {
            el.internal_force(&section, black_box(&e), black_box(&ed), &mut f);
            black_box(&f);
        })
    });
    g.bench_function("internal_force_jacobian", |b| {
        b.iter(|| {
            el.internal_force_jacobian(
                &section,
                black_box(&e),
                black_box(&ed),
                &mut f,
                &mut k,
                &mut cm,
            );
            black_box((&f, &k, &cm));
        })
    });
    g.finish();
}

fn bench_assembly(c: &mut Criterion, fx: &mut Fixture) {
    let n = fx.system.n_dofs();
    let nnz = fx.system.pattern().nnz();
    let (_, gamma_p) = iteration_coefficients(&fx.settings);
    let mut f = vec![0.0; n];
    let mut values = vec![0.0; nnz];
    let mut g = c.benchmark_group("wire_assembly");
    g.bench_function("force", |b| {
        b.iter(|| {
            fx.system
                .force(
                    0.0,
                    black_box(&fx.q_static),
                    black_box(&fx.v_disturbed),
                    &mut f,
                )
                .expect("force");
            black_box(&f);
        })
    });
    g.bench_function("add_force_jacobian", |b| {
        b.iter(|| {
            values.fill(0.0);
            fx.system
                .add_force_jacobian(
                    0.0,
                    black_box(&fx.q_static),
                    black_box(&fx.v_disturbed),
                    1.0,
                    gamma_p,
                    &mut values,
                )
                .expect("jacobian");
            black_box(&values);
        })
    });
    g.finish();
}

fn bench_lu(c: &mut Criterion, fx: &Fixture) -> LuStats {
    let mut lu = SparseLu::new(fx.system.pattern()).expect("symbolic analysis");
    lu.factorize(&fx.iteration_matrix).expect("factorization");
    let mut x = fx.rhs.clone();
    let mut g = c.benchmark_group("sparse_lu");
    g.bench_function("factorize", |b| {
        b.iter(|| {
            lu.factorize(black_box(&fx.iteration_matrix))
                .expect("factorization");
        })
    });
    g.bench_function("solve_in_place", |b| {
        b.iter(|| {
            x.copy_from_slice(&fx.rhs);
            lu.solve_in_place(black_box(&mut x)).expect("solve");
        })
    });
    g.finish();
    lu.stats()
}

/// The paper-case coupled iteration matrix: the wire's iteration matrix plus 3 pantograph
/// masses (5, 10, 15 kg; springs 1e4 N/m) whose rows and columns couple to every wire
/// coordinate (the pattern of `panto::coupled`), with a contact stiffness 5e4 N/m on the
/// vertical coordinates of one element at mid-span.
fn coupled_fixture(fx: &Fixture) -> (SparsityPattern, Vec<f64>, Vec<f64>) {
    let wp = fx.system.pattern();
    let nw = wp.n();
    let np = 3;
    let mut entries = Vec::with_capacity(wp.nnz() + 2 * np * nw + np * np);
    for j in 0..nw {
        for k in wp.col_ptr()[j]..wp.col_ptr()[j + 1] {
            entries.push((wp.row_idx()[k], j));
        }
    }
    for a in 0..np {
        for b in 0..np {
            entries.push((nw + a, nw + b));
        }
        for j in 0..nw {
            entries.push((nw + a, j));
            entries.push((j, nw + a));
        }
    }
    let pattern = SparsityPattern::from_entries(nw + np, &entries).expect("pattern");
    let at = |r: usize, c: usize| pattern.find(r, c).expect("entry in the pattern");
    let mut values = vec![0.0; pattern.nnz()];
    for j in 0..nw {
        for k in wp.col_ptr()[j]..wp.col_ptr()[j + 1] {
            values[at(wp.row_idx()[k], j)] = fx.iteration_matrix[k];
        }
    }
    let (beta_p, _) = iteration_coefficients(&fx.settings);
    for (a, m) in [5.0, 10.0, 15.0].into_iter().enumerate() {
        values[at(nw + a, nw + a)] = beta_p * m + 2.0e4;
        if a + 1 < np {
            values[at(nw + a, nw + a + 1)] = -1.0e4;
            values[at(nw + a + 1, nw + a)] = -1.0e4;
        }
    }
    let first = 4 * (nw / 8);
    let g = [0.0, 0.5, 0.0, 0.06, 0.0, 0.5, 0.0, -0.06];
    let kc = 5.0e4;
    for (r, &gr) in g.iter().enumerate() {
        for (c, &gc) in g.iter().enumerate() {
            values[at(first + r, first + c)] += kc * gr * gc;
        }
        values[at(first + r, nw)] -= kc * gr;
        values[at(nw, first + r)] -= kc * gr;
    }
    values[at(nw, nw)] += kc;
    let mut rhs = fx.rhs.clone();
    rhs.extend([1.0, -2.0, 0.5]);
    (pattern, values, rhs)
}

fn bench_band_vs_faer(c: &mut Criterion, fx: &Fixture) {
    let (pattern, values, rhs) = coupled_fixture(fx);
    let mut band = SparseLu::new(&pattern).expect("band analysis");
    let mut faer = SparseLu::new_faer(&pattern).expect("faer analysis");
    band.factorize(&values).expect("band factorization");
    faer.factorize(&values).expect("faer factorization");
    assert_eq!(band.kind(), LuKind::Banded, "band path not taken");
    assert_eq!(faer.kind(), LuKind::Faer);
    let mut x = rhs.clone();
    let mut g = c.benchmark_group("lu_band_vs_faer");
    for (name, lu) in [("band", &mut band), ("faer", &mut faer)] {
        g.bench_function(format!("{name}/factorize"), |b| {
            b.iter(|| lu.factorize(black_box(&values)).expect("factorization"))
        });
        g.bench_function(format!("{name}/solve_in_place"), |b| {
            b.iter(|| {
                x.copy_from_slice(&rhs);
                lu.solve_in_place(black_box(&mut x)).expect("solve");
            })
        });
    }
    g.bench_function("band/new", |b| {
        b.iter(|| SparseLu::new(black_box(&pattern)).expect("band analysis"))
    });
    g.bench_function("faer/new", |b| {
        b.iter(|| SparseLu::new_faer(black_box(&pattern)).expect("faer analysis"))
    });
    g.finish();
    eprintln!(
        "lu_band_vs_faer: n = {}, nnz = {}, band {:?}, faer nnz(L+U) = {}",
        pattern.n(),
        pattern.nnz(),
        band.band_info(),
        faer.factor_nnz()
    );
}

fn bench_static(c: &mut Criterion, fx: &mut Fixture) {
    let settings = StaticSettings::default();
    let mut q = fx.q_initial.clone();
    let mut g = c.benchmark_group("statics");
    g.bench_function("solve_static_from_straight", |b| {
        b.iter(|| {
            q.copy_from_slice(&fx.q_initial);
            let report = solve_static(&mut fx.system, &mut q, &settings).expect("static solve");
            black_box((report, &q));
        })
    });
    g.finish();
}

fn bench_dynamic(c: &mut Criterion, fx: &mut Fixture) -> (SolverStats, SolverStats) {
    let mut at_rest = GeneralizedAlpha::new(&fx.system, fx.settings).expect("integrator");
    at_rest
        .initialize(&mut fx.system, 0.0, &fx.q_static, &fx.zero)
        .expect("initialize");
    let mut disturbed = GeneralizedAlpha::new(&fx.system, fx.settings).expect("integrator");
    disturbed
        .initialize(&mut fx.system, 0.0, &fx.q_static, &fx.v_disturbed)
        .expect("initialize");
    let mut g = c.benchmark_group("generalized_alpha");
    // Steps continue from the previous state across iterations.
    g.bench_function("step_from_static", |b| {
        b.iter(|| black_box(at_rest.step(&mut fx.system).expect("step")))
    });
    g.bench_function("step_disturbed", |b| {
        b.iter(|| black_box(disturbed.step(&mut fx.system).expect("step")))
    });
    g.finish();
    (at_rest.stats(), disturbed.stats())
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    if n % 2 == 1 {
        xs[n / 2]
    } else {
        0.5 * (xs[n / 2 - 1] + xs[n / 2])
    }
}

fn fmt_stats(s: &SolverStats) -> String {
    format!(
        "steps {}, Newton iterations {} (max {} per step), Jacobians {}, numeric factorizations {}, symbolic analyses {}",
        s.steps,
        s.newton_iterations,
        s.max_iterations_in_step,
        s.jacobian_evaluations,
        s.factorizations,
        s.symbolic_analyses
    )
}

fn report(fx: &mut Fixture, lu_bench: LuStats, dyn_bench: (SolverStats, SolverStats)) {
    let pattern = fx.system.pattern().clone();
    let pattern = &pattern;
    const REPS: usize = 20;
    let mut t_new = Vec::with_capacity(REPS);
    let mut t_first = Vec::with_capacity(REPS);
    let mut t_refactor = Vec::with_capacity(REPS);
    let mut lu = SparseLu::new(pattern).expect("symbolic analysis");
    for _ in 0..REPS {
        let t0 = Instant::now();
        let mut fresh = SparseLu::new(black_box(pattern)).expect("symbolic analysis");
        t_new.push(t0.elapsed().as_secs_f64());
        let t0 = Instant::now();
        fresh
            .factorize(black_box(&fx.iteration_matrix))
            .expect("factorization");
        t_first.push(t0.elapsed().as_secs_f64());
        black_box(&fresh);
    }
    lu.factorize(&fx.iteration_matrix).expect("factorization");
    for _ in 0..REPS {
        let t0 = Instant::now();
        lu.factorize(black_box(&fx.iteration_matrix))
            .expect("factorization");
        t_refactor.push(t0.elapsed().as_secs_f64());
    }
    let extra = 1000;
    for _ in 0..extra {
        lu.factorize(&fx.iteration_matrix).expect("factorization");
    }
    let own = lu.stats();

    // A fresh integrator over 0.1 s of the disturbed wire (1000 steps).
    let mut ga = GeneralizedAlpha::new(&fx.system, fx.settings).expect("integrator");
    ga.initialize(&mut fx.system, 0.0, &fx.q_static, &fx.v_disturbed)
        .expect("initialize");
    for _ in 0..1000 {
        ga.step(&mut fx.system).expect("step");
    }
    let ga_stats = ga.stats();

    let us = |xs: &[f64]| 1e6 * median(xs.to_vec());
    let min_us = |xs: &[f64]| 1e6 * xs.iter().copied().fold(f64::INFINITY, f64::min);
    eprintln!();
    eprintln!("=== symbolic LU analysis reuse (paper wire) ===");
    eprintln!(
        "matrix: n = {}, nnz = {}, nnz(L+U) = {}",
        pattern.n(),
        pattern.nnz(),
        lu.factor_nnz()
    );
    eprintln!(
        "SparseLu::stats() of the benchmarked LU: symbolic_analyses = {}, numeric_factorizations = {}, solves = {}",
        lu_bench.symbolic_analyses, lu_bench.numeric_factorizations, lu_bench.solves
    );
    eprintln!(
        "SparseLu::stats() of a fresh LU after {} factorizations: symbolic_analyses = {}, numeric_factorizations = {}",
        own.numeric_factorizations, own.symbolic_analyses, own.numeric_factorizations
    );
    eprintln!(
        "GeneralizedAlpha::stats() after the step_from_static benchmark: {}",
        fmt_stats(&dyn_bench.0)
    );
    eprintln!(
        "GeneralizedAlpha::stats() after the step_disturbed benchmark:   {}",
        fmt_stats(&dyn_bench.1)
    );
    eprintln!(
        "GeneralizedAlpha::stats() of a fresh integrator, 1000 disturbed steps: {}",
        fmt_stats(&ga_stats)
    );
    eprintln!("timings over {REPS} repetitions (std::time::Instant), median / min:");
    eprintln!(
        "  SparseLu::new (symbolic analysis + scratch):       {:9.1} / {:9.1} us",
        us(&t_new),
        min_us(&t_new)
    );
    eprintln!(
        "  first factorize on a fresh LU (allocates L, U):    {:9.1} / {:9.1} us",
        us(&t_first),
        min_us(&t_first)
    );
    eprintln!(
        "  factorize again (numeric only, buffers reused):    {:9.1} / {:9.1} us",
        us(&t_refactor),
        min_us(&t_refactor)
    );
    eprintln!(
        "  ratio symbolic / numeric (medians):                {:9.2}",
        median(t_new.clone()) / median(t_refactor.clone())
    );
}

fn main() {
    let mut c = Criterion::default()
        .sample_size(15)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3))
        .configure_from_args();
    let mut fx = Fixture::new();
    bench_element(&mut c);
    bench_assembly(&mut c, &mut fx);
    let lu_stats = bench_lu(&mut c, &fx);
    bench_band_vs_faer(&mut c, &fx);
    bench_static(&mut c, &mut fx);
    let dyn_stats = bench_dynamic(&mut c, &mut fx);
    c.final_summary();
    report(&mut fx, lu_stats, dyn_stats);
}
