//! One case from start to end: build the line and the pantograph, solve the static state
//! with the pantograph pressing, integrate in time, record the channels.

use crate::body_vibration::BodyExcitation;
use crate::config::{CaseConfig, WireConfig};
use crate::controller::Controller;
use crate::coupled::{CoupledSystem, PantographUnit, Track};
use crate::error::PantoError;
use crate::linearized::modal::ModalStepper;
use crate::linearized::LinearStepper;
use ancf::{DynamicSystem, GeneralizedAlpha, StaticSettings, StaticSolver};
use serde::Serialize;
use std::time::{Duration, Instant};

/// A check for a pending interruption (Ctrl-C), polled by the time loop at a bounded wall-time
/// interval: between time steps and between the static solves, at most every `every` of
/// wall time. The check returns `true` to stop the run.
pub struct Interrupt<'a> {
    check: &'a mut dyn FnMut() -> bool,
    every: Duration,
    last: Instant,
}

impl<'a> Interrupt<'a> {
    /// Polls `check` at most every `every` of wall time.
    pub fn new(check: &'a mut dyn FnMut() -> bool, every: Duration) -> Self {
        Self {
            check,
            every,
            last: Instant::now(),
        }
    }

    /// Whether the run is to stop (calls the check if `every` has passed since the last
    /// call).
    pub fn poll(&mut self) -> bool {
        if self.last.elapsed() < self.every {
            return false;
        }
        self.last = Instant::now();
        (self.check)()
    }
}

/// Work counters of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct RunStats {
    /// Time steps.
    pub steps: usize,
    /// Newton iterations of the time steps.
    pub newton_iterations: usize,
    /// Numeric factorizations (static and dynamic).
    pub factorizations: usize,
    /// Symbolic analyses (one per solver).
    pub symbolic_analyses: usize,
    /// Residual evaluations of the time steps.
    pub residual_evaluations: usize,
    /// Jacobian assemblies of the time steps.
    pub jacobian_evaluations: usize,
    /// Largest number of Newton iterations in one step.
    pub max_iterations_in_step: usize,
    /// Newton iterations of the static solve.
    pub static_iterations: usize,
    /// Steps retried with full Newton or sub-steps after a failed first attempt.
    pub retried_steps: usize,
    /// Symbolic analyses of the static solver (one for all static solves).
    pub static_symbolic_analyses: usize,
    /// Unknowns of the coupled system.
    pub n_dofs: usize,
    /// Numeric factorizations of the static solves (included in `factorizations`).
    pub static_factorizations: usize,
    /// Back-substitutions with a factorization in the time loop (linear solves).
    pub back_substitutions: usize,
    /// Whether the run used the linearized mode (or the modal model, which is linear).
    pub linearized: bool,
    /// Modes of the modal model (0 unless `solver.modal`).
    pub modes: usize,
    /// Lanczos steps of the modal model's eigen solution (0 unless `solver.modal`).
    pub lanczos_steps: usize,
    /// Of the retried steps, those taken as 2, 4 or 8 sub-steps (nonlinear mode).
    pub substepped_steps: usize,
    /// Steps accepted with an unsettled active set (linearized mode: the contact, link and
    /// saturation states still changed after the pass limit; the last pass is kept).
    pub unsettled_steps: usize,
    /// Factorizations (static and dynamic) where the band LU rejected the values and the
    /// general pivoting LU (faer) was used instead.
    pub band_fallbacks: usize,
    /// Static Newton solves accepted on stagnation at round-off with a residual above the
    /// tolerance (within 1000 times it).
    pub static_stagnations: usize,
}

/// What a [`SolverWarning`] is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SolverWarningKind {
    /// Steps were accepted without settling ([`RunStats::unsettled_steps`]).
    UnsettledStep,
    /// The band LU fell back to the general LU ([`RunStats::band_fallbacks`]).
    SolverFallback,
    /// Static solves were accepted on stagnation ([`RunStats::static_stagnations`]).
    StaticStagnation,
}

