//! Rayleigh (structural) damping of a wire: C = α·M + β·K₀, K₀ the tangent stiffness at the
//! static state.

use super::common;

use ancf::{
    rayleigh_coefficients, solve_static, AncfError, DynamicSettings, DynamicSystem,
    GeneralizedAlpha, StaticSettings, WirePoint, WireSystem,
};
use common::wires::{damping, dense, modal_damping, reduce, single_span, stiffness};
use nalgebra::DVector;
use std::f64::consts::PI;

/// ζ = α/(2ω) + βω/2 (Rayleigh's relation for proportional damping; e.g. Chopra, *Dynamics of
/// Structures*, § 11.4), the reference of the tests below.
fn zeta(alpha: f64, beta: f64, f: f64) -> f64 {
    let w = 2.0 * PI * f;
    alpha / (2.0 * w) + beta * w / 2.0
}

/// The helper inverts the relation: both requested ratios come back (to 1e-12), and invalid
/// requests are named.
#[test]
fn coefficients_reproduce_the_requested_ratios() {
    for (z1, f1, z2, f2) in [
        (0.02, 1.0, 0.02, 10.0),
        (0.01, 0.5, 0.05, 20.0),
        (0.03, 5.0, 0.02, 2.0),
    ] {
        let (a, b) = rayleigh_coefficients(z1, f1, z2, f2).expect("valid pair");
        println!("zeta {z1} at {f1} Hz, {z2} at {f2} Hz: alpha = {a:.6e} 1/s, beta = {b:.6e} s");
        assert!((zeta(a, b, f1) - z1).abs() < 1e-12);
        assert!((zeta(a, b, f2) - z2).abs() < 1e-12);
    }
    let (a, b) = rayleigh_coefficients(0.0, 1.0, 0.0, 3.0).expect("no damping");
    assert_eq!((a, b), (0.0, 0.0));
    let named = |r: ancf::Result<(f64, f64)>| match r {
        Err(AncfError::InvalidParameter { name, .. }) => name,
        other => panic!("expected an invalid parameter, got {other:?}"),
    };
    assert_eq!(named(rayleigh_coefficients(-0.1, 1.0, 0.02, 10.0)), "zeta1");
    assert_eq!(named(rayleigh_coefficients(0.02, 0.0, 0.02, 10.0)), "f1");
    assert_eq!(named(rayleigh_coefficients(0.02, 1.0, 0.02, 1.0)), "f2");
    assert_eq!(named(rayleigh_coefficients(0.02, 1.0, 0.5, 2.0)), "zeta2");
    assert_eq!(named(rayleigh_coefficients(0.02, 1.0, 0.001, 2.0)), "zeta2");
    assert_eq!(
        named(rayleigh_coefficients(0.02, 1.0, f64::NAN, 2.0)),
        "zeta2"
    );
}

/// A sagged 20 m span of the paper's wire (gravity on, no Kelvin–Voigt damping, no drag):
/// the modal damping ratios φᵀCφ/(2ωφᵀMφ) of its first modes equal α/(2ω) + βω/2.
/// Tolerance 1e-6 (C is exactly α·M + β·K₀ on the wire's coordinates).
#[test]
fn modal_ratios_follow_rayleigh_relation() {
    let model = single_span(20.0, 0.25, 19_600.0, 9.8, false);
    let mut sys = WireSystem::new(model).expect("system");
    let mut q = sys.model.initial_coordinates().to_vec();
    solve_static(&mut sys, &mut q, &StaticSettings::default()).expect("static");
    let (alpha, beta) = rayleigh_coefficients(0.02, 2.0, 0.04, 40.0).expect("coefficients");
    sys.model
        .set_rayleigh_damping(0, alpha, beta, &q)
        .expect("damping");
    assert_eq!(sys.model.rayleigh_damping(0), Some((alpha, beta)));
    let fixed = sys.fixed_dofs().to_vec();
    let k = reduce(&stiffness(&mut sys, &q), &fixed);
    let m = reduce(&dense(&sys, sys.mass_values()), &fixed);
    let c = reduce(&damping(&mut sys, &q), &fixed);
    for (n, (f, z)) in modal_damping(&k, &m, &c).iter().take(6).enumerate() {
        let reference = zeta(alpha, beta, *f);
        println!(
            "mode {}: {f:.4} Hz, zeta {z:.6} (relation {reference:.6})",
            n + 1
        );
        assert!((z - reference).abs() < 1e-6 * reference.max(1e-3));
    }
}

