//! Active-control force on the pantograph frame.
//!
//! A [`Controller`] is built for a fixed time step `dt` and produces the control force
//! `f_c` (N, positive up, applied to the frame like the static uplift) at the end of
//! each step, as an affine function of that step's measured input `u_{n+1}`:
//! [`Controller::trial`] returns `(f, ∂f/∂u)`, so a caller can solve the controller
//! inside the same implicit step (no one-step lag), and [`Controller::commit`]
//! advances the internal state once the step has converged.
//!
//! # Laws
//!
//! - `none`: `f_c = 0`.
//! - `vc`: vibration cancellation (Abdullah et al. 2013, §IV, eqs. 11–12). For the
//!   chain model `K = G1/G2` reduces exactly to `k_{n−1} + c_{n−1} s` (see
//!   [`crate::transfer::vc_controller`]), which is improper as a function of `y_B`
//!   alone. It is realised causally from the measured body displacement and velocity
//!   at `t_{n+1}`: `f_c = −(k_{n−1}·y_B + c_{n−1}·ẏ_B)`. The sign makes `G1 − K·G2 = 0`
//!   with `F_c = −K·Y_B`: the force cancels what the moving roof pushes into the frame.
//!   The body signals are exogenous, so `∂f/∂u = 0` and the `u` argument is ignored.
//! - `transfer_function`: `F(s) = (num(s)/den(s))·U(s)`, proper (`deg num <= deg den`),
//!   realised in controllable canonical form and discretised like `state_space`.
//! - `state_space`: `ẋ = A x + B u`, `y = C x + D u`, discretised by the bilinear
//!   (Tustin) rule, i.e. the trapezoidal rule on the state equation:
//!   `x_{n+1} = P x_n + Q (u_n + u_{n+1})` with `P = (I − A dt/2)⁻¹ (I + A dt/2)`,
//!   `Q = (I − A dt/2)⁻¹ B dt/2`, so `y_{n+1} = C P x_n + C Q u_n + (C Q + D) u_{n+1}`.
//!
//! The measured input `u` of a linear controller is the chosen [`MeasuredSignal`]. For
//! the body signals (`body_displacement`, `body_velocity`, `body_acceleration`) it is
//! read from the `body` argument and `u` is ignored; the slope returned is then still
//! `∂f/∂(signal)`, but the signal does not depend on the step's unknowns (see
//! [`Controller::is_exogenous`]). For `contact_force` and `strip_displacement` the
//! caller supplies `u`.
//!
//! # Actuator and saturation
//!
//! An optional first-order actuator lag `1/(1 + s/ω_a)`, `ω_a = 2π·actuator_bandwidth_hz`,
//! follows the control law. It is discretised by the bilinear rule with its corner
//! pre-warped, `ω_a' = (2/dt)·tan(ω_a dt/2)`, so the discrete lag is exactly −3 dB at
//! `actuator_bandwidth_hz`. Optional saturation then clamps `|f_c| <= saturation` (N);
//! a clamped force has slope 0. The actuator's state is its clamped (delivered)
//! output; a linear controller's own state is not affected by the clamp (it filters the
//! measured signal only, so there is no feedback path to wind up).
//!
//! # Sub-steps
//!
//! When the integrator splits a step into sub-steps, [`Controller::set_step`] switches the
//! discretisation (Tustin matrices, actuator coefficients with their pre-warping) to the
//! sub-step's length and every sub-step commits; the continuous state carries over, so the
//! controller behaves as in a run with the smaller step. [`Controller::checkpoint`] and
//! [`Controller::rollback`] save and restore the state around a split that may fail.
//!
//! # Start
//!
//! [`Controller::reset`] puts the controller in steady state for a constant input:
//! the state solves `A x + B u_0 = 0` (equivalently the discrete fixed point), the
//! output is the DC gain times `u_0`, and the actuator output equals it, so a constant
//! input produces a constant force from the first step. If `A` is singular (a pure
//! integrator, no finite steady state) the state starts at zero instead. For `vc` the
//! start force is `−(k_{n−1} y_B(0) + c_{n−1} ẏ_B(0))`.

use nalgebra::{DMatrix, DVector};

use crate::body_vibration::BodyState;
use crate::error::PantoError;
use crate::pantograph::PantographParams;
use crate::transfer::strip_leading_zeros;
use ancf::schema::{self, Field};

