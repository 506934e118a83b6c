//! The linearized mode (`solver.linearized = true`): the wire linearized about its static
//! equilibrium, the droppers still able to go slack, the pantographs, the contact and the
//! controllers as in the nonlinear mode. One factorization for the whole run and one
//! back-substitution per step.
//!
//! # Model
//! With `q_s` the static state (the pantographs pressing) and `x = q − q_s`, the wire's
//! force is replaced by its first-order expansion about `(q_s, 0)`:
//!
//! ```text
//! f_w(q, v) ≈ f_w(q_s, 0) + K_s·x + C_s·v
//! ```
//!
//! `K_s`, `C_s` are the Jacobians of the element forces (elastic and Kelvin–Voigt), the end
//! forces and the links at `(q_s, 0)`. Links are affine in the coordinates anyway
//! (`δ = δ₀ + Gᵀq`, [`ancf::model::linearize`]), so a taut link is represented exactly; a
//! link that can go slack and whose state differs from its state at `q_s` gets an exact
//! rank-one correction `±N·G`. Air drag `c_d·|ż|·ż` has zero slope at `v = 0` and is left
//! out (its effect on the paper's case is measured in `docs/linearized.md`). The pantograph
//! chains are linear already. The contact keeps its law (penalty `k_c·δ + c_c·δ̇`, active
//! only while `δ > 0` and the force is positive), and its geometry is linearized consistently
//! with the wire: the contact point at `x_c(t)` is located on the static wire (element,
//! `ξ`, height `z_s`, slope `z'_s`, height gradient `g` at fixed x), and
//!
//! ```text
//! z_w = z_s + gᵀx_e,     ż_w = gᵀẋ_e + V·(z'_s + sᵀx_e),
//! ```
//!
//! with `s = ∂(z'/x')/∂e` the slope's gradient (the convective term at train speed V).
//!
//! # Time step
//! The integrator is the same generalized-α (Arnold–Brüls) as [`ancf::GeneralizedAlpha`]. For
//! a linear system its implicit equation is solved exactly with the constant iteration
//! matrix `S0 = β'·M + γ'·C + K` of wire and pantographs (links in their static state,
//! without the contact), factorized once. With the predictor `(x*, v*, a*)`:
//!
//! ```text
//! S0·x_b = M·(β'x* − a*) + C·(γ'x* − v*) − f₀ − e(t)         (one back-substitution)
//! ```
//!
//! (`f₀` the constant force at `q_s`, `e(t)` the car-body excitation of the frame springs),
//! which needs two sparse mat-vecs fused in one pass and no element kernel. Everything the
//! base matrix does not contain enters as rank-one terms `u_k·θ_k` in the residual whose
//! scalars are affine in the step's unknown, `θ_k = θ_k* + w_kᵀΔ`:
//!
//! * the contact of each pantograph (`u = [−g on the element; +1 on the strip]`,
//!   `θ = f_1`), while active;
//! * the control force of each pantograph (`u = −e_frame`, `θ = f_c`, affine in the measured
//!   signal within the step, Tustin form; feedback on the contact force or the strip
//!   displacement makes it depend on the unknowns, a saturation switch is resolved like a
//!   contact switch);
//! * each slack-able link whose state differs from that in `S0` (`u = ±G`, `θ = N`).
//!
//! The solution is `x_1 = x_b − Σ_k Z_k θ_k` with `Z_k = S0⁻¹u_k`, and the `θ` follow from
//! the small capacity system `(I + WᵀZ)·θ = θ* + Wᵀ(x_b − x*)` (Woodbury). `Z_k` are
//! combinations of cached columns `S0⁻¹e_j`: those of the nodes of the element under each
//! contact point (4 back-substitutions when the contact enters an element with a new node,
//! about every 30 steps at 300 km/h with 0.25 m elements), of the strip and frame (once), and
//! `S0⁻¹G` of a link (once, when it first changes state). The columns decay fast away from
//! their coordinate and are trimmed where they fall below 1e-18 of their maximum.
//!
//! The active set (contacts in contact, links taut, controllers saturated) is a
//! complementarity problem on a few scalars: each step starts from the previous state,
//! solves, checks every condition at the end of the step, and re-solves the small system
//! with the changed set (no back-substitution, except a link's first column) until nothing
//! changes.
//!
//! # One stepping path
//! The linearized mode shares its pieces with the nonlinear mode and goes through the
//! methods of [`CoupledSystem`], never its fields: the contact search
//! (`CoupledSystem::locate_contact`, here on the static state), the pantograph forces and
//! their Jacobians (`CoupledSystem::pantograph_forces`,
//! `CoupledSystem::add_pantograph_jacobian`, for `f₀`, `K` and `C`), the measured signal
//! and the controller's trial (`CoupledSystem::measured_signal`,
//! `CoupledSystem::controller_trial`) and the commit of an accepted step
//! (`CoupledSystem::commit_unit_state`); the generalized-α predictor, correction and
//! averaged acceleration are [`ancf::AlphaStep`]'s, as in [`ancf::GeneralizedAlpha`]. The
//! module holds the model and its build; `stepper.rs` the time step, `kernels.rs` its
//! kernels.
//!
//! # Initial state
//! The run starts at `x = v = 0` on the static state. The pantograph masses (diagonal mass)
//! get their consistent initial accelerations; the wire's residual at `q_s` is below the
//! static tolerance and is not turned into an initial acceleration (that would need a
//! factorization of `M`).