/// A warning of the solver about its own work: a step or a solve accepted without meeting
/// its test, or a fallback to a slower method. The message is also in
/// [`CaseOutput::warnings`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SolverWarning {
    /// What it is about.
    pub kind: SolverWarningKind,
    /// The human-readable message.
    pub message: String,
}

/// The recorded channels of one pantograph. 2-D channels are row-major (one row per output
/// time).
#[derive(Clone, Debug, Default, Serialize)]
pub struct PantographChannels {
    /// Distance behind the first pantograph, m.
    pub distance: f64,
    /// Contact-point position, m.
    pub contact_position: Vec<f64>,
    /// Contact force f_1, N.
    pub contact_force: Vec<f64>,
    /// 1 while in contact, 0 during contact loss.
    pub in_contact: Vec<f64>,
    /// Wire height at the contact point, m.
    pub wire_height_at_contact: Vec<f64>,
    /// Mass displacements, n_out × n_masses (0 = strip, last = frame), m.
    pub pantograph_displacement: Vec<f64>,
    /// Number of masses.
    pub n_masses: usize,
    /// Car-body displacement y_B, m.
    pub body_displacement: Vec<f64>,
    /// Car-body velocity, m/s.
    pub body_velocity: Vec<f64>,
    /// Control force on the frame, N.
    pub control_force: Vec<f64>,
}

/// The recorded result of a case.
#[derive(Clone, Debug, Default, Serialize)]
pub struct CaseOutput {
    /// Output times, s.
    pub time: Vec<f64>,
    /// The first pantograph's channels.
    pub first: PantographChannels,
    /// The further pantographs' channels, in the order of the configuration.
    pub trailing: Vec<PantographChannels>,
    /// Vertical displacement at the supports, n_out × n_supports, m.
    pub support_displacement: Vec<f64>,
    /// Vertical displacement at the holders, n_out × n_holders, m.
    pub holder_displacement: Vec<f64>,
    /// Tension in each holder (trolley wire) or dropper (catenary) at
    /// `holder_positions`, n_out × n_holders, N: spring, preload and damper; 0 while slack.
    pub holder_force: Vec<f64>,
    /// Support positions, m.
    pub support_positions: Vec<f64>,
    /// Holder positions, m.
    pub holder_positions: Vec<f64>,
    /// End time of each step, s.
    pub step_time: Vec<f64>,
    /// Newton iterations of each step.
    pub step_newton_iterations: Vec<f64>,
    /// Work counters.
    pub stats: RunStats,
    /// Warnings (e.g. a supercritical speed).
    pub warnings: Vec<String>,
    /// The solver's warnings about its own work, by kind (their messages are also in
    /// `warnings`).
    pub solver_warnings: Vec<SolverWarning>,
    /// Wall time of the whole run, s.
    pub wall_time: f64,
    /// Wave speed √(T/ρA) of the contact wire, m/s (None for a rigid track).
    pub wave_speed: Option<f64>,
}

impl CaseOutput {
    /// Records a solver warning (in `solver_warnings` and, its text, in `warnings`).
    pub fn push_solver_warning(&mut self, kind: SolverWarningKind, message: String) {
        self.warnings.push(message.clone());
        self.solver_warnings.push(SolverWarning { kind, message });
    }

    /// Number of output samples.
    pub fn len(&self) -> usize {
        self.time.len()
    }
    /// Whether nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }
}

/// The time stepper of a run.
enum Stepper {
    /// Generalized-α with Newton on the nonlinear model.
    Nonlinear(Box<GeneralizedAlpha>),
    /// The linearized mode ([`crate::linearized`]).
    Linear(Box<LinearStepper>),
    /// The reduced (modal) model ([`crate::linearized::modal`]).
    Modal(Box<ModalStepper>),
}

/// A prepared case: the coupled system in its static state and the integrator.
pub struct Simulation {
    config: CaseConfig,
    system: CoupledSystem,
    stepper: Stepper,
    support_dofs: Vec<usize>,
    holder_dofs: Vec<usize>,
    /// Link index of each holder or dropper, in the order of `holder_positions`.
    holder_links: Vec<usize>,
    /// Velocities at the last record (holder damper forces).
    v_buf: Vec<f64>,
    z_ref: Vec<f64>,
    output: CaseOutput,
    n_steps: usize,
    stride: usize,
    start: Instant,
    /// Simulated duration, s (the end time of the nonlinear run).
    duration: f64,
}

