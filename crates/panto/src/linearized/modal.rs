//! The reduced (modal) model (`solver.modal = true`): the linearized model of
//! [`super`], with the wire's coordinates replaced by its lowest natural modes.
//!
//! # Model
//! The wire part of the linearized model, `M·ẍ + C·ẋ + K·x = f` (links in their static
//! state, contact not included), is projected on the `M`-orthonormal eigenvectors `Φ` of
//! `K·φ = ω²·M·φ` with `ω ≤ 2π·f_c` (`solver.modal_max_frequency`), found by shift-invert
//! Lanczos ([`ancf::eigen`]) on the band `LDLᵀ` of `K − σM`: `x = Φ·η`,
//! `η̈ + diag(c)·η̇ + diag(ω²)·η = Φᵀf`, with the modal damping `c_k = φ_kᵀCφ_k` (the off-
//! diagonal terms of `ΦᵀCΦ` are dropped: exact for undamped and Rayleigh-damped wires).
//! The pantographs keep their own coordinates.
//!
//! Everything else is as in the linearized mode, with the same generalized-α step and the
//! same rank-one terms solved by the same capacity system, now over the reduced vector
//! `y = [η; pantograph coordinates]`: the contact of each pantograph
//! (`u = [−Φ_eᵀg; +1 at the strip]`, the element's rows of `Φ`), the control forces, and
//! the exact correction `±Φᵀ·G` of every slack-able link whose state differs from its static
//! state. The base matrix is diagonal in the modes and a small dense block for the
//! pantographs, so a step costs `O(m)` per term and per link, and nothing of order `n`.
//!
//! The wire's displacement is known only where it is asked for: the contact elements, the
//! links, and the probes the run records (supports, holders), as rows of `Φ` times `η`.

use super::kernels::{dense_solve, predict, update, UpdateVecs};
use super::{base_matrices, non_finite, BaseMatrices};
use crate::body_vibration::BodyState;
use crate::config::ContactParams;
use crate::controller::MeasuredSignal;
use crate::coupled::{ContactPoint, ContactState, CoupledSystem};
use crate::error::PantoError;
use ancf::band_ldl::BandLdl;
use ancf::eigen::{dot, lowest_modes, EigenSettings};
use ancf::model::linearize::LinkLinearization;
use ancf::{AlphaStep, DynamicSettings, DynamicSystem};

const NONE: usize = usize::MAX;

/// Largest number of Lanczos steps (the basis holds one wire-sized vector per step; about
/// 2400 modes of a 10-span catenary, up to about 60 Hz).
pub const MAX_LANCZOS_STEPS: usize = 4000;

fn model_err(msg: &str) -> PantoError {
    PantoError::internal(format!("modal model: {msg}"))
}

/// Work counters and size of the modal model.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ModalStats {
    /// Time steps.
    pub steps: usize,
    /// Wire coordinates (free, not fixed) the modes are of.
    pub wire_dofs: usize,
    /// Modes kept.
    pub modes: usize,
    /// Highest kept natural frequency, Hz.
    pub highest_frequency: f64,
    /// Lanczos steps of the eigen solution.
    pub lanczos_steps: usize,
    /// Wall time of the eigen solution, s.
    pub eigen_seconds: f64,
    /// Extra passes of the active-set loop.
    pub switch_passes: usize,
    /// Steps accepted with an unsettled active set.
    pub unsettled_steps: usize,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    Contact(usize),
    Control(usize),
    Link(usize),
}

/// A functional or force on the wire's physical coordinates, for the residual flexibility:
/// coefficients on the 8 coordinates of contact-wire element `e`, or a link's gradient
/// `G` times `scale`.
#[derive(Clone, Copy)]
enum Phys {
    Zero,
    Elem { e: usize, coef: [f64; 8] },
    Link { l: usize, scale: f64 },
}

/// A rank-one term over the reduced vector: `u·θ`, `θ = θ* + wᵀΔ`, `z = S0⁻¹u`; its three
/// vectors live in the pools at `slot`.
#[derive(Clone, Copy)]
struct Term {
    kind: Kind,
    theta_star: f64,
    slot: usize,
    active: bool,
    /// The position part of `w` and the force `u` on the physical wire coordinates.
    wpos: Phys,
    uphys: Phys,
}

struct Unit {
    /// Reduced index of the strip and of the frame.
    strip: usize,
    frame: usize,
    /// Full coordinates of the strip (for the static state).
    strip_full: usize,
    frame_stiffness: f64,
    frame_damping: f64,
    hint: usize,
    geo: ContactPoint,
    contact_active: bool,
    m_ref: f64,
    fc0: f64,
    fc_slope: f64,
    endogenous: Option<MeasuredSignal>,
    /// Penetration at the predictor (its gradient is the contact term's `u`).
    pen_star: f64,
    raw: f64,
}

struct Link {
    lin: LinkLinearization,
    delta_s: f64,
    taut_s: bool,
    sigma: i8,
    /// `Φᵀ·G` (length m) at `g_off` in `link_g`.
    g_off: usize,
}

/// The modes by rows, and where each full coordinate is among their rows.
struct Basis {
    m: usize,
    /// Wire coordinate index of each full coordinate (`NONE` if fixed or a pantograph's).
    coord: Vec<usize>,
    /// `Φ` by rows (`n_w × m`).
    phi: Vec<f64>,
}

impl Basis {
    fn row(&self, full: usize) -> Option<&[f64]> {
        let c = *self.coord.get(full)?;
        if c == NONE {
            None
        } else {
            Some(&self.phi[c * self.m..(c + 1) * self.m])
        }
    }

    /// `out[..m] += factor · Φ_row(full)`.
    fn add_row(&self, full: usize, factor: f64, out: &mut [f64]) {
        if factor != 0.0 {
            if let Some(row) = self.row(full) {
                axpy(factor, row, &mut out[..self.m]);
            }
        }
    }

    /// The wire displacement (or velocity) of full coordinate `full` for `y`.
    fn value(&self, full: usize, y: &[f64]) -> f64 {
        self.row(full).map_or(0.0, |row| dot(row, &y[..self.m]))
    }
}