use crate::body_vibration::BodyState;
use crate::config::ContactParams;
use crate::controller::MeasuredSignal;
use crate::coupled::{ContactPoint, CoupledSystem};
use crate::error::PantoError;
use ancf::band_ldl::{BandLdl, DiagPair};
use ancf::model::linearize::LinkLinearization;
use ancf::{AlphaStep, AncfError, DynamicSettings, DynamicSystem, SparseLu, SparsityPattern};
use kernels::{trim, SVec, UVec};

/// Largest number of passes of the active-set loop in one step, unless set
/// ([`LinearStepper::set_max_passes`], `solver.max_active_set_passes`).
const MAX_PASSES: usize = 50;
/// Relative threshold below which cached columns are trimmed.
const TRIM: f64 = 1e-18;

/// Work counters of the linearized stepper.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LinearStats {
    /// Time steps.
    pub steps: usize,
    /// Numeric factorizations (one for the whole run).
    pub factorizations: usize,
    /// Back-substitutions with the factorization: one per step plus the cached columns.
    pub back_substitutions: usize,
    /// Of those, the cached columns `S0⁻¹e_j`, `S0⁻¹G`.
    pub column_solves: usize,
    /// Extra passes of the active-set loop (a contact, link or saturation switch).
    pub switch_passes: usize,
    /// Steps whose active set did not settle within the pass limit (the last pass is kept;
    /// the run reports them as a warning).
    pub unsettled_steps: usize,
    /// Factorizations of `S0` where the general sparse LU's band path rejected the values
    /// and faer's pivoting LU was used (only with [`LinearStats::sparse_factor`]).
    pub band_fallbacks: usize,
    /// `S0` is factorized by the general sparse LU instead of the band `LDLᵀ` (not
    /// symmetric positive definite, or its band too wide).
    pub sparse_factor: bool,
}

/// The factorization of `S0`: a band `LDLᵀ` (symmetric positive definite, the usual case)
/// or the general sparse LU.
enum Factor {
    Band(BandLdl),
    Sparse(Box<SparseLu>),
}

impl Factor {
    /// A column solve: `b` is zero before `start`.
    fn solve_column(&mut self, b: &mut [f64], start: usize) -> Result<(), PantoError> {
        self.solve_from(b, Some(start))
    }

    fn solve(&mut self, b: &mut [f64]) -> Result<(), PantoError> {
        self.solve_from(b, None)
    }

