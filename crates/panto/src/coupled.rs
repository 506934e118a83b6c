//! The coupled pantograph–wire system, solved monolithically: the wire coordinates, the
//! pantograph masses and the control force advance together in every implicit step.
//!
//! # Coordinates
//! The wire's ANCF coordinates come first, then one vertical displacement per pantograph mass
//! (`y_0` = contact strip … `y_{n−1}` = frame), all measured from the design height z = 0 of
//! the contact wire. The static state (the pantograph pressing with its static force) is
//! solved first; the frame spring `k_{n−1}` to the roof is referred to the static frame
//! position, so that the static contact force equals the static uplift exactly.
//!
//! # Contact (paper eq. 1)
//! The contact point moves at the train speed, `x_c = x_start + v·t`, and is located on the
//! deformed wire (the material point whose current x equals `x_c`). The penetration is
//! `δ = y_0 − z_w(x_c)` and the force `f_1 = k_c·δ + c_c·δ̇` while `δ > 0` and `f_1 > 0`,
//! zero otherwise (contact loss; no tension). The rate is the total time derivative at the
//! moving point, `δ̇ = ẏ_0 − (∂z_w/∂t|_x + v·∂z_w/∂x)`, convective term included. The force
//! pushes the strip down and the wire up through the element shape functions at fixed x
//! (`g = ∂z_w/∂q`), which makes the contact Jacobian `G·Wᵀ` with `G = [−g; 1]` and
//! `W = (k_c + γ'c_c)·G − c_c·V·[s; 0]`, `s = ∂(z'/x')/∂e` the gradient of the wire slope at
//! fixed ξ: the last term is the convective part `V·∂z_w/∂x` of the rate, the same term that
//! the linearized mode carries ([`crate::linearized`]). Terms with derivatives of `g` and the
//! shift of ξ with the element's x-coordinates are left out of the Jacobian in both modes:
//! the residual is exact, so the converged step is not affected, only the Newton rate
//! (negligibly).
//!
//! Static solves ([`CoupledSystem::set_static_mode`], [`CoupledSystem::set_zero_contact_rate`])
//! use a zero contact rate: the static state is an equilibrium at rest, so the contact damper
//! carries no force there and the start state does not depend on the speed (except through
//! the speed-dependent aerodynamic uplift).
//!
//! # Several pantographs
//! A train may run several pantographs ([`PantographUnit`]), each at its own distance behind
//! the first, with its own parameters, body motion and controller; their coordinates follow
//! one another after the wire's, and all of them advance in the same implicit step.
//!
//! # Control
//! The control force acts on the frame. Controllers are discretised with the trapezoidal
//! (Tustin) rule so that the force at the end of a step is an affine function of that step's
//! measured signal; the signal is evaluated on the current Newton iterate and its slope enters
//! the Jacobian, so there is no one-step lag even for feedback on the contact force.

use crate::body_vibration::{BodyExcitation, BodyState};
use crate::config::{ContactParams, RigidProfile};
use crate::controller::{Controller, MeasuredSignal};
use crate::error::PantoError;
use crate::pantograph::PantographParams;
use ancf::element::Vec8;
use ancf::{AncfError, DynamicSystem, Model, SparsityPattern};

/// The contact line of a coupled system.
pub enum Track {
    /// A flexible wire model; the pantograph runs on wire `contact_wire`.
    Flexible {
        /// The wire model.
        model: Box<Model>,
        /// Index of the contact wire.
        contact_wire: usize,
    },
    /// A rigid contact surface.
    Rigid(RigidProfile),
    /// No contact: the pantograph is free.
    Free,
}

/// The contact state at one evaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactState {
    /// Contact-point position x, m.
    pub x: f64,
    /// Wire height at the contact point, m.
    pub wire_height: f64,
    /// Total rate of the wire height at the moving point, m/s.
    pub wire_height_rate: f64,
    /// Wire slope ∂z/∂x at the contact point.
    pub wire_slope: f64,
    /// Penetration δ, m.
    pub penetration: f64,
    /// Contact force f_1, N (≥ 0).
    pub force: f64,
    /// Whether the force is positive.
    pub active: bool,
    /// Element in contact (flexible track).
    pub element: usize,
}

impl ContactState {
    /// The state at `point` with the wire's `[height, rate, slope]` there, the penetration,
    /// m, the force, N, and whether the contact is active.
    pub(crate) fn at(
        point: &ContactPoint,
        [wire_height, wire_height_rate, wire_slope]: [f64; 3],
        penetration: f64,
        force: f64,
        active: bool,
    ) -> Self {
        Self {
            x: point.x,
            wire_height,
            wire_height_rate,
            wire_slope,
            penetration,
            force,
            active,
            element: point.element,
        }
    }
}

