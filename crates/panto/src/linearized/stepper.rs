//! The linearized stepper's time step: the contact points on the static wire, the rank-one
//! terms, the capacity system and its active set, the update of the state, and the accepted
//! state committed to the coupled system through its interface.

#[cfg(target_arch = "x86_64")]
use super::kernels::update_avx2;
use super::kernels::{all_finite, dense_solve, predict, update, UpdateVecs};
use super::kernels::{SVec, UVec};
use super::{non_finite, Factor, Kind, LinearStepper, Term};
use crate::body_vibration::BodyState;
use crate::controller::MeasuredSignal;
use crate::coupled::{ContactState, CoupledSystem};
use crate::error::PantoError;
use ancf::AncfError;

impl LinearStepper {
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

    /// Locates the contact point of unit `k` at time `t` on the static wire (the coupled
    /// system's contact search on the static state), and caches the columns of its
    /// element's nodes.
    fn locate(&mut self, sys: &CoupledSystem, k: usize, t: f64) -> Result<(), PantoError> {
        let x = sys.contact_position(k, t);
        let point = sys.locate_contact(x, &self.q_s, self.units[k].hint)?;
        self.units[k].geo = point;
        if self.flexible {
            let i = point.element;
            self.units[k].hint = i;
            if i + 1 < self.n_contact_nodes {
                self.ensure_node(k, i, [i, i + 1])?;
                self.ensure_node(k, i + 1, [i, i + 1])?;
            }
        }
        Ok(())
    }

    /// Contact height, its rate and the slope for positions `x` and velocities `v`.
    fn wire_kinematics(&self, k: usize, x: &[f64], v: &[f64]) -> (f64, f64, f64) {
        let geo = &self.units[k].geo;
        if !self.flexible {
            return (geo.height, self.speed * geo.slope, geo.slope);
        }
        let o = geo.first_dof;
        let (mut gx, mut gv, mut sx) = (0.0, 0.0, 0.0);
        for j in 0..8 {
            gx += geo.gradient[j] * x[o + j];
            gv += geo.gradient[j] * v[o + j];
            sx += geo.slope_gradient[j] * x[o + j];
        }
        let slope = geo.slope + sx;
        (geo.height + gx, gv + self.speed * slope, slope)
    }

    /// The contact height, its rate and the slope of unit `k`, with the penetration and its
    /// rate, for positions `x` and velocities `v`.
    fn contact_kinematics(&self, k: usize, x: &[f64], v: &[f64]) -> [f64; 5] {
        let (z, zdot, slope) = self.wire_kinematics(k, x, v);
        let strip = self.units[k].strip;
        let pen = self.q_s[strip] + x[strip] - z;
        let rate = v[strip] - zdot;
        [z, zdot, slope, pen, rate]
    }

