//! Controllers: Tustin discretisation, actuator lag, saturation, validation and the
//! vibration-cancellation law on the chain model.

use nalgebra::{Complex, DMatrix, DVector};
use panto::body_vibration::{BodyExcitation, BodyState, BodyVibrationSpec};
use panto::controller::{ControlSpec, Controller, MeasuredSignal};
use panto::error::PantoError;
use panto::pantograph::PantographParams;
use std::f64::consts::PI;

fn tf_spec(num: Vec<f64>, den: Vec<f64>, bw: Option<f64>, sat: Option<f64>) -> ControlSpec {
    ControlSpec::TransferFunction {
        num,
        den,
        input: MeasuredSignal::ContactForce,
        actuator_bandwidth_hz: bw,
        saturation: sat,
    }
}

/// Drives `ctrl` with `amp·sin(2π f t)` for `t_total` s and returns the complex
/// steady-state output amplitude (a + i b for a sin + b cos) fitted over the last
/// `periods` whole periods.
fn sine_response(
    ctrl: &mut Controller,
    f: f64,
    amp: f64,
    dt: f64,
    t_total: f64,
    periods: usize,
) -> Complex<f64> {
    let w = 2.0 * PI * f;
    let body = BodyState::default();
    let n_total = (t_total / dt).round() as usize;
    let n_fit = (periods as f64 / f / dt).round() as usize;
    let (mut a, mut b) = (0.0, 0.0);
    ctrl.reset(0.0, &body);
    for n in 1..=n_total {
        let t = n as f64 * dt;
        let u = amp * (w * t).sin();
        let (y, slope) = ctrl.trial(u, &body);
        // trial is affine in u with the returned slope (unless saturated).
        let (y2, _) = ctrl.trial(u + 1.0, &body);
        assert!((y2 - y - slope).abs() < 1e-9 * (1.0 + y.abs()));
        ctrl.commit(u, &body);
        assert_eq!(ctrl.force(), y);
        if n > n_total - n_fit {
            a += y * (w * t).sin();
            b += y * (w * t).cos();
        }
    }
    Complex::new(a, b) * (2.0 / n_fit as f64) / amp
}

#[test]
fn tustin_second_order_matches_continuous_steady_state() {
    // Reference: the continuous H(iω) of H(s) = (0.2 s² + 5 s + ωn²)/(s² + 2ζωn s + ωn²),
    // ωn = 2π·3 rad/s, ζ = 0.3, at 2 Hz. Tustin at dt = 1e-4 warps the frequency by
    // (ω dt)²/12 ≈ 1.3e-7 and the transient has decayed by e^-34 after 6 s, so gain and
    // phase must agree within 0.1% (phase: 1e-3 rad).
    let wn = 2.0 * PI * 3.0;
    let (num, den) = (vec![0.2, 5.0, wn * wn], vec![1.0, 2.0 * 0.3 * wn, wn * wn]);
    let dt = 1e-4;
    let p = PantographParams::paper2013();
    let mut c = Controller::new(&tf_spec(num.clone(), den.clone(), None, None), &p, dt).unwrap();
    assert_eq!(c.input_signal(), Some(MeasuredSignal::ContactForce));
    assert!(!c.is_exogenous());
    let h = sine_response(&mut c, 2.0, 10.0, dt, 6.0, 4);
    let s = Complex::new(0.0, 2.0 * PI * 2.0);
    let hc = panto::transfer::TransferFunction::new(num, den).eval(s);
    assert!(
        (h.norm() / hc.norm() - 1.0).abs() < 1e-3,
        "gain {} vs {}",
        h.norm(),
        hc.norm()
    );
    assert!(
        (h.arg() - hc.arg()).abs() < 1e-3,
        "phase {} vs {}",
        h.arg(),
        hc.arg()
    );
}