/// The point of the contact surface under a contact point ([`CoupledSystem::locate_contact`]):
/// where it lies and the geometry that the contact force and its Jacobian need, in both
/// modes (the nonlinear mode on the current wire, the linearized mode on the static one).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct ContactPoint {
    /// Contact-point position x, m.
    pub(crate) x: f64,
    /// Element under the point (flexible track; 0 otherwise).
    pub(crate) element: usize,
    /// First global coordinate of that element.
    pub(crate) first_dof: usize,
    /// Surface height at x, m (−∞ without a contact surface).
    pub(crate) height: f64,
    /// Surface slope ∂z/∂x at x.
    pub(crate) slope: f64,
    /// Height gradient at fixed x on the element's coordinates.
    pub(crate) gradient: Vec8,
    /// Gradient of the slope `z'/x'` at fixed ξ on the element's coordinates (the
    /// convective part of the rate is `V` times the slope).
    pub(crate) slope_gradient: Vec8,
}

/// One pantograph of the train: its model, the car body under it and its controller.
pub struct PantographUnit {
    /// The lumped pantograph.
    pub params: PantographParams,
    /// The car-body motion at its base.
    pub body: BodyExcitation,
    /// Its controller.
    pub controller: Controller,
    /// Distance behind the first pantograph, m (0 for the first).
    pub distance: f64,
}

/// A pantograph unit inside the coupled system.
struct Unit {
    params: PantographParams,
    body: BodyExcitation,
    controller: Controller,
    distance: f64,
    offset: usize,
    n: usize,
    /// Positions of the unit's block (row-major n × n).
    pos: Vec<usize>,
    /// For each unit row p and contact-wire coordinate j (relative to the wire's offset):
    /// positions of (p, j) and (j, p).
    arrow_row: Vec<Vec<usize>>,
    arrow_col: Vec<Vec<usize>>,
    frame_ref: f64,
    strip_ref: f64,
    hint: usize,
    last: ContactState,
    control_force: f64,
    /// `control_force` when a split step began (restored if the split fails).
    saved_control_force: f64,
}

/// The monolithic pantograph–wire system.
pub struct CoupledSystem {
    track: Track,
    contact: ContactParams,
    units: Vec<Unit>,
    speed: f64,
    x_start: f64,
    n_wire: usize,
    n_dofs: usize,
    pattern: SparsityPattern,
    mass: Vec<f64>,
    fixed: Vec<usize>,
    /// Contact-wire element blocks: 64 positions per element (column-major).
    element_pos: Vec<[usize; 64]>,
    contact_offset: usize,
    static_mode: bool,
    /// The contact rate is zero (static equilibria): set for every static solve.
    zero_contact_rate: bool,
    /// Time of the controllers' last committed state (set by [`CoupledSystem::set_reference`]
    /// and every commit): a force evaluation at that time uses the committed control force,
    /// not a step's trial force (which depends on the step length).
    committed_t: Option<f64>,
    load_factor: f64,
    scale: f64,
}

