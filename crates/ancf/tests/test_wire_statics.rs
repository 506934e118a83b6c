//! Static validation of tensioned ANCF wires against analytic references.

use super::common;

use ancf::{
    solve_static, CableSection, Model, StaticSettings, TrolleyWireParams, WireEnd, WirePoint,
    WireSpec, WireSystem,
};
use common::elastica::elastica_tip;
use common::wires::{paper_section, single_span};
use nalgebra::Vector2;

/// Static deflection under a point load of one tensioned span without holders.
///
/// Reference: the taut string, w(a) = P·a·(L − a)/(T·L). Tolerance 1 %: the wire's bending
/// stiffness stiffens it by about 2·λ/L with λ = √(EI/T) = 0.137 m, i.e. 0.55 % for the
/// paper's wire on L = 50 m (EI = 367 N·m², T = 19.6 kN); the measured difference is printed.
#[test]
fn point_load_on_taut_span_matches_string_formula() {
    let (l, t, p) = (50.0, 19_600.0, 200.0);
    let sec = paper_section(false);
    let lambda = (sec.bending_stiffness / t).sqrt();
    println!(
        "EI = {:.1} N m^2, sqrt(EI/T) = {lambda:.4} m, 2 sqrt(EI/T)/L = {:.3} %",
        sec.bending_stiffness,
        200.0 * lambda / l
    );
    for a in [12.5, 25.0] {
        let mut model = single_span(l, 0.25, t, 0.0, false);
        model
            .add_point_load(WirePoint { wire: 0, x: a }, Vector2::new(0.0, -p))
            .expect("load");
        let mut sys = WireSystem::new(model).expect("system");
        let mut q = sys.model.initial_coordinates().to_vec();
        let rep = solve_static(&mut sys, &mut q, &StaticSettings::default()).expect("static");
        let dof = sys.model.vertical_dof_near(0, a).expect("node");
        let w = -q[dof];
        let reference = p * a * (l - a) / (t * l);
        let rel = (w - reference).abs() / reference;
        println!(
            "a = {a} m: w = {w:.6} m, string {reference:.6} m, diff {:.3} % ({} Newton its)",
            100.0 * rel,
            rep.iterations
        );
        assert!(rel < 0.01, "deflection {w} vs {reference}");
    }
}

/// The paper's 2-span wire (Table 1, 10 holders per span) in static equilibrium under gravity.
///
/// Reference: the balance-weight tension T = 19 600 N; tolerance 0.5 % (issue 2) on the axial
/// force EA·ε at every element midpoint. Also prints the sag between holders, to compare with
/// the string estimate w·a²/(8T) for holder spacing a = 5 m (2.6 mm); the holders themselves
/// sit at z = 0 (their preloads are the reactions of rigid holders, see test_holder_preload),
/// and the wire's bending stiffness lowers the sag between them to about 2.3-2.4 mm.
#[test]
fn paper_wire_static_tension_and_sag() {
    let params = TrolleyWireParams::default();
    let built = params.build().expect("paper wire");
    let mut sys = WireSystem::new(built.model).expect("system");
    let mut q = sys.model.initial_coordinates().to_vec();
    let rep = solve_static(&mut sys, &mut q, &StaticSettings::default()).expect("static");
    let ne = sys.model.n_elements(0);
    let mut worst: f64 = 0.0;
    for e in 0..ne {
        let n = sys.model.axial_force(&q, 0, e, 0.5).expect("element");
        worst = worst.max((n - params.tension).abs() / params.tension);
    }
    println!(
        "static solve: {} iterations, {} load steps; max |N - T|/T = {:.2e}",
        rep.iterations, rep.load_steps, worst
    );
    assert!(worst < 0.005, "tension deviates by {worst}");
    let z = |x: f64| q[sys.model.vertical_dof_near(0, x).expect("node")];
    let w = params.section().mass_per_length * params.gravity;
    let a = params.span_length / params.holders_per_span as f64;
    println!(
        "string sag between holders w a^2/(8T) = {:.3} mm",
        1e3 * w * a * a / (8.0 * params.tension)
    );
    for k in 0..4 {
        let xh = params.holder_positions()[k];
        let xm = xh + 0.5 * a;
        println!(
            "holder at {xh:5.2} m: z = {:+.3} mm; mid-way at {xm:5.2} m: z = {:+.3} mm; sag {:.3} mm",
            1e3 * z(xh),
            1e3 * z(xm),
            1e3 * (z(xh) - z(xm))
        );
    }
    let mid = z(params.holder_positions()[4] + 0.5 * a);
    assert!(mid < 0.0 && mid > -0.01, "mid-span height {mid} m");
}

