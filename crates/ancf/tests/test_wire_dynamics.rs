//! Dynamic validation of tensioned ANCF wires: natural frequencies, energy conservation,
//! wave speed, and the solver's error reporting.

use super::common;

use ancf::{
    solve_static, AncfError, DynamicSettings, DynamicSystem, GeneralizedAlpha, StaticSettings,
    WireSystem,
};
use common::wires::{
    damping, dense, modal_damping, natural_frequencies, paper_section, reduce, single_span,
    stiffness,
};

/// First five natural frequencies of one simply supported tensioned span (paper's wire,
/// L = 50 m, T = 19.6 kN, 0.25 m elements), from the linearized Jacobian at equilibrium.
///
/// Reference: the tensioned beam, f_n = (n/2L)·√(T/ρA)·√(1 + (nπ/L)²·EI/T).
/// Tolerance 0.5 % (issue 2).
#[test]
fn first_five_frequencies_match_tensioned_beam() {
    let (l, t) = (50.0, 19_600.0);
    let model = single_span(l, 0.25, t, 0.0, false);
    let mut sys = WireSystem::new(model).expect("system");
    let mut q = sys.model.initial_coordinates().to_vec();
    solve_static(&mut sys, &mut q, &StaticSettings::default()).expect("static");
    let k = stiffness(&mut sys, &q);
    let m = dense(&sys, sys.mass_values());
    let fixed = sys.fixed_dofs().to_vec();
    let f = natural_frequencies(&reduce(&k, &fixed), &reduce(&m, &fixed));
    let sec = paper_section(false);
    let c = (t / sec.mass_per_length).sqrt();
    for n in 1..=5 {
        let nf = n as f64;
        let reference = nf / (2.0 * l)
            * c
            * (1.0 + (nf * std::f64::consts::PI / l).powi(2) * sec.bending_stiffness / t).sqrt();
        let got = f[n - 1];
        let rel = (got - reference).abs() / reference;
        println!(
            "mode {n}: {got:.5} Hz, tensioned beam {reference:.5} Hz, diff {:.4} %",
            100.0 * rel
        );
        assert!(rel < 0.005);
    }
}

/// Documents the modal damping that the Kelvin–Voigt parameter D = 3.239e7 Pa·s gives (no
/// drag, no holders): ζ = φᵀCφ/(2ω φᵀMφ) with C = ∂f/∂v at equilibrium. Transverse string
/// modes strain the wire only to second order, so D damps them through bending alone:
/// ζ ≈ (ω·D/E/2)·(bending share of the modal stiffness), tiny; the axial modes get the full
/// stiffness-proportional ζ = ω·(D/E)/2 (D/E = 2.49e-4 s). Reference for the axial check:
/// that formula, within 5 % (consistent-mass modes are pure axial here).
#[test]
fn kelvin_voigt_modal_damping_is_documented() {
    let model = single_span(50.0, 0.25, 19_600.0, 0.0, true);
    let mut sys = WireSystem::new(model).expect("system");
    let mut q = sys.model.initial_coordinates().to_vec();
    solve_static(&mut sys, &mut q, &StaticSettings::default()).expect("static");
    let fixed = sys.fixed_dofs().to_vec();
    let k = reduce(&stiffness(&mut sys, &q), &fixed);
    let m = reduce(&dense(&sys, sys.mass_values()), &fixed);
    let c = reduce(&damping(&mut sys, &q), &fixed);
    let modes = modal_damping(&k, &m, &c);
    for (n, (f, z)) in modes.iter().take(5).enumerate() {
        println!(
            "transverse mode {}: {f:.4} Hz, damping ratio {z:.3e}",
            n + 1
        );
        assert!(*z >= 0.0 && *z < 1e-3);
    }
    // First mode with substantial damping is the first axial mode (fixed–free bar, c/(4L)).
    let (fa, za) = modes
        .iter()
        .copied()
        .find(|(_, z)| *z > 1e-3)
        .expect("an axial mode");
    let tau = 3.239e7 / 130e9;
    let expected = std::f64::consts::PI * fa * tau;
    println!("first axial mode: {fa:.3} Hz, damping ratio {za:.4} (omega*D/E/2 = {expected:.4})");
    assert!((za - expected).abs() / expected < 0.05);
}

