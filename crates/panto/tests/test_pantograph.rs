//! Lumped pantograph chain: parameters, validation and matrices.

use panto::error::PantoError;
use panto::pantograph::PantographParams;

fn param_name(e: &PantoError) -> &str {
    match e {
        PantoError::InvalidParameter { name, .. } => name,
        other => panic!("expected InvalidParameter, got {other:?}"),
    }
}

#[test]
fn paper_parameters_are_table2() {
    // Reference: Table 2 of Abdullah et al. (2013), exact values.
    let p = PantographParams::paper2013();
    p.validate().unwrap();
    assert_eq!(p.n(), 3);
    assert_eq!(p.masses, vec![12.0, 5.0, 10.38]);
    assert_eq!(p.stiffnesses, vec![32992.0, 14544.0, 611.85]);
    assert_eq!(p.dampings, vec![12.31, 0.11, 50.92]);
    assert_eq!(p.static_force, 54.0);
    PantographParams::en50318_reference().validate().unwrap();
}

#[test]
fn matrices_of_the_grounded_chain() {
    // Reference: hand assembly of eqs. (4)–(6) generalised (the roof spring/damper on
    // the diagonal of the frame row); exact arithmetic on the inputs, 1e-12.
    let p = PantographParams::paper2013();
    let k = p.stiffness_matrix();
    let c = p.damping_matrix();
    let m = p.mass_matrix();
    let k_ref = [
        [32992.0, -32992.0, 0.0],
        [-32992.0, 32992.0 + 14544.0, -14544.0],
        [0.0, -14544.0, 14544.0 + 611.85],
    ];
    let c_ref = [
        [12.31, -12.31, 0.0],
        [-12.31, 12.31 + 0.11, -0.11],
        [0.0, -0.11, 0.11 + 50.92],
    ];
    for i in 0..3 {
        for j in 0..3 {
            assert!((k[(i, j)] - k_ref[i][j]).abs() < 1e-12);
            assert!((c[(i, j)] - c_ref[i][j]).abs() < 1e-12);
            let m_ref = if i == j { p.masses[i] } else { 0.0 };
            assert_eq!(m[(i, j)], m_ref);
        }
    }
    // Symmetric; rigid-body translation loads only the roof spring: K·1 = k3·e3.
    assert_eq!(k, k.transpose());
    let ones = nalgebra::DVector::from_element(3, 1.0);
    let r = &k * &ones;
    assert!(r[0].abs() < 1e-12 && r[1].abs() < 1e-12);
    assert!((r[2] - 611.85).abs() < 1e-12);
    // Body coupling and uplift helpers.
    assert!((p.roof_force(0.01, 0.1) - (611.85 * 0.01 + 50.92 * 0.1)).abs() < 1e-12);
    assert_eq!(p.uplift(80.0), 54.0);
    let a = p.state_matrix();
    assert_eq!((a.nrows(), a.ncols()), (6, 6));
    assert!((a[(3, 0)] + 32992.0 / 12.0).abs() < 1e-9);
}

#[test]
fn single_mass_chain() {
    // n = 1: the single mass is both strip and frame, on the roof spring only.
    let p = PantographParams {
        masses: vec![10.0],
        stiffnesses: vec![600.0],
        dampings: vec![40.0],
        static_force: 50.0,
        aero_coefficient: 0.002,
    };
    p.validate().unwrap();
    assert_eq!(p.stiffness_matrix()[(0, 0)], 600.0);
    assert_eq!(p.damping_matrix()[(0, 0)], 40.0);
    // Aerodynamic uplift c_a·v² at 100 m/s: 50 + 0.002·1e4 = 70 N (exact).
    assert!((p.uplift(100.0) - 70.0).abs() < 1e-12);
}