/// The modal time stepper (module docs).
pub struct ModalStepper {
    alpha: AlphaStep,
    n: usize,
    m: usize,
    /// Length of the reduced vector: m modes and the pantograph coordinates.
    r: usize,
    speed: f64,
    contact_k: f64,
    contact_c: f64,
    contact_enabled: bool,
    q_s: Vec<f64>,
    basis: Basis,
    /// Diagonal of the base matrix in the modes, `β' + γ'c_k + ω_k²`, and `c_k`.
    s0m: Vec<f64>,
    cm: Vec<f64>,
    f0m: Vec<f64>,
    /// Pantograph block: full index of each coordinate, dense `M`, `C`, `S0⁻¹`, `f0`.
    pdof: Vec<usize>,
    pm: Vec<f64>,
    pc: Vec<f64>,
    ps0_inv: Vec<f64>,
    pf0: Vec<f64>,
    y: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    abar: Vec<f64>,
    ys: Vec<f64>,
    vs: Vec<f64>,
    pv: Vec<f64>,
    sv: Vec<f64>,
    yb: Vec<f64>,
    y1: Vec<f64>,
    rhs_p: Vec<f64>,
    t: f64,
    step: usize,
    predicted: bool,
    units: Vec<Unit>,
    links: Vec<Link>,
    link_g: Vec<f64>,
    /// Residual flexibility: `1/(ω² − σ)` of the kept modes; `(K − σM)⁻¹` on each contact
    /// element's 8 coordinates (64 numbers an element); `(K − σM)⁻¹G` of each slack-able
    /// link, of each probed coordinate and of each probed link (`n_w` numbers each).
    wm: Vec<f64>,
    contact_offset: usize,
    kinv_el: Vec<f64>,
    kinv_link: Vec<f64>,
    kinv_probe: Vec<f64>,
    kinv_plink: Vec<f64>,
    nw: usize,
    /// `Φᵀ` of each slot's position functional, and `wm ∘ Φᵀu`.
    pool_pw: Vec<f64>,
    pool_uw: Vec<f64>,
    /// `Σ θ_b · wm ∘ Φᵀu_b` of the solved terms (the modal part of the residual).
    s_vec: Vec<f64>,
    scratch: Vec<f64>,

    /// Term pools: `w`, `u`, `z` of each slot, `r` numbers each.
    pool_w: Vec<f64>,
    pool_u: Vec<f64>,
    pool_z: Vec<f64>,
    terms: Vec<Term>,
    solved: Vec<usize>,
    mat: Vec<f64>,
    rhs_small: Vec<f64>,
    theta: Vec<f64>,
    /// Probes: recorded coordinates, and links whose force is recorded.
    probe_full: Vec<usize>,
    probe_links: Vec<(LinkLinearization, f64, usize)>,
    probe_link_g: Vec<f64>,
    q_out: Vec<f64>,
    v_out: Vec<f64>,
    stats: ModalStats,
    max_passes: usize,
    first_unsettled: Option<f64>,
}

fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

impl ModalStepper {
    /// Builds the modal model about the static state `q_s`: the linear model's matrices,
    /// the modes up to `max_frequency` (Hz), the pantograph block, the links' modal
    /// gradients, and the probes (`probe_dofs`: coordinates whose value is recorded;
    /// `probe_links`: links whose force is recorded, by model index). `stop` is polled
    /// during the eigen solution.
    ///
    /// # Errors
    /// No flexible wire; `K − σM` not positive definite; the eigen solution failed;
    /// [`PantoError::Interrupted`] when `stop` asked for it.
    pub fn new(
        system: &CoupledSystem,
        q_s: &[f64],
        settings: DynamicSettings,
        max_frequency: f64,
        probe_dofs: &[usize],
        probe_links: &[usize],
        stop: &mut dyn FnMut() -> bool,
    ) -> Result<Self, PantoError> {
        settings.validate()?;
        let n = system.n_dofs();
        if q_s.len() != n {
            return Err(model_err("static state has the wrong length"));
        }
        let model = system.model().ok_or_else(|| {
            PantoError::invalid(
                "solver.modal",
                "true",
                "a flexible wire (the modes are the wire's)",
            )
        })?;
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
            ..
        } = base_matrices(system, q_s)?;

