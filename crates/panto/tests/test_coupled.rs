//! Acceptance tests of the coupled pantograph–contact simulation (issue 3), each against an
//! independent reference stated in its comment.

use nalgebra::{Complex, DMatrix, DVector};
use panto::body_vibration::BodyVibrationSpec;
use panto::config::{CaseConfig, FreeTrack, RigidProfile, WireConfig};
use panto::controller::{ControlSpec, MeasuredSignal};
use panto::pantograph::PantographParams;
use panto::simulation::{run_case, CaseOutput};
use panto::transfer::{g1_body_to_strip, g2_control_to_strip, vc_controller};

fn rigid_case(speed_kmh: f64, profile: RigidProfile, duration: f64) -> CaseConfig {
    let mut cfg = CaseConfig::paper2013_body_at_rest(speed_kmh);
    cfg.wire = WireConfig::Rigid(profile);
    cfg.duration = Some(duration);
    cfg.solver.dt = 1e-4;
    cfg
}

/// Least-squares fit of c0 + a·sin(ωt) + b·cos(ωt) on samples with t ≥ t_from; returns the
/// complex amplitude b + i·a (so that x(t) = Re(X e^{iωt}) up to the mean).
fn phasor(t: &[f64], x: &[f64], omega: f64, t_from: f64) -> Complex<f64> {
    let rows: Vec<usize> = (0..t.len()).filter(|&i| t[i] >= t_from).collect();
    let a = DMatrix::from_fn(rows.len(), 3, |r, c| {
        let ti = t[rows[r]];
        match c {
            0 => 1.0,
            1 => (omega * ti).sin(),
            _ => (omega * ti).cos(),
        }
    });
    let y = DVector::from_fn(rows.len(), |r, _| x[rows[r]]);
    let sol = (a.transpose() * &a)
        .lu()
        .solve(&(a.transpose() * y))
        .expect("fit");
    // x = b cos + a sin = Re((b - i a) e^{iωt})
    Complex::new(sol[2], -sol[1])
}

fn column(out: &CaseOutput, col: usize) -> Vec<f64> {
    out.first
        .pantograph_displacement
        .iter()
        .skip(col)
        .step_by(out.first.n_masses)
        .copied()
        .collect()
}

/// On a rigid flat surface the pantograph is in static equilibrium whatever its speed.
/// Reference: the static balance f_1 = static uplift (54 N). Tolerance 0.1 % (issue 3).
#[test]
fn flat_rigid_wire_gives_static_force() {
    let out = run_case(&rigid_case(
        200.0,
        RigidProfile {
            amplitude: 0.0,
            wavelength: 10.0,
            length: 100.0,
        },
        1.0,
    ))
    .expect("run");
    let worst = out
        .first
        .contact_force
        .iter()
        .map(|f| (f - 54.0).abs() / 54.0)
        .fold(0.0, f64::max);
    println!("max |f - 54|/54 = {worst:.2e} over {} samples", out.len());
    assert!(worst < 1e-3);
}

/// A sinusoidal rigid profile z = A sin(2πx/λ) at speed v excites the pantograph at
/// ω = 2πv/λ. Reference: the steady harmonic response of the linear chain with the contact
/// spring and damper, (K + k_c e₁e₁ᵀ − ω²M + iω(C + c_c e₁e₁ᵀ))·Y = (k_c + iωc_c)·Z·e₁ and
/// F = (k_c + iωc_c)(Y₁ − Z). Tolerance 1 % on |F| (issue 3) at 1.5, 4 and 9 Hz; the amplitude
/// is chosen for |F| ≈ 20 N so contact is never lost.
#[test]
fn sinusoidal_profile_matches_harmonic_response() {
    let p = PantographParams::paper2013();
    let (kc, cc) = (39_000.0, 120.0);
    let lambda = 5.0;
    for f in [1.5, 4.0, 9.0] {
        let omega = 2.0 * std::f64::consts::PI * f;
        let n = p.n();
        let mut a = DMatrix::<Complex<f64>>::zeros(n, n);
        let (m, c, k) = (p.mass_matrix(), p.damping_matrix(), p.stiffness_matrix());
        for i in 0..n {
            for j in 0..n {
                a[(i, j)] = Complex::new(k[(i, j)] - omega * omega * m[(i, j)], omega * c[(i, j)]);
            }
        }
        let zc = Complex::new(kc, omega * cc);
        a[(0, 0)] += zc;
        let mut rhs = DVector::<Complex<f64>>::zeros(n);
        rhs[0] = zc;
        let y = a.lu().solve(&rhs).expect("solve");
        let f_unit = (zc * (y[0] - Complex::new(1.0, 0.0))).norm();
        let amp = 20.0 / f_unit;
        let v = f * lambda;
        let duration = 10.0;
        let cfg = rigid_case(
            v * 3.6,
            RigidProfile {
                amplitude: amp,
                wavelength: lambda,
                length: v * duration + 1.0,
            },
            duration,
        );
        let out = run_case(&cfg).expect("run");
        let force = phasor(&out.time, &out.first.contact_force, omega, 6.0).norm();
        let reference = amp * f_unit;
        let rel = (force - reference).abs() / reference;
        println!("{f} Hz (v = {v} m/s, A = {:.3} mm): |F| = {force:.4} N, analytic {reference:.4} N, diff {:.3} %", amp * 1e3, 100.0 * rel);
        assert!(rel < 0.01);
        let kept = out
            .time
            .iter()
            .zip(&out.first.contact_force)
            .all(|(&t, &x)| t < 6.0 || x > 0.0);
        assert!(kept, "contact must be kept in the evaluated window");
    }
}