/// Free decay of the first span mode, measured from the time history.
///
/// A sagged 20 m span of the paper's wire (T = 19.6 kN, gravity, no Kelvin–Voigt damping,
/// no drag) with Rayleigh damping requested as ζ = 2 % at 2 Hz and 4 % at 40 Hz is started
/// from its static state with the velocity of its first mode (an eigenvector of K₀x = ω²Mx;
/// 1 mm amplitude) and integrated with the trapezoidal rule (ρ∞ = 1, no numerical damping),
/// 400 steps per period, over 8 periods. The peaks of the mid-span deflection decay as
/// exp(−ζω_n t): a least-squares line through ln(peak) against time gives ζω_n, the mean peak
/// spacing gives ω_d, and ζ = σ/√(ω_d² + σ²).
///
/// Reference: ζ = α/(2ω_n) + βω_n/2 at the measured frequency. Tolerance 2 % (issue 11).
#[test]
fn free_decay_of_a_span_mode_gives_the_requested_ratio() {
    let l = 20.0;
    let model = single_span(l, 0.25, 19_600.0, 9.8, false);
    let mut sys = WireSystem::new(model).expect("system");
    let mut q = sys.model.initial_coordinates().to_vec();
    solve_static(&mut sys, &mut q, &StaticSettings::default()).expect("static");
    let (alpha, beta) = rayleigh_coefficients(0.02, 2.0, 0.04, 40.0).expect("coefficients");
    sys.model
        .set_rayleigh_damping(0, alpha, beta, &q)
        .expect("damping");

    // First mode of (K₀, M) on the free coordinates.
    let fixed = sys.fixed_dofs().to_vec();
    let n = q.len();
    let free: Vec<usize> = (0..n).filter(|i| !fixed.contains(i)).collect();
    let k = reduce(&stiffness(&mut sys, &q), &fixed);
    let m = reduce(&dense(&sys, sys.mass_values()), &fixed);
    let chol = m.clone().cholesky().expect("SPD mass").l();
    let linv = chol.try_inverse().expect("invertible");
    let a = &linv * (0.5 * (&k + k.transpose())) * linv.transpose();
    let eig = (0.5 * (&a + a.transpose())).symmetric_eigen();
    let (i1, w2) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|x, y| x.1.total_cmp(y.1))
        .expect("a mode");
    let omega = w2.sqrt();
    let phi: DVector<f64> = linv.transpose() * eig.eigenvectors.column(i1);
    let mid = sys
        .model
        .locate(WirePoint {
            wire: 0,
            x: l / 2.0,
        })
        .expect("mid-span");
    let mid_dof = sys.model.vertical_dof_near(0, l / 2.0).expect("node");
    let k_mid = free
        .iter()
        .position(|&j| j == mid_dof)
        .expect("free mid-span");
    let scale = 1e-3 * omega / phi[k_mid];
    let mut v = vec![0.0; n];
    for (r, &j) in free.iter().enumerate() {
        v[j] = scale * phi[r];
    }

    let period = 2.0 * PI / omega;
    let settings = DynamicSettings {
        dt: period / 400.0,
        rho_inf: 1.0,
        tolerance: 1e-10,
        ..DynamicSettings::default()
    };
    let mut integ = GeneralizedAlpha::new(&sys, settings).expect("integrator");
    integ.initialize(&mut sys, 0.0, &q, &v).expect("init");
    let z0 = sys.model.height(&q, &mid);
    let mut history = vec![(0.0, 0.0)];
    while integ.time() < 8.0 * period {
        integ.step(&mut sys).expect("step");
        history.push((integ.time(), sys.model.height(integ.q(), &mid) - z0));
    }
    // Peaks: local maxima, refined by a parabola through three samples.
    let mut peaks = Vec::new();
    for w in history.windows(3) {
        let ((t0, a0), (_, a1), (_, a2)) = (w[0], w[1], w[2]);
        if a1 > a0 && a1 >= a2 && a1 > 0.0 {
            let h = settings.dt;
            let d = a0 - 2.0 * a1 + a2;
            let s = 0.5 * (a0 - a2) / d;
            peaks.push((t0 + h * (1.0 + s), a1 - 0.25 * (a0 - a2) * s));
        }
    }
    assert!(peaks.len() >= 6, "too few peaks: {}", peaks.len());
    let np = peaks.len() as f64;
    let (mt, ml) = peaks
        .iter()
        .fold((0.0, 0.0), |(st, sl), (t, p)| (st + t, sl + p.ln()));
    let (mt, ml) = (mt / np, ml / np);
    let (sxy, sxx) = peaks.iter().fold((0.0, 0.0), |(sxy, sxx), (t, p)| {
        (sxy + (t - mt) * (p.ln() - ml), sxx + (t - mt) * (t - mt))
    });
    let sigma = -sxy / sxx;
    let td = (peaks[peaks.len() - 1].0 - peaks[0].0) / (np - 1.0);
    let wd = 2.0 * PI / td;
    let wn = (wd * wd + sigma * sigma).sqrt();
    let measured = sigma / wn;
    let reference = zeta(alpha, beta, wn / (2.0 * PI));
    let rel = (measured - reference) / reference;
    println!(
        "mode 1: {:.4} Hz (eigenvalue {:.4} Hz); {} peaks; decay rate {sigma:.5} 1/s; zeta \
         measured {measured:.5}, relation {reference:.5} ({:+.3} %)",
        wn / (2.0 * PI),
        omega / (2.0 * PI),
        peaks.len(),
        100.0 * rel
    );
    assert!(rel.abs() < 0.02);
}

/// Invalid coefficients are named by the wire; zero coefficients remove the damping.
#[test]
fn invalid_coefficients_are_named() {
    let mut model = single_span(10.0, 0.5, 19_600.0, 9.8, false);
    let q = model.initial_coordinates().to_vec();
    match model.set_rayleigh_damping(0, -1.0, 0.0, &q) {
        Err(AncfError::InvalidParameter { name, .. }) => assert_eq!(name, "wire.rayleigh_alpha"),
        other => panic!("expected an error, got {other:?}"),
    }
    match model.set_rayleigh_damping(0, 0.0, f64::INFINITY, &q) {
        Err(AncfError::InvalidParameter { name, .. }) => assert_eq!(name, "wire.rayleigh_beta"),
        other => panic!("expected an error, got {other:?}"),
    }
    assert!(model.set_rayleigh_damping(1, 0.1, 0.0, &q).is_err());
    assert!(model.set_rayleigh_damping(0, 0.1, 0.0, &q[1..]).is_err());
    model.set_rayleigh_damping(0, 0.1, 1e-4, &q).expect("valid");
    assert!(model.rayleigh_damping(0).is_some());
    model.set_rayleigh_damping(0, 0.0, 0.0, &q).expect("valid");
    assert!(model.rayleigh_damping(0).is_none());
}