impl Simulation {
    /// Validates the configuration, builds the model and solves the static state.
    pub fn new(config: &CaseConfig) -> Result<Self, PantoError> {
        let mut never = || false;
        Self::new_interruptible(config, &mut Interrupt::new(&mut never, Duration::MAX))
    }

    /// [`Simulation::new`], polling `interrupt` between the static solves.
    ///
    /// # Errors
    /// As [`Simulation::new`]; [`PantoError::Interrupted`] when `interrupt` asked to stop.
    pub fn new_interruptible(
        config: &CaseConfig,
        interrupt: &mut Interrupt<'_>,
    ) -> Result<Self, PantoError> {
        let start = Instant::now();
        config.validate()?;
        let dt = config.solver.dt;
        let duration = config.simulated_duration();
        let mut output = CaseOutput::default();
        let (track, support_x, holder_x, holder_links, wave_speed) = match &config.wire {
            WireConfig::Trolley(w) => {
                let built = w.build()?;
                // The trolley wire's links are its holders, in order of x.
                let links = (0..built.holder_x.len()).collect();
                (
                    Track::Flexible {
                        model: Box::new(built.model),
                        contact_wire: 0,
                    },
                    built.support_x,
                    built.holder_x,
                    links,
                    Some(w.wave_speed()),
                )
            }
            WireConfig::Catenary(c) => {
                let built = c.build()?;
                let cw = &c.contact_wire;
                (
                    Track::Flexible {
                        model: Box::new(built.model),
                        contact_wire: built.contact_wire,
                    },
                    built.support_x,
                    built.dropper_x,
                    built.dropper_links,
                    Some((cw.tension / cw.mass_per_length).sqrt()),
                )
            }
            WireConfig::Rigid(r) => (
                Track::Rigid(r.clone()),
                Vec::new(),
                Vec::new(),
                Vec::new(),
                None,
            ),
            WireConfig::Free(_) => (Track::Free, Vec::new(), Vec::new(), Vec::new(), None),
        };
        let mut units = vec![PantographUnit {
            params: config.pantograph.clone(),
            body: BodyExcitation::new(&config.body_vibration, duration + 2.0 * dt)?,
            controller: Controller::new(&config.control, &config.pantograph, dt)?,
            distance: 0.0,
        }];
        for t in &config.trailing {
            let params = t
                .pantograph
                .clone()
                .unwrap_or_else(|| config.pantograph.clone());
            let body = t.body_vibration.as_ref().unwrap_or(&config.body_vibration);
            let control = t.control.as_ref().unwrap_or(&config.control);
            units.push(PantographUnit {
                body: BodyExcitation::new(body, duration + 2.0 * dt)?,
                controller: Controller::new(control, &params, dt)?,
                params,
                distance: t.distance,
            });
        }
        let mut system =
            CoupledSystem::new(track, units, config.contact, config.speed(), config.x_start)?;
        let (support_dofs, holder_dofs) = match system.model() {
            Some(m) => (
                support_x
                    .iter()
                    .filter_map(|&x| m.vertical_dof_near(0, x))
                    .collect(),
                holder_x
                    .iter()
                    .filter_map(|&x| m.vertical_dof_near(0, x))
                    .collect(),
            ),
            None => (Vec::new(), Vec::new()),
        };
        let z_ref: Vec<f64> = match system.model() {
            Some(m) => {
                let q0 = m.initial_coordinates();
                support_dofs
                    .iter()
                    .chain(&holder_dofs)
                    .map(|&d: &usize| q0[d])
                    .collect()
            }
            None => Vec::new(),
        };
        // Static state with the pantograph pressing. The static force is the nominal contact
        // force: the frame spring to the roof is referred to the frame's mean static height
        // along the run, so that its force averages out over the line (a pantograph's static
        // uplift is regulated at the operating height, not at one particular point).
        let settings = StaticSettings::default();
        let mut statics = StaticSolver::new(&system)?;
        // Static state: zero contact rate in every static solve (solver), so the start state
        // does not depend on the speed, and a static state with contact exists at every speed.
        let (q, static_iterations, stagnations, stagnation_residual) =
            static_state(&mut system, &mut statics, config, &settings, interrupt)?;
        let stepper = if config.solver.modal {
            let mut probes: Vec<usize> = support_dofs.clone();
            probes.extend(&holder_dofs);
            let mut l = ModalStepper::new(
                &system,
                &q,
                config.solver.settings(),
                config.solver.modal_max_frequency,
                &probes,
                &holder_links,
                &mut || interrupt.poll(),
            )?;
            l.set_max_passes(config.solver.max_active_set_passes);
            Stepper::Modal(Box::new(l))
        } else if config.solver.linearized {
            let mut l = LinearStepper::new(&system, &q, config.solver.settings())?;
            l.set_max_passes(config.solver.max_active_set_passes);
            Stepper::Linear(Box::new(l))
        } else {
            let mut integrator = GeneralizedAlpha::new(&system, config.solver.settings())?;
            let v0 = vec![0.0; q.len()];
            integrator.initialize(&mut system, 0.0, &q, &v0)?;
            Stepper::Nonlinear(Box::new(integrator))
        };
        if let Some(c) = wave_speed {
            let v = config.speed();
            if v > c {
                output.warnings.push(format!(
                    "supercritical speed: {:.1} km/h exceeds the wave speed sqrt(T/(rho A)) = {:.1} km/h of the contact wire",
                    config.speed_kmh,
                    c * 3.6
                ));
            } else if v > 0.7 * c {
                output.warnings.push(format!(
                    "speed {:.1} km/h is {:.0}% of the wave speed {:.1} km/h (EN 50119 recommends at most 70%)",
                    config.speed_kmh,
                    100.0 * v / c,
                    c * 3.6
                ));
            }
        }
        if stagnations > 0 {
            output.push_solver_warning(
                SolverWarningKind::StaticStagnation,
                format!(
                    "{stagnations} static Newton solve(s) accepted on stagnation at round-off \
                     with a residual up to {stagnation_residual:.2e} (tolerance {:.0e}, relative \
                     to the force scale): the start state is less accurate than requested",
                    settings.tolerance
                ),
            );
        }
        // Whole steps of dt and a shortened last step that ends the run at `duration`
        // exactly (in the nonlinear mode; the linearized mode's factorization is tied to dt,
        // so it stops at the last whole step, less than one step before the end).
        let n_steps = if config.solver.linearized || config.solver.modal {
            ((duration / dt) + 1e-9).floor().max(1.0) as usize
        } else {
            ((duration / dt) - 1e-9).ceil().max(1.0) as usize
        };
        let stride = ((config.output.interval / dt).round() as usize).max(1);
        output.first.n_masses = config.pantograph.n();
        output.trailing = config
            .trailing
            .iter()
            .map(|t| PantographChannels {
                distance: t.distance,
                n_masses: t
                    .pantograph
                    .as_ref()
                    .map_or(config.pantograph.n(), |p| p.n()),
                ..PantographChannels::default()
            })
            .collect();
        output.support_positions = support_x;
        output.holder_positions = holder_x;
        output.wave_speed = wave_speed;
        output.stats.static_iterations = static_iterations;
        output.stats.n_dofs = system.n_dofs();
        reserve_output(&mut output, &system, n_steps / stride + 2, n_steps)?;
        let mut sim = Self {
            duration,
            config: config.clone(),
            system,
            stepper,
            support_dofs,
            holder_dofs,
            holder_links,
            v_buf: Vec::new(),
            z_ref,
            output,
            n_steps,
            stride,
            start,
        };
        let lu = statics.lu_stats();
        sim.output.stats.factorizations = lu.numeric_factorizations;
        sim.output.stats.static_factorizations = lu.numeric_factorizations;
        sim.output.stats.linearized = config.solver.linearized || config.solver.modal;
        if let Stepper::Modal(l) = &sim.stepper {
            sim.output.stats.modes = l.stats().modes;
            sim.output.stats.lanczos_steps = l.stats().lanczos_steps;
        }
        sim.output.stats.static_symbolic_analyses = lu.symbolic_analyses;
        sim.output.stats.band_fallbacks = lu.band_fallbacks;
        sim.output.stats.static_stagnations = stagnations;
        sim.record();
        Ok(sim)
    }

