//! Runs the paper's case at a speed and prints contact-force statistics and solver work.
//!
//! `cargo run --release -p panto --example paper_case -- 300 [vc] [dt] [element_length]`
//!
//! Environment: `CATENARY[=h]` (EN 50318 catenary), `SPANS` (spans of the trolley wire), `XEND` (end of the run, m), `TOL`,
//! `FULL` (full Newton), `DUMP` (print the channels).

use panto::body_vibration::BodyVibrationSpec;
use panto::config::{CaseConfig, WireConfig};
use panto::controller::ControlSpec;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let speed: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(300.0);
    let vc = args.get(2).is_some_and(|s| s == "vc");
    let mut cfg = CaseConfig::paper2013(speed);
    cfg.body_vibration = BodyVibrationSpec::paper2013();
    if vc {
        cfg.control = ControlSpec::Vc {
            actuator_bandwidth_hz: None,
            saturation: None,
            lever_length: 1.0,
        };
    }
    if let Some(dt) = args.get(3).and_then(|s| s.parse().ok()) {
        cfg.solver.dt = dt;
    }
    if let (Some(h), WireConfig::Trolley(w)) = (
        args.get(4).and_then(|s| s.parse::<f64>().ok()),
        &mut cfg.wire,
    ) {
        w.element_length = h;
    }
    if let (Some(n), WireConfig::Trolley(w)) = (
        std::env::var("SPANS")
            .ok()
            .and_then(|s| s.parse::<usize>().ok()),
        &mut cfg.wire,
    ) {
        w.n_spans = n;
    }
    if let Ok(h) = std::env::var("CATENARY") {
        let mut c = ancf::CatenaryParams::default();
        if let Ok(h) = h.parse::<f64>() {
            c.element_length = h;
        }
        cfg.wire = WireConfig::Catenary(c);
        cfg.pantograph = panto::pantograph::PantographParams::en50318_reference();
        cfg.contact.stiffness = 50_000.0;
        cfg.contact.damping = 0.0;
        cfg.body_vibration = BodyVibrationSpec::None;
    }
    if let Some(x) = std::env::var("XEND").ok().and_then(|s| s.parse().ok()) {
        cfg.x_end = Some(x);
    }
    if let Some(tol) = std::env::var("TOL").ok().and_then(|s| s.parse().ok()) {
        cfg.solver.tolerance = tol;
    }
    if std::env::var("FULL").is_ok() {
        cfg.solver.modified_newton = false;
    }
    match panto::simulation::run_case(&cfg) {
        Ok(out) => {
            let f = &out.first.contact_force;
            let n = f.len() as f64;
            let mean = f.iter().sum::<f64>() / n;
            let std = (f.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
            let max = f.iter().cloned().fold(f64::MIN, f64::max);
            let min = f.iter().cloned().fold(f64::MAX, f64::min);
            let loss = out.first.in_contact.iter().filter(|&&c| c == 0.0).count() as f64 / n;
            let sim_t = out.time.last().copied().unwrap_or(0.0);
            println!(
                "v = {speed} km/h vc = {vc}: mean {mean:.3} N, std {std:.3} N, max {max:.2}, min {min:.2}, loss {:.2} %",
                100.0 * loss
            );
            if std::env::var("DUMP").is_ok() {
                for i in (0..out.time.len()).step_by(10) {
                    println!(
                        "{:.4} {:.3} {:.2} {:.5} {:.5}",
                        out.time[i],
                        out.first.contact_position[i],
                        f[i],
                        out.first.wire_height_at_contact[i],
                        out.first.body_displacement[i]
                    );
                }
            }
            println!(
                "wall {:.3} s for {sim_t:.3} s simulated (real-time factor {:.3}); {:?}; warnings {:?}",
                out.wall_time,
                sim_t / out.wall_time,
                out.stats,
                out.warnings
            );
        }
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}