impl CoupledSystem {
    /// Builds the coupled system with one or more pantographs. `speed` in m/s; the first
    /// pantograph's contact point starts at `x_start`, the others `distance` behind it.
    pub fn new(
        mut track: Track,
        units: Vec<PantographUnit>,
        contact: ContactParams,
        speed: f64,
        x_start: f64,
    ) -> Result<Self, PantoError> {
        if units.is_empty() {
            return Err(PantoError::invalid(
                "pantograph",
                "none",
                "at least one pantograph",
            ));
        }
        for u in &units {
            u.params.validate()?;
        }
        // Entries of the pantographs' blocks and of their couplings to every contact-wire
        // coordinate (the arrow), reserved with the wire's before anything is pushed.
        let unit_entries = |contact_len: usize| -> usize {
            units
                .iter()
                .map(|u| {
                    let np = u.params.n();
                    np * np + 2 * np * contact_len
                })
                .sum()
        };
        let (n_wire, contact_offset, contact_len, wire_fixed, mut entries) = match &track {
            Track::Flexible {
                model,
                contact_wire,
            } => {
                let off = model.wire_offset(*contact_wire).ok_or_else(|| {
                    PantoError::invalid("wire.contact_wire", contact_wire, "an existing wire index")
                })?;
                let len = 4 * model.node_positions(*contact_wire).map_or(0, |n| n.len());
                (
                    model.n_dofs(),
                    off,
                    len,
                    model.fixed_dofs().to_vec(),
                    model.pattern_entries_with(unit_entries(len))?,
                )
            }
            Track::Rigid(_) | Track::Free => (0, 0, 0, Vec::new(), Vec::new()),
        };
        let mut offsets = Vec::with_capacity(units.len());
        let mut n = n_wire;
        for u in &units {
            offsets.push(n);
            let np = u.params.n();
            for a in 0..np {
                for b in 0..np {
                    entries.push((n + a, n + b));
                }
                for j in contact_offset..contact_offset + contact_len {
                    entries.push((n + a, j));
                    entries.push((j, n + a));
                }
            }
            n += np;
        }
        let pattern = SparsityPattern::from_entries(n, &entries)?;
        drop(entries);
        let mut mass = ancf::error::try_filled(pattern.nnz(), 0.0, "the mass matrix")?;
        let mut element_pos = Vec::new();
        if let Track::Flexible {
            model,
            contact_wire,
        } = &mut track
        {
            model.attach_pattern(&pattern)?;
            model.add_mass(&mut mass)?;
            element_pos = ancf::error::try_with_capacity(
                model.n_elements(*contact_wire),
                "the contact-wire layout",
            )?;
            for i in 0..model.n_elements(*contact_wire) {
                let base = contact_offset + 4 * i;
                let mut p = [0usize; 64];
                for c in 0..8 {
                    for r in 0..8 {
                        p[8 * c + r] = find(&pattern, base + r, base + c)?;
                    }
                }
                element_pos.push(p);
            }
        }
        let mut built = Vec::with_capacity(units.len());
        for (u, &off) in units.into_iter().zip(&offsets) {
            let np = u.params.n();
            let mut pos = Vec::with_capacity(np * np);
            for a in 0..np {
                for b in 0..np {
                    pos.push(find(&pattern, off + a, off + b)?);
                }
            }
            for (p, &m) in u.params.masses.iter().enumerate() {
                mass[pos[p * np + p]] += m;
            }
            let mut arrow_row = Vec::with_capacity(np);
            let mut arrow_col = Vec::with_capacity(np);
            for a in 0..np {
                let what = "the pantograph-wire coupling";
                let mut row = ancf::error::try_with_capacity(contact_len, what)?;
                let mut col = ancf::error::try_with_capacity(contact_len, what)?;
                for j in contact_offset..contact_offset + contact_len {
                    row.push(find(&pattern, off + a, j)?);
                    col.push(find(&pattern, j, off + a)?);
                }
                arrow_row.push(row);
                arrow_col.push(col);
            }
            built.push(Unit {
                params: u.params,
                body: u.body,
                controller: u.controller,
                distance: u.distance,
                offset: off,
                n: np,
                pos,
                arrow_row,
                arrow_col,
                frame_ref: 0.0,
                strip_ref: 0.0,
                hint: 0,
                last: ContactState::default(),
                control_force: 0.0,
                saved_control_force: 0.0,
            });
        }
        let wire_scale = match &track {
            Track::Flexible { model, .. } => model.force_scale(),
            Track::Rigid(_) | Track::Free => 1.0,
        };
        let force_scale = built
            .iter()
            .map(|u| u.params.static_force)
            .fold(wire_scale, f64::max)
            .max(1.0);
        Ok(Self {
            track,
            contact,
            units: built,
            speed,
            x_start,
            n_wire,
            n_dofs: n,
            pattern,
            mass,
            fixed: wire_fixed,
            element_pos,
            contact_offset,
            static_mode: false,
            zero_contact_rate: false,
            committed_t: None,
            load_factor: 1.0,
            scale: force_scale,
        })
    }

    /// Number of wire coordinates (the pantographs' follow).
    pub fn n_wire_dofs(&self) -> usize {
        self.n_wire
    }

    /// Number of pantographs.
    pub fn n_units(&self) -> usize {
        self.units.len()
    }

    /// Number of masses of pantograph `unit`.
    pub fn n_masses(&self, unit: usize) -> usize {
        self.units.get(unit).map_or(0, |u| u.n)
    }

    /// First coordinate of pantograph `unit`.
    pub fn unit_offset(&self, unit: usize) -> usize {
        self.units.get(unit).map_or(0, |u| u.offset)
    }

    /// The wire model, if the track is flexible.
    pub fn model(&self) -> Option<&Model> {
        match &self.track {
            Track::Flexible { model, .. } => Some(model),
            Track::Rigid(_) | Track::Free => None,
        }
    }

    fn has_contact(&self) -> bool {
        !matches!(self.track, Track::Free)
    }

    /// Whether the track has a contact surface (not a free pantograph).
    pub fn has_contact_surface(&self) -> bool {
        self.has_contact()
    }

    /// The controller of pantograph `unit`.
    pub fn controller(&self, unit: usize) -> Option<&Controller> {
        self.units.get(unit).map(|u| &u.controller)
    }

    /// Contact-point position of pantograph `unit` at time t, m.
    pub fn contact_position(&self, unit: usize, t: f64) -> f64 {
        let d = self.units.get(unit).map_or(0.0, |u| u.distance);
        self.x_start - d + self.speed * t
    }

    /// Body state under pantograph `unit` at time t.
    pub fn body_state(&self, unit: usize, t: f64) -> BodyState {
        self.units
            .get(unit)
            .map_or_else(BodyState::default, |u| u.body.eval(t))
    }