    /// The coupled system.
    pub fn system(&self) -> &CoupledSystem {
        &self.system
    }

    /// The nonlinear integrator (state, stats); `None` in the linearized mode.
    pub fn integrator(&self) -> Option<&GeneralizedAlpha> {
        match &self.stepper {
            Stepper::Nonlinear(g) => Some(g),
            Stepper::Linear(_) | Stepper::Modal(_) => None,
        }
    }

    /// The nonlinear integrator, mutable (test hooks such as
    /// [`GeneralizedAlpha::force_substeps`]); `None` in the linearized mode.
    pub fn integrator_mut(&mut self) -> Option<&mut GeneralizedAlpha> {
        match &mut self.stepper {
            Stepper::Nonlinear(g) => Some(g),
            Stepper::Linear(_) | Stepper::Modal(_) => None,
        }
    }

    /// The linearized stepper; `None` in the nonlinear mode.
    pub fn linear_stepper(&self) -> Option<&LinearStepper> {
        match &self.stepper {
            Stepper::Linear(l) => Some(l),
            Stepper::Nonlinear(_) | Stepper::Modal(_) => None,
        }
    }

    /// The linearized stepper, mutable (perturbations, switching the contact off).
    pub fn linear_stepper_mut(&mut self) -> Option<&mut LinearStepper> {
        match &mut self.stepper {
            Stepper::Linear(l) => Some(l),
            Stepper::Nonlinear(_) | Stepper::Modal(_) => None,
        }
    }