/// Vibration-cancellation control on a rigid flat wire under body vibration.
/// Reference: the VC law cancels the frame force from the body exactly (G1 − K·G2 = 0), so the
/// strip displacement response to y_B must drop by at least 40 dB (issue 3) against no control.
#[test]
fn vc_cancels_body_vibration_on_rigid_wire() {
    let mut rms = Vec::new();
    for control in [
        ControlSpec::None,
        ControlSpec::Vc {
            actuator_bandwidth_hz: None,
            saturation: None,
        },
    ] {
        let mut cfg = rigid_case(
            200.0,
            RigidProfile {
                amplitude: 0.0,
                wavelength: 10.0,
                length: 100.0,
            },
            1.5,
        );
        cfg.body_vibration = BodyVibrationSpec::RandomSine {
            amplitude: 0.005,
            f_min: 0.5,
            f_max: 16.0,
            seed: 3,
            hold_time: 0.2,
        };
        cfg.control = control;
        let out = run_case(&cfg).expect("run");
        let strip = column(&out, 0);
        let s0 = strip[0];
        let r = (strip.iter().map(|s| (s - s0).powi(2)).sum::<f64>() / strip.len() as f64).sqrt();
        rms.push(r);
    }
    // With an ideal actuator the cancellation is exact up to round-off (rms ~ 0); cap the
    // printed figure at the round-off level.
    let db = 20.0 * (rms[0] / rms[1].max(1e-15)).log10();
    println!(
        "strip rms: none {:.3e} m, vc {:.3e} m, reduction {db:.1} dB",
        rms[0], rms[1]
    );
    assert!(db >= 40.0);
}

/// G1, G2 and K derived from the parameters against a direct frequency sweep of the simulated
/// free pantograph (no contact, stationary). G1 = Y₁/Y_B from a pure-sine body motion;
/// G2 from a second run with f_c = y_B (a unit transfer-function controller):
/// Y₁' = (G1 + G2)·Y_B. Tolerance 1 % (issue 3) on G1, G2 and K = G1/G2 at 1, 5 and 12 Hz.
#[test]
fn transfer_functions_match_simulated_sweep() {
    let p = PantographParams::paper2013();
    let (g1, g2, k) = (
        g1_body_to_strip(&p),
        g2_control_to_strip(&p),
        vc_controller(&p),
    );
    for f in [1.0, 5.0, 12.0] {
        let omega = 2.0 * std::f64::consts::PI * f;
        let mut ratios = Vec::new();
        for unit_control in [false, true] {
            let mut cfg = CaseConfig::paper2013_body_at_rest(0.0);
            cfg.wire = WireConfig::Free(FreeTrack { length: 100.0 });
            cfg.duration = Some(10.0);
            cfg.solver.dt = 1e-4;
            cfg.body_vibration = BodyVibrationSpec::RandomSine {
                amplitude: 0.002,
                f_min: f,
                f_max: f,
                seed: 5,
                hold_time: 0.2,
            };
            if unit_control {
                cfg.control = ControlSpec::TransferFunction {
                    num: vec![1.0],
                    den: vec![1.0],
                    input: MeasuredSignal::BodyDisplacement,
                    actuator_bandwidth_hz: None,
                    saturation: None,
                };
            }
            let out = run_case(&cfg).expect("run");
            let yb = phasor(&out.time, &out.first.body_displacement, omega, 5.0);
            let y1 = phasor(&out.time, &column(&out, 0), omega, 5.0);
            ratios.push(y1 / yb);
        }
        let s = Complex::new(0.0, omega);
        let g1_sim = ratios[0];
        let g2_sim = ratios[1] - ratios[0];
        let k_sim = g1_sim / g2_sim;
        for (name, sim, model) in [
            ("G1", g1_sim, g1.eval(s)),
            ("G2", g2_sim, g2.eval(s)),
            ("K", k_sim, k.eval(s)),
        ] {
            let rel = (sim - model).norm() / model.norm();
            println!(
                "{f:>4} Hz {name}: simulated {sim:.5e}, derived {model:.5e}, diff {:.3} %",
                100.0 * rel
            );
            assert!(rel < 0.01, "{name} at {f} Hz");
        }
    }
}