        // Pantograph coordinates, then the wire's free coordinates.
        let mut is_panto = vec![false; n];
        let mut pdof = Vec::new();
        for k in 0..system.n_units() {
            let off = system.unit_offset(k);
            for p in 0..system.n_masses(k) {
                is_panto[off + p] = true;
                pdof.push(off + p);
            }
        }
        let mut coord = vec![NONE; n];
        let mut wire = Vec::new();
        for i in 0..n {
            if !fixed[i] && !is_panto[i] {
                coord[i] = wire.len();
                wire.push(i);
            }
        }
        let nw = wire.len();
        // Wire CSR of M, C and K − σM.
        let fmin = 0.5_f64.min(0.5 * max_frequency);
        let shift = -(2.0 * std::f64::consts::PI * fmin).powi(2);
        let mut w_ptr = vec![0usize; nw + 1];
        let mut w_col = Vec::new();
        let mut w_m = Vec::new();
        let mut w_c = Vec::new();
        let mut w_s = Vec::new();
        for (i, &row) in wire.iter().enumerate() {
            for e in row_ptr[row]..row_ptr[row + 1] {
                let c = coord[col_idx[e]];
                if c != NONE {
                    w_col.push(c);
                    w_m.push(mc[e][0]);
                    w_c.push(mc[e][1]);
                    w_s.push(k_vals[e] - shift * mc[e][0]);
                }
            }
            w_ptr[i + 1] = w_col.len();
        }
        // The wire's free coordinates in the order of the coupled system's candidate.
        let candidate: Option<Vec<usize>> = system.ordering_candidate().map(|order| {
            order
                .into_iter()
                .filter_map(|i| coord.get(i).copied().filter(|&c| c != NONE))
                .collect()
        });
        let mut ldl = BandLdl::with_candidate(nw, &w_ptr, &w_col, &w_s, candidate.as_deref())
            .ok_or_else(|| {
                PantoError::numerical(
                    "modal model",
                    "the wire's K − σM is not symmetric positive definite (or its band is too \
                 wide); use the linearized mode",
                )
            })?;
        let csr_mul = |vals: &[f64], x: &[f64], y: &mut [f64]| {
            for i in 0..nw {
                let mut s = 0.0;
                for e in w_ptr[i]..w_ptr[i + 1] {
                    s += vals[e] * x[w_col[e]];
                }
                y[i] = s;
            }
        };
        let omega_max = 2.0 * std::f64::consts::PI * max_frequency;
        let started = std::time::Instant::now();
        let modes = lowest_modes(
            nw,
            |x, y| csr_mul(&w_m, x, y),
            |b| {
                ldl.solve(b);
                if b.iter().all(|v| v.is_finite()) {
                    Ok(())
                } else {
                    Err(ancf::AncfError::internal("non-finite modal solve"))
                }
            },
            &mut *stop,
            EigenSettings {
                shift,
                max_value: omega_max * omega_max,
                max_steps: nw.min(MAX_LANCZOS_STEPS),
                tolerance: 1e-10,
            },
        )
        .map_err(|e| match e {
            ancf::AncfError::InvalidParameter {
                value, expected, ..
            } => PantoError::invalid("solver.modal_max_frequency", &value, &expected),
            other => PantoError::from(other),
        })?
        .ok_or(PantoError::Interrupted { steps: 0 })?;
        let eigen_seconds = started.elapsed().as_secs_f64();
        let m = modes.len();
        let mut phi = vec![0.0; nw * m];
        for k in 0..m {
            for (i, &x) in modes.vector(k).iter().enumerate() {
                phi[i * m + k] = x;
            }
        }
        let mut cm = vec![0.0; m];
        let mut tmp = vec![0.0; nw];
        for (k, ck) in cm.iter_mut().enumerate() {
            csr_mul(&w_c, modes.vector(k), &mut tmp);
            *ck = dot(modes.vector(k), &tmp);
        }
        let om2 = modes.values().to_vec();
        let s0m: Vec<f64> = (0..m).map(|k| beta_p + gamma_p * cm[k] + om2[k]).collect();
        let mut f0m = vec![0.0; m];
        for (i, &row) in wire.iter().enumerate() {
            axpy(f0[row], &phi[i * m..(i + 1) * m], &mut f0m);
        }

        // Pantograph block (dense).
        let np = pdof.len();
        let mut pidx = vec![NONE; n];
        for (j, &d) in pdof.iter().enumerate() {
            pidx[d] = j;
        }
        let mut pm = vec![0.0; np * np];
        let mut pc = vec![0.0; np * np];
        let mut ps0 = vec![0.0; np * np];
        for (i, &row) in pdof.iter().enumerate() {
            for e in row_ptr[row]..row_ptr[row + 1] {
                let j = pidx[col_idx[e]];
                if j != NONE {
                    pm[i * np + j] = mc[e][0];
                    pc[i * np + j] = mc[e][1];
                    ps0[i * np + j] = beta_p * mc[e][0] + gamma_p * mc[e][1] + k_vals[e];
                }
            }
        }
        let mut ps0_inv = vec![0.0; np * np];
        for c in 0..np {
            let mut a = ps0.clone();
            let mut b = vec![0.0; np];
            b[c] = 1.0;
            dense_solve(&mut a, &mut b, np)?;
            for r_ in 0..np {
                ps0_inv[r_ * np + c] = b[r_];
            }
        }
        let pf0: Vec<f64> = pdof.iter().map(|&d| f0[d]).collect();
        let r = m + np;