    /// Current time, s.
    pub fn time(&self) -> f64 {
        match &self.stepper {
            Stepper::Nonlinear(g) => g.time(),
            Stepper::Linear(l) => l.time(),
            Stepper::Modal(l) => l.time(),
        }
    }

    /// Current coordinates (wire, then pantographs). In the modal model only the
    /// pantographs' and the recorded probes' are current (elsewhere the static state).
    pub fn q(&mut self) -> &[f64] {
        match &mut self.stepper {
            Stepper::Nonlinear(g) => g.q(),
            Stepper::Linear(l) => l.q(),
            Stepper::Modal(l) => l.q(),
        }
    }

    /// Current velocities (in the modal model, as of the last [`Simulation::q`]).
    pub fn v(&self) -> &[f64] {
        match &self.stepper {
            Stepper::Nonlinear(g) => g.v(),
            Stepper::Linear(l) => l.v(),
            Stepper::Modal(l) => l.v(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &CaseConfig {
        &self.config
    }

    /// Steps the run will take.
    pub fn n_steps(&self) -> usize {
        self.n_steps
    }

    fn record(&mut self) {
        let modal = if let Stepper::Modal(l) = &self.stepper {
            for i in 0..self.holder_links.len() {
                self.output.holder_force.push(l.probe_link_force(i));
            }
            true
        } else {
            false
        };
        // The velocities are copied into a buffer of the run (no allocation after the
        // first record): the linearized stepper's q() needs a mutable borrow.
        let v_buf = &mut self.v_buf;
        let (t, q) = match &mut self.stepper {
            Stepper::Nonlinear(g) => {
                v_buf.clear();
                v_buf.extend_from_slice(g.v());
                (g.time(), g.q())
            }
            Stepper::Linear(l) => {
                v_buf.clear();
                v_buf.extend_from_slice(l.v());
                (l.time(), l.q())
            }
            Stepper::Modal(l) => {
                let t = l.time();
                let q = l.q();
                (t, q)
            }
        };
        let v: &[f64] = v_buf;
        let sys = &self.system;
        let o = &mut self.output;
        o.time.push(t);
        for u in 0..sys.n_units() {
            let c = sys.last_contact(u);
            let body = sys.body_state(u, t);
            let ch = if u == 0 {
                &mut o.first
            } else {
                &mut o.trailing[u - 1]
            };
            ch.contact_position.push(c.x);
            ch.contact_force.push(c.force);
            ch.in_contact.push(if c.active { 1.0 } else { 0.0 });
            ch.wire_height_at_contact.push(c.wire_height);
            let off = sys.unit_offset(u);
            for p in 0..sys.n_masses(u) {
                ch.pantograph_displacement.push(q[off + p]);
            }
            ch.body_displacement.push(body.displacement);
            ch.body_velocity.push(body.velocity);
            ch.control_force.push(sys.last_control_force(u));
        }
        let ns = self.support_dofs.len();
        for (k, &d) in self.support_dofs.iter().enumerate() {
            o.support_displacement.push(q[d] - self.z_ref[k]);
        }
        for (k, &d) in self.holder_dofs.iter().enumerate() {
            o.holder_displacement.push(q[d] - self.z_ref[ns + k]);
        }
        if modal {
            // Recorded above, from the modal model's link gradients.
        } else if let Some(m) = sys.model() {
            for &l in &self.holder_links {
                o.holder_force
                    .push(m.link_state(l, q, v).map_or(f64::NAN, |s| s.1));
            }
        }
    }

    /// Advances one step, recording on the output grid.
    pub fn step(&mut self) -> Result<usize, PantoError> {
        let (it, k, t) = match &mut self.stepper {
            Stepper::Nonlinear(g) => {
                let it = if g.step_index() + 1 == self.n_steps {
                    // The last step ends at the end time exactly (shortened, never extended
                    // beyond dt by more than the 1e-9 relative slack of the step count).
                    let h = self.duration - g.time();
                    if h > 0.0 && (h - g.settings().dt).abs() > 1e-12 * g.settings().dt {
                        g.step_by(&mut self.system, h)?
                    } else {
                        g.step(&mut self.system)?
                    }
                } else {
                    g.step(&mut self.system)?
                };
                (it, g.step_index(), g.time())
            }
            Stepper::Linear(l) => {
                l.step(&mut self.system)?;
                (1, l.step_index(), l.time())
            }
            Stepper::Modal(l) => {
                l.step(&mut self.system)?;
                (1, l.step_index(), l.time())
            }
        };
        self.output.step_time.push(t);
        self.output.step_newton_iterations.push(it as f64);
        if k.is_multiple_of(self.stride) || k == self.n_steps {
            self.record();
        }
        Ok(it)
    }

    /// Runs to the end and returns the output.
    pub fn run(mut self) -> Result<CaseOutput, PantoError> {
        for _ in 0..self.n_steps {
            self.step()?;
        }
        Ok(self.finish())
    }

    /// Runs to the end, polling `interrupt` between steps; returns the output and whether
    /// the run was interrupted (the output then holds the steps done).
    pub fn run_interruptible(
        mut self,
        interrupt: &mut Interrupt<'_>,
    ) -> Result<(CaseOutput, bool), PantoError> {
        for _ in 0..self.n_steps {
            if interrupt.poll() {
                return Ok((self.finish(), true));
            }
            self.step()?;
        }
        Ok((self.finish(), false))
    }

    /// The output so far, with the counters and the wall time.
    pub fn finish(mut self) -> CaseOutput {
        let mut linear_report = None;
        let st = &mut self.output.stats;
        match &self.stepper {
            Stepper::Nonlinear(g) => {
                let s = g.stats();
                st.steps = s.steps;
                st.newton_iterations = s.newton_iterations;
                st.factorizations += s.factorizations;
                st.symbolic_analyses = s.symbolic_analyses + st.static_symbolic_analyses;
                st.residual_evaluations = s.residual_evaluations;
                st.jacobian_evaluations = s.jacobian_evaluations;
                st.max_iterations_in_step = s.max_iterations_in_step;
                st.retried_steps = s.retried_steps;
                st.substepped_steps = s.substepped_steps;
                st.band_fallbacks += s.band_fallbacks;
                // One back-substitution per Newton iteration and one for a₀.
                st.back_substitutions = s.newton_iterations + 1;
            }
            Stepper::Linear(l) => {
                let s = l.stats();
                st.steps = s.steps;
                // One exact linear solve per step (no Newton iteration, no residual or
                // Jacobian evaluation of the nonlinear model).
                st.newton_iterations = s.steps;
                st.max_iterations_in_step = usize::from(s.steps > 0);
                st.factorizations += s.factorizations;
                st.symbolic_analyses = 1 + st.static_symbolic_analyses;
                st.back_substitutions = s.back_substitutions;
                st.unsettled_steps = s.unsettled_steps;
                st.band_fallbacks += s.band_fallbacks;
                linear_report = Some((
                    s.unsettled_steps,
                    s.steps,
                    l.first_unsettled_time(),
                    l.max_passes(),
                ));
            }
            Stepper::Modal(l) => {
                let s = l.stats();
                st.steps = s.steps;
                st.newton_iterations = s.steps;
                st.max_iterations_in_step = usize::from(s.steps > 0);
                st.symbolic_analyses = 1 + st.static_symbolic_analyses;
                st.unsettled_steps = s.unsettled_steps;
                linear_report = Some((
                    s.unsettled_steps,
                    s.steps,
                    l.first_unsettled_time(),
                    l.max_passes(),
                ));
            }
        }
        if let Some((unsettled, steps, first, passes)) = linear_report {
            if unsettled > 0 {
                let at = first.map_or(String::new(), |t| format!(", the first at t = {t:.4} s"));
                self.output.push_solver_warning(
                    SolverWarningKind::UnsettledStep,
                    format!(
                        "{unsettled} of {} linearized step(s) accepted with an unsettled \
                             active set (contact, dropper or saturation states still switching \
                             after {} passes; the last pass was kept){at}: reduce solver.dt or \
                             use the nonlinear mode there",
                        steps, passes
                    ),
                );
            }
        }
        let fallbacks = self.output.stats.band_fallbacks;
        if fallbacks > 0 {
            self.output.push_solver_warning(
                SolverWarningKind::SolverFallback,
                format!(
                    "{fallbacks} factorization(s) fell back from the band LU to the general \
                     pivoting LU (faer): a small or growing pivot in the band elimination \
                     (slower; the solution is as accurate)"
                ),
            );
        }
        self.output.wall_time = self.start.elapsed().as_secs_f64();
        self.output
    }
}

/// Runs one case.
pub fn run_case(config: &CaseConfig) -> Result<CaseOutput, PantoError> {
    Simulation::new(config)?.run()
}

/// Runs one case, polling `interrupt` (see [`Interrupt`]); returns the output and whether the
/// run was interrupted. An interruption before the first step is
/// [`PantoError::Interrupted`].
pub fn run_case_interruptible(
    config: &CaseConfig,
    interrupt: &mut Interrupt<'_>,
) -> Result<(CaseOutput, bool), PantoError> {
    Simulation::new_interruptible(config, interrupt)?.run_interruptible(interrupt)
}

/// Reserves every output channel for `n_out` samples and `n_steps` steps up front, fallibly:
/// recording never reallocates, and a machine without the memory gives an error, not an
/// abort.
fn reserve_output(
    o: &mut CaseOutput,
    sys: &CoupledSystem,
    n_out: usize,
    n_steps: usize,
) -> Result<(), PantoError> {
    fn r(v: &mut Vec<f64>, len: usize, what: &str) -> Result<(), PantoError> {
        v.try_reserve_exact(len).map_err(|_| {
            PantoError::Wire(ancf::AncfError::OutOfMemory {
                what: format!("the output channel {what}"),
                bytes: len.saturating_mul(8),
            })
        })
    }
    r(&mut o.time, n_out, "time")?;
    r(&mut o.step_time, n_steps, "step_time")?;
    r(
        &mut o.step_newton_iterations,
        n_steps,
        "step_newton_iterations",
    )?;
    let (ns, nh) = (o.support_positions.len(), o.holder_positions.len());
    r(
        &mut o.support_displacement,
        n_out.saturating_mul(ns),
        "support_displacement",
    )?;
    r(
        &mut o.holder_displacement,
        n_out.saturating_mul(nh),
        "holder_displacement",
    )?;
    r(
        &mut o.holder_force,
        n_out.saturating_mul(nh),
        "holder_force",
    )?;
    for u in 0..sys.n_units() {
        let nm = sys.n_masses(u);
        let ch = if u == 0 {
            &mut o.first
        } else {
            match o.trailing.get_mut(u - 1) {
                Some(c) => c,
                None => continue,
            }
        };
        for (v, what) in [
            (&mut ch.contact_position, "contact_position"),
            (&mut ch.contact_force, "contact_force"),
            (&mut ch.in_contact, "in_contact"),
            (&mut ch.wire_height_at_contact, "wire_height_at_contact"),
            (&mut ch.body_displacement, "body_displacement"),
            (&mut ch.body_velocity, "body_velocity"),
            (&mut ch.control_force, "control_force"),
        ] {
            r(v, n_out, what)?;
        }
        r(
            &mut ch.pantograph_displacement,
            n_out.saturating_mul(nm),
            "pantograph_displacement",
        )?;
    }
    Ok(())
}

/// The static state of the coupled system with the pantographs pressing, and the static
/// Newton iterations it took. The static force is the nominal contact force: the frame spring
/// to the roof is referred to the frame's mean static height along the run, so that its force
/// averages out over the line (a pantograph's static uplift is regulated at the operating
/// height, not at one particular point).
fn static_state(
    system: &mut CoupledSystem,
    statics: &mut StaticSolver,
    config: &CaseConfig,
    settings: &StaticSettings,
    interrupt: &mut Interrupt<'_>,
) -> Result<(Vec<f64>, usize, usize, f64), PantoError> {
    let mut static_iterations = 0;
    // Solves accepted on stagnation, and the largest residual so accepted.
    let mut stagnations = 0;
    let mut stagnation_residual: f64 = 0.0;
    let mut note = |rep: &ancf::StaticReport| {
        if rep.stagnations > 0 {
            stagnations += rep.stagnations;
            stagnation_residual = stagnation_residual.max(rep.residual);
        }
    };
    system.set_static_mode(true);
    let mut q = system.initial_guess()?;
    let x_end = if config.speed_kmh > 0.0 {
        config.end_position()
    } else {
        config.x_start
    };
    let n_units = system.n_units();
    let frame_ref = if system.has_contact_surface() && x_end > config.x_start {
        let n = 41;
        let mut sum = vec![0.0; n_units];
        for k in 0..n {
            if interrupt.poll() {
                return Err(PantoError::Interrupted { steps: 0 });
            }
            let x = config.x_start + (x_end - config.x_start) * k as f64 / (n - 1) as f64;
            system.set_origin(x);
            system.reseat_pantographs(&mut q)?;
            let rep = statics.solve(system, &mut q, settings)?;
            static_iterations += rep.iterations;
            note(&rep);
            for (u, s) in sum.iter_mut().enumerate() {
                *s += system.frame_position(u, &q);
            }
        }
        Some(sum.into_iter().map(|s| s / n as f64).collect::<Vec<f64>>())
    } else {
        None
    };
    system.set_origin(config.x_start);
    system.reseat_pantographs(&mut q)?;
    let report = statics.solve(system, &mut q, settings)?;
    static_iterations += report.iterations;
    note(&report);
    system.set_reference(&q)?;
    system.set_static_mode(false);
    if let Some(r) = frame_ref {
        for (u, &y) in r.iter().enumerate() {
            system.set_frame_reference(u, y);
        }
        // Equilibrium at t = 0 with the frame springs, the body positions and the
        // controllers as they are at t = 0; at rest, so with a zero contact rate (the
        // convective term V·∂z/∂x would make the start state depend on the speed).
        system.set_zero_contact_rate(true);
        let rep = statics.solve(system, &mut q, settings);
        let rep = rep.inspect_err(|_| system.set_zero_contact_rate(false))?;
        static_iterations += rep.iterations;
        note(&rep);
        let referenced = system.set_reference(&q);
        system.set_zero_contact_rate(false);
        referenced?;
        for (u, &y) in r.iter().enumerate() {
            system.set_frame_reference(u, y);
        }
    }
    Ok((q, static_iterations, stagnations, stagnation_residual))
}