    /// The contact state of pantograph `unit` at the last force evaluation.
    pub fn last_contact(&self, unit: usize) -> ContactState {
        self.units
            .get(unit)
            .map_or_else(ContactState::default, |u| u.last)
    }

    /// The control force of pantograph `unit` at the last evaluation, N (on the frame, up).
    pub fn last_control_force(&self, unit: usize) -> f64 {
        self.units.get(unit).map_or(0.0, |u| u.control_force)
    }

    /// Switches the static mode: the frame springs to the roof are left out (when there is a
    /// contact surface), the time is 0 and the controllers are off.
    /// Static mode also implies a zero contact rate (module docs).
    pub fn set_static_mode(&mut self, on: bool) {
        self.static_mode = on;
    }

    /// Sets the contact rate to zero (on) or back to the total rate at the moving point
    /// (off), for an equilibrium solved outside the static mode (the state at t = 0 with the
    /// frame springs and controllers). The static mode has a zero rate whatever this says.
    pub fn set_zero_contact_rate(&mut self, on: bool) {
        self.zero_contact_rate = on;
    }

    /// The speed in the convective part of the contact rate: 0 in equilibrium solves.
    fn convective_speed(&self) -> f64 {
        if self.static_mode || self.zero_contact_rate {
            0.0
        } else {
            self.speed
        }
    }

    /// Moves the first contact point's origin (its position at t = 0), m.
    pub fn set_origin(&mut self, x: f64) {
        self.x_start = x;
        for u in &mut self.units {
            u.hint = 0;
        }
    }

    /// Places every pantograph on the contact surface at the current origin with its static
    /// chain offsets (a starting guess for a static solve after [`CoupledSystem::set_origin`]).
    pub fn reseat_pantographs(&mut self, q: &mut [f64]) -> Result<(), PantoError> {
        if !self.has_contact() {
            return Ok(());
        }
        let zero = vec![0.0; q.len()];
        for k in 0..self.units.len() {
            let z = self.evaluate_contact(k, 0.0, q, &zero)?.0.wire_height;
            let u = &self.units[k];
            let f = u.params.uplift(self.speed);
            let mut y = z + f / self.contact.stiffness;
            q[u.offset] = y;
            for p in 1..u.n {
                y -= f / u.params.stiffnesses[p - 1];
                q[u.offset + p] = y;
            }
        }
        Ok(())
    }

    /// Sets the frame position of pantograph `unit` at which its frame spring to the roof is
    /// unstressed, m.
    pub fn set_frame_reference(&mut self, unit: usize, y: f64) {
        if let Some(u) = self.units.get_mut(unit) {
            u.frame_ref = y;
        }
    }

    /// Frame coordinate of pantograph `unit` in a state, m.
    pub fn frame_position(&self, unit: usize, q: &[f64]) -> f64 {
        self.units.get(unit).map_or(0.0, |u| q[u.offset + u.n - 1])
    }

    /// Refers the frame springs and the strip measurements to the state `q` (the static state)
    /// and resets the controllers to steady state there, committed at t = 0 (a force
    /// evaluation at t = 0 then uses the reset control force).
    pub fn set_reference(&mut self, q: &[f64]) -> Result<(), PantoError> {
        let zero = vec![0.0; q.len()];
        let contact = self.has_contact();
        for k in 0..self.units.len() {
            let (c, _) = self.evaluate_contact(k, 0.0, q, &zero)?;
            let u = &mut self.units[k];
            if contact {
                u.frame_ref = q[u.offset + u.n - 1];
            }
            u.strip_ref = q[u.offset];
            u.last = c;
            let body0 = u.body.eval(0.0);
            let u0 = self.measured(k, q, &c, &body0);
            let u = &mut self.units[k];
            u.controller.reset(u0, &body0);
            u.control_force = u.controller.force();
        }
        self.committed_t = Some(0.0);
        Ok(())
    }

    /// A static starting guess: the wire as built and the pantographs pressing with their
    /// static forces (or, without a contact surface, resting on their frame springs).
    pub fn initial_guess(&mut self) -> Result<Vec<f64>, PantoError> {
        let mut q = vec![0.0; self.n_dofs];
        if let Track::Flexible { model, .. } = &self.track {
            q[..self.n_wire].copy_from_slice(model.initial_coordinates());
        }
        if !self.has_contact() {
            for u in &self.units {
                let y = u.params.uplift(self.speed) / u.params.stiffnesses[u.n - 1];
                for p in 0..u.n {
                    q[u.offset + p] = y;
                }
            }
            return Ok(q);
        }
        self.reseat_pantographs(&mut q)?;
        Ok(q)
    }