        let ContactParams {
            stiffness: contact_k,
            damping: contact_c,
        } = system.contact_params();
        let rest = BodyState::default();
        let mut units = Vec::new();
        for k in 0..system.n_units() {
            let p = system
                .pantograph(k)
                .ok_or_else(|| model_err("a pantograph is missing"))?;
            let npk = p.n();
            let off = system.unit_offset(k);
            let last = system.last_contact(k);
            let endogenous = match system.controller(k).and_then(|c| c.input_signal()) {
                Some(s @ (MeasuredSignal::ContactForce | MeasuredSignal::StripDisplacement)) => {
                    Some(s)
                }
                _ => None,
            };
            let m_ref = match endogenous {
                Some(_) => system.measured_signal(k, q_s[off], last.force, &rest),
                None => 0.0,
            };
            units.push(Unit {
                strip: m + pidx[off],
                frame: m + pidx[off + npk - 1],
                strip_full: off,
                frame_stiffness: p.stiffnesses[npk - 1],
                frame_damping: p.dampings[npk - 1],
                hint: last.element,
                geo: ContactPoint::default(),
                contact_active: last.active && system.has_contact_surface(),
                m_ref,
                fc0: 0.0,
                fc_slope: 0.0,
                endogenous,
                pen_star: 0.0,
                raw: 0.0,
            });
        }
        let gradient_of = |lin: &LinkLinearization| {
            let mut g = vec![0.0; m];
            for (&j, &gj) in lin.dofs.iter().zip(&lin.gradient) {
                let c = coord[j];
                if c != NONE {
                    axpy(gj, &phi[c * m..(c + 1) * m], &mut g);
                }
            }
            g
        };
        let mut link_g = Vec::with_capacity(links.len() * m);
        let mut mlinks = Vec::new();
        for (lin, delta_s, taut_s) in links {
            let g_off = link_g.len();
            link_g.extend(gradient_of(&lin));
            mlinks.push(Link {
                lin,
                delta_s,
                taut_s,
                sigma: 0,
                g_off,
            });
        }
        let all_lin = model.link_linearizations();
        let mut plinks = Vec::new();
        let mut probe_link_g = Vec::new();
        for &l in probe_links {
            let lin = all_lin
                .get(l)
                .ok_or_else(|| model_err("a probed link is missing"))?
                .clone();
            let ds = lin.elongation(q_s);
            probe_link_g.extend(gradient_of(&lin));
            let at = plinks.len() * m;
            plinks.push((lin, ds, at));
        }
        // Residual flexibility (module docs): columns of (K − σM)⁻¹.
        let wm: Vec<f64> = om2.iter().map(|&w2| 1.0 / (w2 - shift)).collect();
        let contact_offset = system.contact_offset();
        let n_cn = system.n_contact_nodes();
        let n_el = n_cn.saturating_sub(1);
        let mut kinv_el = vec![0.0; n_el * 64];
        let mut col = vec![0.0; nw];
        for node in 0..n_cn {
            for c in 0..4 {
                let wc = coord[contact_offset + 4 * node + c];
                if wc == NONE {
                    continue;
                }
                col.fill(0.0);
                col[wc] = 1.0;
                ldl.solve(&mut col);
                for (e, local) in [(node.wrapping_sub(1), 4 + c), (node, c)] {
                    if e < n_el {
                        for b in 0..8 {
                            let cb = coord[contact_offset + 4 * e + b];
                            if cb != NONE {
                                kinv_el[e * 64 + local * 8 + b] = col[cb];
                            }
                        }
                    }
                }
            }
        }
        let mut solve_gradient = |lin: &LinkLinearization, out: &mut Vec<f64>| {
            col.fill(0.0);
            for (&j, &gj) in lin.dofs.iter().zip(&lin.gradient) {
                let c = coord[j];
                if c != NONE {
                    col[c] += gj;
                }
            }
            ldl.solve(&mut col);
            out.extend_from_slice(&col);
        };
        let mut kinv_link = Vec::with_capacity(mlinks.len() * nw);
        for link in &mlinks {
            solve_gradient(&link.lin, &mut kinv_link);
        }
        let mut kinv_plink = Vec::with_capacity(plinks.len() * nw);
        for (lin, _, _) in &plinks {
            solve_gradient(lin, &mut kinv_plink);
        }
        let mut kinv_probe = Vec::with_capacity(probe_dofs.len() * nw);
        for &d in probe_dofs {
            col.fill(0.0);
            if let Some(&c) = coord.get(d) {
                if c != NONE {
                    col[c] = 1.0;
                    ldl.solve(&mut col);
                }
            }
            kinv_probe.extend_from_slice(&col);
        }
        let cap = 2 * units.len() + mlinks.len();
        let pool = cap;
        let mut me = Self {
            alpha: step,
            n,
            m,
            r,
            speed: system.speed(),
            contact_k,
            contact_c,
            contact_enabled: system.has_contact_surface(),
            q_s: q_s.to_vec(),
            basis: Basis { m, coord, phi },
            s0m,
            cm,
            f0m,
            pdof,
            pm,
            pc,
            ps0_inv,
            pf0,
            y: vec![0.0; r],
            v: vec![0.0; r],
            a: vec![0.0; r],
            abar: vec![0.0; r],
            ys: vec![0.0; r],
            vs: vec![0.0; r],
            pv: vec![0.0; r],
            sv: vec![0.0; r],
            yb: vec![0.0; r],
            y1: vec![0.0; r],
            rhs_p: vec![0.0; np],
            t: 0.0,
            step: 0,
            predicted: false,
            units,
            links: mlinks,
            link_g,
            wm,
            contact_offset,
            kinv_el,
            kinv_link,
            kinv_probe,
            kinv_plink,
            nw,
            pool_pw: vec![0.0; pool * m],
            pool_uw: vec![0.0; pool * m],
            s_vec: vec![0.0; m],
            scratch: vec![0.0; m],
            pool_w: vec![0.0; pool * r],
            pool_u: vec![0.0; pool * r],
            pool_z: vec![0.0; pool * r],
            terms: Vec::with_capacity(cap),
            solved: Vec::with_capacity(cap),
            mat: vec![0.0; cap * cap],
            rhs_small: vec![0.0; cap],
            theta: vec![0.0; cap],
            probe_full: probe_dofs.to_vec(),
            probe_links: plinks,
            probe_link_g,
            q_out: q_s.to_vec(),
            v_out: vec![0.0; n],
            stats: ModalStats {
                wire_dofs: nw,
                modes: m,
                highest_frequency: om2.last().map_or(0.0, |w2| w2.max(0.0).sqrt())
                    / (2.0 * std::f64::consts::PI),
                lanczos_steps: modes.steps(),
                eigen_seconds,
                ..ModalStats::default()
            },
            max_passes: 50,
            first_unsettled: None,
        };
        // Consistent initial accelerations of the pantograph masses (as the linearized
        // mode).
        for k in 0..me.units.len() {
            let acc = super::initial_pantograph_accelerations(system, k, &f0, me.contact_c);
            let off = system.unit_offset(k);
            for (i, ai) in acc.into_iter().enumerate() {
                if let Some(ai) = ai {
                    let j = m + pidx[off + i];
                    me.a[j] = ai;
                    me.abar[j] = ai;
                }
            }
        }
        Ok(me)
    }

    fn slot(v: &[f64], s: usize, r: usize) -> &[f64] {
        &v[s * r..(s + 1) * r]
    }

    /// Locates the contact point of unit `k` at `t` on the static wire.
    fn locate(&mut self, sys: &CoupledSystem, k: usize, t: f64) -> Result<(), PantoError> {
        let x = sys.contact_position(k, t);
        let point = sys.locate_contact(x, &self.q_s, self.units[k].hint)?;
        self.units[k].hint = point.element;
        self.units[k].geo = point;
        Ok(())
    }

    /// Contact height, rate, slope, penetration and its rate of unit `k` for `(y, v)`.
    fn contact_kinematics(&self, k: usize, y: &[f64], v: &[f64]) -> [f64; 5] {
        let u = &self.units[k];
        let geo = &u.geo;
        let (mut gx, mut gv, mut sx) = (0.0, 0.0, 0.0);
        for j in 0..8 {
            let d = geo.first_dof + j;
            if let Some(row) = self.basis.row(d) {
                let xd = dot(row, &y[..self.m]);
                let vd = dot(row, &v[..self.m]);
                gx += geo.gradient[j] * xd;
                gv += geo.gradient[j] * vd;
                sx += geo.slope_gradient[j] * xd;
            }
        }
        let slope = geo.slope + sx;
        let z = geo.height + gx;
        let zdot = gv + self.speed * slope;
        let pen = self.q_s[u.strip_full] + y[u.strip] - z;
        [z, zdot, slope, pen, v[u.strip] - zdot]
    }

    /// `z = S0⁻¹u` of pool slot `s` (diagonal in the modes, dense for the pantographs).
    fn solve_slot(&mut self, s: usize) {
        let (m, r) = (self.m, self.r);
        let np = r - m;
        let u = &self.pool_u[s * r..(s + 1) * r];
        let z = &mut self.pool_z[s * r..(s + 1) * r];
        for k in 0..m {
            z[k] = u[k] / self.s0m[k];
        }
        for i in 0..np {
            let row = &self.ps0_inv[i * np..(i + 1) * np];
            z[m + i] = dot(row, &u[m..]);
        }
    }

    /// Clears slot `s` of the `w` and `u` pools.
    fn clear_slot(&mut self, s: usize) {
        let r = self.r;
        self.pool_w[s * r..(s + 1) * r].fill(0.0);
        self.pool_u[s * r..(s + 1) * r].fill(0.0);
    }

    /// Builds the terms for the current predictor and active states.
    fn build_terms(&mut self, sys: &CoupledSystem) {
        self.terms.clear();
        let r = self.r;
        let (kc, cc, gp, vt) = (
            self.contact_k,
            self.contact_c,
            self.alpha.gamma_p,
            self.speed,
        );
        let kk = kc + gp * cc;
        let mut next = 0;
        let n_units = self.units.len();
        if self.contact_enabled {
            for k in 0..n_units {
                let s = next;
                next += 1;
                self.clear_slot(s);
                let strip = self.units[k].strip;
                let geo = self.units[k].geo;
                {
                    let w = &mut self.pool_w[s * r..(s + 1) * r];
                    w[strip] = kk;
                    for j in 0..8 {
                        let g = -kk * geo.gradient[j] - cc * vt * geo.slope_gradient[j];
                        self.basis.add_row(geo.first_dof + j, g, w);
                    }
                }
                {
                    let u = &mut self.pool_u[s * r..(s + 1) * r];
                    u[strip] = 1.0;
                    for j in 0..8 {
                        self.basis.add_row(geo.first_dof + j, -geo.gradient[j], u);
                    }
                }
                self.solve_slot(s);
                let [_, _, _, pen, rate] = self.contact_kinematics(k, &self.ys, &self.vs);
                let raw = sys.contact_law(pen, rate);
                self.units[k].pen_star = pen;
                let active = self.units[k].contact_active;
                let e = (geo.first_dof - self.contact_offset) / 4;
                let mut cw = [0.0; 8];
                let mut cu = [0.0; 8];
                for j in 0..8 {
                    cw[j] = -kc * geo.gradient[j] - cc * vt * geo.slope_gradient[j];
                    cu[j] = -geo.gradient[j];
                }
                let wpos = Phys::Elem { e, coef: cw };
                self.set_residual_slot(s, &wpos);
                self.terms.push(Term {
                    kind: Kind::Contact(k),
                    theta_star: raw,
                    slot: s,
                    active,
                    wpos,
                    uphys: Phys::Elem { e, coef: cu },
                });
            }
        }
        for k in 0..n_units {
            let s = next;
            next += 1;
            self.clear_slot(s);
            let u = &self.units[k];
            let (frame, strip) = (u.frame, u.strip);
            let mut theta_star = u.fc0 - u.fc_slope * u.m_ref;
            let slope = u.fc_slope;
            let mut wpos = Phys::Zero;
            match u.endogenous {
                Some(MeasuredSignal::ContactForce) if u.contact_active && self.contact_enabled => {
                    if let Some(t) = self.terms.iter().find(|t| t.kind == Kind::Contact(k)) {
                        theta_star += slope * t.theta_star;
                        if let Phys::Elem { e, coef } = t.wpos {
                            wpos = Phys::Elem {
                                e,
                                coef: coef.map(|c| slope * c),
                            };
                        }
                        let src = t.slot;
                        for i in 0..r {
                            self.pool_w[s * r + i] = slope * self.pool_w[src * r + i];
                        }
                    }
                }
                Some(MeasuredSignal::StripDisplacement) => {
                    let z = self.q_s[self.units[k].strip_full] + self.ys[strip];
                    theta_star += slope * sys.measured_signal(k, z, 0.0, &BodyState::default());
                    self.pool_w[s * r + strip] = slope;
                }
                _ => {}
            }
            self.pool_u[s * r + frame] = -1.0;
            self.solve_slot(s);
            self.set_residual_slot(s, &wpos);
            self.terms.push(Term {
                kind: Kind::Control(k),
                theta_star,
                slot: s,
                active: true,
                wpos,
                uphys: Phys::Zero,
            });
        }
        let m = self.m;
        for l in 0..self.links.len() {
            let link = &self.links[l];
            if link.sigma == 0 {
                continue;
            }
            let s = next;
            next += 1;
            let g = &self.link_g[link.g_off..link.g_off + m];
            let lin = &link.lin;
            let gx = dot(g, &self.ys[..m]);
            let gv = dot(g, &self.vs[..m]);
            let n_star = lin.preload + lin.stiffness * (link.delta_s + gx) + lin.damping * gv;
            let kl = lin.stiffness + gp * lin.damping;
            let sigma = f64::from(link.sigma);
            let (w, u, z) = (
                &mut self.pool_w[s * r..(s + 1) * r],
                &mut self.pool_u[s * r..(s + 1) * r],
                &mut self.pool_z[s * r..(s + 1) * r],
            );
            w.fill(0.0);
            u.fill(0.0);
            z.fill(0.0);
            for k in 0..m {
                w[k] = kl * g[k];
                u[k] = sigma * g[k];
                z[k] = u[k] / self.s0m[k];
            }
            let wpos = Phys::Link {
                l,
                scale: lin.stiffness,
            };
            self.set_residual_slot(s, &wpos);
            self.terms.push(Term {
                kind: Kind::Link(l),
                theta_star: n_star,
                slot: s,
                active: true,
                wpos,
                uphys: Phys::Link { l, scale: sigma },
            });
        }
    }

    /// `wᵀ(y_b − y*)` for pool vector `w`.
    fn w_base(&self, w: &[f64]) -> f64 {
        let mut s = 0.0;
        for ((wi, b), x) in w.iter().zip(&self.yb).zip(&self.ys) {
            s += wi * (b - x);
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
        let n = self.solved.len();
        let r = self.r;
        for a in 0..n {
            let ta = self.terms[self.solved[a]];
            let wa = Self::slot(&self.pool_w, ta.slot, r);
            self.rhs_small[a] = ta.theta_star + self.w_base(wa);
            for b in 0..n {
                let tb = self.terms[self.solved[b]];
                let v = dot(wa, Self::slot(&self.pool_z, tb.slot, r))
                    + self.residual(&ta.wpos, ta.slot, &tb);
                self.mat[a * n + b] = v + if a == b { 1.0 } else { 0.0 };
            }
        }
        dense_solve(&mut self.mat[..n * n], &mut self.rhs_small[..n], n)?;
        self.theta[..n].copy_from_slice(&self.rhs_small[..n]);
        Ok(())
    }

    /// `θ* + wᵀΔ` at the current solution, for the term in slot `slot` (its `w`, or with
    /// `pen` its `u`, the penetration's gradient), with the residual part of `wpos`.
    fn functional(&self, theta_star: f64, slot: usize, pen: bool, wpos: &Phys) -> f64 {
        let (m, r) = (self.m, self.r);
        let w = if pen {
            Self::slot(&self.pool_u, slot, r)
        } else {
            Self::slot(&self.pool_w, slot, r)
        };
        // Φᵀwpos: the pool's for w; for the penetration, u's modal part itself.
        let pw = if pen {
            &self.pool_u[slot * r..slot * r + m]
        } else {
            &self.pool_pw[slot * m..(slot + 1) * m]
        };
        let mut v = theta_star + self.w_base(w);
        for (a, &i) in self.solved.iter().enumerate() {
            let tb = &self.terms[i];
            let res = self.residual_with(wpos, pw, tb);
            v -= (dot(w, Self::slot(&self.pool_z, tb.slot, r)) + res) * self.theta[a];
        }
        v
    }

    /// Projects `p` on the modes: `Φᵀp` into `out` (length m).
    fn project(&self, p: &Phys, out: &mut [f64]) {
        out.fill(0.0);
        match *p {
            Phys::Zero => {}
            Phys::Elem { e, coef } => {
                let first = self.contact_offset + 4 * e;
                for (j, &c) in coef.iter().enumerate() {
                    self.basis.add_row(first + j, c, out);
                }
            }
            Phys::Link { l, scale } => {
                let off = self.links[l].g_off;
                axpy(scale, &self.link_g[off..off + self.m], out);
            }
        }
    }

    /// `bᵀv` for a vector `v` over the wire coordinates.
    fn apply_phys(&self, b: &Phys, v: &[f64]) -> f64 {
        let at = |full: usize| {
            let c = self.basis.coord[full];
            if c == NONE {
                0.0
            } else {
                v[c]
            }
        };
        match *b {
            Phys::Zero => 0.0,
            Phys::Elem { e, coef } => {
                let first = self.contact_offset + 4 * e;
                coef.iter()
                    .enumerate()
                    .map(|(j, &c)| c * at(first + j))
                    .sum()
            }
            Phys::Link { l, scale } => {
                let lin = &self.links[l].lin;
                scale
                    * lin
                        .dofs
                        .iter()
                        .zip(&lin.gradient)
                        .map(|(&j, &g)| g * at(j))
                        .sum::<f64>()
            }
        }
    }

    /// `aᵀ(K − σM)⁻¹b`: within one contact element from its block; with a link from the
    /// link's column; between two different elements 0 (the residual flexibility is local,
    /// and two pantographs are never on one element).
    fn kinv_pair(&self, a: &Phys, b: &Phys) -> f64 {
        let nw = self.nw;
        match (*a, *b) {
            (Phys::Zero, _) | (_, Phys::Zero) => 0.0,
            (Phys::Elem { e: ea, coef: ca }, Phys::Elem { e: eb, coef: cb }) => {
                if ea != eb {
                    return 0.0;
                }
                let blk = &self.kinv_el[ea * 64..(ea + 1) * 64];
                let mut s = 0.0;
                for i in 0..8 {
                    for j in 0..8 {
                        s += ca[i] * blk[i * 8 + j] * cb[j];
                    }
                }
                s
            }
            (Phys::Link { l, scale }, other) | (other, Phys::Link { l, scale }) => {
                scale * self.apply_phys(&other, &self.kinv_link[l * nw..(l + 1) * nw])
            }
        }
    }

    /// `R(wpos, u_b)`, the residual flexibility `wposᵀ[(K − σM)⁻¹ − Φ(Ω² − σ)⁻¹Φᵀ]u_b`,
    /// with `Φᵀwpos` from the pool at `slot`.
    fn residual(&self, wpos: &Phys, slot: usize, tb: &Term) -> f64 {
        let m = self.m;
        self.residual_with(wpos, &self.pool_pw[slot * m..(slot + 1) * m], tb)
    }

    /// [`Self::residual`] with `Φᵀwpos` given as `pw`.
    fn residual_with(&self, wpos: &Phys, pw: &[f64], tb: &Term) -> f64 {
        if matches!(wpos, Phys::Zero) || matches!(tb.uphys, Phys::Zero) {
            return 0.0;
        }
        let m = self.m;
        let uw = &self.pool_uw[tb.slot * m..(tb.slot + 1) * m];
        self.kinv_pair(wpos, &tb.uphys) - dot(pw, uw)
    }

    /// Fills the residual pools of slot `s`: `Φᵀwpos` and `wm ∘ Φᵀu` (u's modal part is
    /// already in the `u` pool).
    fn set_residual_slot(&mut self, s: usize, wpos: &Phys) {
        let (m, r) = (self.m, self.r);
        let mut pw = std::mem::take(&mut self.pool_pw);
        self.project(wpos, &mut pw[s * m..(s + 1) * m]);
        self.pool_pw = pw;
        for k in 0..m {
            self.pool_uw[s * m + k] = self.wm[k] * self.pool_u[s * r + k];
        }
    }

    /// The residual displacement's value for a functional `p`, `−Σ θ_b R(p, u_b)`, from
    /// `Φᵀp` (`proj`) and `pᵀ(K − σM)⁻¹u_b` (`kinv`).
    fn residual_value(&self, proj: &[f64], kinv: impl Fn(&Phys) -> f64) -> f64 {
        let mut v = dot(proj, &self.s_vec);
        for (a, &i) in self.solved.iter().enumerate() {
            v -= self.theta[a] * kinv(&self.terms[i].uphys);
        }
        v
    }

    /// `y1 = y_b − Σ θ·z`, and the modal part of the residual, `s = Σ θ·wm ∘ Φᵀu`.
    fn combine(&mut self) {
        let (m, r) = (self.m, self.r);
        self.y1.copy_from_slice(&self.yb);
        self.s_vec.fill(0.0);
        for (a, &i) in self.solved.iter().enumerate() {
            let s = self.terms[i].slot;
            axpy(
                -self.theta[a],
                &self.pool_z[s * r..(s + 1) * r],
                &mut self.y1,
            );
            if !matches!(self.terms[i].uphys, Phys::Zero) {
                axpy(
                    self.theta[a],
                    &self.pool_uw[s * m..(s + 1) * m],
                    &mut self.s_vec,
                );
            }
        }
    }

    /// Advances one step.
    ///
    /// # Errors
    /// A non-finite state or a singular capacity system.
    pub fn step(&mut self, sys: &mut CoupledSystem) -> Result<(), PantoError> {
        let t1 = self.t + self.alpha.h;
        let (m, r) = (self.m, self.r);
        let np = r - m;
        if !self.predicted {
            for i in 0..r {
                let (ys, vs, pv, sv) =
                    predict(&self.alpha, self.y[i], self.v[i], self.a[i], self.abar[i]);
                self.ys[i] = ys;
                self.vs[i] = vs;
                self.pv[i] = pv;
                self.sv[i] = sv;
            }
        }
        self.predicted = false;
        for k in 0..m {
            self.yb[k] = (self.pv[k] + self.cm[k] * self.sv[k] - self.f0m[k]) / self.s0m[k];
        }
        for i in 0..np {
            let row = i * np..(i + 1) * np;
            self.rhs_p[i] = dot(&self.pm[row.clone()], &self.pv[m..])
                + dot(&self.pc[row], &self.sv[m..])
                - self.pf0[i];
        }
        let mut bodies = [BodyState::default(); 8];
        for k in 0..self.units.len() {
            let body = sys.body_state(k, t1);
            if k < bodies.len() {
                bodies[k] = body;
            }
            let u = &self.units[k];
            self.rhs_p[u.frame - m] +=
                u.frame_stiffness * body.displacement + u.frame_damping * body.velocity;
        }
        for i in 0..np {
            self.yb[m + i] = dot(&self.ps0_inv[i * np..(i + 1) * np], &self.rhs_p);
        }
        if !self.yb.iter().all(|x| x.is_finite()) {
            return Err(match non_finite() {
                PantoError::Wire(ancf::AncfError::NonFinite { .. }) => {
                    PantoError::Wire(ancf::AncfError::NonFinite {
                        time: t1,
                        step: self.step + 1,
                        residual: f64::NAN,
                    })
                }
                other => other,
            });
        }
        for k in 0..self.units.len() {
            self.locate(sys, k, t1)?;
            let body = body_at(&bodies, sys, k, t1);
            let (f, s) = sys.controller_trial(k, self.units[k].m_ref, &body);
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
            self.build_terms(sys);
            self.solve_small()?;
            let mut changed = false;
            for ti in 0..self.terms.len() {
                let t = self.terms[ti];
                if let Kind::Contact(k) = t.kind {
                    let raw = if t.active {
                        let a = self.solved.iter().position(|&i| i == ti).unwrap_or(0);
                        self.theta[a]
                    } else {
                        self.functional(t.theta_star, t.slot, false, &t.wpos)
                    };
                    let pen = self.functional(self.units[k].pen_star, t.slot, true, &t.uphys);
                    let now = pen > 0.0 && raw > 0.0;
                    self.units[k].raw = raw;
                    if now != t.active {
                        self.units[k].contact_active = now;
                        changed = true;
                    }
                }
            }
            if !changed {
                self.combine();
                for l in 0..self.links.len() {
                    let link = &self.links[l];
                    let g = &self.link_g[link.g_off..link.g_off + m];
                    let me_l = Phys::Link { l, scale: 1.0 };
                    let delta = link.delta_s
                        + dot(g, &self.y1[..m])
                        + self.residual_value(g, |u| self.kinv_pair(&me_l, u));
                    let taut = link.lin.is_taut(delta);
                    let sigma = i8::from(taut) - i8::from(link.taut_s);
                    if sigma != link.sigma {
                        self.links[l].sigma = sigma;
                        changed = true;
                    }
                }
                for k in 0..self.units.len() {
                    if self.units[k].endogenous.is_none() {
                        continue;
                    }
                    let meas = self.measured_with(sys, k, self.units[k].raw.max(0.0));
                    let body = body_at(&bodies, sys, k, t1);
                    let u = &self.units[k];
                    let model = u.fc0 + u.fc_slope * (meas - u.m_ref);
                    let (f_true, s_true) = sys.controller_trial(k, meas, &body);
                    if (f_true - model).abs() > 1e-9 * (1.0 + f_true.abs()) {
                        let um = &mut self.units[k];
                        um.m_ref = meas;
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
                self.combine();
                self.stats.unsettled_steps += 1;
                if self.first_unsettled.is_none() {
                    self.first_unsettled = Some(t1);
                }
                break;
            }
            self.stats.switch_passes += 1;
        }
        update(
            &self.alpha,
            UpdateVecs {
                x1: &self.y1,
                x: &mut self.y,
                v: &mut self.v,
                a: &mut self.a,
                abar: &mut self.abar,
                xs: &mut self.ys,
                vs: &mut self.vs,
                pv: &mut self.pv,
                sv: &mut self.sv,
            },
        );
        self.predicted = true;
        self.t = t1;
        self.step += 1;
        self.stats.steps += 1;
        for k in 0..self.units.len() {
            let [mut z, mut zdot, mut slope, mut pen, mut rate] =
                self.contact_kinematics(k, &self.y, &self.v);
            // The residual displacement under the contact (positions only: quasi-static).
            let (dz, ds) = self.contact_residual(k);
            z += dz;
            pen -= dz;
            slope += ds;
            zdot += self.speed * ds;
            rate -= self.speed * ds;
            let u = &self.units[k];
            let active = self.contact_enabled && u.contact_active;
            let force = if active {
                sys.contact_law(pen, rate)
            } else {
                0.0
            };
            let contact = ContactState::at(&u.geo, [z, zdot, slope], pen, force.max(0.0), active);
            let meas = match u.endogenous {
                Some(_) => {
                    let strip = self.q_s[u.strip_full] + self.y[u.strip];
                    let f = if active { force.max(0.0) } else { 0.0 };
                    sys.measured_signal(k, strip, f, &BodyState::default())
                }
                None => 0.0,
            };
            let body = body_at(&bodies, sys, k, t1);
            sys.commit_unit_state(k, contact, meas, &body);
            if self.units[k].endogenous.is_some() {
                self.units[k].m_ref = meas;
            }
        }
        Ok(())
    }

    /// The endogenous measured signal at `y1` with the contact force `force`.
    fn measured_with(&self, sys: &CoupledSystem, k: usize, force: f64) -> f64 {
        let u = &self.units[k];
        let f = if u.contact_active && self.contact_enabled {
            force
        } else {
            0.0
        };
        let strip = self.q_s[u.strip_full] + self.y1[u.strip];
        sys.measured_signal(k, strip, f, &BodyState::default())
    }

    /// The residual displacement's height and slope at unit `k`'s contact point.
    fn contact_residual(&mut self, k: usize) -> (f64, f64) {
        if self.solved.is_empty() {
            return (0.0, 0.0);
        }
        let geo = self.units[k].geo;
        let e = (geo.first_dof - self.contact_offset) / 4;
        let mut out = [0.0; 2];
        let mut proj = std::mem::take(&mut self.scratch);
        for (o, coef) in out.iter_mut().zip([geo.gradient, geo.slope_gradient]) {
            let p = Phys::Elem {
                e,
                coef: std::array::from_fn(|j| coef[j]),
            };
            self.project(&p, &mut proj);
            *o = self.residual_value(&proj, |u| self.kinv_pair(&p, u));
        }
        self.scratch = proj;
        (out[0], out[1])
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Steps taken.
    pub fn step_index(&self) -> usize {
        self.step
    }

    /// The full coordinates, current at the pantographs and the probes only (elsewhere
    /// the static state): the modal model does not expand the whole wire.
    pub fn q(&mut self) -> &[f64] {
        let m = self.m;
        for (j, &d) in self.pdof.iter().enumerate() {
            self.q_out[d] = self.q_s[d] + self.y[m + j];
            self.v_out[d] = self.v[m + j];
        }
        let nw = self.nw;
        for (i, &d) in self.probe_full.iter().enumerate() {
            let mut x = self.basis.value(d, &self.y);
            if let Some(row) = self.basis.row(d) {
                let kv = &self.kinv_probe[i * nw..(i + 1) * nw];
                x += self.residual_value(row, |u| self.apply_phys(u, kv));
            }
            self.q_out[d] = self.q_s[d] + x;
            self.v_out[d] = self.basis.value(d, &self.v);
        }
        &self.q_out
    }

    /// The velocities of [`ModalStepper::q`] (call that first).
    pub fn v(&self) -> &[f64] {
        self.v_out.as_slice()
    }

    /// The force of probed link `i` (in the order given to [`ModalStepper::new`]), N.
    pub fn probe_link_force(&self, i: usize) -> f64 {
        let m = self.m;
        let Some((lin, delta_s, off)) = self.probe_links.get(i) else {
            return f64::NAN;
        };
        let g = &self.probe_link_g[*off..off + m];
        let kv = &self.kinv_plink[i * self.nw..(i + 1) * self.nw];
        let d = delta_s + dot(g, &self.y[..m]) + self.residual_value(g, |u| self.apply_phys(u, kv));
        if lin.is_taut(d) {
            lin.preload + lin.stiffness * d + lin.damping * dot(g, &self.v[..m])
        } else {
            0.0
        }
    }

    /// Work counters and model size.
    pub fn stats(&self) -> ModalStats {
        self.stats
    }

    /// Sets the active-set pass limit.
    pub fn set_max_passes(&mut self, n: usize) {
        self.max_passes = n.max(1);
    }

    /// The active-set pass limit.
    pub fn max_passes(&self) -> usize {
        self.max_passes
    }

    /// End time of the first step accepted with an unsettled active set.
    pub fn first_unsettled_time(&self) -> Option<f64> {
        self.first_unsettled
    }

    /// Order of the full model.
    pub fn n(&self) -> usize {
        self.n
    }
}

fn body_at(bodies: &[BodyState], sys: &CoupledSystem, k: usize, t: f64) -> BodyState {
    match bodies.get(k) {
        Some(b) => *b,
        None => sys.body_state(k, t),
    }
}