/// Largest state dimension accepted for a linear controller.
pub const MAX_CONTROLLER_ORDER: usize = 32;

/// Which measured signal feeds a linear controller.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MeasuredSignal {
    /// Car-body displacement `y_B`, m (the default).
    #[default]
    BodyDisplacement,
    /// Car-body velocity `ẏ_B`, m/s.
    BodyVelocity,
    /// Car-body acceleration `ÿ_B`, m/s².
    BodyAcceleration,
    /// Contact force `f_1`, N.
    ContactForce,
    /// Contact-strip displacement `y_p1`, m.
    StripDisplacement,
}

impl MeasuredSignal {
    /// `true` for the car-body signals, which do not depend on the pantograph or wire
    /// state.
    pub fn is_body_signal(self) -> bool {
        matches!(
            self,
            MeasuredSignal::BodyDisplacement
                | MeasuredSignal::BodyVelocity
                | MeasuredSignal::BodyAcceleration
        )
    }

    fn read_body(self, body: &BodyState) -> Option<f64> {
        match self {
            MeasuredSignal::BodyDisplacement => Some(body.displacement),
            MeasuredSignal::BodyVelocity => Some(body.velocity),
            MeasuredSignal::BodyAcceleration => Some(body.acceleration),
            _ => None,
        }
    }
}

/// The control law, serialised with a `kind` tag in snake case, e.g.
/// `{"kind": "vc", "actuator_bandwidth_hz": 20.0}`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize, Default)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ControlSpec {
    /// No control force.
    #[default]
    None,
    /// Vibration cancellation, `f_c = −(k_{n−1} y_B + c_{n−1} ẏ_B)`.
    Vc {
        /// Optional actuator bandwidth in Hz (finite, `> 0`, below Nyquist `1/(2 dt)`).
        #[serde(default)]
        actuator_bandwidth_hz: Option<f64>,
        /// Optional force limit in N (finite, `> 0`).
        #[serde(default)]
        saturation: Option<f64>,
    },
    /// Proper rational transfer function from the measured signal to the force;
    /// coefficients in descending powers of `s`.
    TransferFunction {
        /// Numerator, highest power first (finite; degree <= the denominator's).
        num: Vec<f64>,
        /// Denominator, highest power first (finite, not all zero).
        den: Vec<f64>,
        /// The measured signal (default the body displacement).
        #[serde(default)]
        input: MeasuredSignal,
        /// Optional actuator bandwidth in Hz.
        #[serde(default)]
        actuator_bandwidth_hz: Option<f64>,
        /// Optional force limit in N.
        #[serde(default)]
        saturation: Option<f64>,
    },
    /// Continuous state-space controller `ẋ = A x + B u`, `f = C x + D u`.
    StateSpace {
        /// `A`, row-major, n×n (n may be 0).
        a: Vec<Vec<f64>>,
        /// `B`, n entries.
        b: Vec<f64>,
        /// `C`, n entries.
        c: Vec<f64>,
        /// `D` (default 0).
        #[serde(default)]
        d: f64,
        /// The measured signal (default the body displacement).
        #[serde(default)]
        input: MeasuredSignal,
        /// Optional actuator bandwidth in Hz.
        #[serde(default)]
        actuator_bandwidth_hz: Option<f64>,
        /// Optional force limit in N.
        #[serde(default)]
        saturation: Option<f64>,
    },
}

/// The kinds of `[control]`, in the order of [`ControlSpec`].
pub const CONTROL_KINDS: &[&str] = &["none", "vc", "transfer_function", "state_space"];

/// Signals a linear controller can measure (the values of `control.input`).
pub const CONTROLLER_INPUTS: &[&str] = &[
    "body_displacement",
    "body_velocity",
    "body_acceleration",
    "contact_force",
    "strip_displacement",
];

const BANDWIDTH: Field = Field::float(
    "actuator_bandwidth_hz",
    "Hz",
    "first-order actuator lag cut-off, below Nyquist 1/(2 dt); absent: ideal actuator",
)
.positive()
.optional();
const SATURATION: Field = Field::float(
    "saturation",
    "N",
    "symmetric limit of the control force; absent: none",
)
.positive()
.optional();
const INPUT: Field = Field::choice("input", CONTROLLER_INPUTS, "the measured signal");