    /// Builds the term list for the current predictor and active states.
    fn build_terms(&mut self, sys: &CoupledSystem) {
        self.terms.clear();
        let (kc, cc, gp, v_train) = (
            self.contact_k,
            self.contact_c,
            self.alpha.gamma_p,
            self.speed,
        );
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
            uu.push_nonzero(u.strip_col, 1.0);
            if self.flexible {
                let geo = &u.geo;
                let node0 = geo.element;
                for j in 0..8 {
                    let dof = geo.first_dof + j;
                    if self.fixed[dof] {
                        continue;
                    }
                    let g = geo.gradient[j];
                    w.push(dof, -kk * g - cc * v_train * geo.slope_gradient[j]);
                    p.push(dof, -g);
                    if let Some(col) = self.node_column(k, node0 + j / 4, j % 4) {
                        uu.push_nonzero(col, -g);
                    }
                }
            }
            let [_, _, _, pen, rate] = self.contact_kinematics(k, &self.xs, &self.vs);
            let raw = sys.contact_law(pen, rate);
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
                    let strip = self.q_s[u.strip] + self.xs[u.strip];
                    theta_star +=
                        u.fc_slope * sys.measured_signal(k, strip, 0.0, &BodyState::default());
                    w.push(u.strip, u.fc_slope);
                }
                _ => {}
            }
            let mut uu = UVec::new();
            uu.push_nonzero(u.frame_col, -1.0);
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
            uu.push_nonzero(link.col, f64::from(link.sigma));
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
            let col = &self.columns[u.idx[m]].data;
            s += u.val[m] * w.dot(col);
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
                self.coef[t.u.idx[m]] += t.u.val[m] * self.theta[a];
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
        let t1 = self.t + self.alpha.h;
        let n = self.n;
        // Predictor (constant acceleration) and the two combinations for the mat-vec; the
        // previous step computes them with its update, in the same pass.
        if !self.predicted {
            for i in 0..n {
                let (xs, vs, pv, sv) =
                    predict(&self.alpha, self.x[i], self.v[i], self.a[i], self.abar[i]);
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
            let body = sys.body_state(k, t1);
            if k < bodies.len() {
                bodies[k] = body;
            }
            let u = &self.units[k];
            self.xb[xo + u.frame] += u.body_force(&body);
        }
        let solved = match &mut self.factor {
            Factor::Band(b) => b.solve_padded(&mut self.xb),
            Factor::Sparse(_) => false,
        };
        let result = if solved {
            if all_finite(&self.xb) {
                Ok(())
            } else {
                Err(non_finite())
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
                    if self.units[k].endogenous.is_none() {
                        continue;
                    }
                    let m = self.measured(sys, k);
                    let body = body_at(&bodies, sys, k, t1);
                    let u = &self.units[k];
                    let model = u.fc0 + u.fc_slope * (m - u.m_ref);
                    let (f_true, s_true) = sys.controller_trial(k, m, &body);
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
                unsafe { update_avx2(&self.alpha, vecs) };
            } else {
                update(&self.alpha, vecs);
            }
            #[cfg(not(target_arch = "x86_64"))]
            update(&self.alpha, vecs);
        }
        self.predicted = true;
        self.t = t1;
        self.step += 1;
        self.stats.steps += 1;

        // The accepted state into the coupled system (contact states, controllers).
        for k in 0..self.units.len() {
            let [z, zdot, slope, pen, rate] = self.contact_kinematics(k, &self.x, &self.v);
            let u = &self.units[k];
            let active = self.contact_enabled && u.contact_active;
            let force = if active {
                sys.contact_law(pen, rate)
            } else {
                0.0
            };
            let contact = ContactState::at(&u.geo, [z, zdot, slope], pen, force.max(0.0), active);
            let m = match u.endogenous {
                Some(_) => self.measured_with(sys, k, force.max(0.0), active),
                None => 0.0,
            };
            let body = body_at(&bodies, sys, k, t1);
            sys.commit_unit_state(k, contact, m, &body);
            let um = &mut self.units[k];
            if um.endogenous.is_some() {
                um.m_ref = m;
            }
        }
        Ok(())
    }

    /// The controller's measured signal at the candidate solution `x1` (an endogenous
    /// signal: the contact force or the strip displacement).
    fn measured(&self, sys: &CoupledSystem, k: usize) -> f64 {
        let u = &self.units[k];
        self.measured_with(sys, k, u.raw.max(0.0), u.contact_active)
    }

    /// The endogenous measured signal at `x1` with the contact force `force` (counted only
    /// while the contact is `active`).
    fn measured_with(&self, sys: &CoupledSystem, k: usize, force: f64, active: bool) -> f64 {
        let strip = self.units[k].strip;
        let force = if active && self.contact_enabled {
            force
        } else {
            0.0
        };
        sys.measured_signal(
            k,
            self.q_s[strip] + self.x1[strip],
            force,
            &BodyState::default(),
        )
    }
}

/// The roof's state under unit `k` at `t`: from `bodies` (evaluated once per step for the
/// first eight units), else evaluated.
fn body_at(bodies: &[BodyState], sys: &CoupledSystem, k: usize, t: f64) -> BodyState {
    match bodies.get(k) {
        Some(b) => *b,
        None => sys.body_state(k, t),
    }
}