/// Undamped free vibration with the trapezoidal setting (ρ∞ = 1) keeps the total energy.
///
/// Reference: conservation of energy (no damping, no drag). The vibration energy
/// E(t) − E_static (kinetic + strain + work potentials, minus the static potential) must stay
/// within 0.1 % of its initial value over 1 s (issue 2).
#[test]
fn trapezoidal_rule_conserves_energy() {
    let l = 20.0;
    let model = single_span(l, 0.25, 19_600.0, 9.8, false);
    let mut sys = WireSystem::new(model).expect("system");
    let mut q = sys.model.initial_coordinates().to_vec();
    solve_static(&mut sys, &mut q, &StaticSettings::default()).expect("static");
    let e_static = sys.energy(&q, &vec![0.0; q.len()]);
    // Initial velocity in the shape of the first two modes (2 cm amplitude equivalent).
    let mut v = vec![0.0; q.len()];
    let xs = sys.model.node_positions(0).expect("nodes").to_vec();
    let omega = std::f64::consts::PI * 108.0 / l;
    for (i, &x) in xs.iter().enumerate() {
        let s =
            (std::f64::consts::PI * x / l).sin() + 0.5 * (2.0 * std::f64::consts::PI * x / l).sin();
        let ds = std::f64::consts::PI / l
            * ((std::f64::consts::PI * x / l).cos() + (2.0 * std::f64::consts::PI * x / l).cos());
        v[4 * i + 1] = 0.02 * omega * s;
        v[4 * i + 3] = 0.02 * omega * ds;
    }
    for &j in sys.fixed_dofs() {
        v[j] = 0.0;
    }
    let settings = DynamicSettings {
        dt: 2e-4,
        rho_inf: 1.0,
        tolerance: 1e-9,
        ..DynamicSettings::default()
    };
    let mut integ = GeneralizedAlpha::new(&sys, settings).expect("integrator");
    integ.initialize(&mut sys, 0.0, &q, &v).expect("init");
    let e0 = sys.energy(integ.q(), integ.v()) - e_static;
    let mut worst: f64 = 0.0;
    while integ.time() < 1.0 - 1e-12 {
        integ.step(&mut sys).expect("step");
        let e = sys.energy(integ.q(), integ.v()) - e_static;
        worst = worst.max((e - e0).abs() / e0);
    }
    let stats = integ.stats();
    println!("vibration energy {e0:.4} J; max relative drift over 1 s: {worst:.2e}; {stats:?}");
    assert!(worst < 1e-3);
}

/// A transverse pulse on a taut wire travels at c = √(T/ρA).
///
/// Reference: d'Alembert's right-travelling wave. Initial shape z = A·exp(−((x − x0)/w)²)
/// with ż = −c·∂z/∂x; the peak position is tracked (parabolic fit through the largest nodal
/// value) between t = 0.05 s and 0.25 s. Tolerance 1 % (issue 2); bending dispersion at this
/// pulse width (w = 1.5 m) changes the speed by far less.
#[test]
fn pulse_travels_at_wave_speed() {
    let l = 80.0;
    let t = 19_600.0;
    let model = single_span(l, 0.25, t, 0.0, false);
    let mut sys = WireSystem::new(model).expect("system");
    let q0 = sys.model.initial_coordinates().to_vec();
    let sec = paper_section(false);
    let c = (t / sec.mass_per_length).sqrt();
    let stretch = 1.0 + t / sec.axial_stiffness;
    let (amp, x0, w) = (0.001, 20.0, 5.0);
    let xs = sys.model.node_positions(0).expect("nodes").to_vec();
    let mut q = q0.clone();
    let mut v = vec![0.0; q.len()];
    for (i, &x) in xs.iter().enumerate() {
        let u = (x - x0) / w;
        let z = amp * (-u * u).exp();
        let dz = -2.0 * u / w * z;
        let ddz = (4.0 * u * u - 2.0) / (w * w) * z;
        q[4 * i + 1] = z;
        q[4 * i + 3] = stretch * dz;
        v[4 * i + 1] = -c * dz;
        v[4 * i + 3] = -c * stretch * ddz;
    }
    let settings = DynamicSettings {
        dt: 1e-4,
        rho_inf: 1.0,
        tolerance: 1e-9,
        ..DynamicSettings::default()
    };
    let mut integ = GeneralizedAlpha::new(&sys, settings).expect("integrator");
    integ.initialize(&mut sys, 0.0, &q, &v).expect("init");
    let peak = |q: &[f64]| -> f64 {
        let (mut best, mut k) = (f64::MIN, 0);
        for i in 0..xs.len() {
            if q[4 * i + 1] > best {
                best = q[4 * i + 1];
                k = i;
            }
        }
        let (zm, z0, zp) = (q[4 * (k - 1) + 1], q[4 * k + 1], q[4 * (k + 1) + 1]);
        let h = xs[k + 1] - xs[k];
        xs[k] + 0.5 * h * (zm - zp) / (zm - 2.0 * z0 + zp)
    };
    let mut marks = Vec::new();
    for target in [0.05, 0.25] {
        while integ.time() < target - 1e-9 {
            integ.step(&mut sys).expect("step");
        }
        marks.push((integ.time(), peak(integ.q())));
    }
    let speed = (marks[1].1 - marks[0].1) / (marks[1].0 - marks[0].0);
    let rel = (speed - c).abs() / c;
    println!(
        "pulse speed {speed:.3} m/s, sqrt(T/rho A) = {c:.3} m/s ({:.1} km/h), diff {:.3} %",
        c * 3.6,
        100.0 * rel
    );
    assert!(rel < 0.01);
}