fn paper_case_stats(speed: f64, dt: f64, h: f64, vibration: bool) -> (f64, f64, f64) {
    let mut cfg = CaseConfig::paper2013_body_at_rest(speed);
    cfg.solver.dt = dt;
    if let WireConfig::Trolley(w) = &mut cfg.wire {
        w.element_length = h;
    }
    if vibration {
        cfg.body_vibration = BodyVibrationSpec::stress_random_sine();
    }
    let out = run_case(&cfg).expect("paper case");
    let f = &out.first.contact_force;
    let n = f.len() as f64;
    let mean = f.iter().sum::<f64>() / n;
    let std = (f.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
    let max = f.iter().copied().fold(f64::MIN, f64::max);
    println!("v = {speed} km/h, dt = {dt:e}, h = {h}: mean {mean:.3} N, std {std:.3} N, max {max:.2} N, wall {:.2} s", out.wall_time);
    (mean, std, max)
}

/// The paper's case at 100 km/h without body vibration. Reference: the nominal (static)
/// contact force of 54 N; tolerance 2 % on the mean (issue 3).
#[test]
fn paper_case_100kmh_mean_is_nominal() {
    let (mean, _, _) = paper_case_stats(100.0, 2e-4, 0.25, false);
    assert!((mean - 54.0).abs() / 54.0 < 0.02, "mean {mean}");
}

/// Convergence of the paper's case at 300 km/h (with body vibration): halving the time step,
/// and separately the element length, changes the contact-force standard deviation by less
/// than 2 % (issue 3, DESIGN §4).
#[test]
fn paper_case_300kmh_converges_in_dt_and_element_length() {
    let (_, s0, _) = paper_case_stats(300.0, 2e-4, 0.25, true);
    let (_, s_dt, _) = paper_case_stats(300.0, 1e-4, 0.25, true);
    let (_, s_h, _) = paper_case_stats(300.0, 2e-4, 0.125, true);
    let d_dt = (s_dt - s0).abs() / s0;
    let d_h = (s_h - s0).abs() / s0;
    println!(
        "std change: halving dt {:.3} %, halving element length {:.3} %",
        100.0 * d_dt,
        100.0 * d_h
    );
    assert!(d_dt < 0.02 && d_h < 0.02);
}

/// A run above the wave speed √(T/ρA) ≈ 389 km/h works and says it is supercritical.
#[test]
fn supercritical_speed_warns() {
    let mut cfg = CaseConfig::paper2013_body_at_rest(400.0);
    cfg.x_end = Some(20.0);
    let out = run_case(&cfg).expect("run at 400 km/h");
    assert!(
        out.warnings.iter().any(|w| w.contains("supercritical")),
        "{:?}",
        out.warnings
    );
}

/// Configuration errors name the parameter.
#[test]
fn invalid_configuration_names_the_field() {
    let mut cfg = CaseConfig::paper2013_body_at_rest(-5.0);
    assert!(run_case(&cfg)
        .expect_err("negative speed")
        .to_string()
        .contains("speed_kmh"));
    cfg.speed_kmh = 0.0;
    assert!(run_case(&cfg)
        .expect_err("no duration")
        .to_string()
        .contains("duration"));
    cfg.speed_kmh = 100.0;
    cfg.solver.dt = 0.0;
    assert!(run_case(&cfg)
        .expect_err("dt")
        .to_string()
        .contains("solver.dt"));
    cfg.solver.dt = 2e-4;
    cfg.pantograph.masses[1] = -1.0;
    assert!(run_case(&cfg)
        .expect_err("mass")
        .to_string()
        .contains("pantograph.masses[1]"));
}

/// Repeated contact loss and re-contact on a rigid flat surface, driven by a strong 5 Hz body
/// motion (A = 30 mm, well past the amplitude at which the strip lifts off). A spurious
/// impulse at re-contact would grow as the step shrinks (an impulse delivered in one step is a
/// force ∝ 1/dt). Reference: convergence in dt — halving the step twice must change the
/// peak contact force and the contact-loss ratio by less than 2 %, and the force at the
/// first sample after each re-contact must stay below c_c·|approach speed| + k_c·(one step of
/// penetration) + 1 N: the penalty law applied at the instant of contact, nothing more.
#[test]
fn re_contact_injects_no_impulse() {
    let mut peaks = Vec::new();
    for dt in [2e-4, 1e-4, 5e-5] {
        let mut cfg = rigid_case(
            100.0,
            RigidProfile {
                amplitude: 0.0,
                wavelength: 10.0,
                length: 100.0,
            },
            2.0,
        );
        cfg.solver.dt = dt;
        cfg.output.interval = dt;
        cfg.body_vibration = BodyVibrationSpec::RandomSine {
            amplitude: 0.03,
            f_min: 5.0,
            f_max: 5.0,
            seed: 2,
            hold_time: 0.2,
        };
        let out = run_case(&cfg).expect("bouncing run");
        let n = out.len();
        let loss = out.first.in_contact.iter().filter(|&&c| c == 0.0).count() as f64 / n as f64;
        let strip = column(&out, 0);
        let mut worst_excess: f64 = 0.0;
        for i in 1..n {
            if out.first.in_contact[i] == 1.0 && out.first.in_contact[i - 1] == 0.0 {
                let approach = ((strip[i] - strip[i - 1]) / dt).abs();
                let bound = 120.0 * approach + 39_000.0 * approach * dt + 1.0;
                worst_excess = worst_excess.max(out.first.contact_force[i] - bound);
            }
        }
        let peak = out.first.contact_force.iter().copied().fold(0.0, f64::max);
        println!("dt = {dt:e}: peak force {peak:.3} N, contact loss {:.3} %, worst force above the re-contact bound {worst_excess:.3} N", 100.0 * loss);
        assert!(loss > 0.05, "the case must actually lose contact");
        assert!(worst_excess <= 0.0);
        peaks.push((peak, loss));
    }
    for w in peaks.windows(2) {
        assert!(
            (w[1].0 - w[0].0).abs() / w[0].0 < 0.02,
            "peak force not converged: {peaks:?}"
        );
        assert!(
            (w[1].1 - w[0].1).abs() / w[0].1 < 0.02,
            "contact loss not converged: {peaks:?}"
        );
    }
}

/// Two pantographs in one run, 20 m apart, each with its own channels. On a rigid flat
/// surface both must carry exactly the static force (reference: static balance, 0.1 %); on
/// the paper's wire the second one runs into the waves of the first, so their forces differ,
/// while the static state still gives each its 54 N at rest.
#[test]
fn two_pantographs_are_recorded() {
    use panto::config::TrailingPantograph;
    let mut cfg = rigid_case(
        200.0,
        RigidProfile {
            amplitude: 0.0,
            wavelength: 10.0,
            length: 100.0,
        },
        0.5,
    );
    cfg.x_start = 20.0;
    cfg.trailing = vec![TrailingPantograph {
        distance: 20.0,
        pantograph: Some(PantographParams::en50318_reference()),
        control: None,
        body_vibration: None,
    }];
    let out = run_case(&cfg).expect("two pantographs on a rigid wire");
    assert_eq!(out.trailing.len(), 1);
    let second = &out.trailing[0];
    assert_eq!(second.contact_force.len(), out.len());
    assert_eq!(second.n_masses, 2);
    let f2 = PantographParams::en50318_reference().static_force;
    for (a, b) in out.first.contact_force.iter().zip(&second.contact_force) {
        assert!(
            (a - 54.0).abs() < 0.054 && (b - f2).abs() < 1e-3 * f2,
            "{a} {b}"
        );
    }
    assert!((second.contact_position[0] - 0.0).abs() < 1e-12);

    let mut cfg = CaseConfig::paper2013_body_at_rest(250.0);
    cfg.x_start = 20.0;
    cfg.x_end = Some(80.0);
    cfg.trailing = vec![TrailingPantograph {
        distance: 20.0,
        pantograph: None,
        control: None,
        body_vibration: None,
    }];
    let out = run_case(&cfg).expect("two pantographs on the paper wire");
    let (a, b) = (&out.first.contact_force, &out.trailing[0].contact_force);
    let diff = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    println!("two pantographs at 250 km/h: first starts at {:.2} N, second at {:.2} N; max difference {diff:.2} N", a[0], b[0]);
    assert!(
        diff > 1.0,
        "the trailing pantograph must see a different force"
    );
}
