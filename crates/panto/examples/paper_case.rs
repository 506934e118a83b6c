//! Runs the paper's case at a speed and prints contact-force statistics and solver work.
//!
//! `cargo run --release -p panto --example paper_case -- 300 [vc] [dt] [element_length]`
//!
//! Environment: `LINEAR=1` runs the linearized mode (`solver.linearized`), `NODRAG=1` sets
//! the air drag to zero, `CATENARY[=h]` runs the catenary, `SPANS` sets the spans of the
//! trolley wire, `XEND` (end of the run, m), `TOL`, `FULL` (full Newton), `DUMP`.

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
    if std::env::var("LINEAR").is_ok_and(|s| s != "0") {
        cfg.solver.linearized = true;
    }
    if std::env::var("NODRAG").is_ok() {
        match &mut cfg.wire {
            WireConfig::Trolley(w) => w.drag_coefficient = 0.0,
            WireConfig::Catenary(c) => c.drag_coefficient = 0.0,
            _ => {}
        }
    }
    let t0 = std::time::Instant::now();
    let mut best_block = f64::INFINITY;
    let result = panto::simulation::Simulation::new(&cfg).and_then(|mut sim| {
        let setup = t0.elapsed().as_secs_f64();
        let t1 = std::time::Instant::now();
        // Steps in blocks of 200: the fastest block shows the cost per step without the
        // interference of other processes on a shared machine.
        let n = sim.n_steps();
        let mut k = 0;
        while k < n {
            let tb = std::time::Instant::now();
            let m = 200.min(n - k);
            for _ in 0..m {
                sim.step()?;
            }
            k += m;
            if m == 200 {
                best_block = best_block.min(tb.elapsed().as_secs_f64() / 200.0);
            }
        }
        let stepping = t1.elapsed().as_secs_f64();
        Ok((sim.finish(), setup, stepping))
    });
    match result {
        Ok((out, setup, stepping)) => {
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
            println!(
                "setup (build + statics) {setup:.3} s, time loop {stepping:.3} s \
                 (real-time factor of the time loop {:.2}, {:.2} us per step; \
                 fastest block of 200 steps {:.2} us per step)",
                sim_t / stepping,
                1e6 * stepping / out.stats.steps.max(1) as f64,
                1e6 * best_block
            );
        }
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}