    /// Locates the point of the contact surface at position `x`, m, for the wire state `q`:
    /// the element under it (searched from element `hint` along the nodes' current x), its
    /// height, slope and their gradients. Both modes locate their contact points with this
    /// (the linearized mode on the static state).
    ///
    /// # Errors
    /// An internal error if the contact wire lacks the element found.
    pub(crate) fn locate_contact(
        &self,
        x: f64,
        q: &[f64],
        hint: usize,
    ) -> Result<ContactPoint, PantoError> {
        match &self.track {
            Track::Rigid(r) => {
                let (height, slope) = r.height(x);
                Ok(ContactPoint {
                    x,
                    height,
                    slope,
                    ..ContactPoint::default()
                })
            }
            Track::Free => Ok(ContactPoint {
                x,
                height: f64::NEG_INFINITY,
                ..ContactPoint::default()
            }),
            Track::Flexible {
                model,
                contact_wire,
            } => {
                let wire = *contact_wire;
                let ne = model.n_elements(wire);
                let off = self.contact_offset;
                let mut i = hint.min(ne.saturating_sub(1));
                while i > 0 && x < q[off + 4 * i] {
                    i -= 1;
                }
                while i + 1 < ne && x > q[off + 4 * (i + 1)] {
                    i += 1;
                }
                let el = model.element(wire, i).ok_or_else(|| {
                    PantoError::internal(format!(
                        "contact element {i} of {ne} missing on the contact wire"
                    ))
                })?;
                let o = off + 4 * i;
                let e = Vec8::from_column_slice(&q[o..o + 8]);
                // The element was chosen by its nodes' current x, so the search succeeds
                // inside the line; at the line's ends the point is clamped to the end node.
                let xi = el
                    .find_xi_at_x(&e, x)
                    .unwrap_or(if x <= q[o] { 0.0 } else { 1.0 });
                let (height, slope, gradient) = el.height_at_x(&e, xi);
                // s = ∂(z'/x')/∂e at fixed ξ, for the convective term of the Jacobian.
                let d = el.shape_ds(xi);
                let (mut xp, mut zp) = (0.0, 0.0);
                for m in 0..4 {
                    xp += d[m] * e[2 * m];
                    zp += d[m] * e[2 * m + 1];
                }
                let mut slope_gradient = Vec8::zeros();
                for m in 0..4 {
                    slope_gradient[2 * m] = -zp * d[m] / (xp * xp);
                    slope_gradient[2 * m + 1] = d[m] / xp;
                }
                Ok(ContactPoint {
                    x,
                    element: i,
                    first_dof: o,
                    height,
                    slope,
                    gradient,
                    slope_gradient,
                })
            }
        }
    }

    /// Contact state of pantograph `k` for (t, q, v), and the point of the wire under it.
    fn evaluate_contact(
        &mut self,
        k: usize,
        t: f64,
        q: &[f64],
        v: &[f64],
    ) -> Result<(ContactState, ContactPoint), PantoError> {
        let x = self.contact_position(k, t);
        let strip = self.units[k].offset;
        let speed = self.convective_speed();
        let point = self.locate_contact(x, q, self.units[k].hint)?;
        let ContactPoint {
            first_dof,
            height: z,
            slope,
            gradient,
            ..
        } = point;
        let zdot = match &self.track {
            Track::Rigid(_) => speed * slope,
            Track::Free => 0.0,
            Track::Flexible { .. } => {
                if self.static_mode || self.zero_contact_rate {
                    0.0
                } else {
                    let ed = Vec8::from_column_slice(&v[first_dof..first_dof + 8]);
                    gradient.dot(&ed) + speed * slope
                }
            }
        };
        let zero_rate = self.static_mode || self.zero_contact_rate;
        let (pen, rate) = if self.has_contact() {
            (q[strip] - z, if zero_rate { 0.0 } else { v[strip] - zdot })
        } else {
            (f64::NEG_INFINITY, 0.0)
        };
        let raw = self.contact_law(pen, rate);
        let active = self.has_contact() && pen > 0.0 && raw > 0.0;
        let force = if active { raw } else { 0.0 };
        let state = ContactState::at(&point, [z, zdot, slope], pen, force, active);
        Ok((state, point))
    }

    /// The penalty law of the contact (paper eq. 1) before its switch: `k_c·δ + c_c·δ̇` for
    /// the penetration `δ`, m, and its rate `δ̇`, m/s (both modes).
    pub(crate) fn contact_law(&self, penetration: f64, rate: f64) -> f64 {
        self.contact.stiffness * penetration + self.contact.damping * rate
    }

