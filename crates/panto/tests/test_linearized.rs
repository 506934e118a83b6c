//! The linearized mode (`solver.linearized = true`) against the nonlinear mode, its energy
//! conservation, the slack droppers of a catenary and its work counters.

use ancf::CatenaryParams;
use panto::body_vibration::BodyVibrationSpec;
use panto::config::{CaseConfig, WireConfig};
use panto::pantograph::PantographParams;
use panto::simulation::{run_case, CaseOutput, Simulation};

fn stats(f: &[f64]) -> (f64, f64, f64) {
    let n = f.len() as f64;
    let mean = f.iter().sum::<f64>() / n;
    let std = (f.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
    let max = f.iter().copied().fold(f64::MIN, f64::max);
    (mean, std, max)
}

fn both(cfg: &CaseConfig) -> (CaseOutput, CaseOutput) {
    let nl = run_case(cfg).expect("nonlinear run");
    let mut lc = cfg.clone();
    lc.solver.linearized = true;
    let li = run_case(&lc).expect("linearized run");
    (nl, li)
}

fn trolley(cfg: &mut CaseConfig) -> &mut ancf::TrolleyWireParams {
    match &mut cfg.wire {
        WireConfig::Trolley(w) => w,
        _ => unreachable!("paper case is a trolley wire"),
    }
}

/// (1) A pantograph at rest (speed 0) under a small harmonic body motion (0.2 mm at 3 Hz):
/// the wire moves by well under a millimetre, the nonlinear terms (geometric stiffening,
/// drag, the shift of the contact point along the wire) are of second order in that motion,
/// so both modes must give the same contact force to a small fraction of its variation.
/// Tolerance: 0.5 % of the peak-to-peak force variation, against an observed difference of
/// the order of 1e-4 of it (the rest is the Newton tolerance and the O(δ²) terms).
#[test]
fn small_motion_at_rest_matches_nonlinear() {
    let mut cfg = CaseConfig::paper2013_body_at_rest(0.0);
    cfg.x_start = 26.25;
    cfg.duration = Some(0.4);
    cfg.body_vibration = BodyVibrationSpec::RandomSine {
        amplitude: 2e-4,
        f_min: 3.0,
        f_max: 3.0,
        seed: 1,
        hold_time: 0.2,
    };
    trolley(&mut cfg).element_length = 0.5;
    let (nl, li) = both(&cfg);
    let f_nl = &nl.first.contact_force;
    let f_li = &li.first.contact_force;
    assert_eq!(f_nl.len(), f_li.len());
    let span = f_nl.iter().copied().fold(f64::MIN, f64::max)
        - f_nl.iter().copied().fold(f64::MAX, f64::min);
    assert!(
        span > 0.5,
        "the excitation must move the force (span {span} N)"
    );
    let diff = f_nl
        .iter()
        .zip(f_li)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        diff <= 5e-3 * span,
        "max |ΔF| = {diff:.3e} N, span {span:.3} N"
    );
    // Wire height at the contact and the strip displacement agree too.
    let dz = nl
        .first
        .wire_height_at_contact
        .iter()
        .zip(&li.first.wire_height_at_contact)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(dz < 1e-5, "wire height differs by {dz:.3e} m");
}

/// Rayleigh damping of the wire (C = α·M + β·K₀, issue 11) enters the linearized mode
/// exactly: the linear force C·v is the same in both modes. The case of (1) with ζ = 5 %
/// at 1 and 20 Hz on the wire: the two modes agree to 0.5 % of the force variation (as in
/// (1)), and by less than 5 % of the change that the damping itself makes (against the
/// undamped nonlinear run: observed 2.4e-5 N against 5.9e-3 N), so the comparison cannot pass
/// with the damping left out of one mode.
#[test]
fn rayleigh_damping_enters_the_linearized_mode() {
    let mut cfg = CaseConfig::paper2013(0.0);
    cfg.x_start = 26.25;
    cfg.duration = Some(0.4);
    cfg.body_vibration = BodyVibrationSpec::RandomSine {
        amplitude: 2e-4,
        f_min: 3.0,
        f_max: 3.0,
        seed: 1,
        hold_time: 0.2,
    };
    trolley(&mut cfg).element_length = 0.5;
    let undamped = run_case(&cfg).expect("undamped run");
    let (alpha, beta) = ancf::rayleigh_coefficients(0.05, 1.0, 0.05, 20.0).expect("alpha, beta");
    {
        let w = trolley(&mut cfg);
        w.rayleigh_alpha = alpha;
        w.rayleigh_beta = beta;
    }
    let (nl, li) = both(&cfg);
    let f_nl = &nl.first.contact_force;
    let span = f_nl.iter().copied().fold(f64::MIN, f64::max)
        - f_nl.iter().copied().fold(f64::MAX, f64::min);
    let max_diff = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    let modes = max_diff(f_nl, &li.first.contact_force);
    let effect = max_diff(f_nl, &undamped.first.contact_force);
    println!(
        "alpha {alpha:.4e} 1/s, beta {beta:.4e} s; force span {span:.3} N; nonlinear vs \
         linearized {modes:.3e} N; damped vs undamped {effect:.3e} N"
    );
    assert!(modes <= 5e-3 * span, "modes differ by {modes:.3e} N");
    assert!(modes < 0.05 * effect, "damping effect {effect:.3e} N");
}

