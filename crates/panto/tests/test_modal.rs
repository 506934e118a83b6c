//! The modal model (`solver.modal = true`) against the linearized mode it reduces.
//!
//! With every mode of the wire kept the modal model is the linearized model in other
//! coordinates (the residual flexibility is then zero). With the modes far above the
//! contact's frequencies kept, the dropped ones respond quasi-statically and the residual
//! flexibility represents them, so both models must give the same contact force to a small
//! fraction of it.

use panto::body_vibration::BodyVibrationSpec;
use panto::config::{CaseConfig, WireConfig};
use panto::simulation::run_case;

/// The paper's case without body motion, wire damping and drag, for `duration` s.
fn undamped_paper(duration: f64) -> CaseConfig {
    let mut cfg = CaseConfig::paper2013(300.0);
    cfg.body_vibration = BodyVibrationSpec::None;
    cfg.duration = Some(duration);
    if let WireConfig::Trolley(w) = &mut cfg.wire {
        w.damping_parameter = 0.0;
        w.drag_coefficient = 0.0;
    }
    cfg.solver.linearized = true;
    cfg
}

/// `cfg` in the modal model with the modes up to `max_frequency` Hz.
fn modal_of(cfg: &CaseConfig, max_frequency: f64) -> CaseConfig {
    let mut mc = cfg.clone();
    mc.solver.linearized = false;
    mc.solver.modal = true;
    mc.solver.modal_max_frequency = max_frequency;
    mc
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// The paper's trolley wire without wire damping or drag (so that the modal damping is
/// exact), 0.3 s at 300 km/h, 1 m elements, the modes up to 2000 Hz (307 of the 408 free
/// coordinates; the rest, all above 2000 Hz, enter only through the residual flexibility):
/// the contact force of the two models agrees to 1e-6 of its peak, the strip displacement
/// to 1e-9 m and the holder forces to 1e-6 of the peak contact force.
#[test]
fn all_modes_reproduce_the_linearized_mode() {
    let mut cfg = undamped_paper(0.3);
    if let WireConfig::Trolley(w) = &mut cfg.wire {
        w.element_length = 1.0;
    }
    let lin = run_case(&cfg).expect("linearized run");
    let mc = modal_of(&cfg, 2000.0);
    let modal = run_case(&mc).expect("modal run");
    let free = modal.stats.n_dofs - 3 - fixed_count(&mc);
    assert!(
        modal.stats.modes > free / 2 && modal.stats.modes < free,
        "{} modes of {free}",
        modal.stats.modes
    );
    let f_l = &lin.first.contact_force;
    let peak = f_l.iter().copied().fold(0.0, f64::max);
    let d = max_diff(f_l, &modal.first.contact_force);
    assert!(d <= 1e-6 * peak, "max |ΔF| = {d:e} N of {peak} N");
    let dz = max_diff(
        &lin.first.pantograph_displacement,
        &modal.first.pantograph_displacement,
    );
    assert!(dz < 1e-9, "strip displacement differs by {dz:e} m");
    let dh = max_diff(&lin.holder_force, &modal.holder_force);
    assert!(dh < 1e-6 * peak, "holder force differs by {dh:e} N");
}

/// Fixed coordinates of the case (the modes are of the free wire coordinates).
fn fixed_count(cfg: &CaseConfig) -> usize {
    let sim = panto::simulation::Simulation::new(cfg).expect("build");
    ancf::DynamicSystem::fixed_dofs(sim.system()).len()
}

/// Fewer modes: the contact force's mean and standard deviation over the run stay within
/// 1 % of the linearized mode's with the modes up to 200 Hz (observed 0.1 %), and every
/// mode is below the cut.
#[test]
fn truncated_modes_keep_the_statistics() {
    let cfg = undamped_paper(0.6);
    let lin = run_case(&cfg).expect("linearized run");
    let mc = modal_of(&cfg, 200.0);
    let modal = run_case(&mc).expect("modal run");
    assert!(modal.stats.modes > 0 && modal.stats.modes < modal.stats.n_dofs / 2);
    let st = |f: &[f64]| {
        let n = f.len() as f64;
        let mean = f.iter().sum::<f64>() / n;
        let var = f.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        (mean, var.sqrt())
    };
    let (ml, sl) = st(&lin.first.contact_force);
    let (mm, sm) = st(&modal.first.contact_force);
    assert!(((mm - ml) / ml).abs() < 0.01, "mean {mm} vs {ml}");
    assert!(((sm - sl) / sl).abs() < 0.01, "std {sm} vs {sl}");
}

/// A modal model needs a flexible wire.
#[test]
fn rigid_profile_is_refused() {
    let mut cfg = CaseConfig::paper2013(100.0);
    cfg.wire = WireConfig::Rigid(panto::config::RigidProfile {
        amplitude: 0.0,
        wavelength: 50.0,
        length: 200.0,
    });
    cfg.solver.modal = true;
    let Err(err) = run_case(&cfg) else {
        panic!("a rigid profile with solver.modal must be refused");
    };
    assert!(err.to_string().contains("solver.modal"), "{err}");
}

/// The EN 50318 catenary shortened to 3 spans with 1 m elements (1546 unknowns), the
/// contact point from 20 to 150 m at 300 km/h, droppers slack-able: with the modes up to
/// 320 Hz the modal model follows the linearized mode, slack droppers included. Tolerance
/// 1e-3 of the peak contact force and of the largest dropper force (observed: below 1e-4 N
/// for both); the run must have slack droppers (a dropper force of 0), so that their
/// correction and its residual flexibility are exercised.
#[test]
fn catenary_with_slack_droppers_follows_the_linearized_mode() {
    let mut cfg = CaseConfig::preset("en50318").expect("preset");
    cfg.speed_kmh = 300.0;
    cfg.x_start = 20.0;
    cfg.x_end = Some(150.0);
    if let WireConfig::Catenary(c) = &mut cfg.wire {
        c.n_spans = 3;
        c.element_length = 1.0;
    }
    cfg.solver.linearized = true;
    let lin = run_case(&cfg).expect("linearized run");
    let mc = modal_of(&cfg, 320.0);
    let modal = run_case(&mc).expect("modal run");
    let f_l = &lin.first.contact_force;
    let peak = f_l.iter().copied().fold(0.0, f64::max);
    let d = max_diff(f_l, &modal.first.contact_force);
    assert!(d <= 1e-3 * peak, "max |ΔF| = {d:e} N of {peak} N");
    let dmax = lin.holder_force.iter().copied().fold(0.0, f64::max);
    let dh = max_diff(&lin.holder_force, &modal.holder_force);
    assert!(
        dh <= 1e-3 * dmax,
        "dropper force differs by {dh:e} N of {dmax} N"
    );
    assert!(
        lin.holder_force.contains(&0.0),
        "no dropper went slack: the case does not test the slack correction"
    );
}