    /// Writes the forces of pantograph `k`'s chain on its masses into `f` at (q, v): the
    /// springs and dampers between the masses, the frame spring and damper to the roof at
    /// `body` (`None`: left out, the static mode on a contact surface) and the uplift (times
    /// the load factor); no contact, no control. Both modes take the pantograph forces from
    /// here (the linearized mode its constant part, at the static state with the roof at rest).
    pub(crate) fn pantograph_forces(
        &self,
        k: usize,
        q: &[f64],
        v: &[f64],
        body: Option<&BodyState>,
        f: &mut [f64],
    ) {
        let u = &self.units[k];
        let (o, np, p) = (u.offset, u.n, &u.params);
        for i in 0..np {
            f[o + i] = 0.0;
        }
        for i in 0..np.saturating_sub(1) {
            let s = p.stiffnesses[i] * (q[o + i] - q[o + i + 1])
                + p.dampings[i] * (v[o + i] - v[o + i + 1]);
            f[o + i] += s;
            f[o + i + 1] -= s;
        }
        let frame = o + np - 1;
        if let Some(b) = body {
            f[frame] += p.stiffnesses[np - 1] * (q[frame] - u.frame_ref - b.displacement)
                + p.dampings[np - 1] * (v[frame] - b.velocity);
        }
        f[frame] -= self.load_factor * p.uplift(self.speed);
    }

    /// Whether the frame spring to the roof acts (not in the static mode on a contact surface).
    fn frame_spring_acts(&self) -> bool {
        !self.static_mode || !self.has_contact()
    }

    /// Adds `ck·K + cv·C` of pantograph `k`'s chain (the Jacobians of
    /// [`CoupledSystem::pantograph_forces`]) to `values` on the coupled pattern.
    pub(crate) fn add_pantograph_jacobian(&self, k: usize, ck: f64, cv: f64, values: &mut [f64]) {
        let u = &self.units[k];
        let np = u.n;
        let p = &u.params;
        let pos = |a: usize, b: usize| u.pos[a * np + b];
        for i in 0..np.saturating_sub(1) {
            let cc = ck * p.stiffnesses[i] + cv * p.dampings[i];
            values[pos(i, i)] += cc;
            values[pos(i + 1, i + 1)] += cc;
            values[pos(i, i + 1)] -= cc;
            values[pos(i + 1, i)] -= cc;
        }
        if self.frame_spring_acts() {
            values[pos(np - 1, np - 1)] += ck * p.stiffnesses[np - 1] + cv * p.dampings[np - 1];
        }
    }

    /// The signal that pantograph `k`'s controller measures, with the strip at `strip`, m,
    /// the contact force `contact_force`, N, and the roof at `body` (0 without a controller).
    pub(crate) fn measured_signal(
        &self,
        k: usize,
        strip: f64,
        contact_force: f64,
        body: &BodyState,
    ) -> f64 {
        let u = &self.units[k];
        match u.controller.input_signal() {
            Some(MeasuredSignal::ContactForce) => contact_force,
            Some(MeasuredSignal::StripDisplacement) => strip - u.strip_ref,
            Some(MeasuredSignal::BodyDisplacement) => body.displacement,
            Some(MeasuredSignal::BodyVelocity) => body.velocity,
            Some(MeasuredSignal::BodyAcceleration) => body.acceleration,
            None => 0.0,
        }
    }

    /// The measured signal of pantograph `k` in the state `q` with the contact state `c`.
    fn measured(&self, k: usize, q: &[f64], c: &ContactState, body: &BodyState) -> f64 {
        self.measured_signal(k, q[self.units[k].offset], c.force, body)
    }

    /// Pantograph `k`'s control force and its slope with respect to the measured signal
    /// at the end of the step being solved, for the signal `m` and the roof at `body`
    /// (the controller's trial, its committed state unchanged).
    pub(crate) fn controller_trial(&self, k: usize, m: f64, body: &BodyState) -> (f64, f64) {
        self.units[k].controller.trial(m, body)
    }

    /// Records the contact state of pantograph `k` at an accepted state (the recorded
    /// channels, and the next contact search starts at its element).
    fn set_contact(&mut self, k: usize, c: ContactState) {
        let u = &mut self.units[k];
        u.hint = c.element;
        u.last = c;
    }

    /// Commits pantograph `k`'s controller at the end of an accepted step with the
    /// measured signal `m` and the roof at `body`.
    fn commit_controller(&mut self, k: usize, m: f64, body: &BodyState) {
        let u = &mut self.units[k];
        u.controller.commit(m, body);
        u.control_force = u.controller.force();
    }

    /// Commits pantograph `k`'s state at the end of a step accepted outside the integrator
    /// (the linearized mode): its contact state `c`, and its controller with the measured
    /// signal `m` and the roof at `body`, as [`DynamicSystem::commit_step`] does.
    pub(crate) fn commit_unit_state(
        &mut self,
        k: usize,
        c: ContactState,
        m: f64,
        body: &BodyState,
    ) {
        self.set_contact(k, c);
        self.commit_controller(k, m, body);
    }

    /// Pantograph `k`'s parameters.
    pub(crate) fn pantograph(&self, k: usize) -> Option<&PantographParams> {
        self.units.get(k).map(|u| &u.params)
    }

    /// The train speed, m/s.
    pub(crate) fn speed(&self) -> f64 {
        self.speed
    }

    /// The contact law's parameters.
    pub(crate) fn contact_params(&self) -> ContactParams {
        self.contact
    }