    /// A solve in place; with `Some(start)` a column solve (`b` is zero before `start`).
    fn solve_from(&mut self, b: &mut [f64], start: Option<usize>) -> Result<(), PantoError> {
        match self {
            Factor::Band(f) => {
                match start {
                    Some(start) => f.solve_local(b, start),
                    None => f.solve(b),
                }
                if b.iter().any(|v| !v.is_finite()) {
                    return Err(non_finite());
                }
                Ok(())
            }
            Factor::Sparse(lu) => Ok(lu.solve_in_place(b)?),
        }
    }
}

/// A non-finite solution (the time and step are filled in by the caller).
fn non_finite() -> PantoError {
    PantoError::Wire(AncfError::NonFinite {
        time: f64::NAN,
        step: 0,
        residual: f64::NAN,
    })
}

/// A cached column `S0⁻¹b`, zero outside `lo..hi`.
struct Column {
    data: Vec<f64>,
    lo: usize,
    hi: usize,
}

mod kernels;
pub mod modal;
mod stepper;

#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    Contact(usize),
    Control(usize),
    Link(usize),
}

/// A rank-one term `u·θ` of the residual with `θ = θ* + wᵀΔ`.
#[derive(Clone, Copy)]
struct Term {
    kind: Kind,
    theta_star: f64,
    w: SVec,
    u: UVec,
    /// Whether the term is in the solved set (contacts may be inactive candidates).
    active: bool,
}

/// The cached columns of one node of the contact wire.
#[derive(Clone, Copy)]
struct Slot {
    node: usize,
    col: [usize; 4],
    has: [bool; 4],
}

struct LinUnit {
    offset: usize,
    strip: usize,
    frame: usize,
    frame_stiffness: f64,
    frame_damping: f64,
    strip_col: usize,
    frame_col: usize,
    slots: [Slot; 3],
    hint: usize,
    /// The contact point on the static wire.
    geo: ContactPoint,
    contact_active: bool,
    /// Linearization point of the controller (its measured signal).
    m_ref: f64,
    /// Controller output and slope at `m_ref` for this step.
    fc0: f64,
    fc_slope: f64,
    endogenous: Option<MeasuredSignal>,
    /// Contact functionals of the step: penetration `pen = pen* + pᵀΔ`.
    pen_star: f64,
    p: SVec,
    raw: f64,
    pen: f64,
}

impl LinUnit {
    /// The force of the frame spring and damper from the roof's motion `body` (the
    /// excitation `e(t)` on the frame).
    fn body_force(&self, body: &BodyState) -> f64 {
        self.frame_stiffness * body.displacement + self.frame_damping * body.velocity
    }
}

struct LinLink {
    lin: LinkLinearization,
    /// Gradient with the fixed coordinates zeroed (the force direction).
    force_dir: Vec<f64>,
    delta_s: f64,
    taut_s: bool,
    /// Correction present: +1 taut now but slack in S0, −1 slack now but taut in S0.
    sigma: i8,
    col: usize,
    col_ready: bool,
}

/// The linearized time stepper (module docs).
pub struct LinearStepper {
    n: usize,
    /// The generalized-α step (the predictor and update formulas shared with
    /// [`ancf::GeneralizedAlpha`]).
    alpha: AlphaStep,
    speed: f64,
    contact_k: f64,
    contact_c: f64,
    contact_offset: usize,
    n_contact_nodes: usize,
    flexible: bool,
    contact_enabled: bool,
    /// CSR of the base matrices (structurally symmetric pattern).
    row_ptr: Vec<usize>,
    col_idx: Vec<usize>,
    mc: Vec<[f64; 2]>,
    k_vals: Vec<f64>,
    fixed: Vec<bool>,
    factor: Factor,
    diag: Option<DiagPair>,
    q_s: Vec<f64>,
    f0: Vec<f64>,
    t: f64,
    step: usize,
    predicted: bool,
    x: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    abar: Vec<f64>,
    xs: Vec<f64>,
    vs: Vec<f64>,
    /// `β'x* − a` and `γ'x* − v*`, with `pv_pad` zeros on each side for the mat-vec.
    pv: Vec<f64>,
    sv: Vec<f64>,
    pv_pad: usize,
    /// The base solution `x_b`, with `xb_pad` entries on each side for the band solve.
    xb: Vec<f64>,
    xb_pad: usize,
    x1: Vec<f64>,
    q_out: Vec<f64>,
    columns: Vec<Column>,
    coef: Vec<f64>,
    units: Vec<LinUnit>,
    links: Vec<LinLink>,
    terms: Vec<Term>,
    solved: Vec<usize>,
    mat: Vec<f64>,
    rhs_small: Vec<f64>,
    theta: Vec<f64>,
    stats: LinearStats,
    /// End time of the first step accepted with an unsettled active set, s.
    first_unsettled: Option<f64>,
    /// Pass limit of the active-set loop ([`MAX_PASSES`] unless set for a test).
    max_passes: usize,
}