#[test]
fn state_space_equals_transfer_function() {
    // The same H(s) as a state-space spec (observable-form matrices written by hand)
    // must give the same output sequence: both are Tustin on exact realisations of one
    // H(s), so they agree to round-off (1e-9 relative to the peak).
    let wn = 2.0 * PI * 3.0;
    let z = 0.3;
    let (b0, b1, b2) = (0.2, 5.0, wn * wn);
    let (a1, a2) = (2.0 * z * wn, wn * wn);
    // H = b0 + [(b1 − b0 a1) s + (b2 − b0 a2)]/(s² + a1 s + a2), observable canonical form.
    let ss = ControlSpec::StateSpace {
        a: vec![vec![-a1, 1.0], vec![-a2, 0.0]],
        b: vec![b1 - b0 * a1, b2 - b0 * a2],
        c: vec![1.0, 0.0],
        d: b0,
        input: MeasuredSignal::StripDisplacement,
        actuator_bandwidth_hz: None,
        saturation: None,
    };
    let p = PantographParams::paper2013();
    let dt = 1e-3;
    let mut c1 = Controller::new(&ss, &p, dt).unwrap();
    let mut c2 = Controller::new(
        &tf_spec(vec![b0, b1, b2], vec![1.0, a1, a2], None, None),
        &p,
        dt,
    )
    .unwrap();
    let body = BodyState::default();
    for n in 1..3000 {
        let u = (0.013 * n as f64).sin() + 0.3 * (0.17 * n as f64).cos();
        let (y1, d1) = c1.trial(u, &body);
        let (y2, d2) = c2.trial(u, &body);
        assert!((y1 - y2).abs() < 1e-9 * 40.0, "step {n}: {y1} vs {y2}");
        assert!((d1 - d2).abs() < 1e-12);
        c1.commit(u, &body);
        c2.commit(u, &body);
    }
}

#[test]
fn actuator_lag_is_minus_3db_at_bandwidth() {
    // Reference: the first-order lag 1/(1 + s/ω_a) has |H| = 1/√2 at the bandwidth.
    // The discrete lag is pre-warped, so it is exact there up to the fit (1% asked);
    // at 1 Hz it must match the continuous 1/√(1 + 0.01) within 0.1%.
    let p = PantographParams::paper2013();
    let dt = 1e-4;
    let mut c = Controller::new(&tf_spec(vec![1.0], vec![1.0], Some(10.0), None), &p, dt).unwrap();
    let h10 = sine_response(&mut c, 10.0, 1.0, dt, 2.0, 10);
    assert!(
        (h10.norm() * 2f64.sqrt() - 1.0).abs() < 0.01,
        "|H(10 Hz)| = {}",
        h10.norm()
    );
    // Phase −45° at the corner.
    assert!((h10.arg() + PI / 4.0).abs() < 0.01);
    let h1 = sine_response(&mut c, 1.0, 1.0, dt, 3.0, 2);
    assert!(
        (h1.norm() * (1.01f64).sqrt() - 1.0).abs() < 1e-3,
        "|H(1 Hz)| = {}",
        h1.norm()
    );
}

#[test]
fn saturation_clamps_with_zero_slope() {
    // Gain 100 with a ±50 N limit: exact clamping and slope 0 when clamped.
    let p = PantographParams::paper2013();
    let c = Controller::new(&tf_spec(vec![100.0], vec![1.0], None, Some(50.0)), &p, 1e-3).unwrap();
    let body = BodyState::default();
    assert_eq!(c.trial(1.0, &body), (50.0, 0.0));
    assert_eq!(c.trial(-1.0, &body), (-50.0, 0.0));
    assert_eq!(c.trial(0.1, &body), (10.0, 100.0));
    // With an actuator: the delivered (clamped) force is the actuator's state.
    let mut c = Controller::new(
        &tf_spec(vec![100.0], vec![1.0], Some(5.0), Some(50.0)),
        &p,
        1e-3,
    )
    .unwrap();
    for _ in 0..5000 {
        c.commit(1.0, &body);
        assert!(c.force() <= 50.0);
    }
    assert_eq!(c.force(), 50.0);
    assert_eq!(c.trial(1.0, &body), (50.0, 0.0));
}

