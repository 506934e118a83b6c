//! No silent steps (issue 11, part 5): the solver counts and reports every step or solve it
//! accepts without meeting its test, controllers see the sub-step's length when a step is
//! split, internal failures are typed, and the static state does not depend on the speed.

use ancf::AncfError;
use panto::config::{CaseConfig, WireConfig};
use panto::controller::{ControlSpec, MeasuredSignal};
use panto::error::PantoError;
use panto::simulation::{CaseOutput, Simulation, SolverWarningKind};

fn trolley(cfg: &mut CaseConfig) -> &mut ancf::TrolleyWireParams {
    match &mut cfg.wire {
        WireConfig::Trolley(w) => w,
        _ => unreachable!("paper case is a trolley wire"),
    }
}

/// A short stretch of the paper's line (0.5 m elements), 20 m to 50 m.
fn short_paper_case(speed_kmh: f64) -> CaseConfig {
    let mut cfg = CaseConfig::paper2013(speed_kmh);
    trolley(&mut cfg).element_length = 0.5;
    cfg.x_start = 20.0;
    cfg.x_end = Some(50.0);
    cfg
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// The static state is an equilibrium at rest: with a zero contact rate the contact damper
/// carries no force there, so the start state (wire and pantograph coordinates) is the same
/// for two speeds. Before the fix the convective term `V·∂z/∂x` of the rate entered the
/// static solves. Reference: the state at 100 km/h. Tolerance: 1e-12 m (round-off of
/// coordinates of order 100 m; the two solves run the same operations, the observed
/// difference is 0). The paper's pantograph has no aerodynamic uplift (`aero_coefficient =
/// 0`), the only other way the speed enters the static state.
#[test]
fn static_state_does_not_depend_on_speed() {
    let mut states = Vec::new();
    for speed in [100.0, 300.0] {
        let cfg = short_paper_case(speed);
        assert_eq!(cfg.pantograph.aero_coefficient, 0.0);
        let mut sim = Simulation::new(&cfg).expect("static solve");
        states.push(sim.q().to_vec());
    }
    let d = max_abs_diff(&states[0], &states[1]);
    println!("static state, 100 vs 300 km/h: max |Δq| = {d:.3e} m");
    assert!(
        d <= 1e-12,
        "static state differs by {d:.3e} m between speeds"
    );
}

fn tustin_case(dt: f64) -> CaseConfig {
    let mut cfg = short_paper_case(250.0);
    cfg.x_end = Some(35.0);
    cfg.solver.dt = dt;
    // Tight Newton tests, so that the runs differ by their step lengths, not by Newton.
    cfg.solver.tolerance = 1e-13;
    cfg.solver.increment_tolerance = 0.0;
    cfg.output.interval = 2e-4;
    // A first-order low-pass on the contact force (τ = 0.3 ms, gain −0.2) through an actuator
    // lag of 400 Hz: both stateful, both discretised by the bilinear rule with dt, fast
    // enough (ω·dt = 0.33 and 0.25 at dt = 1e-4 s) for the discretisation to show.
    cfg.control = ControlSpec::TransferFunction {
        num: vec![-0.2],
        den: vec![3e-4, 1.0],
        input: MeasuredSignal::ContactForce,
        actuator_bandwidth_hz: Some(400.0),
        saturation: None,
    };
    cfg
}

fn run_forced(cfg: &CaseConfig, substeps: usize) -> CaseOutput {
    let mut sim = Simulation::new(cfg).expect("case");
    if let Some(g) = sim.integrator_mut() {
        g.force_substeps(substeps);
    }
    sim.run().expect("run")
}

/// A step split into sub-steps gives the controllers the sub-step's length: a run at
/// dt = 1e-4 s with every step forced into 4 sub-steps (the retry path) matches the plain
/// run at dt = 2.5e-5 s. Reference: the plain run at the smaller step. Tolerance: 1e-5 N on
/// the contact force and 1e-6 N on the control force. The two runs differ only by their
/// Newton iterates (full Newton on the sub-steps, modified Newton in the plain run): without
/// a controller the same pair differs by 1.3e-6 N in contact force, as much as the plain run
/// with full against modified Newton (measured while writing this test); with the controller
/// observed 1.4e-6 N and 2.4e-7 N. The plain run at dt = 1e-4 s differs from the reference by
/// 2.1e-3 N in control force (printed), so the test tells the step lengths apart. Before the
/// fix (controllers discretised for the full step in the sub-steps, and a step-length
/// dependent start force) the forced run was 5.1e-3 N off in control force.
#[test]
fn tustin_controller_under_substeps_matches_smaller_step() {
    let forced = run_forced(&tustin_case(1e-4), 4);
    assert_eq!(forced.stats.substepped_steps, forced.stats.steps);
    let fine = run_forced(&tustin_case(2.5e-5), 0);
    let coarse = run_forced(&tustin_case(1e-4), 0);
    assert_eq!(fine.stats.substepped_steps, 0);
    assert_eq!(forced.time.len(), fine.time.len());
    assert!(max_abs_diff(&forced.time, &fine.time) < 1e-12);
    let df = max_abs_diff(&forced.first.contact_force, &fine.first.contact_force);
    let dc = max_abs_diff(&forced.first.control_force, &fine.first.control_force);
    let dcoarse = max_abs_diff(&coarse.first.control_force, &fine.first.control_force);
    let (cmin, cmax) = fine
        .first
        .control_force
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
    println!(
        "forced 4 sub-steps vs dt/4: contact {df:.3e} N, control {dc:.3e} N; \
         plain dt vs dt/4: control {dcoarse:.3e} N; control range {cmin:.3} .. {cmax:.3} N"
    );
    assert!(cmax - cmin > 0.5, "the controller must act");
    assert!(df < 1e-5, "contact force differs by {df:.3e} N");
    assert!(dc < 1e-6, "control force differs by {dc:.3e} N");
    assert!(
        dcoarse > 100.0 * dc.max(1e-9),
        "the test must tell dt from dt/4"
    );
}

/// The linearized mode's unsettled steps are counted and reported: with the pass limit of
/// the active-set loop lowered to 1 (a hook), every step whose contact switches is
/// accepted unsettled, and the run says so. With the default limit the same run settles
/// every step and reports nothing. Reference: counts of the run itself (exact).
#[test]
fn unsettled_linearized_steps_are_reported() {
    // The catenary of `test_linearized.rs` whose droppers go slack under the pantograph.
    let mut cfg = CaseConfig::paper2013(250.0);
    cfg.wire = WireConfig::Catenary(ancf::CatenaryParams {
        n_spans: 3,
        element_length: 1.0,
        ..ancf::CatenaryParams::default()
    });
    cfg.pantograph = panto::pantograph::PantographParams::en50318_reference();
    cfg.pantograph.static_force = 300.0;
    cfg.contact.stiffness = 50_000.0;
    cfg.contact.damping = 0.0;
    cfg.x_start = 60.0;
    cfg.x_end = Some(120.0);
    cfg.solver.linearized = true;
    let plain = Simulation::new(&cfg).expect("case").run().expect("run");
    let mut sim = Simulation::new(&cfg).expect("case");
    sim.linear_stepper_mut()
        .expect("linearized")
        .set_max_passes(1);
    let forced = sim.run().expect("run");
    println!(
        "unsettled {} (default limit); unsettled {} / {} steps with limit 1",
        plain.stats.unsettled_steps, forced.stats.unsettled_steps, forced.stats.steps
    );
    assert_eq!(plain.stats.unsettled_steps, 0);
    assert!(plain
        .solver_warnings
        .iter()
        .all(|w| w.kind != SolverWarningKind::UnsettledStep));
    assert!(forced.stats.unsettled_steps > 0);
    let w: Vec<_> = forced
        .solver_warnings
        .iter()
        .filter(|w| w.kind == SolverWarningKind::UnsettledStep)
        .collect();
    assert_eq!(w.len(), 1);
    assert!(w[0]
        .message
        .contains(&forced.stats.unsettled_steps.to_string()));
    assert!(forced.warnings.contains(&w[0].message));
}

/// Every counter of the solver's acceptances is in the run statistics, and a normal run of
/// the paper case reports none of them (nothing to warn about).
#[test]
fn normal_run_reports_no_solver_warnings() {
    let cfg = short_paper_case(200.0);
    let out = Simulation::new(&cfg).expect("case").run().expect("run");
    let s = out.stats;
    println!(
        "band fallbacks {}, static stagnations {}, retried {}, sub-stepped {}, unsettled {}",
        s.band_fallbacks,
        s.static_stagnations,
        s.retried_steps,
        s.substepped_steps,
        s.unsettled_steps
    );
    assert!(out.solver_warnings.is_empty(), "{:?}", out.solver_warnings);
    assert_eq!(s.unsettled_steps, 0);
}

/// Internal failures are typed: `PantoError::Internal`, or `AncfError::Internal` from the
/// wire crate, both recognised by `is_internal` (which the Python layer maps to
/// `pantors.InternalError`), and a user error is not.
#[test]
fn internal_errors_are_typed() {
    assert!(PantoError::internal("contact element missing").is_internal());
    assert!(PantoError::from(AncfError::internal("x")).is_internal());
    assert!(!PantoError::from(AncfError::InvalidModel("no wire 3".into())).is_internal());
    assert!(!PantoError::invalid("solver.dt", -1.0, "> 0").is_internal());
    let e = PantoError::internal("contact element 7 of 4 missing");
    assert_eq!(
        e.to_string(),
        "internal error: contact element 7 of 4 missing"
    );
}

/// At the controller level: a controller built for dt, switched to dt/4 for four steps,
/// gives the same forces as one built for dt/4, for a Tustin law with an actuator lag.
/// Reference: the controller built for dt/4. Tolerance 1e-12 N (round-off).
#[test]
fn controller_set_step_matches_smaller_dt() {
    use panto::body_vibration::BodyState;
    let spec = ControlSpec::TransferFunction {
        num: vec![-0.2],
        den: vec![3e-4, 1.0],
        input: MeasuredSignal::ContactForce,
        actuator_bandwidth_hz: Some(400.0),
        saturation: None,
    };
    let p = panto::pantograph::PantographParams::paper2013();
    let mut a = panto::controller::Controller::new(&spec, &p, 1e-4).expect("a");
    let mut b = panto::controller::Controller::new(&spec, &p, 2.5e-5).expect("b");
    let body = BodyState::default();
    a.reset(54.0, &body);
    b.reset(54.0, &body);
    let mut worst: f64 = 0.0;
    for k in 0..400 {
        let u = 54.0 + 10.0 * (k as f64 * 0.05).sin();
        if k % 4 == 0 {
            a.checkpoint();
            a.set_step(2.5e-5).expect("sub-step");
        }
        let (fa, sa) = a.trial(u, &body);
        let (fb, sb) = b.trial(u, &body);
        worst = worst.max((fa - fb).abs()).max((sa - sb).abs());
        a.commit(u, &body);
        b.commit(u, &body);
        worst = worst.max((a.force() - b.force()).abs());
        if k % 4 == 3 {
            a.restore_step();
        }
    }
    println!("controller dt/4 via set_step vs built for dt/4: {worst:.3e} N");
    assert!(worst <= 1e-12, "{worst:.3e}");
}

/// A coupled system on the paper's wire with the strip pressed 1 mm into the wire at
/// x = 22.3 m, at train speed `kmh`.
fn pressed_system(kmh: f64) -> (panto::coupled::CoupledSystem, Vec<f64>) {
    use panto::body_vibration::{BodyExcitation, BodyVibrationSpec};
    use panto::controller::Controller;
    use panto::coupled::{CoupledSystem, PantographUnit, Track};
    let cfg = short_paper_case(kmh);
    let WireConfig::Trolley(w) = &cfg.wire else {
        unreachable!("paper case is a trolley wire")
    };
    let built = w.build().expect("wire");
    let unit = PantographUnit {
        params: cfg.pantograph.clone(),
        body: BodyExcitation::new(&BodyVibrationSpec::None, 1.0).expect("body"),
        controller: Controller::new(&ControlSpec::None, &cfg.pantograph, 1e-4).expect("ctrl"),
        distance: 0.0,
    };
    let track = Track::Flexible {
        model: Box::new(built.model),
        contact_wire: 0,
    };
    let mut sys =
        CoupledSystem::new(track, vec![unit], cfg.contact, cfg.speed(), 22.3).expect("system");
    let mut q = sys.initial_guess().expect("guess");
    // A sagged wire (slope at the contact point) and the strip pressed in.
    let n_wire = sys.n_wire_dofs();
    for (i, qi) in q.iter_mut().enumerate().take(n_wire) {
        if i % 4 == 1 {
            let x = 0.5 * (i / 4) as f64;
            *qi -= 0.02 * (x * std::f64::consts::PI / 50.0).sin();
        }
    }
    let strip = sys.unit_offset(0);
    let zero = vec![0.0; q.len()];
    let mut f = vec![0.0; q.len()];
    ancf::DynamicSystem::force(&mut sys, 0.0, &q, &zero, &mut f).expect("force");
    q[strip] = sys.last_contact(0).wire_height + 1e-3;
    (sys, q)
}

/// Central differences of the strip's force row over the contact element's coordinates.
fn strip_row_fd(sys: &mut panto::coupled::CoupledSystem, q: &[f64]) -> (usize, Vec<f64>) {
    use ancf::DynamicSystem;
    let n = q.len();
    let strip = sys.unit_offset(0);
    let v = vec![0.0; n];
    let mut f = vec![0.0; n];
    sys.force(0.0, q, &v, &mut f).expect("force");
    let c = sys.last_contact(0);
    assert!(c.active, "the strip must press on the wire");
    let first = 4 * c.element;
    let mut row = Vec::new();
    for j in 0..8 {
        let h = 1e-7;
        let mut qp = q.to_vec();
        qp[first + j] += h;
        sys.force(0.0, &qp, &v, &mut f).expect("force");
        let fp = f[strip];
        qp[first + j] -= 2.0 * h;
        sys.force(0.0, &qp, &v, &mut f).expect("force");
        row.push((fp - f[strip]) / (2.0 * h));
    }
    (first, row)
}

/// The nonlinear contact Jacobian carries the convective term of the contact rate,
/// `c_c·V·∂(z'/x')/∂e` (as the linearized mode does; issue 13): the strip's row over the
/// contact element's coordinates matches central differences of the force. Reference:
/// central differences (h = 1e-7 m). Tolerance: 1e-3 of the convective part itself (the
/// difference of the rows at 300 and 0 km/h), which the left-out terms (the shift of ξ
/// with the element's x-coordinates, O(curvature)) and the difference error stay below.
#[test]
fn contact_jacobian_carries_the_convective_term() {
    use ancf::DynamicSystem;
    let (mut sys0, q0) = pressed_system(0.0);
    let (_, fd0) = strip_row_fd(&mut sys0, &q0);
    let (mut sys, q) = pressed_system(300.0);
    let (first, fd) = strip_row_fd(&mut sys, &q);
    let strip = sys.unit_offset(0);
    let mut values = vec![0.0; sys.pattern().nnz()];
    let v = vec![0.0; q.len()];
    sys.add_force_jacobian(0.0, &q, &v, 1.0, 0.0, &mut values)
        .expect("jacobian");
    let mut err: f64 = 0.0;
    let mut conv: f64 = 0.0;
    for j in 0..8 {
        let k = sys.pattern().find(strip, first + j).expect("entry");
        err = err.max((values[k] - fd[j]).abs());
        conv = conv.max((fd[j] - fd0[j]).abs());
    }
    println!("strip row: |J − FD| = {err:.3e} N/m, convective part {conv:.3e} N/m");
    assert!(conv > 1.0, "the case must have a convective part");
    assert!(err <= 1e-3 * conv, "{err:.3e} vs {conv:.3e}");
}

/// The Newton increment test weighs the wire's slopes by a quarter of their elements'
/// length (`ancf::Model::increment_weights`: what a slope increment moves the wire), so that
/// it tests a displacement in metres, at the default 3e-9 m. On the paper's case at 300 km/h
/// (whole line, default 0.25 m elements) that takes fewer iterations than the former test
/// (1e-8 on every coordinate: 1.66 per step; measured now 1.48), and the contact force stays
/// where a run converged to a residual of 1e-10 (increment test off) puts it.
/// Reference: that converged run. Tolerance: 0.01 % on the mean, the standard deviation and
/// the maximum of the contact force (measured: 0.0055 %, 0.004 % and 0.0023 %; with the former
/// test all three were within 0.0007 %), 100 times below the 1 % that issue 14 allows the
/// discretization.
#[test]
fn weighted_increment_test_keeps_the_paper_case_converged() {
    let cfg = CaseConfig::paper2013(300.0);
    let mut tight = cfg.clone();
    tight.solver.tolerance = 1e-10;
    tight.solver.increment_tolerance = 0.0;
    let fast = Simulation::new(&cfg).expect("case").run().expect("run");
    let reference = Simulation::new(&tight).expect("case").run().expect("run");
    let stats = |f: &[f64]| {
        let n = f.len() as f64;
        let mean = f.iter().sum::<f64>() / n;
        let std = (f.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
        let max = f.iter().copied().fold(f64::MIN, f64::max);
        [mean, std, max]
    };
    let a = stats(&fast.first.contact_force);
    let b = stats(&reference.first.contact_force);
    let per_step = fast.stats.newton_iterations as f64 / fast.stats.steps as f64;
    println!("mean/std/max {a:?} vs converged {b:?}; {per_step:.3} iterations per step");
    for (name, (x, y)) in ["mean", "std", "max"].iter().zip(a.iter().zip(&b)) {
        assert!(((x - y) / y).abs() < 1e-4, "{name}: {x} vs {y}");
    }
    assert!(per_step < 1.55, "{per_step} iterations per step");
}