/// (2) Without damping, drag, body motion and contact, the trapezoidal rule (ρ∞ = 1)
/// conserves the energy ½vᵀMv + ½xᵀKx + f₀ᵀx of the linear system to round-off. The start
/// (the static state with the pantograph's push removed, a₀ = 0) is not an equilibrium of
/// the contact-free system, so the first step is not energy-consistent; from the first step
/// on the energy is constant.
#[test]
fn energy_conserved_by_trapezoidal_rule() {
    let mut cfg = CaseConfig::paper2013_body_at_rest(0.0);
    cfg.x_start = 30.0;
    cfg.duration = Some(0.05);
    cfg.solver.rho_inf = 1.0;
    cfg.solver.linearized = true;
    cfg.contact.damping = 0.0;
    cfg.pantograph.dampings = vec![0.0; cfg.pantograph.dampings.len()];
    {
        let w = trolley(&mut cfg);
        w.element_length = 0.5;
        w.damping_parameter = 0.0;
        w.drag_coefficient = 0.0;
        w.holder_damping = 0.0;
    }
    let mut sim = Simulation::new(&cfg).expect("prepares");
    let n = sim.n_steps();
    let stepper = sim.linear_stepper_mut().expect("linearized");
    stepper.set_contact_enabled(false);
    sim.step().expect("first step");
    let e1 = sim
        .linear_stepper()
        .map(|s| s.linear_energy())
        .unwrap_or(0.0);
    let mut worst = 0.0_f64;
    let mut kinetic_scale = 0.0_f64;
    for _ in 1..n {
        sim.step().expect("step");
        let s = sim.linear_stepper().expect("linearized");
        let e = s.linear_energy();
        worst = worst.max((e - e1).abs());
        kinetic_scale = kinetic_scale.max(s.v().iter().map(|v| v * v).sum::<f64>());
    }
    assert!(kinetic_scale > 0.0, "the system must move");
    let scale = e1.abs().max(1e-3);
    assert!(
        worst <= 1e-9 * scale,
        "energy drift {worst:.3e} J against {scale:.3e} J"
    );
}

/// (3) + (5) The paper's case at 300 km/h on a coarse setting (0.5 m elements, 0.2 ms):
/// contact-force standard deviation within 2 % of the nonlinear mode, one factorization in
/// the time loop and about one back-substitution per step.
#[test]
fn paper_case_300_coarse_matches_nonlinear() {
    let mut cfg = CaseConfig::paper2013_body_at_rest(300.0);
    cfg.body_vibration = BodyVibrationSpec::stress_random_sine();
    trolley(&mut cfg).element_length = 0.5;
    let (nl, li) = both(&cfg);
    let (m_nl, s_nl, x_nl) = stats(&nl.first.contact_force);
    let (m_li, s_li, x_li) = stats(&li.first.contact_force);
    assert!(
        (s_li / s_nl - 1.0).abs() < 0.02,
        "std {s_li:.3} N (linearized) vs {s_nl:.3} N"
    );
    assert!((m_li / m_nl - 1.0).abs() < 0.01, "mean {m_li} vs {m_nl}");
    assert!((x_li / x_nl - 1.0).abs() < 0.05, "max {x_li} vs {x_nl}");
    let st = li.stats;
    assert!(st.linearized);
    assert_eq!(st.factorizations - st.static_factorizations, 1);
    assert_eq!(st.residual_evaluations, 0);
    assert_eq!(st.steps, nl.stats.steps);
    assert!(st.back_substitutions >= st.steps);
    assert!(
        (st.back_substitutions as f64) < 1.2 * st.steps as f64,
        "{} back-substitutions for {} steps",
        st.back_substitutions,
        st.steps
    );
    // Every channel is recorded with the same length.
    assert_eq!(li.time.len(), nl.time.len());
    assert_eq!(
        li.first.pantograph_displacement.len(),
        nl.first.pantograph_displacement.len()
    );
    assert_eq!(li.holder_displacement.len(), nl.holder_displacement.len());
}

/// Slack steps and first slack step of every slack-able link over a run.
fn dropper_slackness(cfg: &CaseConfig) -> Vec<(usize, Option<usize>)> {
    let mut sim = Simulation::new(cfg).expect("prepares");
    let model_links: Vec<usize> = {
        let m = sim.system().model().expect("flexible");
        (0..m.n_links())
            .filter(|&l| m.link_spec(l).is_some_and(|s| s.slack))
            .collect()
    };
    let mut out = vec![(0usize, None); model_links.len()];
    for k in 0..sim.n_steps() {
        sim.step().expect("step");
        let q = sim.q().to_vec();
        let v = sim.v().to_vec();
        let m = sim.system().model().expect("flexible");
        for (slot, &l) in out.iter_mut().zip(&model_links) {
            let (_, n) = m.link_state(l, &q, &v).expect("link");
            if n == 0.0 {
                slot.0 += 1;
                slot.1.get_or_insert(k);
            }
        }
    }
    out
}