const VC_FIELDS: &[Field] = &[BANDWIDTH, SATURATION];
const TF_FIELDS: &[Field] = &[
    Field::floats("num", 1, "", "numerator, descending powers of s").required(),
    Field::floats("den", 1, "", "denominator, descending powers of s").required(),
    INPUT,
    BANDWIDTH,
    SATURATION,
];
const SS_FIELDS: &[Field] = &[
    Field::matrix("a", "", "n x n state matrix A (n may be 0), by rows").required(),
    Field::floats("b", 0, "", "input vector B, n entries").required(),
    Field::floats("c", 0, "", "output vector C, n entries").required(),
    Field::float("d", "", "feed-through D"),
    INPUT,
    BANDWIDTH,
    SATURATION,
];

impl ControlSpec {
    /// The fields of the `[control]` section of `kind` (besides `kind`): range, unit and
    /// meaning (defaults: the serde defaults); `None` for an unknown kind.
    pub fn schema(kind: &str) -> Option<&'static [Field]> {
        match kind {
            "none" => Some(&[]),
            "vc" => Some(VC_FIELDS),
            "transfer_function" => Some(TF_FIELDS),
            "state_space" => Some(SS_FIELDS),
            _ => None,
        }
    }

    /// The `kind` tag.
    pub fn kind(&self) -> &'static str {
        match self {
            ControlSpec::None => "none",
            ControlSpec::Vc { .. } => "vc",
            ControlSpec::TransferFunction { .. } => "transfer_function",
            ControlSpec::StateSpace { .. } => "state_space",
        }
    }

    /// Checks the fields' ranges ([`Self::schema`]); errors name `control.<field>`.
    pub fn check_fields(&self) -> Result<(), PantoError> {
        let fields = Self::schema(self.kind()).unwrap_or(&[]);
        Ok(schema::check_typed("control", self, fields)?)
    }
}

/// Largest number of step lengths whose Tustin matrices a controller keeps (the run's step
/// and the sub-steps 1/2, 1/4, 1/8 of it).
const MAX_DISCRETISATIONS: usize = 4;

/// Tustin matrices `P = (I − A dt/2)⁻¹ (I + A dt/2)`, `Q = (I − A dt/2)⁻¹ B dt/2`.
fn tustin(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    dt: f64,
    name: &str,
) -> Result<(DMatrix<f64>, DVector<f64>), PantoError> {
    let n = a.nrows();
    let h = 0.5 * dt;
    if n == 0 {
        return Ok((DMatrix::zeros(0, 0), DVector::zeros(0)));
    }
    let lhs = DMatrix::<f64>::identity(n, n) - a * h;
    let rhs = DMatrix::<f64>::identity(n, n) + a * h;
    let lu = lhs.lu();
    let p = lu.solve(&rhs).ok_or_else(|| {
        PantoError::numerical(
            &format!("{name} (Tustin discretisation)"),
            format!("I − A·dt/2 is singular at dt = {dt} s (A has an eigenvalue 2/dt)"),
        )
    })?;
    let q = lu.solve(&(b * h)).ok_or_else(|| {
        PantoError::numerical(
            &format!("{name} (Tustin discretisation)"),
            format!("I − A·dt/2 is singular at dt = {dt} s"),
        )
    })?;
    if p.iter().chain(q.iter()).any(|v| !v.is_finite()) {
        return Err(PantoError::numerical(
            &format!("{name} (Tustin discretisation)"),
            "non-finite discrete matrices",
        ));
    }
    Ok((p, q))
}

/// Discrete linear law `x_{n+1} = P x_n + Q (u_n + u_{n+1})`, `y = C x + D u`.
#[derive(Clone, Debug)]
struct DiscreteLinear {
    p: DMatrix<f64>,
    q: DVector<f64>,
    /// `(dt, P, Q)` of the step lengths used so far (the first is the run's step).
    levels: Vec<(f64, DMatrix<f64>, DVector<f64>)>,
    name: String,
    /// Saved `x`, `u_prev` ([`Controller::checkpoint`]).
    saved_x: DVector<f64>,
    saved_u_prev: f64,
    c: DVector<f64>,
    d: f64,
    /// Continuous `A`, `B` for the steady state at reset.
    a: DMatrix<f64>,
    b: DVector<f64>,
    x: DVector<f64>,
    u_prev: f64,
    /// `C P x_n + C Q u_n`: the part of `y_{n+1}` fixed by the past.
    y_free: f64,
    /// `C Q + D`: the slope of `y_{n+1}` in `u_{n+1}`.
    y_slope: f64,
}