/// Cantilever under a large tip load, against the Euler elastica.
///
/// Reference: `elastica_tip(α)` (shooting solution, checked against Bisshopp & Drucker 1945)
/// for α = P·L²/EI = 1, 3, 10. Tolerance 1 % on the vertical tip deflection (issue 2). The
/// cable is made nearly inextensible (EA/P = 1e5: axial strain ≤ 1e-5) so the elastica's assumption holds.
#[test]
fn cantilever_matches_elastica() {
    let (l, ei) = (2.0, 100.0);
    for alpha in [1.0, 3.0, 10.0] {
        let p = alpha * ei / (l * l);
        let section = CableSection {
            axial_stiffness: 1e5 * p,
            bending_stiffness: ei,
            mass_per_length: 1.0,
            axial_damping: 0.0,
            bending_damping: 0.0,
        };
        let mut model = Model::new(vec![WireSpec {
            name: "cantilever".into(),
            x_start: 0.0,
            x_end: l,
            height: 0.0,
            section,
            tension: 0.0,
            element_length: l / 32.0,
            drag_coefficient: 0.0,
            gravity: 0.0,
            supports: vec![],
            nodes_at: vec![],
            left: WireEnd::Clamped,
            right: WireEnd::Free,
        }])
        .expect("cantilever");
        model
            .add_point_load(WirePoint { wire: 0, x: l }, Vector2::new(0.0, -p))
            .expect("tip load");
        let mut sys = WireSystem::new(model).expect("system");
        let mut q = sys.model.initial_coordinates().to_vec();
        let rep = solve_static(&mut sys, &mut q, &StaticSettings::default()).expect("static");
        let tip = sys.model.vertical_dof_near(0, l).expect("tip");
        let (dx_ref, dz_ref) = elastica_tip(alpha);
        let dz = -q[tip] / l;
        let dx = 1.0 - q[tip - 1] / l;
        let rel = (dz - dz_ref).abs() / dz_ref;
        println!(
            "alpha = {alpha}: tip dz/L = {dz:.5} (elastica {dz_ref:.5}, diff {:.3} %), dx/L = {dx:.5} (elastica {dx_ref:.5}); {} its, {} load steps",
            100.0 * rel,
            rep.iterations,
            rep.load_steps
        );
        assert!(rel < 0.01);
        assert!((dx - dx_ref).abs() < 0.01 * dx_ref.max(0.01));
    }
}

/// Bad input gives typed errors, not panics.
#[test]
fn invalid_parameters_are_reported_by_name() {
    let params = TrolleyWireParams {
        tension: -1.0,
        ..TrolleyWireParams::default()
    };
    let Err(err) = params.build() else {
        panic!("must fail")
    };
    assert!(err.to_string().contains("wire.tension"), "{err}");
    let params = TrolleyWireParams {
        element_length: 0.0,
        ..TrolleyWireParams::default()
    };
    let Err(err) = params.build() else {
        panic!("must fail")
    };
    assert!(err.to_string().contains("wire.element_length"), "{err}");
    for (params, name) in [
        (
            TrolleyWireParams {
                rayleigh_alpha: -1.0,
                ..TrolleyWireParams::default()
            },
            "wire.rayleigh_alpha",
        ),
        (
            TrolleyWireParams {
                rayleigh_beta: f64::NAN,
                ..TrolleyWireParams::default()
            },
            "wire.rayleigh_beta",
        ),
    ] {
        let Err(err) = params.build() else {
            panic!("must fail")
        };
        assert!(err.to_string().contains(name), "{err}");
    }
}