#[test]
fn reset_starts_in_steady_state() {
    // H(s) = (s + 2)/(s + 1) has DC gain 2: after reset(3), a constant input 3 must
    // give exactly 6 from the first step on (1e-12), also through the actuator lag.
    let p = PantographParams::paper2013();
    let body = BodyState::default();
    for bw in [None, Some(20.0)] {
        let mut c =
            Controller::new(&tf_spec(vec![1.0, 2.0], vec![1.0, 1.0], bw, None), &p, 1e-3).unwrap();
        c.reset(3.0, &body);
        assert!((c.force() - 6.0).abs() < 1e-12);
        for _ in 0..100 {
            let (f, _) = c.trial(3.0, &body);
            assert!((f - 6.0).abs() < 1e-12, "{f}");
            c.commit(3.0, &body);
        }
    }
    // An integrator has no finite steady state: reset starts at zero state, no panic.
    let mut c = Controller::new(&tf_spec(vec![1.0], vec![1.0, 0.0], None, None), &p, 1e-3).unwrap();
    c.reset(1.0, &body);
    assert!(c.force().abs() < 1e-15);
}

#[test]
fn body_signal_inputs_are_read_from_the_body_state() {
    // A gain of 2 on body velocity: the value comes from `body`, `u` is ignored.
    let p = PantographParams::paper2013();
    let spec = ControlSpec::TransferFunction {
        num: vec![2.0],
        den: vec![1.0],
        input: MeasuredSignal::BodyVelocity,
        actuator_bandwidth_hz: None,
        saturation: None,
    };
    let c = Controller::new(&spec, &p, 1e-3).unwrap();
    assert!(c.is_exogenous());
    let body = BodyState {
        displacement: 0.1,
        velocity: -0.3,
        acceleration: 4.0,
    };
    assert_eq!(c.trial(123.0, &body).0, -0.6);
}