impl DiscreteLinear {
    fn new(
        a: DMatrix<f64>,
        b: DVector<f64>,
        c: DVector<f64>,
        d: f64,
        dt: f64,
        name: &str,
    ) -> Result<Self, PantoError> {
        let n = a.nrows();
        let (p, q) = tustin(&a, &b, dt, name)?;
        let y_slope = c.dot(&q) + d;
        let mut lin = DiscreteLinear {
            x: DVector::zeros(n),
            levels: vec![(dt, p.clone(), q.clone())],
            name: name.to_string(),
            saved_x: DVector::zeros(n),
            saved_u_prev: 0.0,
            p,
            q,
            c,
            d,
            a,
            b,
            u_prev: 0.0,
            y_free: 0.0,
            y_slope,
        };
        lin.update_free();
        Ok(lin)
    }

    /// Switches to the Tustin matrices of step `dt` (computed on first use and kept).
    fn set_dt(&mut self, dt: f64) -> Result<(), PantoError> {
        let k = match self.levels.iter().position(|l| l.0 == dt) {
            Some(k) => k,
            None => {
                let (p, q) = tustin(&self.a, &self.b, dt, &self.name)?;
                if self.levels.len() >= MAX_DISCRETISATIONS {
                    self.levels.truncate(MAX_DISCRETISATIONS - 1);
                }
                self.levels.push((dt, p, q));
                self.levels.len() - 1
            }
        };
        self.use_level(k);
        Ok(())
    }

    /// Switches to the kept discretisation `k` (0 = the run's step; always kept).
    fn use_level(&mut self, k: usize) {
        let Some((_, p, q)) = self.levels.get(k) else {
            return;
        };
        self.p.copy_from(p);
        self.q.copy_from(q);
        self.y_slope = self.c.dot(&self.q) + self.d;
        self.update_free();
    }

    fn checkpoint(&mut self) {
        self.saved_x.copy_from(&self.x);
        self.saved_u_prev = self.u_prev;
    }

    fn rollback(&mut self) {
        self.x.copy_from(&self.saved_x);
        self.u_prev = self.saved_u_prev;
        self.update_free();
    }

    fn update_free(&mut self) {
        let px = &self.p * &self.x;
        self.y_free = self.c.dot(&px) + self.c.dot(&self.q) * self.u_prev;
    }

    fn trial(&self, u: f64) -> (f64, f64) {
        (self.y_free + self.y_slope * u, self.y_slope)
    }

    fn commit(&mut self, u: f64) {
        let x_new = &self.p * &self.x + &self.q * (self.u_prev + u);
        self.x = x_new;
        self.u_prev = u;
        self.update_free();
    }

    /// Steady state for constant `u0`; returns the output `C x + D u0`.
    fn reset(&mut self, u0: f64) -> f64 {
        let n = self.a.nrows();
        self.x = if n == 0 {
            DVector::zeros(0)
        } else {
            match self.a.clone().lu().solve(&(&self.b * (-u0))) {
                Some(x) if x.iter().all(|v| v.is_finite()) => x,
                _ => DVector::zeros(n),
            }
        };
        self.u_prev = u0;
        self.update_free();
        self.c.dot(&self.x) + self.d * u0
    }
}

/// Bilinear first-order lag `f_{n+1} = α f_n + β (y_n + y_{n+1})`.
#[derive(Clone, Debug)]
struct Actuator {
    bandwidth_hz: f64,
    alpha: f64,
    beta: f64,
    f_prev: f64,
    y_prev: f64,
    /// Saved `f_prev`, `y_prev` ([`Controller::checkpoint`]).
    saved: (f64, f64),
}

impl Actuator {
    fn new(bandwidth_hz: f64, dt: f64) -> Self {
        let mut act = Actuator {
            bandwidth_hz,
            alpha: 0.0,
            beta: 0.0,
            f_prev: 0.0,
            y_prev: 0.0,
            saved: (0.0, 0.0),
        };
        act.set_dt(dt);
        act
    }