    /// First coordinate of the contact wire (0 without a flexible track).
    pub(crate) fn contact_offset(&self) -> usize {
        self.contact_offset
    }

    /// Nodes of the contact wire (0 without a flexible track).
    pub(crate) fn n_contact_nodes(&self) -> usize {
        match &self.track {
            Track::Flexible {
                model,
                contact_wire,
            } => model.node_positions(*contact_wire).map_or(0, <[f64]>::len),
            Track::Rigid(_) | Track::Free => 0,
        }
    }
}

fn find(p: &SparsityPattern, r: usize, c: usize) -> Result<usize, PantoError> {
    p.find(r, c)
        .ok_or_else(|| PantoError::internal(format!("coupled sparsity pattern lacks ({r}, {c})")))
}

/// Converts an error of the coupled system's own code for the integrator's interface. Only
/// the contact search fails there, and only on an internal inconsistency, so everything
/// but a wire error is an internal error.
pub(crate) fn to_ancf(e: PantoError) -> AncfError {
    match e {
        PantoError::Wire(a) => a,
        PantoError::Internal(s) => AncfError::Internal(s),
        other => AncfError::Internal(other.to_string()),
    }
}

impl DynamicSystem for CoupledSystem {
    fn n_dofs(&self) -> usize {
        self.n_dofs
    }
    fn pattern(&self) -> &SparsityPattern {
        &self.pattern
    }
    /// The wire's coordinates by position along the line
    /// ([`ancf::Model::dofs_by_position`]: messenger and contact wire node by node), then
    /// the pantographs'; `None` without a flexible wire.
    fn ordering_candidate(&self) -> Option<Vec<usize>> {
        let model = self.model()?;
        let mut order = model.dofs_by_position();
        order.extend(model.n_dofs()..self.n_dofs());
        Some(order)
    }
    /// The wire's weights ([`ancf::Model::increment_weights`]: slopes by a quarter of their
    /// elements' length), then 1 for the pantographs' coordinates (lengths).
    fn increment_weights(&self) -> Option<Vec<f64>> {
        let model = self.model()?;
        let mut w = model.increment_weights();
        w.resize(self.n_dofs(), 1.0);
        Some(w)
    }
    fn mass_values(&self) -> &[f64] {
        &self.mass
    }
    fn fixed_dofs(&self) -> &[usize] {
        &self.fixed
    }
    fn force(&mut self, t: f64, q: &[f64], v: &[f64], f: &mut [f64]) -> ancf::Result<()> {
        let t = if self.static_mode { 0.0 } else { t };
        if let Track::Flexible { model, .. } = &self.track {
            model.force(q, v, f)?;
        }
        let flexible = matches!(self.track, Track::Flexible { .. });
        for k in 0..self.units.len() {
            let body = self.frame_spring_acts().then(|| self.units[k].body.eval(t));
            self.pantograph_forces(k, q, v, body.as_ref(), f);
            let (c, point) = self.evaluate_contact(k, t, q, v).map_err(to_ancf)?;
            let strip = self.units[k].offset;
            if c.active {
                f[strip] += c.force;
                if flexible {
                    for j in 0..8 {
                        f[point.first_dof + j] -= c.force * point.gradient[j];
                    }
                }
            }
            self.set_contact(k, c);
            let frame = strip + self.units[k].n - 1;
            if self.static_mode {
                self.units[k].control_force = 0.0;
            } else {
                let body = body.unwrap_or_else(|| self.units[k].body.eval(t));
                let m = self.measured(k, q, &c, &body);
                // At a committed time (the start, t = 0) the control force is the committed
                // one; `trial` is the force at the end of a step that ends at t.
                let fc = if self.committed_t.is_some_and(|tc| t <= tc) {
                    self.units[k].controller.force()
                } else {
                    self.controller_trial(k, m, &body).0
                };
                self.units[k].control_force = fc;
                f[frame] -= fc;
            }
        }
        Ok(())
    }