/// Failures are typed errors with the time, the step and the residual; the symbolic
/// factorization is computed once and modified Newton keeps factorizations across steps.
#[test]
fn divergence_is_reported_and_factorization_is_reused() {
    let model = single_span(20.0, 0.25, 19_600.0, 9.8, true);
    let mut sys = WireSystem::new(model).expect("system");
    let q = sys.model.initial_coordinates().to_vec();
    let v = vec![0.0; q.len()];
    // Straight start (not in equilibrium) with one iteration allowed at a tiny tolerance.
    let bad = DynamicSettings {
        dt: 1e-3,
        max_iterations: 1,
        tolerance: 1e-14,
        ..DynamicSettings::default()
    };
    let mut integ = GeneralizedAlpha::new(&sys, bad).expect("integrator");
    integ.initialize(&mut sys, 0.0, &q, &v).expect("init");
    match integ.step(&mut sys) {
        Err(AncfError::Divergence {
            time,
            step,
            residual,
            ..
        }) => {
            println!("divergence reported at t = {time}, step {step}, residual {residual:.2e}");
            assert!((time - 1e-3).abs() < 1e-12 && step == 1 && residual > 0.0);
        }
        other => panic!("expected Divergence, got {other:?}"),
    }
    let mut integ = GeneralizedAlpha::new(&sys, DynamicSettings::default()).expect("integrator");
    integ.initialize(&mut sys, 0.0, &q, &v).expect("init");
    for _ in 0..200 {
        integ.step(&mut sys).expect("step");
    }
    let s = integ.stats();
    println!("200 steps of a sagging wire: {s:?}");
    assert_eq!(s.symbolic_analyses, 1);
    assert!(
        s.factorizations < s.newton_iterations,
        "modified Newton must reuse factorizations"
    );
    assert!(DynamicSettings {
        dt: -1.0,
        ..DynamicSettings::default()
    }
    .validate()
    .is_err());
}

/// The Newton increment test (accept a step when the estimated distance from the solution,
/// θ/(1 − θ)·‖Δq‖, is at most `increment_tolerance`) gives the same motion as the residual
/// test alone, with fewer residual evaluations.
///
/// Reference: the same run with `increment_tolerance = 0` and a residual tolerance of 1e-10
/// (converged Newton). Tolerance: 1e-7 m on every coordinate after 0.2 s (2000 steps) of a
/// 2 cm vibration; each step may leave up to 1e-8 m, and the integrator carries it along
/// without growth (it is stable), so the accumulated difference stays well below this.
#[test]
fn increment_test_matches_the_residual_test() {
    let l = 20.0;
    let model = single_span(l, 0.25, 19_600.0, 9.8, true);
    let mut sys = WireSystem::new(model).expect("system");
    let mut q = sys.model.initial_coordinates().to_vec();
    solve_static(&mut sys, &mut q, &StaticSettings::default()).expect("static");
    let xs = sys.model.node_positions(0).expect("nodes").to_vec();
    let omega = std::f64::consts::PI * 108.0 / l;
    let mut v = vec![0.0; q.len()];
    for (i, &x) in xs.iter().enumerate() {
        v[4 * i + 1] = 0.02 * omega * (std::f64::consts::PI * x / l).sin();
    }
    for &j in sys.fixed_dofs() {
        v[j] = 0.0;
    }
    let run = |sys: &mut WireSystem, increment_tolerance: f64, tolerance: f64| {
        let settings = DynamicSettings {
            dt: 1e-4,
            tolerance,
            increment_tolerance,
            ..DynamicSettings::default()
        };
        let mut integ = GeneralizedAlpha::new(&*sys, settings).expect("integrator");
        integ.initialize(sys, 0.0, &q, &v).expect("init");
        while integ.time() < 0.2 - 1e-9 {
            integ.step(sys).expect("step");
        }
        (integ.q().to_vec(), integ.stats())
    };
    let (q_ref, s_ref) = run(&mut sys, 0.0, 1e-10);
    let (q_inc, s_inc) = run(&mut sys, 1e-8, 1e-8);
    let diff = q_ref
        .iter()
        .zip(&q_inc)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    println!(
        "max coordinate difference {diff:.2e} m; residual evaluations {} (residual test) vs {} (increment test) for {} steps",
        s_ref.residual_evaluations, s_inc.residual_evaluations, s_inc.steps
    );
    assert!(diff < 1e-7, "difference {diff:e} m");
    assert!(s_inc.residual_evaluations < s_ref.residual_evaluations);
}