    /// Coefficients for step `dt`, the corner pre-warped for that step.
    fn set_dt(&mut self, dt: f64) {
        let w = (2.0 / dt) * (std::f64::consts::PI * self.bandwidth_hz * dt).tan();
        let hw = 0.5 * dt * w;
        self.alpha = (1.0 - hw) / (1.0 + hw);
        self.beta = hw / (1.0 + hw);
    }

    /// Output for a trial law output `y` with slope `dy`.
    fn trial(&self, y: f64, dy: f64) -> (f64, f64) {
        (
            self.alpha * self.f_prev + self.beta * (self.y_prev + y),
            self.beta * dy,
        )
    }
}

#[derive(Clone, Debug)]
enum Law {
    None,
    Vc {
        k: f64,
        c: f64,
    },
    Linear {
        lin: Box<DiscreteLinear>,
        input: MeasuredSignal,
    },
}

/// A control law built for a fixed time step (module docs).
#[derive(Clone, Debug)]
pub struct Controller {
    law: Law,
    actuator: Option<Actuator>,
    saturation: Option<f64>,
    dt: f64,
    /// Length of the steps being taken: `dt`, or a sub-step's ([`Controller::set_step`]).
    step_dt: f64,
    /// Last committed force.
    force: f64,
    /// Saved force ([`Controller::checkpoint`]).
    saved_force: f64,
}

fn validate_finite(name: &str, v: &[f64]) -> Result<(), PantoError> {
    for (i, &x) in v.iter().enumerate() {
        if !x.is_finite() {
            return Err(PantoError::invalid(
                &format!("{name}[{i}]"),
                x,
                "a finite number",
            ));
        }
    }
    Ok(())
}

/// Continuous state-space matrices `(A, B, C, D)` of a single-input single-output law.
type StateSpaceMatrices = (DMatrix<f64>, DVector<f64>, DVector<f64>, f64);

/// Controllable canonical realisation of a proper `num/den` (descending).
fn tf_to_ss(num: &[f64], den: &[f64]) -> Result<StateSpaceMatrices, PantoError> {
    validate_finite("control.num", num)?;
    validate_finite("control.den", den)?;
    let den = strip_leading_zeros(den);
    if den.is_empty() {
        return Err(PantoError::invalid(
            "control.den",
            "all zero",
            "a denominator with a non-zero coefficient",
        ));
    }
    let num = strip_leading_zeros(num);
    let n = den.len() - 1;
    if num.len() > den.len() {
        return Err(PantoError::invalid(
            "control.num",
            format!("degree {}", num.len() - 1),
            &format!(
                "a proper transfer function: numerator degree <= denominator degree {n} \
                 (an improper controller cannot be realised causally)"
            ),
        ));
    }
    if n > MAX_CONTROLLER_ORDER {
        return Err(PantoError::invalid(
            "control.den",
            format!("degree {n}"),
            &format!("degree <= {MAX_CONTROLLER_ORDER}"),
        ));
    }
    let lead = den[0];
    let a_coef: Vec<f64> = den[1..].iter().map(|v| v / lead).collect(); // a_1..a_n
    let mut b_coef = vec![0.0; n + 1]; // b_0..b_n, padded
    for (i, v) in num.iter().enumerate() {
        b_coef[n + 1 - num.len() + i] = v / lead;
    }
    let d = b_coef[0];
    let mut a = DMatrix::zeros(n, n);
    let mut b = DVector::zeros(n);
    let mut c = DVector::zeros(n);
    for i in 0..n {
        if i + 1 < n {
            a[(i, i + 1)] = 1.0;
        }
        // Last row: ẋ_n = −a_n x_1 − … − a_1 x_n + u.
        a[(n - 1, i)] = -a_coef[n - 1 - i];
        c[i] = b_coef[n - i] - d * a_coef[n - 1 - i];
    }
    if n > 0 {
        b[n - 1] = 1.0;
    }
    Ok((a, b, c, d))
}