#[test]
fn validation_errors_name_the_parameter() {
    // Each invalid field must be reported by its dotted name, with the value and the
    // expected range in the message.
    let base = PantographParams::paper2013();

    let mut p = base.clone();
    p.masses[1] = -5.0;
    let e = p.validate().unwrap_err();
    assert_eq!(param_name(&e), "pantograph.masses[1]");
    let msg = e.to_string();
    assert!(
        msg.contains("pantograph.masses[1]")
            && msg.contains("-5")
            && msg.contains("in [0.001, 1e+06] (kg)")
    );

    let mut p = base.clone();
    p.stiffnesses[2] = 0.0;
    assert_eq!(
        param_name(&p.validate().unwrap_err()),
        "pantograph.stiffnesses[2]"
    );

    let mut p = base.clone();
    p.dampings[0] = f64::NAN;
    assert_eq!(
        param_name(&p.validate().unwrap_err()),
        "pantograph.dampings[0]"
    );

    let mut p = base.clone();
    p.dampings[0] = -0.1;
    assert_eq!(
        param_name(&p.validate().unwrap_err()),
        "pantograph.dampings[0]"
    );

    let mut p = base.clone();
    p.dampings.pop();
    assert_eq!(
        param_name(&p.validate().unwrap_err()),
        "pantograph.dampings"
    );

    let mut p = base.clone();
    p.stiffnesses.push(1.0);
    assert_eq!(
        param_name(&p.validate().unwrap_err()),
        "pantograph.stiffnesses"
    );

    let mut p = base.clone();
    p.static_force = -1.0;
    assert_eq!(
        param_name(&p.validate().unwrap_err()),
        "pantograph.static_force"
    );

    let mut p = base.clone();
    p.aero_coefficient = f64::INFINITY;
    assert_eq!(
        param_name(&p.validate().unwrap_err()),
        "pantograph.aero_coefficient"
    );

    let empty = PantographParams {
        masses: vec![],
        stiffnesses: vec![],
        dampings: vec![],
        static_force: 54.0,
        aero_coefficient: 0.0,
    };
    assert_eq!(
        param_name(&empty.validate().unwrap_err()),
        "pantograph.masses"
    );
    let seven = PantographParams {
        masses: vec![1.0; 7],
        stiffnesses: vec![1.0; 7],
        dampings: vec![1.0; 7],
        static_force: 54.0,
        aero_coefficient: 0.0,
    };
    assert_eq!(
        param_name(&seven.validate().unwrap_err()),
        "pantograph.masses"
    );
}

#[test]
fn invalid_parameters_never_panic_in_matrices_or_transfer_functions() {
    // Unvalidated, inconsistent input must give garbage-in values, not a panic.
    let p = PantographParams {
        masses: vec![1.0, 2.0, 3.0],
        stiffnesses: vec![1.0],
        dampings: vec![],
        static_force: 0.0,
        aero_coefficient: 0.0,
    };
    let _ = p.stiffness_matrix();
    let _ = p.damping_matrix();
    let _ = p.state_matrix();
    let _ = panto::transfer::g1_body_to_strip(&p).poles();
    let _ = panto::transfer::vc_controller_unreduced(&p).poles();
    let empty = PantographParams {
        masses: vec![],
        stiffnesses: vec![],
        dampings: vec![],
        static_force: 0.0,
        aero_coefficient: 0.0,
    };
    let _ = panto::transfer::g2_control_to_strip(&empty).poles();
    let _ = panto::transfer::vc_controller(&empty);
}

#[test]
fn serde_round_trip_and_unknown_fields() {
    let p = PantographParams::paper2013();
    let json = serde_json::to_string(&p).unwrap();
    let back: PantographParams = serde_json::from_str(&json).unwrap();
    assert_eq!(p, back);
    // aero_coefficient defaults to 0.
    let q: PantographParams = serde_json::from_str(
        r#"{"masses":[7.2,15],"stiffnesses":[4200,50],"dampings":[10,90],"static_force":120}"#,
    )
    .unwrap();
    assert_eq!(q, PantographParams::en50318_reference());
    // Unknown fields are rejected.
    let bad = serde_json::from_str::<PantographParams>(
        r#"{"masses":[1],"stiffnesses":[1],"dampings":[1],"static_force":1,"mass":3}"#,
    );
    assert!(bad.is_err());
}