/// An inconsistency between the linear model and the coupled system it was built from (a
/// bug, not a user error).
fn model_err(msg: &str) -> PantoError {
    PantoError::internal(format!("linearized model: {msg}"))
}

impl LinearStepper {
    /// Builds the linear model about the static state `q_s` of `system` (after the static
    /// solve and [`CoupledSystem::set_reference`]), factorizes `S0` and caches the
    /// pantograph columns.
    ///
    /// # Errors
    /// Invalid settings, a state of the wrong length, or a singular `S0`.
    pub fn new(
        system: &CoupledSystem,
        q_s: &[f64],
        settings: DynamicSettings,
    ) -> Result<Self, PantoError> {
        settings.validate()?;
        let n = system.n_dofs();
        if q_s.len() != n {
            return Err(model_err("static state has the wrong length"));
        }
        let step = ancf::AlphaParameters::new(settings.rho_inf).step(settings.dt);
        let (beta_p, gamma_p) = (step.beta_p, step.gamma_p);

        let BaseMatrices {
            row_ptr,
            col_idx,
            mc,
            k_vals,
            fixed,
            f0,
            links,
            entries,
            m_vals,
            k_c,
            c_c,
        } = base_matrices(system, q_s)?;
        let total = entries.len();
        let flexible = system.model().is_some();
        let rest = BodyState::default();
        let m_vals = &m_vals[..];
        let s0_of = |r: usize, c: usize, k: usize| {
            if fixed[r] || fixed[c] {
                if r == c {
                    1.0
                } else {
                    0.0
                }
            } else {
                beta_p * m_vals[k] + gamma_p * c_c[k] + k_c[k]
            }
        };
        // S0 on the CSR pattern, for the band solver.
        let mut s0_csr = vec![0.0; total];
        {
            let mut next = row_ptr.clone();
            for &(r, c, k) in &entries {
                s0_csr[next[r]] = s0_of(r, c, k);
                next[r] += 1;
            }
        }
        let candidate = system.ordering_candidate();
        let (factor, diag) =
            match BandLdl::with_candidate(n, &row_ptr, &col_idx, &s0_csr, candidate.as_deref()) {
                Some(band) => {
                    let diag = DiagPair::new(n, &row_ptr, &col_idx, &mc, band.perm());
                    (Factor::Band(band), Some(diag))
                }
                None => {
                    let s0_entries: Vec<(usize, usize)> =
                        entries.iter().map(|&(r, c, _)| (r, c)).collect();
                    let s0_pattern = SparsityPattern::from_entries(n, &s0_entries)?;
                    let mut s0 = vec![0.0; s0_pattern.nnz()];
                    for &(r, c, k) in &entries {
                        let pos = s0_pattern
                            .find(r, c)
                            .ok_or_else(|| model_err("S0 pattern lacks an entry"))?;
                        s0[pos] += s0_of(r, c, k);
                    }
                    let mut lu = SparseLu::new(&s0_pattern)?;
                    lu.factorize(&s0)?;
                    (Factor::Sparse(Box::new(lu)), None)
                }
            };

        let n_contact_nodes = system.n_contact_nodes();
        let contact_offset = system.contact_offset();
        let ContactParams {
            stiffness: contact_k,
            damping: contact_c,
        } = system.contact_params();

        let pv_pad = diag.as_ref().map_or(0, DiagPair::padding);
        let xb_pad = match &factor {
            Factor::Band(b) => b.padding(),
            Factor::Sparse(_) => 0,
        };
        let mut me = Self {
            n,
            alpha: step,
            speed: system.speed(),
            contact_k,
            contact_c,
            contact_offset,
            n_contact_nodes,
            flexible,
            contact_enabled: system.has_contact_surface(),
            row_ptr,
            col_idx,
            mc,
            k_vals,
            fixed,
            factor,
            diag,
            q_s: q_s.to_vec(),
            f0,
            t: 0.0,
            step: 0,
            predicted: false,
            x: vec![0.0; n],
            v: vec![0.0; n],
            a: vec![0.0; n],
            abar: vec![0.0; n],
            xs: vec![0.0; n],
            vs: vec![0.0; n],
            pv: vec![0.0; n + 2 * pv_pad],
            sv: vec![0.0; n + 2 * pv_pad],
            pv_pad,
            xb: vec![0.0; n + 2 * xb_pad],
            xb_pad,
            x1: vec![0.0; n],
            q_out: q_s.to_vec(),
            columns: Vec::new(),
            coef: Vec::new(),
            units: Vec::new(),
            links: Vec::new(),
            terms: Vec::new(),
            solved: Vec::new(),
            mat: Vec::new(),
            rhs_small: Vec::new(),
            theta: Vec::new(),
            stats: LinearStats {
                factorizations: 1,
                ..LinearStats::default()
            },
            first_unsettled: None,
            max_passes: MAX_PASSES,
        };

        // Column pool: per unit 3 node slots of 4 columns, strip and frame; one per link.
        let n_units = system.n_units();
        let n_cols = n_units * 14 + links.len();
        me.columns = (0..n_cols)
            .map(|_| Column {
                data: vec![0.0; n],
                lo: 0,
                hi: 0,
            })
            .collect();
        me.coef = vec![0.0; n_cols];
        let mut next_col = 0;
        for k in 0..n_units {
            let p = system
                .pantograph(k)
                .ok_or_else(|| model_err("a pantograph is missing"))?;
            let np = p.n();
            let offset = system.unit_offset(k);
            let last = system.last_contact(k);
            let mut slots = [Slot {
                node: usize::MAX,
                col: [0; 4],
                has: [false; 4],
            }; 3];
            for s in &mut slots {
                for c in &mut s.col {
                    *c = next_col;
                    next_col += 1;
                }
            }
            let strip_col = next_col;
            let frame_col = next_col + 1;
            next_col += 2;
            let endogenous = match system.controller(k).and_then(|c| c.input_signal()) {
                Some(s @ (MeasuredSignal::ContactForce | MeasuredSignal::StripDisplacement)) => {
                    Some(s)
                }
                _ => None,
            };
            let m_ref = match endogenous {
                Some(_) => system.measured_signal(k, q_s[offset], last.force, &rest),
                None => 0.0,
            };
            me.units.push(LinUnit {
                offset,
                strip: offset,
                frame: offset + np - 1,
                frame_stiffness: p.stiffnesses[np - 1],
                frame_damping: p.dampings[np - 1],
                strip_col,
                frame_col,
                slots,
                hint: last.element,
                geo: ContactPoint::default(),
                contact_active: last.active && me.contact_enabled,
                m_ref,
                fc0: 0.0,
                fc_slope: 0.0,
                endogenous,
                pen_star: 0.0,
                p: SVec::new(),
                raw: 0.0,
                pen: 0.0,
            });
        }
        for (lin, delta_s, taut_s) in links {
            let force_dir = lin
                .dofs
                .iter()
                .zip(&lin.gradient)
                .map(|(&j, &g)| if me.fixed[j] { 0.0 } else { g })
                .collect();
            me.links.push(LinLink {
                lin,
                force_dir,
                delta_s,
                taut_s,
                sigma: 0,
                col: next_col,
                col_ready: false,
            });
            next_col += 1;
        }
        for k in 0..me.units.len() {
            let (s, f) = (me.units[k].strip, me.units[k].frame);
            let (cs, cf) = (me.units[k].strip_col, me.units[k].frame_col);
            me.unit_column(cs, s)?;
            me.unit_column(cf, f)?;
        }
        let cap = 2 * me.units.len() + me.links.len();
        me.terms = Vec::with_capacity(cap);
        me.solved = Vec::with_capacity(cap);
        me.mat = vec![0.0; cap * cap];
        me.rhs_small = vec![0.0; cap];
        me.theta = vec![0.0; cap];

        // Consistent initial accelerations of the pantograph masses.
        for k in 0..n_units {
            let acc = initial_pantograph_accelerations(system, k, &me.f0, me.contact_c);
            let off = me.units[k].offset;
            for (i, ai) in acc.into_iter().enumerate() {
                if let Some(ai) = ai {
                    me.a[off + i] = ai;
                    me.abar[off + i] = ai;
                }
            }
        }
        Ok(me)
    }