impl Controller {
    /// Validates `spec` and builds the controller for time step `dt` (s). Errors name
    /// the field as `control.<field>`.
    pub fn new(
        spec: &ControlSpec,
        pantograph: &PantographParams,
        dt: f64,
    ) -> Result<Self, PantoError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(PantoError::invalid("dt", dt, "a finite time step > 0 s"));
        }
        spec.check_fields()?;
        let (law, bandwidth, saturation) = match spec {
            ControlSpec::None => (Law::None, None, None),
            ControlSpec::Vc {
                actuator_bandwidth_hz,
                saturation,
            } => {
                pantograph.validate()?;
                (
                    Law::Vc {
                        k: pantograph.roof_stiffness(),
                        c: pantograph.roof_damping(),
                    },
                    *actuator_bandwidth_hz,
                    *saturation,
                )
            }
            ControlSpec::TransferFunction {
                num,
                den,
                input,
                actuator_bandwidth_hz,
                saturation,
            } => {
                let (a, b, c, d) = tf_to_ss(num, den)?;
                let lin = DiscreteLinear::new(a, b, c, d, dt, "control")?;
                (
                    Law::Linear {
                        lin: Box::new(lin),
                        input: *input,
                    },
                    *actuator_bandwidth_hz,
                    *saturation,
                )
            }
            ControlSpec::StateSpace {
                a,
                b,
                c,
                d,
                input,
                actuator_bandwidth_hz,
                saturation,
            } => {
                let n = a.len();
                if n > MAX_CONTROLLER_ORDER {
                    return Err(PantoError::invalid(
                        "control.a",
                        format!("{n} rows"),
                        &format!("at most {MAX_CONTROLLER_ORDER} states"),
                    ));
                }
                for (i, row) in a.iter().enumerate() {
                    if row.len() != n {
                        return Err(PantoError::invalid(
                            &format!("control.a[{i}]"),
                            format!("{} entries", row.len()),
                            &format!("{n} entries (A must be square)"),
                        ));
                    }
                    validate_finite(&format!("control.a[{i}]"), row)?;
                }
                for (name, v) in [("control.b", b), ("control.c", c)] {
                    if v.len() != n {
                        return Err(PantoError::invalid(
                            name,
                            format!("{} entries", v.len()),
                            &format!("{n} entries, one per row of `control.a`"),
                        ));
                    }
                    validate_finite(name, v)?;
                }
                if !d.is_finite() {
                    return Err(PantoError::invalid("control.d", d, "a finite number"));
                }
                let am = DMatrix::from_fn(n, n, |i, j| a[i][j]);
                let lin = DiscreteLinear::new(
                    am,
                    DVector::from_column_slice(b),
                    DVector::from_column_slice(c),
                    *d,
                    dt,
                    "control.a",
                )?;
                (
                    Law::Linear {
                        lin: Box::new(lin),
                        input: *input,
                    },
                    *actuator_bandwidth_hz,
                    *saturation,
                )
            }
        };
        if let Some(bw) = bandwidth {
            let nyquist = 0.5 / dt;
            if bw >= nyquist {
                return Err(PantoError::invalid(
                    "control.actuator_bandwidth_hz",
                    bw,
                    &format!("a bandwidth below the Nyquist frequency 1/(2 dt) = {nyquist} Hz"),
                ));
            }
        }
        let mut ctrl = Controller {
            law,
            actuator: bandwidth.map(|bw| Actuator::new(bw, dt)),
            saturation,
            dt,
            step_dt: dt,
            force: 0.0,
            saved_force: 0.0,
        };
        ctrl.reset(0.0, &BodyState::default());
        Ok(ctrl)
    }

    /// The signal the caller must measure and pass as `u`: `None` for `none` and for
    /// `vc` (which uses the body state internally), the chosen signal otherwise.
    pub fn input_signal(&self) -> Option<MeasuredSignal> {
        match &self.law {
            Law::Linear { input, .. } => Some(*input),
            _ => None,
        }
    }

    /// `true` if the force does not depend on the step's unknowns (pantograph or wire
    /// state): `none`, `vc`, and linear laws on a body signal. The caller then need not
    /// iterate the controller with the step.
    pub fn is_exogenous(&self) -> bool {
        self.input_signal().is_none_or(|s| s.is_body_signal())
    }

    /// The time step the controller was built for, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The length of the steps the controller is discretised for now, s: [`Controller::dt`]
    /// or a sub-step's.
    pub fn step_dt(&self) -> f64 {
        self.step_dt
    }

    /// Discretises for steps of length `dt` (s, finite, > 0; a sub-step of a split time
    /// step, or the run's step to return to it). The state carries over.
    ///
    /// # Errors
    /// An invalid `dt`, or a Tustin discretisation that is singular at `dt`.
    pub fn set_step(&mut self, dt: f64) -> Result<(), PantoError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(PantoError::invalid("dt", dt, "a finite time step > 0 s"));
        }
        if dt == self.step_dt {
            return Ok(());
        }
        if let Law::Linear { lin, .. } = &mut self.law {
            lin.set_dt(dt)?;
        }
        if let Some(act) = &mut self.actuator {
            act.set_dt(dt);
        }
        self.step_dt = dt;
        Ok(())
    }

    /// Returns to the run's step [`Controller::dt`] after sub-steps (the state carries over).
    pub fn restore_step(&mut self) {
        if self.step_dt == self.dt {
            return;
        }
        if let Law::Linear { lin, .. } = &mut self.law {
            lin.use_level(0);
        }
        if let Some(act) = &mut self.actuator {
            act.set_dt(self.dt);
        }
        self.step_dt = self.dt;
    }

    /// Saves the state (law, actuator, force) for [`Controller::rollback`].
    pub fn checkpoint(&mut self) {
        if let Law::Linear { lin, .. } = &mut self.law {
            lin.checkpoint();
        }
        if let Some(act) = &mut self.actuator {
            act.saved = (act.f_prev, act.y_prev);
        }
        self.saved_force = self.force;
    }

    /// Restores the state saved by [`Controller::checkpoint`] (the discretisation is kept).
    pub fn rollback(&mut self) {
        if let Law::Linear { lin, .. } = &mut self.law {
            lin.rollback();
        }
        if let Some(act) = &mut self.actuator {
            (act.f_prev, act.y_prev) = act.saved;
        }
        self.force = self.saved_force;
    }

    /// The last committed (or reset) control force, N.
    pub fn force(&self) -> f64 {
        self.force
    }

    /// Input actually used: body signals come from `body`, others from `u`.
    fn resolve_input(&self, u: f64, body: &BodyState) -> f64 {
        match &self.law {
            Law::Linear { input, .. } => input.read_body(body).unwrap_or(u),
            _ => u,
        }
    }

    /// Law output (before actuator and saturation) and its slope in `u`.
    fn law_trial(&self, u: f64, body: &BodyState) -> (f64, f64) {
        match &self.law {
            Law::None => (0.0, 0.0),
            Law::Vc { k, c } => (-(k * body.displacement + c * body.velocity), 0.0),
            Law::Linear { lin, .. } => lin.trial(self.resolve_input(u, body)),
        }
    }

    fn saturate(&self, f: f64, df: f64) -> (f64, f64) {
        match self.saturation {
            Some(s) if f > s => (s, 0.0),
            Some(s) if f < -s => (-s, 0.0),
            _ => (f, df),
        }
    }

    /// Control force at the end of the current step for the trial input `u_next`
    /// (the step's measured signal at `t_{n+1}`) and body state `body_next` at
    /// `t_{n+1}`: returns `(f, ∂f/∂u)`. Does not change the state.
    pub fn trial(&self, u_next: f64, body_next: &BodyState) -> (f64, f64) {
        let (y, dy) = self.law_trial(u_next, body_next);
        let (f, df) = match &self.actuator {
            Some(act) => act.trial(y, dy),
            None => (y, dy),
        };
        self.saturate(f, df)
    }

    /// Accepts the step with the converged input: advances the internal state.
    pub fn commit(&mut self, u_next: f64, body_next: &BodyState) {
        let (y, _) = self.law_trial(u_next, body_next);
        let (f, _) = self.trial(u_next, body_next);
        let u = self.resolve_input(u_next, body_next);
        if let Law::Linear { lin, .. } = &mut self.law {
            lin.commit(u);
        }
        if let Some(act) = &mut self.actuator {
            act.f_prev = f;
            act.y_prev = y;
        }
        self.force = f;
    }

    /// Restarts in steady state for the constant input `u0` and body state `body0`
    /// (module docs): a constant input then gives a constant force from the first step.
    pub fn reset(&mut self, u0: f64, body0: &BodyState) {
        let u = self.resolve_input(u0, body0);
        let y = match &mut self.law {
            Law::None => 0.0,
            Law::Vc { k, c } => -(*k * body0.displacement + *c * body0.velocity),
            Law::Linear { lin, .. } => lin.reset(u),
        };
        let (f, _) = self.saturate(y, 0.0);
        if let Some(act) = &mut self.actuator {
            act.f_prev = f;
            act.y_prev = y;
        }
        self.force = f;
    }
}