/// (4) A catenary whose droppers go slack as the pantograph lifts the contact wire: the
/// linearized mode (droppers exact, rank-one corrections when they change state) finds the
/// same droppers slack, at nearly the same steps and for nearly as long.
#[test]
fn catenary_slack_droppers_match_nonlinear() {
    let mut cfg = CaseConfig::paper2013_body_at_rest(250.0);
    let cat = CatenaryParams {
        n_spans: 3,
        element_length: 1.0,
        ..CatenaryParams::default()
    };
    cfg.wire = WireConfig::Catenary(cat);
    cfg.pantograph = PantographParams::en50318_reference();
    cfg.pantograph.static_force = 300.0;
    cfg.contact.stiffness = 50_000.0;
    cfg.contact.damping = 0.0;
    cfg.x_start = 60.0;
    cfg.x_end = Some(120.0);
    let nl = dropper_slackness(&cfg);
    let mut lc = cfg.clone();
    lc.solver.linearized = true;
    let li = dropper_slackness(&lc);
    let slack_nl: usize = nl.iter().map(|s| s.0).sum();
    assert!(slack_nl > 0, "the case must slacken droppers");
    let mut matched = 0;
    for (i, (a, b)) in nl.iter().zip(&li).enumerate() {
        if let (Some(t_nl), Some(t_li)) = (a.1, b.1) {
            // First slack step within 2 ms (10 steps of 0.2 ms).
            assert!(
                t_nl.abs_diff(t_li) <= 10,
                "dropper {i}: first slack at step {t_nl} (nonlinear) vs {t_li}"
            );
            matched += 1;
        } else {
            // A dropper slack in one mode only may be so only briefly.
            assert!(
                a.0.max(b.0) <= 10,
                "dropper {i} slack for {} / {} steps",
                a.0,
                b.0
            );
        }
    }
    assert!(matched > 0);
    let slack_li: usize = li.iter().map(|s| s.0).sum();
    let ratio = slack_li as f64 / slack_nl as f64;
    assert!(
        (ratio - 1.0).abs() < 0.2,
        "total slack steps {slack_li} (linearized) vs {slack_nl}"
    );
}

/// Controllers (vibration cancellation with actuator and saturation, proportional feedback
/// on the contact force and on the strip displacement, both saturating) and a trailing
/// pantograph: the linearized mode follows the nonlinear one on a short stretch.
#[test]
fn controllers_and_trailing_pantograph_match_nonlinear() {
    use panto::config::TrailingPantograph;
    use panto::controller::{ControlSpec, MeasuredSignal};
    let controls = [
        ControlSpec::Vc {
            actuator_bandwidth_hz: Some(20.0),
            saturation: Some(15.0),
        },
        ControlSpec::TransferFunction {
            num: vec![0.3],
            den: vec![1.0],
            input: MeasuredSignal::ContactForce,
            actuator_bandwidth_hz: None,
            saturation: Some(8.0),
        },
        ControlSpec::TransferFunction {
            num: vec![-800.0],
            den: vec![1.0],
            input: MeasuredSignal::StripDisplacement,
            actuator_bandwidth_hz: None,
            saturation: Some(10.0),
        },
    ];
    for control in controls {
        let mut cfg = CaseConfig::paper2013_body_at_rest(250.0);
        cfg.body_vibration = BodyVibrationSpec::stress_random_sine();
        trolley(&mut cfg).element_length = 0.5;
        cfg.x_start = 20.0;
        cfg.x_end = Some(60.0);
        cfg.control = control.clone();
        cfg.trailing = vec![TrailingPantograph {
            distance: 15.0,
            pantograph: None,
            control: None,
            body_vibration: None,
        }];
        let (nl, li) = both(&cfg);
        for (a, b, name) in [
            (&nl.first, &li.first, "first"),
            (&nl.trailing[0], &li.trailing[0], "trailing"),
        ] {
            let (m_nl, s_nl, _) = stats(&a.contact_force);
            let (m_li, s_li, _) = stats(&b.contact_force);
            assert!(
                (s_li / s_nl - 1.0).abs() < 0.02 && (m_li / m_nl - 1.0).abs() < 0.01,
                "{control:?} {name}: mean {m_li:.3}/{m_nl:.3}, std {s_li:.3}/{s_nl:.3}"
            );
            let (_, c_nl, _) = stats(&a.control_force);
            let (_, c_li, _) = stats(&b.control_force);
            assert!(
                (c_li - c_nl).abs() <= 0.05 * c_nl.max(1e-3),
                "{control:?} {name}: control-force std {c_li:.4} vs {c_nl:.4}"
            );
        }
        assert_eq!(li.stats.factorizations - li.stats.static_factorizations, 1);
    }
}