    /// Computes the cached column `S0⁻¹e_j` into pool slot `col`.
    fn unit_column(&mut self, col: usize, j: usize) -> Result<(), PantoError> {
        let c = &mut self.columns[col];
        c.data.iter_mut().for_each(|v| *v = 0.0);
        c.data[j] = 1.0;
        self.solve_column(col, j)
    }

    /// Solves pool column `col` in place (its right-hand side, zero before `start`, set)
    /// and trims it.
    fn solve_column(&mut self, col: usize, start: usize) -> Result<(), PantoError> {
        let c = &mut self.columns[col];
        self.factor.solve_column(&mut c.data, start)?;
        self.stats.back_substitutions += 1;
        self.stats.column_solves += 1;
        trim(c);
        Ok(())
    }

    /// Computes `S0⁻¹G` of link `l` (once).
    fn link_column(&mut self, l: usize) -> Result<(), PantoError> {
        if self.links[l].col_ready {
            return Ok(());
        }
        let col = self.links[l].col;
        let c = &mut self.columns[col];
        c.data.iter_mut().for_each(|v| *v = 0.0);
        let link = &self.links[l];
        for (&j, &g) in link.lin.dofs.iter().zip(&link.force_dir) {
            c.data[j] += g;
        }
        let start = link.lin.dofs.iter().copied().min().unwrap_or(0);
        self.solve_column(col, start)?;
        self.links[l].col_ready = true;
        Ok(())
    }