/// The per-coordinate formulas of one generalized-α step (`AlphaStep`, used by
/// `GeneralizedAlpha` and by panto's linearized stepper) satisfy the scheme's relations: a
/// position increment `d` on the predictor, with the corrected velocity and acceleration and
/// the averaged acceleration at the end of the step, gives
/// `q₁ = q + h·v + h²(½ − β)·ā + h²β·ā₁`, `v₁ = v + h(1 − γ)·ā + hγ·ā₁` and
/// `(1 − α_m)·ā₁ + α_m·ā = (1 − α_f)·a₁ + α_f·a`.
#[test]
fn alpha_step_formulas_satisfy_the_scheme() {
    for rho in [0.0, 0.5, 0.8, 1.0] {
        let alpha = ancf::AlphaParameters::new(rho);
        let h = 1e-3;
        let step = alpha.step(h);
        assert_eq!((step.beta_p, step.gamma_p), alpha.iteration_coefficients(h));
        let (q, v, a, abar) = (0.3, -1.2, 40.0, 35.0);
        let (qs, vs) = step.predict(q, v, a, abar);
        for d in [0.0, 1e-6, -3e-5] {
            let q1 = qs + d;
            let (v1, a1) = step.correct(d, vs, a);
            let abar1 = step.averaged_acceleration(a, a1, abar);
            let (beta, gamma) = (alpha.beta, alpha.gamma);
            let q_ref = q + h * v + h * h * (0.5 - beta) * abar + h * h * beta * abar1;
            let v_ref = v + h * (1.0 - gamma) * abar + h * gamma * abar1;
            assert!(
                (q1 - q_ref).abs() <= 1e-15,
                "rho {rho}, d {d}: q {q1} vs {q_ref}"
            );
            assert!(
                (v1 - v_ref).abs() <= 1e-12,
                "rho {rho}, d {d}: v {v1} vs {v_ref}"
            );
            let lhs = (1.0 - alpha.alpha_m) * abar1 + alpha.alpha_m * abar;
            let rhs = (1.0 - alpha.alpha_f) * a1 + alpha.alpha_f * a;
            assert!(
                (lhs - rhs).abs() <= 1e-9,
                "rho {rho}, d {d}: {lhs} vs {rhs}"
            );
        }
    }
}

/// The weights of the increment test (`Model::increment_weights`): 1 for the positions, a
/// quarter of the longer adjacent element for the slopes, and that quarter is what a slope
/// increment can move the wire. Reference: the cubic Hermite shape functions of the slopes,
/// `h·ξ(1 − ξ)²` and `−h·ξ²(1 − ξ)`; slopes `+δ` and `−δ` at the two nodes of an element
/// lift its midpoint by `h₀/4·δ`, and no point of the element by more (sampled at 201
/// points), with `h₀` the element's stress-free length, shorter than the mesh spacing `h`
/// by the strain `T/EA` (8e-4 on the paper's wire): the weight `h/4` is the bound, and the
/// midpoint reaches it within 0.2 %. Round-off: 1e-12 m on heights of about 5 m.
#[test]
fn increment_weights_are_the_largest_displacement_of_a_slope_increment() {
    use ancf::{TrolleyWireParams, WirePoint};
    let wire = TrolleyWireParams::default().build().expect("paper wire");
    let m = &wire.model;
    let w = m.increment_weights();
    assert_eq!(w.len(), m.n_dofs());
    let xs = m.node_positions(0).expect("nodes");
    let q0 = m.initial_coordinates().to_vec();
    let d = 1e-3;
    for k in [0, 1, 57, xs.len() - 2] {
        let longer = if k == 0 {
            xs[1] - xs[0]
        } else {
            (xs[k] - xs[k - 1]).max(xs[k + 1] - xs[k])
        };
        assert_eq!(&w[4 * k..4 * k + 2], &[1.0, 1.0], "positions of node {k}");
        assert_eq!(w[4 * k + 2], 0.25 * longer, "∂x/∂s of node {k}");
        assert_eq!(w[4 * k + 3], 0.25 * longer, "∂z/∂s of node {k}");
        let he = xs[k + 1] - xs[k];
        let mut q = q0.clone();
        q[4 * k + 3] += d;
        q[4 * (k + 1) + 3] -= d;
        let mut largest = 0.0_f64;
        for i in 0..=200 {
            let x = xs[k] + he * (i as f64) / 200.0;
            let at = m.locate(WirePoint { wire: 0, x }).expect("on the wire");
            let dz = m.height(&q, &at) - m.height(&q0, &at);
            largest = largest.max(dz.abs());
            if i == 100 {
                assert!(
                    (dz / (0.25 * he * d) - 1.0).abs() < 2e-3,
                    "midpoint of element {k}: {dz:e}"
                );
            }
        }
        assert!(largest <= 0.25 * he * d + 1e-12, "element {k}: {largest:e}");
    }
}