    fn add_force_jacobian(
        &mut self,
        t: f64,
        q: &[f64],
        v: &[f64],
        ck: f64,
        cv: f64,
        values: &mut [f64],
    ) -> ancf::Result<()> {
        let t = if self.static_mode { 0.0 } else { t };
        if let Track::Flexible { model, .. } = &self.track {
            model.add_force_jacobian(q, v, ck, cv, values)?;
        }
        let flexible = matches!(self.track, Track::Flexible { .. });
        let zero_rate = self.static_mode || self.zero_contact_rate;
        let coef = if zero_rate {
            ck * self.contact.stiffness
        } else {
            ck * self.contact.stiffness + cv * self.contact.damping
        };
        // ∂f_1/∂e = −(coef·g + conv·s): the convective part of the rate, V·z'(e).
        let conv = ck * self.contact.damping * self.convective_speed();
        for k in 0..self.units.len() {
            let (c, point) = self.evaluate_contact(k, t, q, v).map_err(to_ancf)?;
            self.add_pantograph_jacobian(k, ck, cv, values);
            let u = &self.units[k];
            let np = u.n;
            let pos = |a: usize, b: usize| u.pos[a * np + b];
            if c.active {
                values[pos(0, 0)] += coef;
                if flexible {
                    let rel = point.first_dof - self.contact_offset;
                    let g = &point.gradient;
                    let w = coef * g + conv * point.slope_gradient;
                    for j in 0..8 {
                        values[u.arrow_row[0][rel + j]] -= w[j];
                        values[u.arrow_col[0][rel + j]] -= coef * g[j];
                    }
                    let ep = &self.element_pos[c.element];
                    for cc in 0..8 {
                        for r in 0..8 {
                            values[ep[8 * cc + r]] += g[r] * w[cc];
                        }
                    }
                }
            }
            if !self.static_mode {
                // Endogenous control: f_frame −= f_c(u), ∂f_c/∂u = slope.
                let body = u.body.eval(t);
                let m = self.measured(k, q, &c, &body);
                let slope = if self.committed_t.is_some_and(|tc| t <= tc) {
                    0.0
                } else {
                    self.controller_trial(k, m, &body).1
                };
                let frame = np - 1;
                match u.controller.input_signal() {
                    Some(MeasuredSignal::StripDisplacement) if slope != 0.0 => {
                        values[pos(frame, 0)] -= ck * slope;
                    }
                    Some(MeasuredSignal::ContactForce) if slope != 0.0 && c.active => {
                        // u = f_1: ∂u/∂q = k_c·G, ∂u/∂v = c_c·G with G = [1 (strip); −g (wire)].
                        values[pos(frame, 0)] -= slope * coef;
                        if flexible {
                            let rel = point.first_dof - self.contact_offset;
                            for j in 0..8 {
                                values[u.arrow_row[frame][rel + j]] += slope
                                    * (coef * point.gradient[j] + conv * point.slope_gradient[j]);
                            }
                        }
                    }
                    _ => {}
                }
            }
        }
        Ok(())
    }

    fn force_scale(&self) -> f64 {
        self.scale
    }

    fn force_round_off(&self) -> f64 {
        match &self.track {
            Track::Flexible { model, .. } => model.force_round_off(),
            _ => 0.0,
        }
    }

    fn set_load_factor(&mut self, lambda: f64) {
        self.load_factor = lambda;
        if let Track::Flexible { model, .. } = &mut self.track {
            model.set_load_factor(lambda);
        }
    }

    fn begin_substeps(&mut self, h: f64) -> ancf::Result<()> {
        for u in &mut self.units {
            u.controller.checkpoint();
            u.saved_control_force = u.control_force;
            u.controller
                .set_step(h)
                .map_err(|e| AncfError::SingularMatrix {
                    time: f64::NAN,
                    step: 0,
                    detail: format!("controller for a sub-step of {h} s: {e}"),
                })?;
        }
        Ok(())
    }

    fn cancel_substeps(&mut self) {
        for u in &mut self.units {
            u.controller.rollback();
            u.control_force = u.saved_control_force;
            u.controller.restore_step();
        }
    }

    fn end_substeps(&mut self) {
        for u in &mut self.units {
            u.controller.restore_step();
        }
    }

    fn commit_step(&mut self, t: f64, q: &[f64], v: &[f64], _a: &[f64]) {
        if self.static_mode {
            return;
        }
        // The integrator may accept a step on its increment test, after the last correction
        // and without a new force evaluation: renew the contact state at the accepted state,
        // so that the controller and the recorded channels see it.
        for k in 0..self.units.len() {
            if let Ok((c, _)) = self.evaluate_contact(k, t, q, v) {
                self.set_contact(k, c);
            }
            let body = self.units[k].body.eval(t);
            let m = self.measured(k, q, &self.units[k].last, &body);
            self.commit_controller(k, m, &body);
        }
        self.committed_t = Some(t);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An internal failure of the contact search crosses the integrator's interface as the
    /// typed internal error (not as an invalid model, which Python reports as a
    /// configuration error), and comes back as an internal `PantoError`.
    #[test]
    fn internal_errors_cross_the_integrator_interface_typed() {
        let e = to_ancf(PantoError::internal("contact element 3 of 2 missing"));
        assert_eq!(
            e,
            AncfError::Internal("contact element 3 of 2 missing".into())
        );
        assert!(PantoError::from(e).is_internal());
        assert!(matches!(
            to_ancf(PantoError::numerical("a", "b")),
            AncfError::Internal(_)
        ));
        let d = AncfError::Divergence {
            time: 1.0,
            step: 2,
            residual: 3.0,
            iterations: 4,
        };
        assert_eq!(to_ancf(PantoError::Wire(d.clone())), d);
    }
}