    /// Time, s.
    pub fn time(&self) -> f64 {
        self.t
    }
    /// Steps taken.
    pub fn step_index(&self) -> usize {
        self.step
    }
    /// Coordinates `q = q_s + x` (filled on demand).
    pub fn q(&mut self) -> &[f64] {
        for ((q, s), x) in self.q_out.iter_mut().zip(&self.q_s).zip(&self.x) {
            *q = s + x;
        }
        &self.q_out
    }
    /// Displacements from the static state, `x = q − q_s`.
    pub fn displacement(&self) -> &[f64] {
        &self.x
    }
    /// Velocities.
    pub fn v(&self) -> &[f64] {
        &self.v
    }
    /// Accelerations.
    pub fn a(&self) -> &[f64] {
        &self.a
    }
    /// The static state the model is linearized about.
    pub fn static_state(&self) -> &[f64] {
        &self.q_s
    }
    /// Work counters.
    pub fn stats(&self) -> LinearStats {
        let mut s = self.stats;
        if let Factor::Sparse(lu) = &self.factor {
            s.band_fallbacks = lu.stats().band_fallbacks;
            s.sparse_factor = true;
        }
        s
    }

    /// Sets the pass limit of the active-set loop (default [`MAX_PASSES`], at least 1;
    /// `solver.max_active_set_passes`).
    pub fn set_max_passes(&mut self, n: usize) {
        self.max_passes = n.max(1);
    }

    /// Pass limit of the active-set loop.
    pub fn max_passes(&self) -> usize {
        self.max_passes
    }

