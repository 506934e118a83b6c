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
//! # Initial state
//! The run starts at `x = v = 0` on the static state. The pantograph masses (diagonal mass)
//! get their consistent initial accelerations; the wire's residual at `q_s` is below the
//! static tolerance and is not turned into an initial acceleration (that would need a
//! factorization of `M`).

use crate::body_vibration::BodyState;
use crate::controller::MeasuredSignal;
use crate::coupled::{ContactState, CoupledSystem, Track};
use crate::error::PantoError;
use ancf::band_ldl::{BandLdl, DiagPair};
use ancf::element::Vec8;
use ancf::model::linearize::LinkLinearization;
use ancf::{AncfError, DynamicSettings, SparseLu, SparsityPattern};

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
        match self {
            Factor::Band(f) => {
                f.solve_local(b, start);
                if b.iter().any(|v| !v.is_finite()) {
                    return Err(PantoError::Wire(AncfError::NonFinite {
                        time: f64::NAN,
                        step: 0,
                        residual: f64::NAN,
                    }));
                }
                Ok(())
            }
            Factor::Sparse(lu) => Ok(lu.solve_in_place(b)?),
        }
    }

    fn solve(&mut self, b: &mut [f64]) -> Result<(), PantoError> {
        match self {
            Factor::Band(f) => {
                f.solve(b);
                if b.iter().any(|v| !v.is_finite()) {
                    return Err(PantoError::Wire(AncfError::NonFinite {
                        time: f64::NAN,
                        step: 0,
                        residual: f64::NAN,
                    }));
                }
                Ok(())
            }
            Factor::Sparse(lu) => Ok(lu.solve_in_place(b)?),
        }
    }
}

/// A cached column `S0⁻¹b`, zero outside `lo..hi`.
struct Column {
    data: Vec<f64>,
    lo: usize,
    hi: usize,
}

/// Sparse vector with at most 18 entries (two elements, strip and frame).
#[derive(Clone, Copy)]
struct SVec {
    idx: [usize; 18],
    val: [f64; 18],
    n: usize,
}

impl SVec {
    const fn new() -> Self {
        Self {
            idx: [0; 18],
            val: [0.0; 18],
            n: 0,
        }
    }
    fn push(&mut self, i: usize, v: f64) {
        if self.n < 18 {
            self.idx[self.n] = i;
            self.val[self.n] = v;
            self.n += 1;
        }
    }
    fn dot(&self, x: &[f64]) -> f64 {
        (0..self.n).map(|k| self.val[k] * x[self.idx[k]]).sum()
    }
    fn dot_diff(&self, a: &[f64], b: &[f64]) -> f64 {
        (0..self.n)
            .map(|k| self.val[k] * (a[self.idx[k]] - b[self.idx[k]]))
            .sum()
    }
}

/// `u = Σ coef·e_col` in terms of cached columns (at most 10: an element, strip, frame).
#[derive(Clone, Copy)]
struct UVec {
    col: [usize; 10],
    coef: [f64; 10],
    n: usize,
}

impl UVec {
    const fn new() -> Self {
        Self {
            col: [0; 10],
            coef: [0.0; 10],
            n: 0,
        }
    }
    fn push(&mut self, c: usize, v: f64) {
        if self.n < 10 && v != 0.0 {
            self.col[self.n] = c;
            self.coef[self.n] = v;
            self.n += 1;
        }
    }
}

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

/// Contact geometry at the current contact point on the static wire.
#[derive(Clone, Copy, Default)]
struct Geometry {
    x: f64,
    element: usize,
    first_dof: usize,
    z_s: f64,
    slope_s: f64,
    g: Vec8,
    s: Vec8,
}