#[test]
fn vc_law_sign() {
    // Reference: f_c = −(k3·y_B + c3·ẏ_B) with Table 2's k3 = 611.85 N/m, c3 = 50.92 N s/m
    // (exact arithmetic), slope 0 (exogenous).
    let p = PantographParams::paper2013();
    let spec: ControlSpec = serde_json::from_str(r#"{"kind":"vc"}"#).unwrap();
    let mut c = Controller::new(&spec, &p, 1e-3).unwrap();
    assert_eq!(c.input_signal(), None);
    assert!(c.is_exogenous());
    let body = BodyState {
        displacement: 0.002,
        velocity: 0.05,
        acceleration: 0.0,
    };
    let (f, slope) = c.trial(0.0, &body);
    assert_eq!(f, -(611.85 * 0.002 + 50.92 * 0.05));
    assert_eq!(slope, 0.0);
    c.commit(0.0, &body);
    assert_eq!(c.force(), f);
    let d: ControlSpec = serde_json::from_str(r#"{"kind":"vc"}"#).unwrap();
    assert_eq!(
        d,
        ControlSpec::Vc {
            actuator_bandwidth_hz: None,
            saturation: None,
        }
    );
    // The former `lever_length` changed nothing and was removed: an unknown field now.
    let old = serde_json::from_str::<ControlSpec>(r#"{"kind":"vc","lever_length":1.5}"#);
    assert!(old.unwrap_err().to_string().contains("lever_length"));
}

/// Strip displacement history of the paper pantograph on a moving roof, integrated
/// with the trapezoidal rule (Newmark β = 1/4, γ = 1/2) from its own equations: the
/// roof acts on the frame as −k3 (y3 − y_B) − c3 (ẏ3 − ẏ_B), the controller force at
/// t_{n+1} is added on the frame, no contact force.
fn simulate_strip(spec: &ControlSpec, t_end: f64, dt: f64) -> Vec<f64> {
    let p = PantographParams::paper2013();
    let body = BodyExcitation::new(
        &BodyVibrationSpec::RandomSine {
            amplitude: 0.005,
            f_min: 0.5,
            f_max: 16.0,
            seed: 9,
            hold_time: 0.2,
        },
        t_end,
    )
    .unwrap();
    let mut ctrl = Controller::new(spec, &p, dt).unwrap();
    let n = p.n();
    // Free chain: internal springs/dampers only; the roof terms are written explicitly.
    let (k3, c3) = (p.stiffnesses[n - 1], p.dampings[n - 1]);
    let mut k = p.stiffness_matrix();
    let mut c = p.damping_matrix();
    k[(n - 1, n - 1)] -= k3;
    c[(n - 1, n - 1)] -= c3;
    let m = p.mass_matrix();
    let force = |y: &DVector<f64>, v: &DVector<f64>, b: &BodyState, fc: f64| {
        let mut f = -(&k * y) - (&c * v);
        f[n - 1] += -k3 * (y[n - 1] - b.displacement) - c3 * (v[n - 1] - b.velocity) + fc;
        f
    };
    // Start: chain at rest at its static position. (VC makes the strip independent of
    // y_B, not of the initial conditions, so the start must not contain body motion.)
    let b0 = body.eval(0.0);
    ctrl.reset(0.0, &b0);
    let mut y = DVector::zeros(n);
    let mut v = DVector::zeros(n);
    let minv = DMatrix::from_diagonal(&DVector::from_iterator(n, p.masses.iter().map(|x| 1.0 / x)));
    let mut a = &minv * force(&y, &v, &b0, ctrl.force());
    // Effective matrix of the linear trapezoidal step, including the roof terms.
    let mut kk = k.clone();
    let mut cc = c.clone();
    kk[(n - 1, n - 1)] += k3;
    cc[(n - 1, n - 1)] += c3;
    let keff = &m * (4.0 / (dt * dt)) + &cc * (2.0 / dt) + &kk;
    let lu = keff.lu();
    let mut out = vec![y[0]];
    let steps = (t_end / dt).round() as usize;
    for s in 1..=steps {
        let b = body.eval(s as f64 * dt);
        let (fc, _) = ctrl.trial(0.0, &b);
        let mut ext = DVector::zeros(n);
        ext[n - 1] = k3 * b.displacement + c3 * b.velocity + fc;
        let rhs = ext
            + &m * (&y * (4.0 / (dt * dt)) + &v * (4.0 / dt) + &a)
            + &cc * (&y * (2.0 / dt) + &v);
        let y_new = lu.solve(&rhs).unwrap();
        let v_new = (&y_new - &y) * (2.0 / dt) - &v;
        let a_new = (&v_new - &v) * (2.0 / dt) - &a;
        y = y_new;
        v = v_new;
        a = a_new;
        ctrl.commit(0.0, &b);
        out.push(y[0]);
    }
    out
}

#[test]
fn vc_cancels_body_vibration_in_the_chain() {
    // Reference: eq. (11), G1 − K·G2 = 0. In a time simulation of the chain written
    // from its own equations (not through the transfer functions), the ideal VC force
    // leaves the strip at rest up to round-off: RMS below 1e-9 of the uncontrolled RMS.
    // With a 50 Hz actuator lag the cancellation is partial (residual ≈ |G1|·|1 − L|,
    // ω/ω_a ≤ 0.3 in the 0.5–16 Hz band): RMS below 50% of the uncontrolled one.
    let rms = |x: &[f64]| (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt();
    let (t_end, dt) = (10.0, 1e-3);
    let free = simulate_strip(&ControlSpec::None, t_end, dt);
    let vc = simulate_strip(
        &ControlSpec::Vc {
            actuator_bandwidth_hz: None,
            saturation: None,
        },
        t_end,
        dt,
    );
    let lag = simulate_strip(
        &ControlSpec::Vc {
            actuator_bandwidth_hz: Some(50.0),
            saturation: None,
        },
        t_end,
        dt,
    );
    let (r_free, r_vc, r_lag) = (rms(&free), rms(&vc), rms(&lag));
    println!("strip RMS: uncontrolled {r_free:e}, VC {r_vc:e}, VC + 50 Hz lag {r_lag:e}");
    assert!(r_free > 1e-4, "uncontrolled strip RMS {r_free}");
    assert!(r_vc < 1e-9 * r_free, "VC residual {r_vc} vs {r_free}");
    assert!(
        r_lag < 0.5 * r_free && r_lag > r_vc,
        "lagged VC {r_lag} vs {r_free}"
    );
}

fn param_name(e: &PantoError) -> String {
    match e {
        PantoError::InvalidParameter { name, .. } => name.clone(),
        other => panic!("expected InvalidParameter, got {other:?}"),
    }
}

#[test]
fn validation_errors_name_the_parameter() {
    let p = PantographParams::paper2013();
    let err = |spec: &ControlSpec, dt: f64| param_name(&Controller::new(spec, &p, dt).unwrap_err());

    // Improper transfer function.
    let e = Controller::new(
        &tf_spec(vec![1.0, 0.0, 0.0], vec![1.0, 1.0], None, None),
        &p,
        1e-3,
    )
    .unwrap_err();
    assert_eq!(param_name(&e), "control.num");
    assert!(e.to_string().contains("proper"));
    // Leading zeros do not count towards the degree.
    assert!(Controller::new(
        &tf_spec(vec![0.0, 0.0, 1.0], vec![1.0, 1.0], None, None),
        &p,
        1e-3
    )
    .is_ok());
    assert_eq!(
        err(&tf_spec(vec![1.0], vec![0.0, 0.0], None, None), 1e-3),
        "control.den"
    );
    assert_eq!(
        err(&tf_spec(vec![f64::NAN], vec![1.0], None, None), 1e-3),
        "control.num[0]"
    );
    assert_eq!(
        err(&tf_spec(vec![1.0], vec![1.0], Some(-1.0), None), 1e-3),
        "control.actuator_bandwidth_hz"
    );
    assert_eq!(
        err(&tf_spec(vec![1.0], vec![1.0], Some(600.0), None), 1e-3),
        "control.actuator_bandwidth_hz"
    );
    assert_eq!(
        err(&tf_spec(vec![1.0], vec![1.0], None, Some(0.0)), 1e-3),
        "control.saturation"
    );
    assert_eq!(err(&tf_spec(vec![1.0], vec![1.0], None, None), 0.0), "dt");
    let ss = |a: Vec<Vec<f64>>, b: Vec<f64>, c: Vec<f64>| ControlSpec::StateSpace {
        a,
        b,
        c,
        d: 0.0,
        input: MeasuredSignal::ContactForce,
        actuator_bandwidth_hz: None,
        saturation: None,
    };
    assert_eq!(
        err(&ss(vec![vec![1.0, 0.0]], vec![1.0], vec![1.0]), 1e-3),
        "control.a[0]"
    );
    assert_eq!(
        err(&ss(vec![vec![1.0]], vec![1.0, 2.0], vec![1.0]), 1e-3),
        "control.b"
    );
    assert_eq!(
        err(&ss(vec![vec![1.0]], vec![1.0], vec![]), 1e-3),
        "control.c"
    );
    // A pure gain state space (n = 0) is fine.
    assert!(Controller::new(&ss(vec![], vec![], vec![]), &p, 1e-3).is_ok());
    // I − A dt/2 singular: A = 2/dt.
    let e = Controller::new(&ss(vec![vec![2000.0]], vec![1.0], vec![1.0]), &p, 1e-3).unwrap_err();
    assert!(matches!(e, PantoError::Numerical { .. }), "{e:?}");
    // VC checks the pantograph.
    let mut bad = p.clone();
    bad.masses[2] = 0.0;
    let e = Controller::new(
        &ControlSpec::Vc {
            actuator_bandwidth_hz: None,
            saturation: None,
        },
        &bad,
        1e-3,
    )
    .unwrap_err();
    assert_eq!(param_name(&e), "pantograph.masses[2]");
}

#[test]
fn serde_forms() {
    let s: ControlSpec = serde_json::from_str(
        r#"{"kind":"transfer_function","num":[1],"den":[1,2],"input":"contact_force"}"#,
    )
    .unwrap();
    assert_eq!(s, tf_spec(vec![1.0], vec![1.0, 2.0], None, None));
    let s: ControlSpec = serde_json::from_str(
        r#"{"kind":"state_space","a":[[0]],"b":[1],"c":[1],"d":0,"input":"strip_displacement"}"#,
    )
    .unwrap();
    assert!(matches!(
        s,
        ControlSpec::StateSpace {
            saturation: None,
            actuator_bandwidth_hz: None,
            ..
        }
    ));
    assert!(serde_json::from_str::<ControlSpec>(r#"{"kind":"vc","gain":2}"#).is_err());
    let n: ControlSpec = serde_json::from_str(r#"{"kind":"none"}"#).unwrap();
    assert_eq!(n, ControlSpec::None);
    let c = Controller::new(&n, &PantographParams::paper2013(), 1e-3).unwrap();
    assert_eq!(c.trial(5.0, &BodyState::default()), (0.0, 0.0));
}