    /// End time of the first step whose active set did not settle within the pass limit
    /// (accepted with the last pass), s; `None` if every step settled.
    pub fn first_unsettled_time(&self) -> Option<f64> {
        self.first_unsettled
    }
    /// Half-bandwidth of the band factorization of `S0` (`None`: general sparse LU).
    pub fn band_width(&self) -> Option<usize> {
        match &self.factor {
            Factor::Band(b) => Some(b.bandwidth()),
            Factor::Sparse(_) => None,
        }
    }
    /// Switches the contacts off (`false`) or on; for studies of the free line and tests.
    pub fn set_contact_enabled(&mut self, on: bool) {
        self.contact_enabled = on;
        if !on {
            for u in &mut self.units {
                u.contact_active = false;
            }
        }
    }
    /// Sets the velocities (e.g. an initial perturbation); fixed coordinates stay at rest.
    ///
    /// # Errors
    /// A vector of the wrong length.
    pub fn set_velocity(&mut self, v: &[f64]) -> Result<(), PantoError> {
        if v.len() != self.n {
            return Err(PantoError::invalid(
                "velocity",
                format!("{} entries", v.len()),
                &format!("{} entries, one per coordinate", self.n),
            ));
        }
        for (i, (dst, &src)) in self.v.iter_mut().zip(v).enumerate() {
            *dst = if self.fixed[i] { 0.0 } else { src };
        }
        self.predicted = false;
        Ok(())
    }
    /// Energy of the base linear system, `½vᵀMv + ½xᵀKx + f₀ᵀx`, J: conserved by the
    /// trapezoidal rule (`ρ∞ = 1`) without damping, body motion, control and contact.
    pub fn linear_energy(&self) -> f64 {
        let mut e = 0.0;
        for i in 0..self.n {
            let (mut mv, mut kx) = (0.0, 0.0);
            for k in self.row_ptr[i]..self.row_ptr[i + 1] {
                let c = self.col_idx[k];
                mv += self.mc[k][0] * self.v[c];
                kx += self.k_vals[k] * self.x[c];
            }
            e += 0.5 * self.v[i] * mv + 0.5 * self.x[i] * kx + self.f0[i] * self.x[i];
        }
        e
    }
}

/// The linear model's constant matrices at the static state `q_s`, on the coupled pattern
/// without the pantograph–wire arrow (the contact is not in them), as CSR: mass and damping
/// (`mc`), stiffness (`k_vals`), zero in the rows and columns of fixed coordinates; the
/// constant force `f0`, the slack-able links with their static elongation and state, and
/// the pattern-ordered values for the sparse fallback.
pub(super) struct BaseMatrices {
    pub(super) row_ptr: Vec<usize>,
    pub(super) col_idx: Vec<usize>,
    pub(super) mc: Vec<[f64; 2]>,
    pub(super) k_vals: Vec<f64>,
    pub(super) fixed: Vec<bool>,
    pub(super) f0: Vec<f64>,
    pub(super) links: Vec<(LinkLinearization, f64, bool)>,
    /// `(row, column, pattern index)` of each CSR entry.
    pub(super) entries: Vec<(usize, usize, usize)>,
    pub(super) m_vals: Vec<f64>,
    pub(super) k_c: Vec<f64>,
    pub(super) c_c: Vec<f64>,
}