struct LinUnit {
    offset: usize,
    n: usize,
    strip: usize,
    frame: usize,
    mass_diag: Vec<f64>,
    frame_stiffness: f64,
    frame_damping: f64,
    strip_ref: f64,
    distance: f64,
    strip_col: usize,
    frame_col: usize,
    slots: [Slot; 3],
    hint: usize,
    geo: Geometry,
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
    h: f64,
    alpha_m: f64,
    alpha_f: f64,
    beta: f64,
    gamma: f64,
    beta_p: f64,
    gamma_p: f64,
    speed: f64,
    x_start: f64,
    contact_k: f64,
    contact_c: f64,
    contact_wire: usize,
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
        system: &mut CoupledSystem,
        q_s: &[f64],
        settings: DynamicSettings,
    ) -> Result<Self, PantoError> {
        settings.validate()?;
        let n = system.n_dofs;
        if q_s.len() != n {
            return Err(model_err("static state has the wrong length"));
        }
        let alpha = ancf::AlphaParameters::new(settings.rho_inf);
        let ancf::AlphaParameters {
            alpha_m,
            alpha_f,
            beta,
            gamma,
        } = alpha;
        let h = settings.dt;
        let (beta_p, gamma_p) = alpha.iteration_coefficients(h);

        // Base matrices on the coupled pattern: mass, wire Jacobians at (q_s, 0) (elements,
        // end forces, links in their static state; the velocity Jacobian includes each wire's
        // Rayleigh damping α·M + β·K₀, a constant matrix, so C·v is exact here), pantograph
        // springs and dampers.
        let pattern = &system.pattern;
        let nnz = pattern.nnz();
        let m_vals = system.mass.clone();
        let mut k_c = vec![0.0; nnz];
        let mut c_c = vec![0.0; nnz];
        let zero = vec![0.0; n];
        let mut f0 = vec![0.0; n];
        let mut links = Vec::new();
        let (flexible, contact_wire) = match &system.track {
            Track::Flexible {
                model,
                contact_wire,
            } => {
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
                (true, *contact_wire)
            }
            Track::Rigid(_) | Track::Free => (false, 0),
        };
        for u in &system.units {
            let np = u.n;
            let p = &u.params;
            let pos = |a: usize, b: usize| u.pos[a * np + b];
            for i in 0..np.saturating_sub(1) {
                for (vals, c) in [(&mut k_c, p.stiffnesses[i]), (&mut c_c, p.dampings[i])] {
                    vals[pos(i, i)] += c;
                    vals[pos(i + 1, i + 1)] += c;
                    vals[pos(i, i + 1)] -= c;
                    vals[pos(i + 1, i)] -= c;
                }
            }
            k_c[pos(np - 1, np - 1)] += p.stiffnesses[np - 1];
            c_c[pos(np - 1, np - 1)] += p.dampings[np - 1];
            // Constant pantograph forces at q_s (body at rest, no control, no contact).
            let o = u.offset;
            for i in 0..np.saturating_sub(1) {
                let s = p.stiffnesses[i] * (q_s[o + i] - q_s[o + i + 1]);
                f0[o + i] += s;
                f0[o + i + 1] -= s;
            }
            let frame = o + np - 1;
            f0[frame] += p.stiffnesses[np - 1] * (q_s[frame] - u.frame_ref);
            f0[frame] -= system.load_factor * p.uplift(system.speed);
        }
        let mut fixed = vec![false; n];
        for &j in &system.fixed {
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
                    || (!fixed[r]
                        && !fixed[c]
                        && (m_vals[k] != 0.0 || k_c[k] != 0.0 || c_c[k] != 0.0));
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
        let mut s0_entries = Vec::with_capacity(total);
        for &(r, c, k) in &entries {
            let dst = next[r];
            next[r] += 1;
            col_idx[dst] = c;
            if !(fixed[r] || fixed[c]) {
                mc[dst] = [m_vals[k], c_c[k]];
                k_vals[dst] = k_c[k];
            }
            s0_entries.push((r, c));
        }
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
        let (factor, diag) = match BandLdl::new(n, &row_ptr, &col_idx, &s0_csr) {
            Some(band) => {
                let diag = DiagPair::new(n, &row_ptr, &col_idx, &mc, band.perm());
                (Factor::Band(band), Some(diag))
            }
            None => {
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

        let (n_contact_nodes, contact_offset) = match &system.track {
            Track::Flexible {
                model,
                contact_wire,
            } => (
                model.node_positions(*contact_wire).map_or(0, |x| x.len()),
                system.contact_offset,
            ),
            _ => (0, 0),
        };

        let pv_pad = diag.as_ref().map_or(0, DiagPair::padding);
        let xb_pad = match &factor {
            Factor::Band(b) => b.padding(),
            Factor::Sparse(_) => 0,
        };
        let mut me = Self {
            n,
            h,
            alpha_m,
            alpha_f,
            beta,
            gamma,
            beta_p,
            gamma_p,
            speed: system.speed,
            x_start: system.x_start,
            contact_k: system.contact.stiffness,
            contact_c: system.contact.damping,
            contact_wire,
            contact_offset,
            n_contact_nodes,
            flexible,
            contact_enabled: !matches!(system.track, Track::Free),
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
        let n_units = system.units.len();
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
        for u in &system.units {
            let np = u.n;
            let p = &u.params;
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
            let endogenous = match u.controller.input_signal() {
                Some(s @ (MeasuredSignal::ContactForce | MeasuredSignal::StripDisplacement)) => {
                    Some(s)
                }
                _ => None,
            };
            let m_ref = match endogenous {
                Some(MeasuredSignal::ContactForce) => u.last.force,
                Some(MeasuredSignal::StripDisplacement) => q_s[u.offset] - u.strip_ref,
                _ => 0.0,
            };
            me.units.push(LinUnit {
                offset: u.offset,
                n: np,
                strip: u.offset,
                frame: u.offset + np - 1,
                mass_diag: p.masses.clone(),
                frame_stiffness: p.stiffnesses[np - 1],
                frame_damping: p.dampings[np - 1],
                strip_ref: u.strip_ref,
                distance: u.distance,
                strip_col,
                frame_col,
                slots,
                hint: u.last.element,
                geo: Geometry::default(),
                contact_active: u.last.active && me.contact_enabled,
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
        for (k, u) in system.units.iter().enumerate() {
            let lu_ = &me.units[k];
            let body0 = u.body.eval(0.0);
            let mut r = vec![0.0; lu_.n];
            for (i, ri) in r.iter_mut().enumerate() {
                *ri = me.f0[lu_.offset + i];
            }
            r[lu_.n - 1] -= lu_.frame_stiffness * body0.displacement
                + lu_.frame_damping * body0.velocity
                + u.control_force;
            if u.last.active {
                // The contact force at t = 0 with the wire at rest, as in the nonlinear
                // mode's initial accelerations: the static force (solved with a zero
                // contact rate) plus the damper's convective part −c_c·V·z'.
                let raw = u.last.force - me.contact_c * me.speed * u.last.wire_slope;
                r[0] += raw.max(0.0);
            }
            for (i, ri) in r.iter().enumerate() {
                let m = lu_.mass_diag[i];
                if m > 0.0 {
                    me.a[lu_.offset + i] = -ri / m;
                    me.abar[lu_.offset + i] = -ri / m;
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
        self.factor.solve_column(&mut c.data, j)?;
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
        self.factor.solve_column(&mut c.data, start)?;
        self.stats.back_substitutions += 1;
        self.stats.column_solves += 1;
        trim(c);
        self.links[l].col_ready = true;
        Ok(())
    }

    /// Makes sure the columns of contact-wire node `node` are cached for unit `k`, keeping
    /// the nodes in `keep`.
    fn ensure_node(&mut self, k: usize, node: usize, keep: [usize; 2]) -> Result<(), PantoError> {
        if self.units[k].slots.iter().any(|s| s.node == node) {
            return Ok(());
        }
        let slot = self.units[k]
            .slots
            .iter()
            .position(|s| !keep.contains(&s.node))
            .unwrap_or(0);
        let base = self.contact_offset + 4 * node;
        for c in 0..4 {
            let j = base + c;
            let col = self.units[k].slots[slot].col[c];
            let has = !self.fixed[j];
            self.units[k].slots[slot].has[c] = has;
            if has {
                self.unit_column(col, j)?;
            }
        }
        self.units[k].slots[slot].node = node;
        Ok(())
    }

    fn node_column(&self, k: usize, node: usize, c: usize) -> Option<usize> {
        self.units[k]
            .slots
            .iter()
            .find(|s| s.node == node)
            .and_then(|s| if s.has[c] { Some(s.col[c]) } else { None })
    }

    /// Locates the contact point of unit `k` at time `t` on the static wire.
    fn locate(&mut self, sys: &CoupledSystem, k: usize, t: f64) -> Result<(), PantoError> {
        let x = self.x_start - self.units[k].distance + self.speed * t;
        match &sys.track {
            Track::Flexible { model, .. } => {
                let ne = model.n_elements(self.contact_wire);
                let off = self.contact_offset;
                let q = &self.q_s;
                let mut i = self.units[k].hint.min(ne.saturating_sub(1));
                while i > 0 && x < q[off + 4 * i] {
                    i -= 1;
                }
                while i + 1 < ne && x > q[off + 4 * (i + 1)] {
                    i += 1;
                }
                let el = model
                    .element(self.contact_wire, i)
                    .ok_or_else(|| model_err("contact element missing"))?;
                let o = off + 4 * i;
                let e = Vec8::from_column_slice(&q[o..o + 8]);
                let xi = el
                    .find_xi_at_x(&e, x)
                    .unwrap_or(if x <= q[o] { 0.0 } else { 1.0 });
                let (z, dzdx, g) = el.height_at_x(&e, xi);
                let d = el.shape_ds(xi);
                let (mut xp, mut zp) = (0.0, 0.0);
                for m in 0..4 {
                    xp += d[m] * e[2 * m];
                    zp += d[m] * e[2 * m + 1];
                }
                let mut s = Vec8::zeros();
                for m in 0..4 {
                    s[2 * m] = -zp * d[m] / (xp * xp);
                    s[2 * m + 1] = d[m] / xp;
                }
                let u = &mut self.units[k];
                u.hint = i;
                u.geo = Geometry {
                    x,
                    element: i,
                    first_dof: o,
                    z_s: z,
                    slope_s: dzdx,
                    g,
                    s,
                };
                if i + 1 < self.n_contact_nodes {
                    self.ensure_node(k, i, [i, i + 1])?;
                    self.ensure_node(k, i + 1, [i, i + 1])?;
                }
            }
            Track::Rigid(r) => {
                let (z, s) = r.height(x);
                self.units[k].geo = Geometry {
                    x,
                    z_s: z,
                    slope_s: s,
                    ..Geometry::default()
                };
            }
            Track::Free => {
                self.units[k].geo = Geometry {
                    x,
                    z_s: f64::NEG_INFINITY,
                    ..Geometry::default()
                };
            }
        }
        Ok(())
    }

    /// Contact height, its rate and the slope for positions `x` and velocities `v`.
    fn wire_kinematics(&self, k: usize, x: &[f64], v: &[f64]) -> (f64, f64, f64) {
        let geo = &self.units[k].geo;
        if !self.flexible {
            return (geo.z_s, self.speed * geo.slope_s, geo.slope_s);
        }
        let o = geo.first_dof;
        let (mut gx, mut gv, mut sx) = (0.0, 0.0, 0.0);
        for j in 0..8 {
            gx += geo.g[j] * x[o + j];
            gv += geo.g[j] * v[o + j];
            sx += geo.s[j] * x[o + j];
        }
        let slope = geo.slope_s + sx;
        (geo.z_s + gx, gv + self.speed * slope, slope)
    }

    /// Builds the term list for the current predictor and active states.
    fn build_terms(&mut self) {
        self.terms.clear();
        let (kc, cc, gp, v_train) = (self.contact_k, self.contact_c, self.gamma_p, self.speed);
        for k in 0..self.units.len() {
            if !self.contact_enabled {
                continue;
            }
            let u = &self.units[k];
            let mut w = SVec::new();
            let mut uu = UVec::new();
            let mut p = SVec::new();
            let kk = kc + gp * cc;
            w.push(u.strip, kk);
            p.push(u.strip, 1.0);
            uu.push(u.strip_col, 1.0);
            if self.flexible {
                let geo = &u.geo;
                let node0 = geo.element;
                for j in 0..8 {
                    let dof = geo.first_dof + j;
                    if self.fixed[dof] {
                        continue;
                    }
                    w.push(dof, -kk * geo.g[j] - cc * v_train * geo.s[j]);
                    p.push(dof, -geo.g[j]);
                    if let Some(col) = self.node_column(k, node0 + j / 4, j % 4) {
                        uu.push(col, -geo.g[j]);
                    }
                }
            }
            let (z, zdot, _) = self.wire_kinematics(k, &self.xs, &self.vs);
            let pen = self.q_s[u.strip] + self.xs[u.strip] - z;
            let rate = self.vs[u.strip] - zdot;
            let raw = kc * pen + cc * rate;
            let active = u.contact_active;
            let um = &mut self.units[k];
            um.pen_star = pen;
            um.p = p;
            self.terms.push(Term {
                kind: Kind::Contact(k),
                theta_star: raw,
                w,
                u: uu,
                active,
            });
        }
        for k in 0..self.units.len() {
            let u = &self.units[k];
            let c0 = u.fc0 - u.fc_slope * u.m_ref;
            let mut w = SVec::new();
            let mut theta_star = c0;
            match u.endogenous {
                Some(MeasuredSignal::ContactForce) if u.contact_active && self.contact_enabled => {
                    if let Some(t) = self.terms.iter().find(|t| t.kind == Kind::Contact(k)) {
                        theta_star += u.fc_slope * t.theta_star;
                        for m in 0..t.w.n {
                            w.push(t.w.idx[m], u.fc_slope * t.w.val[m]);
                        }
                    }
                }
                Some(MeasuredSignal::StripDisplacement) => {
                    theta_star += u.fc_slope * (self.q_s[u.strip] + self.xs[u.strip] - u.strip_ref);
                    w.push(u.strip, u.fc_slope);
                }
                _ => {}
            }
            let mut uu = UVec::new();
            uu.push(u.frame_col, -1.0);
            self.terms.push(Term {
                kind: Kind::Control(k),
                theta_star,
                w,
                u: uu,
                active: true,
            });
        }
        for (l, link) in self.links.iter().enumerate() {
            if link.sigma == 0 {
                continue;
            }
            let lin = &link.lin;
            let mut gx = 0.0;
            let mut gv = 0.0;
            let mut w = SVec::new();
            let kk = lin.stiffness + gp * lin.damping;
            for (&j, &g) in lin.dofs.iter().zip(&lin.gradient) {
                gx += g * self.xs[j];
                gv += g * self.vs[j];
                if !self.fixed[j] {
                    w.push(j, kk * g);
                }
            }
            let n_star = lin.preload + lin.stiffness * (link.delta_s + gx) + lin.damping * gv;
            let mut uu = UVec::new();
            uu.push(link.col, f64::from(link.sigma));
            self.terms.push(Term {
                kind: Kind::Link(l),
                theta_star: n_star,
                w,
                u: uu,
                active: true,
            });
        }
    }

    /// `wᵀ Z(u)` for a sparse `w` and `Z(u) = Σ coef·column`.
    fn w_dot_z(&self, w: &SVec, u: &UVec) -> f64 {
        let mut s = 0.0;
        for m in 0..u.n {
            let col = &self.columns[u.col[m]].data;
            s += u.coef[m] * w.dot(col);
        }
        s
    }

    /// Solves the capacity system for the active terms; writes `theta`.
    fn solve_small(&mut self) -> Result<(), PantoError> {
        self.solved.clear();
        for (i, t) in self.terms.iter().enumerate() {
            if t.active {
                self.solved.push(i);
            }
        }
        let m = self.solved.len();
        for a in 0..m {
            let ta = self.terms[self.solved[a]];
            let xb = &self.xb[self.xb_pad..self.xb_pad + self.n];
            self.rhs_small[a] = ta.theta_star + ta.w.dot_diff(xb, &self.xs);
            for b in 0..m {
                let tb = &self.terms[self.solved[b]];
                let v = self.w_dot_z(&ta.w, &tb.u);
                self.mat[a * m + b] = v + if a == b { 1.0 } else { 0.0 };
            }
        }
        dense_solve(&mut self.mat[..m * m], &mut self.rhs_small[..m], m)?;
        for a in 0..m {
            self.theta[a] = self.rhs_small[a];
        }
        Ok(())
    }

    /// Value of the functional `θ* + wᵀΔ` at the current solution.
    fn functional(&self, theta_star: f64, w: &SVec) -> f64 {
        let xb = &self.xb[self.xb_pad..self.xb_pad + self.n];
        let mut v = theta_star + w.dot_diff(xb, &self.xs);
        for (a, &i) in self.solved.iter().enumerate() {
            v -= self.w_dot_z(w, &self.terms[i].u) * self.theta[a];
        }
        v
    }

    /// `x1 = x_b − Σ θ·Z`.
    fn combine(&mut self) {
        self.x1
            .copy_from_slice(&self.xb[self.xb_pad..self.xb_pad + self.n]);
        self.coef.iter_mut().for_each(|c| *c = 0.0);
        for (a, &i) in self.solved.iter().enumerate() {
            let t = &self.terms[i];
            for m in 0..t.u.n {
                self.coef[t.u.col[m]] += t.u.coef[m] * self.theta[a];
            }
        }
        for (c, col) in self.columns.iter().enumerate() {
            let f = self.coef[c];
            if f != 0.0 {
                for (x, z) in self.x1[col.lo..col.hi]
                    .iter_mut()
                    .zip(&col.data[col.lo..col.hi])
                {
                    *x -= f * z;
                }
            }
        }
    }

    /// Advances one step.
    ///
    /// # Errors
    /// A failed back-substitution or a singular capacity system.
    pub fn step(&mut self, sys: &mut CoupledSystem) -> Result<(), PantoError> {
        let (am, af, h) = (self.alpha_m, self.alpha_f, self.h);
        let (bp, gp) = (self.beta_p, self.gamma_p);
        let t1 = self.t + h;
        let n = self.n;
        // Predictor (constant acceleration) and the two combinations for the mat-vec; the
        // previous step computes them with its update, in the same pass.
        if !self.predicted {
            let pc = self.predictor_constants();
            for i in 0..n {
                let (xs, vs, pv, sv) = predict(&pc, self.x[i], self.v[i], self.a[i], self.abar[i]);
                self.xs[i] = xs;
                self.vs[i] = vs;
                self.pv[self.pv_pad + i] = pv;
                self.sv[self.pv_pad + i] = sv;
            }
        }
        self.predicted = false;
        // x_b = S0⁻¹ [M p + C s − f0 − e(t1)]: M and C in one fused pass (by diagonals in
        // the band ordering, or over the CSR pattern).
        let (po, xo) = (self.pv_pad, self.xb_pad);
        let done = match &mut self.diag {
            Some(d) => {
                let xb = &mut self.xb[xo..xo + n];
                // The constant force f0 is subtracted in the same pass.
                if !d.apply_padded(&self.pv, &self.sv, &self.f0, xb) {
                    d.apply(&self.pv[po..po + n], &self.sv[po..po + n], xb);
                    for (x, f) in xb.iter_mut().zip(&self.f0) {
                        *x -= f;
                    }
                }
                true
            }
            None => false,
        };
        if !done {
            for i in 0..n {
                let mut acc = -self.f0[i];
                for k in self.row_ptr[i]..self.row_ptr[i + 1] {
                    let c = self.col_idx[k];
                    let [m, d] = self.mc[k];
                    acc += m * self.pv[po + c] + d * self.sv[po + c];
                }
                self.xb[xo + i] = acc;
            }
        }
        let mut bodies = [BodyState::default(); 8];
        for k in 0..self.units.len() {
            let body = sys.units[k].body.eval(t1);
            if k < bodies.len() {
                bodies[k] = body;
            }
            let u = &self.units[k];
            self.xb[xo + u.frame] +=
                u.frame_stiffness * body.displacement + u.frame_damping * body.velocity;
        }
        let solved = match &mut self.factor {
            Factor::Band(b) => b.solve_padded(&mut self.xb),
            Factor::Sparse(_) => false,
        };
        let result = if solved {
            if all_finite(&self.xb) {
                Ok(())
            } else {
                Err(PantoError::Wire(AncfError::NonFinite {
                    time: f64::NAN,
                    step: 0,
                    residual: f64::NAN,
                }))
            }
        } else {
            self.factor.solve(&mut self.xb[xo..xo + n])
        };
        result.map_err(|e| match e {
            PantoError::Wire(AncfError::NonFinite { .. }) => {
                PantoError::Wire(AncfError::NonFinite {
                    time: t1,
                    step: self.step + 1,
                    residual: f64::NAN,
                })
            }
            other => other,
        })?;
        self.stats.back_substitutions += 1;

        for k in 0..self.units.len() {
            self.locate(sys, k, t1)?;
            let body = if k < bodies.len() {
                bodies[k]
            } else {
                sys.units[k].body.eval(t1)
            };
            let (f, s) = sys.units[k].controller.trial(self.units[k].m_ref, &body);
            self.units[k].fc0 = f;
            self.units[k].fc_slope = if self.units[k].endogenous.is_some() {
                s
            } else {
                0.0
            };
        }

        let mut passes = 0;
        loop {
            passes += 1;
            self.build_terms();
            self.solve_small()?;
            let mut changed = false;
            // Contacts.
            for ti in 0..self.terms.len() {
                let t = self.terms[ti];
                if let Kind::Contact(k) = t.kind {
                    let raw = if t.active {
                        let a = self.solved.iter().position(|&i| i == ti).unwrap_or(0);
                        self.theta[a]
                    } else {
                        self.functional(t.theta_star, &t.w)
                    };
                    let p = self.units[k].p;
                    let pen = self.functional(self.units[k].pen_star, &p);
                    let now = pen > 0.0 && raw > 0.0;
                    self.units[k].raw = raw;
                    self.units[k].pen = pen;
                    if now != t.active {
                        self.units[k].contact_active = now;
                        changed = true;
                    }
                }
            }
            if !changed {
                self.combine();
                // Links.
                for l in 0..self.links.len() {
                    let link = &self.links[l];
                    let mut gx = 0.0;
                    for (&j, &g) in link.lin.dofs.iter().zip(&link.lin.gradient) {
                        gx += g * self.x1[j];
                    }
                    let taut = link.lin.is_taut(link.delta_s + gx);
                    let sigma = i8::from(taut) - i8::from(link.taut_s);
                    if sigma != link.sigma {
                        self.links[l].sigma = sigma;
                        if sigma != 0 {
                            self.link_column(l)?;
                        }
                        changed = true;
                    }
                }
                // Controller saturation (a change of the affine branch).
                for k in 0..self.units.len() {
                    let Some(sig) = self.units[k].endogenous else {
                        continue;
                    };
                    let m = self.measured(k, sig);
                    let body = if k < bodies.len() {
                        bodies[k]
                    } else {
                        sys.units[k].body.eval(t1)
                    };
                    let u = &self.units[k];
                    let model = u.fc0 + u.fc_slope * (m - u.m_ref);
                    let (f_true, s_true) = sys.units[k].controller.trial(m, &body);
                    if (f_true - model).abs() > 1e-9 * (1.0 + f_true.abs()) {
                        let um = &mut self.units[k];
                        um.m_ref = m;
                        um.fc0 = f_true;
                        um.fc_slope = s_true;
                        changed = true;
                    }
                }
            }
            if !changed {
                break;
            }
            if passes >= self.max_passes {
                // Accepted unsettled (no retry can settle it: a sub-step would need another
                // factorization of S0); counted and reported by the run as a warning.
                self.combine();
                self.stats.unsettled_steps += 1;
                if self.first_unsettled.is_none() {
                    self.first_unsettled = Some(t1);
                }
                break;
            }
            self.stats.switch_passes += 1;
        }

        // Accept: update the state, and predict the next step in the same pass.
        {
            let pc = self.predictor_constants();
            let k = [bp, gp, af, am, 1.0 / (1.0 - am)];
            let po = self.pv_pad;
            let vecs = UpdateVecs {
                x1: &self.x1[..n],
                x: &mut self.x[..n],
                v: &mut self.v[..n],
                a: &mut self.a[..n],
                abar: &mut self.abar[..n],
                xs: &mut self.xs[..n],
                vs: &mut self.vs[..n],
                pv: &mut self.pv[po..po + n],
                sv: &mut self.sv[po..po + n],
            };
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above).
                unsafe { update_avx2(&pc, &k, vecs) };
            } else {
                update(&pc, &k, vecs);
            }
            #[cfg(not(target_arch = "x86_64"))]
            update(&pc, &k, vecs);
        }
        self.predicted = true;
        self.t = t1;
        self.step += 1;
        self.stats.steps += 1;

        // Outputs into the coupled system (contact states, controllers).
        for k in 0..self.units.len() {
            let (z, zdot, slope) = self.wire_kinematics(k, &self.x, &self.v);
            let u = &self.units[k];
            let pen = self.q_s[u.strip] + self.x[u.strip] - z;
            let rate = self.v[u.strip] - zdot;
            let active = self.contact_enabled && u.contact_active;
            let force = if active {
                self.contact_k * pen + self.contact_c * rate
            } else {
                0.0
            };
            let geo = u.geo;
            let contact = ContactState {
                x: geo.x,
                wire_height: z,
                wire_height_rate: zdot,
                wire_slope: slope,
                penetration: pen,
                force: force.max(0.0),
                active,
                element: geo.element,
                first_dof: geo.first_dof,
                gradient: geo.g,
                slope_gradient: geo.s,
            };
            let m = match u.endogenous {
                Some(sig) => self.measured_with(k, sig, force.max(0.0), active),
                None => 0.0,
            };
            let body = if k < bodies.len() {
                bodies[k]
            } else {
                sys.units[k].body.eval(t1)
            };
            let su = &mut sys.units[k];
            su.last = contact;
            su.hint = geo.element;
            su.controller.commit(m, &body);
            su.control_force = su.controller.force();
            let um = &mut self.units[k];
            if um.endogenous.is_some() {
                um.m_ref = m;
            }
        }
        Ok(())
    }

    /// Constants of [`predict`].
    fn predictor_constants(&self) -> [f64; 9] {
        let (am, beta, gamma, h) = (self.alpha_m, self.beta, self.gamma, self.h);
        [
            1.0 / (1.0 - am),
            am,
            h,
            h * h * (0.5 - beta),
            h * h * beta,
            h * (1.0 - gamma),
            h * gamma,
            self.beta_p,
            self.gamma_p,
        ]
    }

    /// The controller's measured signal at the candidate solution `x1`.
    fn measured(&self, k: usize, sig: MeasuredSignal) -> f64 {
        let u = &self.units[k];
        self.measured_with(k, sig, u.raw.max(0.0), u.contact_active)
    }

    fn measured_with(&self, k: usize, sig: MeasuredSignal, force: f64, active: bool) -> f64 {
        let u = &self.units[k];
        match sig {
            MeasuredSignal::ContactForce if active && self.contact_enabled => force,
            MeasuredSignal::StripDisplacement => self.q_s[u.strip] + self.x1[u.strip] - u.strip_ref,
            _ => 0.0,
        }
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

/// The vectors of [`update`], all of one length.
struct UpdateVecs<'a> {
    x1: &'a [f64],
    x: &'a mut [f64],
    v: &'a mut [f64],
    a: &'a mut [f64],
    abar: &'a mut [f64],
    xs: &'a mut [f64],
    vs: &'a mut [f64],
    pv: &'a mut [f64],
    sv: &'a mut [f64],
}

/// The end of a step: the state from the solution `x1` and the predictor `(xs, vs)`, and the
/// next step's predictor and mat-vec inputs in the same pass; `k = [β', γ', α_f, α_m,
/// 1/(1 − α_m)]`.
#[inline(always)]
fn update(pc: &[f64; 9], k: &[f64; 5], u: UpdateVecs<'_>) {
    let [bp, gp, af, am, inv] = *k;
    let n = u.x1.len();
    // Slices of one length, so that the loop runs without bounds checks (vectorized).
    let (x, v, a, abar) = (
        &mut u.x[..n],
        &mut u.v[..n],
        &mut u.a[..n],
        &mut u.abar[..n],
    );
    let (xs, vs, pv, sv) = (
        &mut u.xs[..n],
        &mut u.vs[..n],
        &mut u.pv[..n],
        &mut u.sv[..n],
    );
    for (i, &x_new) in u.x1.iter().enumerate() {
        let d = x_new - xs[i];
        let a_new = a[i] + bp * d;
        let v_new = vs[i] + gp * d;
        let abar_new = (af * a[i] + (1.0 - af) * a_new - am * abar[i]) * inv;
        v[i] = v_new;
        abar[i] = abar_new;
        a[i] = a_new;
        x[i] = x_new;
        let (p0, p1, p2, p3) = predict(pc, x_new, v_new, a_new, abar_new);
        xs[i] = p0;
        vs[i] = p1;
        pv[i] = p2;
        sv[i] = p3;
    }
}

/// [`update`] compiled for AVX2 (4-wide; no fused multiply-add, so the same round-off),
/// chosen at run time.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn update_avx2(pc: &[f64; 9], k: &[f64; 5], u: UpdateVecs<'_>) {
    update(pc, k, u);
}

/// Predictor of one coordinate (constant acceleration) with the constants of
/// [`LinearStepper::predictor_constants`]: `(x*, v*, β'x* − a, γ'x* − v*)`.
#[inline(always)]
fn predict(c: &[f64; 9], x: f64, v: f64, a: f64, abar: f64) -> (f64, f64, f64, f64) {
    let [inv, am, h, hh0, hh1, hg0, hg1, bp, gp] = *c;
    let abar1 = (a - am * abar) * inv;
    let xs = x + h * v + hh0 * abar + hh1 * abar1;
    let vs = v + hg0 * abar + hg1 * abar1;
    (xs, vs, bp * xs - a, gp * xs - vs)
}

/// Whether every entry is finite, in independent lanes without an early exit (vectorized):
/// `v·0` is zero for a finite `v` and NaN otherwise.
fn all_finite(v: &[f64]) -> bool {
    let mut acc = [0.0_f64; 8];
    let chunks = v.chunks_exact(8);
    let rest = chunks.remainder();
    for c in chunks {
        for (a, &x) in acc.iter_mut().zip(c) {
            *a += x * 0.0;
        }
    }
    acc.iter().chain(rest).all(|x| x.is_finite())
}

/// Zeroes a column where it is below [`TRIM`] of its maximum and records the range.
fn trim(c: &mut Column) {
    let max = c.data.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let thr = TRIM * max;
    let lo = c.data.iter().position(|v| v.abs() > thr).unwrap_or(0);
    let hi = c
        .data
        .iter()
        .rposition(|v| v.abs() > thr)
        .map_or(0, |i| i + 1);
    for v in &mut c.data[..lo] {
        *v = 0.0;
    }
    for v in &mut c.data[hi.max(lo)..] {
        *v = 0.0;
    }
    c.lo = lo;
    c.hi = hi.max(lo);
}

/// Gaussian elimination with partial pivoting of a small dense `m × m` system (row-major),
/// in place; the solution overwrites `b`.
fn dense_solve(a: &mut [f64], b: &mut [f64], m: usize) -> Result<(), PantoError> {
    for c in 0..m {
        let mut p = c;
        for r in c + 1..m {
            if a[r * m + c].abs() > a[p * m + c].abs() {
                p = r;
            }
        }
        let piv = a[p * m + c];
        if !(piv.is_finite() && piv.abs() > 1e-300) {
            return Err(PantoError::numerical(
                "linearized capacity system",
                format!("zero pivot {piv:e} in column {c}"),
            ));
        }
        if p != c {
            for j in 0..m {
                a.swap(c * m + j, p * m + j);
            }
            b.swap(c, p);
        }
        for r in c + 1..m {
            let f = a[r * m + c] / piv;
            if f != 0.0 {
                for j in c..m {
                    a[r * m + j] -= f * a[c * m + j];
                }
                b[r] -= f * b[c];
            }
        }
    }
    for c in (0..m).rev() {
        let mut s = b[c];
        for j in c + 1..m {
            s -= a[c * m + j] * b[j];
        }
        b[c] = s / a[c * m + c];
    }
    Ok(())
}