/// Builds [`BaseMatrices`] for `system` about `q_s` (shared by both linear steppers).
pub(super) fn base_matrices(
    system: &CoupledSystem,
    q_s: &[f64],
) -> Result<BaseMatrices, PantoError> {
    let n = system.n_dofs();
    // Base matrices on the coupled pattern: mass, wire Jacobians at (q_s, 0) (elements,
    // end forces, links in their static state; the velocity Jacobian includes each wire's
    // Rayleigh damping α·M + β·K₀, a constant matrix, so C·v is exact here), pantograph
    // springs and dampers.
    let pattern = system.pattern();
    let nnz = pattern.nnz();
    let m_vals = system.mass_values();
    let mut k_c = vec![0.0; nnz];
    let mut c_c = vec![0.0; nnz];
    let zero = vec![0.0; n];
    let mut f0 = vec![0.0; n];
    let mut links = Vec::new();
    let model = system.model();
    if let Some(model) = model {
        model.add_force_jacobian(q_s, &zero, 1.0, 0.0, &mut k_c)?;
        model.add_force_jacobian(q_s, &zero, 0.0, 1.0, &mut c_c)?;
        model.force(q_s, &zero, &mut f0)?;
        for lin in model.link_linearizations() {
            if lin.slack {
                let delta_s = lin.elongation(q_s);
                let taut_s = lin.is_taut(delta_s);
                links.push((lin, delta_s, taut_s));
            }
        }
    }
    let rest = BodyState::default();
    for k in 0..system.n_units() {
        system.add_pantograph_jacobian(k, 1.0, 0.0, &mut k_c);
        system.add_pantograph_jacobian(k, 0.0, 1.0, &mut c_c);
        // Constant pantograph forces at q_s (body at rest, no control, no contact).
        system.pantograph_forces(k, q_s, &zero, Some(&rest), &mut f0);
    }
    let mut fixed = vec![false; n];
    for &j in system.fixed_dofs() {
        if j < n {
            fixed[j] = true;
            f0[j] = 0.0;
        }
    }

    // Compact pattern (no pantograph–wire arrow: the contact is not in S0) as CSR.
    let col_ptr = pattern.col_ptr();
    let row_idx = pattern.row_idx();
    let mut entries = Vec::with_capacity(nnz);
    let mut count = vec![0usize; n + 1];
    for c in 0..n {
        for k in col_ptr[c]..col_ptr[c + 1] {
            let r = row_idx[k];
            let keep = r == c
                || (!fixed[r] && !fixed[c] && (m_vals[k] != 0.0 || k_c[k] != 0.0 || c_c[k] != 0.0));
            if keep {
                entries.push((r, c, k));
                count[r + 1] += 1;
            }
        }
    }
    for r in 0..n {
        count[r + 1] += count[r];
    }
    let row_ptr = count.clone();
    let mut next = count;
    let total = entries.len();
    let mut col_idx = vec![0usize; total];
    let mut mc = vec![[0.0; 2]; total];
    let mut k_vals = vec![0.0; total];
    for &(r, c, k) in &entries {
        let dst = next[r];
        next[r] += 1;
        col_idx[dst] = c;
        if !(fixed[r] || fixed[c]) {
            mc[dst] = [m_vals[k], c_c[k]];
            k_vals[dst] = k_c[k];
        }
    }
    Ok(BaseMatrices {
        row_ptr,
        col_idx,
        mc,
        k_vals,
        fixed,
        f0,
        links,
        entries,
        m_vals: m_vals.to_vec(),
        k_c,
        c_c,
    })
}

/// The consistent initial accelerations of unit `k`'s masses (`None` for a massless one):
/// the constant force `f0` at the static state, the roof's spring and damper at t = 0, the
/// control force, and the contact force at t = 0 with the wire at rest, as in the nonlinear
/// mode's initial accelerations (the static force, solved with a zero contact rate, plus the
/// damper's convective part `−c_c·V·z'`).
pub(super) fn initial_pantograph_accelerations(
    system: &CoupledSystem,
    k: usize,
    f0: &[f64],
    contact_c: f64,
) -> Vec<Option<f64>> {
    let Some(p) = system.pantograph(k) else {
        return Vec::new();
    };
    let np = p.n();
    let off = system.unit_offset(k);
    let body0 = system.body_state(k, 0.0);
    let last = system.last_contact(k);
    let mut r: Vec<f64> = (0..np).map(|i| f0[off + i]).collect();
    r[np - 1] -= p.stiffnesses[np - 1] * body0.displacement
        + p.dampings[np - 1] * body0.velocity
        + system.last_control_force(k);
    if last.active {
        let raw = last.force - contact_c * system.speed() * last.wire_slope;
        r[0] += raw.max(0.0);
    }
    r.iter()
        .zip(&p.masses)
        .map(|(ri, &m)| if m > 0.0 { Some(-ri / m) } else { None })
        .collect()
}
