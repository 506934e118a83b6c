//! Implicit time integration: the generalized-α method of Chung and Hulbert (1993) in the
//! form of Arnold and Brüls (2007), which evaluates the equations of motion at the end of
//! the step (no force interpolation) and is second-order accurate for every spectral radius.
//!
//! With `ρ∞` the spectral radius at infinite frequency:
//! `α_m = (2ρ∞ − 1)/(ρ∞ + 1)`, `α_f = ρ∞/(ρ∞ + 1)`, `γ = ½ + α_f − α_m`, `β = ¼(γ + ½)²`.
//! The step solves `M·a_{n+1} + f(t_{n+1}, q_{n+1}, v_{n+1}) = 0` with
//!
//! ```text
//! (1 − α_m)·ā_{n+1} + α_m·ā_n = (1 − α_f)·a_{n+1} + α_f·a_n
//! q_{n+1} = q_n + h·v_n + h²(½ − β)·ā_n + h²β·ā_{n+1}
//! v_{n+1} = v_n + h(1 − γ)·ā_n + hγ·ā_{n+1}
//! ```
//!
//! by Newton on the position increment, with the iteration matrix
//! `β'·M + γ'·C + K`, `β' = (1 − α_m)/(h²β(1 − α_f))`, `γ' = γ/(hβ)`.
//! `ρ∞ = 1` gives `α_m = α_f = ½`, `γ = ½`, `β = ¼`: the trapezoidal rule (average
//! acceleration), which conserves the energy of linear undamped systems.
//!
//! # Predictor
//! Newton starts from the state that the scheme's formulas give for a predicted end-of-step
//! acceleration: the cubic through the last four accelerations of steps of the same length,
//! `a_{n+1} ≈ 4a_n − 6a_{n−1} + 4a_{n−2} − a_{n−3}` (the quadratic, linear or constant one
//! while fewer are known: after [`GeneralizedAlpha::initialize`], a split step or a change of
//! the step length). After every step the extrapolation and the constant acceleration are
//! both compared with the converged acceleration (largest entry of the difference), and the
//! next step uses the one that was closer: where the accelerations are rough (the paper's
//! case at dt = 1e-4 s, where the cubic amplifies their step-to-step noise and took 1.42
//! Newton iterations per step against 1.23), the constant predictor is kept; at dt = 2e-4 s
//! the extrapolation wins on most steps (paper case 1.835 → 1.576 iterations per step).
//! The converged step does not depend on the predictor, up to the Newton tolerance; a closer start leaves a smaller error when the test below accepts an iterate.
//! On the `en50318` scenario (dt = 2e-4 s, 300 km/h) the first increment, `‖Δq_1‖∞`, falls
//! from about 1e-5 to 7e-7 with it (its largest entries are the slopes `∂z/∂s` of the
//! wires, which vibrate at a few hundred hertz, resolved by the step), and the contact-force
//! figures agree with a run converged to a residual of 1e-10 to 0.001 % (0.01 % for the
//! minimum with the constant-acceleration predictor).
//!
//! # Convergence test
//! A step is accepted when the residual, scaled by the system's force scale, is below
//! [`DynamicSettings::tolerance`], or, with modified Newton, when the iterate is estimated to
//! lie within [`DynamicSettings::increment_tolerance`] of the solution: with `θ` the
//! contraction of successive increments, `θ = ‖Δq_k‖/‖Δq_{k−1}‖`, the remaining error is
//! about `η‖Δq_k‖`, `η = θ/(1 − θ)` (the simplified-Newton test of Hairer & Wanner, *Solving
//! Ordinary Differential Equations II*, §IV.8). The norm is the maximum over the
//! coordinates weighted by [`DynamicSystem::increment_weights`], in metres: a wire's slopes
//! count by a quarter of their elements' length, the largest displacement of the wire that a
//! slope increment makes. (Before, every coordinate counted as a length, and a dimensionless
//! slope error of 3e-8 counted as 3e-8 m although it moves the wire by less than 1e-9 m.)
//! The default tolerance, 3e-9 m, keeps the accuracy of the former test (1e-8 on every
//! coordinate): on the paper's case at 300 km/h its 0-20 Hz std, max and min stay within
//! 0.015 % of a run converged to a residual of 1e-10 (the former test: 0.008 %), with 1.48
//! instead of 1.66 Newton iterations per step; the `en50318` scenario keeps 2.00 and its
//! figures to 1e-6. A weighted tolerance of 1e-8 m would take the paper's case to 1.27
//! iterations per step, but moves its 2.4 N filtered minimum by 0.26 % (6 mN).
//! Before the second iteration of a step `θ` is
//! not known; the estimate of the previous step is used, raised to the power 0.8 so that it
//! drifts towards 1 until it is measured again. The test saves the residual evaluation after
//! the last correction.
//!
//! A step takes two iterations when the kept matrix contracts too little for the first
//! increment: on the `en50318` scenario `θ ≈ 4e-3` with the constant-acceleration
//! predictor (`θ` grows by about 1e-4 per step after a factorization, as the wires move away
//! from the state of the kept matrix, and levels off), so that `η‖Δq_1‖ ≈ 3e-8` m > 1e-8 m in
//! almost every step, even with the `θ` of the step itself; the largest entries of the second
//! increment are the slopes `∂x/∂s` (the axial strain, stiff, with a contraction of about
//! 0.4). A refactorization costs some 20 to 30 iterations there (wall time), so the step
//! keeps two iterations; with the extrapolating predictor the first increment is smaller but
//! the error it leaves is still about 2e-8 (1.98 iterations per step).
//!
//! The iteration matrix has a fixed sparsity pattern; its symbolic LU factorization is
//! computed once in [`GeneralizedAlpha::new`]. With `modified_newton` the numeric factorization
//! is also kept across iterations and steps, and renewed only when the residual stops
//! falling fast between two iterates (ratio above [`DynamicSettings::refactor_ratio`]); the
//! ratio from the predictor's residual to the first iterate's measures the predictor, not the
//! matrix, and is not tested.

use crate::sparse::SparseLu;
use crate::system::{norm_inf, weighted_norm_inf, DynamicSystem, FixedDofFilter, SolverStats};
use crate::{AncfError, Result};

/// Settings of the implicit integrator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DynamicSettings {
    /// Time step h, s (> 0).
    pub dt: f64,
    /// Spectral radius at infinite frequency ρ∞, in [0, 1]. 1 = trapezoidal (no numerical
    /// dissipation), 0 = asymptotic annihilation.
    pub rho_inf: f64,
    /// Newton tolerance on the maximum residual, relative to the system's force scale.
    pub tolerance: f64,
    /// Maximum Newton iterations per step.
    pub max_iterations: usize,
    /// Keep the factorization across iterations and steps while Newton converges.
    pub modified_newton: bool,
    /// With modified Newton: refactorize when ‖r_{k+1}‖ > ratio·‖r_k‖, `k ≥ 1` (`r_0`, the
    /// residual of the predictor, is not compared).
    pub refactor_ratio: f64,
    /// Increment test, m (0 = off): the step is also accepted, without evaluating the
    /// residual again, when the estimated distance of the iterate from the solution,
    /// `θ/(1 − θ)·‖Δq‖∞` with `θ` the observed contraction of the increments, is at most this
    /// (see [`GeneralizedAlpha`]).
    pub increment_tolerance: f64,
}

impl Default for DynamicSettings {
    fn default() -> Self {
        Self {
            dt: 1e-4,
            rho_inf: 0.8,
            tolerance: 1e-8,
            max_iterations: 25,
            modified_newton: true,
            refactor_ratio: 0.25,
            increment_tolerance: 3e-9,
        }
    }
}

/// The integrator's fields of a `[solver]` table: range, unit and meaning (defaults:
/// those of the configuration, `panto::config::SolverConfig`).
pub mod fields {
    use crate::schema::Field;
    /// `solver.dt`.
    pub const DT: Field = Field::float("dt", "s", "time step").positive();
    /// `solver.rho_inf`.
    pub const RHO_INF: Field = Field::float(
        "rho_inf",
        "",
        "generalized-alpha spectral radius at infinity",
    )
    .min(0.0)
    .max(1.0);
    /// `solver.tolerance`.
    pub const TOLERANCE: Field = Field::float("tolerance", "", "relative residual tolerance")
        .positive()
        .below(1.0);
    /// `solver.max_iterations`.
    pub const MAX_ITERATIONS: Field = Field::int("max_iterations", "Newton iterations per step")
        .min(1.0)
        .max(1000.0);
    /// `solver.modified_newton`.
    pub const MODIFIED_NEWTON: Field =
        Field::bool("modified_newton", "reuse the factorization across steps");
    /// `solver.increment_tolerance`.
    pub const INCREMENT_TOLERANCE: Field = Field::float(
        "increment_tolerance",
        "m",
        "Newton increment test on the estimated position error (0 = off)",
    )
    .non_negative();
    /// The refactorization ratio (not a configuration key).
    pub const REFACTOR_RATIO: Field = Field::float(
        "refactor_ratio",
        "",
        "modified Newton: refactorize when the residual falls by less than this",
    )
    .positive()
    .below(1.0);
}

impl DynamicSettings {
    /// Checks the ranges of every field ([`fields`]).
    pub fn validate(&self) -> Result<()> {
        use crate::schema::check_one;
        use serde_json::json;
        check_one("solver", &fields::DT, json!(self.dt))?;
        check_one("solver", &fields::RHO_INF, json!(self.rho_inf))?;
        check_one("solver", &fields::TOLERANCE, json!(self.tolerance))?;
        check_one(
            "solver",
            &fields::MAX_ITERATIONS,
            json!(self.max_iterations),
        )?;
        check_one(
            "solver",
            &fields::INCREMENT_TOLERANCE,
            json!(self.increment_tolerance),
        )?;
        check_one(
            "solver",
            &fields::REFACTOR_RATIO,
            json!(self.refactor_ratio),
        )?;
        Ok(())
    }
}

/// The constant mass matrix, compressed to its nonzero entries.
///
/// The iteration matrix's pattern also holds every coupling that the stiffness may need (the
/// pantograph rows reach along the whole contact wire), most of which are zero in `M`; the
/// product `M·a` of every Newton iteration runs over the nonzeros only. A wire's consistent
/// mass couples a coordinate with the same component (x or z, position or slope) of its own
/// and the two neighbouring nodes, so `M` lies on a handful of diagonals (offsets −6 … 6 for
/// a single wire): it is then stored by diagonals, which makes the product a few contiguous,
/// vectorized multiply-adds. Otherwise (more than [`MAX_MASS_DIAGONALS`] distinct offsets) it
/// is stored by rows.
enum MassOperator {
    /// `(offset, values)`: `values[i] = M[i, i + offset]` (zero where out of range).
    Diagonals(Vec<(isize, Vec<f64>)>),
    Rows {
        row_ptr: Vec<usize>,
        col: Vec<usize>,
        val: Vec<f64>,
    },
}

/// Largest number of distinct diagonals for the diagonal storage of the mass matrix.
const MAX_MASS_DIAGONALS: usize = 24;

impl MassOperator {
    fn new(pattern: &crate::sparse::SparsityPattern, values: &[f64]) -> Self {
        let n = pattern.n();
        // (row, column, value) of the nonzeros, column by column.
        let entries = || {
            (0..n).flat_map(move |j| {
                let range = pattern.col_ptr()[j]..pattern.col_ptr()[j + 1];
                pattern.row_idx()[range.clone()]
                    .iter()
                    .zip(&values[range])
                    .filter(|(_, &m)| m != 0.0)
                    .map(move |(&i, &m)| (i, j, m))
            })
        };
        let mut offsets: Vec<isize> = Vec::new();
        for (i, j, _) in entries() {
            let o = j as isize - i as isize;
            if !offsets.contains(&o) {
                offsets.push(o);
                if offsets.len() > MAX_MASS_DIAGONALS {
                    break;
                }
            }
        }
        if offsets.len() <= MAX_MASS_DIAGONALS {
            offsets.sort_unstable();
            let mut diags: Vec<(isize, Vec<f64>)> =
                offsets.iter().map(|&o| (o, vec![0.0; n])).collect();
            for (i, j, m) in entries() {
                let o = j as isize - i as isize;
                if let Ok(d) = offsets.binary_search(&o) {
                    diags[d].1[i] = m;
                }
            }
            return Self::Diagonals(diags);
        }
        let mut count = vec![0usize; n + 1];
        for (i, _, _) in entries() {
            count[i + 1] += 1;
        }
        for i in 0..n {
            count[i + 1] += count[i];
        }
        let nnz = count[n];
        let mut next = count.clone();
        let mut col = vec![0; nnz];
        let mut val = vec![0.0; nnz];
        for (i, j, m) in entries() {
            col[next[i]] = j;
            val[next[i]] = m;
            next[i] += 1;
        }
        Self::Rows {
            row_ptr: count,
            col,
            val,
        }
    }

    /// `y += M x`.
    fn add_product(&self, x: &[f64], y: &mut [f64]) {
        match self {
            Self::Diagonals(diags) => {
                let n = x.len().min(y.len());
                for (o, d) in diags {
                    let k = o.unsigned_abs().min(n);
                    let (yy, dd, xx) = if *o >= 0 {
                        (&mut y[..n - k], &d[..n - k], &x[k..n])
                    } else {
                        (&mut y[k..n], &d[k..n], &x[..n - k])
                    };
                    for ((yi, di), xi) in yy.iter_mut().zip(dd).zip(xx) {
                        *yi += di * xi;
                    }
                }
            }
            Self::Rows { row_ptr, col, val } => {
                for (i, yi) in y.iter_mut().enumerate() {
                    let range = row_ptr[i]..row_ptr[i + 1];
                    let mut s = 0.0;
                    for (&j, &m) in col[range.clone()].iter().zip(&val[range]) {
                        s += m * x[j];
                    }
                    *yi += s;
                }
            }
        }
    }
}

/// The parameters of the generalized-α method for a spectral radius `ρ∞` (module
/// documentation): `α_m = (2ρ∞ − 1)/(ρ∞ + 1)`, `α_f = ρ∞/(ρ∞ + 1)`, `γ = ½ + α_f − α_m`,
/// `β = ¼(γ + ½)²`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AlphaParameters {
    /// `α_m`.
    pub alpha_m: f64,
    /// `α_f`.
    pub alpha_f: f64,
    /// `β`.
    pub beta: f64,
    /// `γ`.
    pub gamma: f64,
}

impl AlphaParameters {
    /// The parameters for the spectral radius at infinite frequency `rho_inf` (in [0, 1]).
    pub fn new(rho_inf: f64) -> Self {
        let rho = rho_inf;
        let alpha_m = (2.0 * rho - 1.0) / (rho + 1.0);
        let alpha_f = rho / (rho + 1.0);
        let gamma = 0.5 + alpha_f - alpha_m;
        let beta = 0.25 * (gamma + 0.5) * (gamma + 0.5);
        Self {
            alpha_m,
            alpha_f,
            beta,
            gamma,
        }
    }

    /// `(β', γ')` of the iteration matrix `β'·M + γ'·C + K` for a step `h`, s:
    /// `β' = (1 − α_m)/(h²β(1 − α_f))`, `γ' = γ/(hβ)`.
    pub fn iteration_coefficients(&self, h: f64) -> (f64, f64) {
        let beta_p = (1.0 - self.alpha_m) / (h * h * self.beta * (1.0 - self.alpha_f));
        (beta_p, self.gamma / (h * self.beta))
    }

    /// The coefficients of a step of length `h`, s, for the per-coordinate formulas of
    /// [`AlphaStep`].
    pub fn step(&self, h: f64) -> AlphaStep {
        let (beta_p, gamma_p) = self.iteration_coefficients(h);
        AlphaStep {
            alpha_m: self.alpha_m,
            alpha_f: self.alpha_f,
            h,
            beta_p,
            gamma_p,
            inv_1am: 1.0 / (1.0 - self.alpha_m),
            cq0: h * h * (0.5 - self.beta),
            cq1: h * h * self.beta,
            cv0: h * (1.0 - self.gamma),
            cv1: h * self.gamma,
        }
    }
}

/// One generalized-α step of length `h` ([`AlphaParameters::step`]): the per-coordinate
/// formulas of the predictor, the correction by a position increment and the averaged
/// acceleration at the end of the step (module documentation). [`GeneralizedAlpha`] and the
/// linearized stepper of `panto` both advance their coordinates with these, so that the
/// two modes share one implementation of the scheme; the functions are `#[inline(always)]`
/// so that a caller's loop over the coordinates vectorizes (also inside a function
/// compiled for AVX2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AlphaStep {
    /// `α_m`.
    pub alpha_m: f64,
    /// `α_f`.
    pub alpha_f: f64,
    /// The step length h, s.
    pub h: f64,
    /// `β' = (1 − α_m)/(h²β(1 − α_f))`: `∂a_{n+1}/∂q_{n+1}`.
    pub beta_p: f64,
    /// `γ' = γ/(hβ)`: `∂v_{n+1}/∂q_{n+1}`.
    pub gamma_p: f64,
    /// `1/(1 − α_m)`.
    inv_1am: f64,
    /// `h²(½ − β)`, `h²β`.
    cq0: f64,
    cq1: f64,
    /// `h(1 − γ)`, `hγ`.
    cv0: f64,
    cv1: f64,
}

impl AlphaStep {
    /// The predictor of one coordinate (constant acceleration, `a_{n+1} = a_n`, hence
    /// `ā_{n+1} = (a_n − α_m ā_n)/(1 − α_m)`): `(q*, v*)` from `(q_n, v_n, a_n, ā_n)`; the
    /// predicted acceleration is `a_n`.
    #[inline(always)]
    pub fn predict(&self, q: f64, v: f64, a: f64, abar: f64) -> (f64, f64) {
        let abar1 = (a - self.alpha_m * abar) * self.inv_1am;
        (
            q + self.h * v + self.cq0 * abar + self.cq1 * abar1,
            v + self.cv0 * abar + self.cv1 * abar1,
        )
    }

    /// The predictor of one coordinate for a predicted end-of-step acceleration `a_next`:
    /// `(q*, v*)` from `(q_n, v_n, a_n, ā_n)` with `ā_{n+1}` of
    /// [`averaged_acceleration`](Self::averaged_acceleration)`(a_n, a_next, ā_n)`.
    /// [`predict`](Self::predict) is the case `a_next = a_n`.
    #[inline(always)]
    pub fn predict_with(&self, q: f64, v: f64, a: f64, abar: f64, a_next: f64) -> (f64, f64) {
        let abar1 = self.averaged_acceleration(a, a_next, abar);
        (
            q + self.h * v + self.cq0 * abar + self.cq1 * abar1,
            v + self.cv0 * abar + self.cv1 * abar1,
        )
    }

    /// The velocity and acceleration after a position increment `d` of the step's unknown:
    /// `(v + γ'd, a + β'd)`.
    #[inline(always)]
    pub fn correct(&self, d: f64, v: f64, a: f64) -> (f64, f64) {
        (v + self.gamma_p * d, a + self.beta_p * d)
    }

    /// The averaged acceleration at the end of the step, `ā_{n+1} = (α_f a_n + (1 − α_f)
    /// a_{n+1} − α_m ā_n)/(1 − α_m)`.
    #[inline(always)]
    pub fn averaged_acceleration(&self, a: f64, a_new: f64, abar: f64) -> f64 {
        (self.alpha_f * a + (1.0 - self.alpha_f) * a_new - self.alpha_m * abar) * self.inv_1am
    }
}

/// The integrator's state and work arrays.
pub struct GeneralizedAlpha {
    settings: DynamicSettings,
    /// Weights of the increment test ([`DynamicSystem::increment_weights`]; `None`: 1).
    weights: Option<Vec<f64>>,
    alpha: AlphaParameters,
    lu: SparseLu,
    mass: MassOperator,
    filter: FixedDofFilter,
    values: Vec<f64>,
    t: f64,
    step: usize,
    q: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    abar: Vec<f64>,
    /// Trial state of the step being solved (swapped with the state when it converges).
    tq: Vec<f64>,
    tv: Vec<f64>,
    ta: Vec<f64>,
    tabar: Vec<f64>,
    r: Vec<f64>,
    saved_q: Vec<f64>,
    saved_v: Vec<f64>,
    saved_a: Vec<f64>,
    saved_abar: Vec<f64>,
    saved_t: f64,
    factor_valid: bool,
    scale: f64,
    /// The residual tolerance, floored at a few times the force's round-off.
    tolerance: f64,
    stats: SolverStats,
    last_iterations: usize,
    /// Estimate of `θ/(1 − θ)` from the last measured contraction `θ` of the increments.
    eta: f64,
    /// Test hook: split every step into this many sub-steps (0 or 1: off).
    forced_substeps: usize,
    /// Length of the last step, s (the kept factorization is for it).
    last_h: f64,
    /// The accelerations before the current one, `a_{n−1}, a_{n−2}, a_{n−3}` (the first
    /// [`Self::history_len`] are valid), at the spacing [`Self::history_h`]: the predictor
    /// extrapolates them.
    history: [Vec<f64>; PREDICTOR_ORDER],
    history_len: usize,
    history_h: f64,
    /// Whether the next step extrapolates (the extrapolation was closer than the constant
    /// acceleration on the last step that could compare them).
    extrapolate: bool,
}

/// Degree of the polynomial through the last accelerations that the predictor extrapolates
/// (module documentation); lower while fewer accelerations are known.
const PREDICTOR_ORDER: usize = 3;

/// Coefficients of the extrapolation `a_{n+1} ≈ Σ c_k a_{n−k}` by the polynomial of degree
/// `p` through `a_n, …, a_{n−p}` (row `p − 1`; `(−1)^k·C(p+1, k+1)`).
const EXTRAPOLATION: [[f64; PREDICTOR_ORDER + 1]; PREDICTOR_ORDER] = [
    [2.0, -1.0, 0.0, 0.0],
    [3.0, -3.0, 1.0, 0.0],
    [4.0, -6.0, 4.0, -1.0],
];

impl GeneralizedAlpha {
    /// Prepares the integrator for `system`: parameters, symbolic factorization, buffers.
    pub fn new<S: DynamicSystem>(system: &S, settings: DynamicSettings) -> Result<Self> {
        settings.validate()?;
        let n = system.n_dofs();
        let pattern = system.pattern();
        if pattern.n() != n || system.mass_values().len() != pattern.nnz() {
            return Err(AncfError::internal(
                "pattern size and mass values do not match the system",
            ));
        }
        let lu = SparseLu::with_candidate(pattern, system.ordering_candidate().as_deref())?;
        let mass = MassOperator::new(pattern, system.mass_values());
        let filter = FixedDofFilter::new(pattern, system.fixed_dofs())?;
        let stats = SolverStats {
            symbolic_analyses: 1,
            ..SolverStats::default()
        };
        Ok(Self {
            settings,
            alpha: AlphaParameters::new(settings.rho_inf),
            lu,
            mass,
            filter,
            values: vec![0.0; pattern.nnz()],
            t: 0.0,
            step: 0,
            q: vec![0.0; n],
            v: vec![0.0; n],
            a: vec![0.0; n],
            abar: vec![0.0; n],
            tq: vec![0.0; n],
            tv: vec![0.0; n],
            ta: vec![0.0; n],
            tabar: vec![0.0; n],
            r: vec![0.0; n],
            saved_q: vec![0.0; n],
            saved_v: vec![0.0; n],
            saved_a: vec![0.0; n],
            saved_abar: vec![0.0; n],
            saved_t: 0.0,
            factor_valid: false,
            scale: system.force_scale().max(f64::MIN_POSITIVE),
            tolerance: settings.tolerance.max(
                crate::statics::ROUND_OFF_MARGIN * system.force_round_off()
                    / system.force_scale().max(f64::MIN_POSITIVE),
            ),
            stats,
            last_iterations: 0,
            eta: 1.0,
            forced_substeps: 0,
            last_h: settings.dt,
            history: std::array::from_fn(|_| vec![0.0; n]),
            history_len: 0,
            history_h: settings.dt,
            extrapolate: true,
            weights: system.increment_weights().filter(|w| w.len() == n),
        })
    }

    /// Sets the initial state and computes consistent accelerations `a₀ = −M⁻¹ f(t₀, q₀, v₀)`.
    pub fn initialize<S: DynamicSystem>(
        &mut self,
        system: &mut S,
        t0: f64,
        q0: &[f64],
        v0: &[f64],
    ) -> Result<()> {
        let n = self.q.len();
        if q0.len() != n || v0.len() != n {
            return Err(AncfError::Internal(format!(
                "initial state has {} / {} entries, the system {n}",
                q0.len(),
                v0.len()
            )));
        }
        self.t = t0;
        self.step = 0;
        self.q.copy_from_slice(q0);
        self.v.copy_from_slice(v0);
        for &j in system.fixed_dofs() {
            self.v[j] = 0.0;
        }
        system.force(t0, &self.q, &self.v, &mut self.r)?;
        self.stats.residual_evaluations += 1;
        for x in self.r.iter_mut() {
            *x = -*x;
        }
        self.filter.apply_vector(&mut self.r);
        self.values.copy_from_slice(system.mass_values());
        self.filter.apply_matrix(&mut self.values);
        self.factorize(t0)?;
        self.lu.solve_in_place(&mut self.r)?;
        self.factor_valid = false;
        self.a.copy_from_slice(&self.r);
        self.abar.copy_from_slice(&self.r);
        self.history_len = 0;
        if !norm_inf(&self.a).is_finite() {
            return Err(AncfError::NonFinite {
                time: t0,
                step: 0,
                residual: f64::NAN,
            });
        }
        Ok(())
    }

    fn factorize(&mut self, t: f64) -> Result<()> {
        self.stats.factorizations += 1;
        self.lu.factorize(&self.values).map_err(|e| match e {
            AncfError::SingularMatrix { detail, .. } => AncfError::SingularMatrix {
                time: t,
                step: self.step,
                detail,
            },
            other => other,
        })
    }

    /// One attempt at a step of length `h` from the current state with (modified or full)
    /// Newton, on the trial arrays; on success the trial state becomes the state, at `t + h`.
    /// On failure the state is unchanged.
    fn attempt<S: DynamicSystem>(
        &mut self,
        system: &mut S,
        h: f64,
        modified: bool,
        step_index: usize,
    ) -> Result<usize> {
        let t1 = self.t + h;
        let step = self.alpha.step(h);
        let (beta_p, gamma_p) = (step.beta_p, step.gamma_p);
        // Predictor: the acceleration extrapolated from the last ones at this spacing
        // (constant without a history).
        let available = if self.history_h == h {
            self.history_len.min(PREDICTOR_ORDER)
        } else {
            0
        };
        let order = if self.extrapolate { available } else { 0 };
        if order == 0 {
            for ((((tq, tv), ta), (&q, &v)), (&a, &abar)) in self
                .tq
                .iter_mut()
                .zip(self.tv.iter_mut())
                .zip(self.ta.iter_mut())
                .zip(self.q.iter().zip(&self.v))
                .zip(self.a.iter().zip(&self.abar))
            {
                (*tq, *tv) = step.predict(q, v, a, abar);
                *ta = a;
            }
        } else {
            let c = EXTRAPOLATION[order - 1];
            let [h1, h2, h3] = &self.history;
            for ((((tq, tv), ta), (&q, &v)), ((&a, &abar), ((&a1, &a2), &a3))) in self
                .tq
                .iter_mut()
                .zip(self.tv.iter_mut())
                .zip(self.ta.iter_mut())
                .zip(self.q.iter().zip(&self.v))
                .zip(
                    self.a
                        .iter()
                        .zip(&self.abar)
                        .zip(h1.iter().zip(h2.iter()).zip(h3.iter())),
                )
            {
                // Unused coefficients are 0 (and their history entries finite).
                let next = c[0] * a + c[1] * a1 + c[2] * a2 + c[3] * a3;
                (*tq, *tv) = step.predict_with(q, v, a, abar, next);
                *ta = next;
            }
        }
        for &j in system.fixed_dofs() {
            self.ta[j] = 0.0;
        }
        let mut prev = f64::INFINITY;
        let mut fresh = false;
        let mut iterations = 0;
        let mut res;
        // Without a measured contraction in this step, start from the last one, moved
        // towards 1 so that a stale estimate cannot stay optimistic for long.
        let mut eta = self.eta.max(f64::EPSILON).powf(0.8);
        let mut prev_dq = f64::INFINITY;
        let inc_tol = if modified {
            self.settings.increment_tolerance
        } else {
            0.0
        };
        loop {
            system.force(t1, &self.tq, &self.tv, &mut self.r)?;
            self.stats.residual_evaluations += 1;
            self.mass.add_product(&self.ta, &mut self.r);
            self.filter.apply_vector(&mut self.r);
            res = norm_inf(&self.r) / self.scale;
            if !res.is_finite() {
                return Err(AncfError::NonFinite {
                    time: t1,
                    step: step_index,
                    residual: res,
                });
            }
            if res <= self.tolerance {
                break;
            }
            if iterations >= self.settings.max_iterations {
                return Err(AncfError::Divergence {
                    time: t1,
                    step: step_index,
                    residual: res,
                    iterations,
                });
            }
            // The first ratio, from the predictor to the first iterate, measures the
            // predictor, not the kept matrix: the test starts with the second.
            let slow = iterations >= 2 && res > self.settings.refactor_ratio * prev;
            if !modified || !self.factor_valid || (slow && !fresh) {
                let mass = system.mass_values();
                for (v, m) in self.values.iter_mut().zip(mass) {
                    *v = beta_p * m;
                }
                system.add_force_jacobian(
                    t1,
                    &self.tq,
                    &self.tv,
                    1.0,
                    gamma_p,
                    &mut self.values,
                )?;
                self.stats.jacobian_evaluations += 1;
                self.filter.apply_matrix(&mut self.values);
                self.factorize(t1)?;
                self.factor_valid = true;
                fresh = true;
            }
            for x in self.r.iter_mut() {
                *x = -*x;
            }
            self.lu.solve_in_place(&mut self.r)?;
            for (((&d, tq), tv), ta) in self
                .r
                .iter()
                .zip(self.tq.iter_mut())
                .zip(self.tv.iter_mut())
                .zip(self.ta.iter_mut())
            {
                *tq += d;
                (*tv, *ta) = step.correct(d, *tv, *ta);
            }
            let dq = weighted_norm_inf(&self.r, self.weights.as_deref());
            prev = res;
            iterations += 1;
            if iterations >= 2 {
                let theta = dq / prev_dq;
                eta = if theta < 1.0 {
                    theta / (1.0 - theta)
                } else {
                    f64::INFINITY
                };
            }
            prev_dq = dq;
            if eta * dq <= inc_tol {
                break;
            }
        }
        if eta.is_finite() {
            self.eta = eta;
        }
        for ((tabar, &a), (&ta, &abar)) in self
            .tabar
            .iter_mut()
            .zip(&self.a)
            .zip(self.ta.iter().zip(&self.abar))
        {
            *tabar = step.averaged_acceleration(a, ta, abar);
        }
        // Which predictor would have been closer to this step's converged acceleration:
        // the constant one or the extrapolation (whichever was used); the next step takes
        // that one.
        // Compared on every eighth step only (the pass reads five vectors; the choice changes
        // slowly).
        if available > 0 && step_index.is_multiple_of(8) {
            let c = EXTRAPOLATION[available - 1];
            let [h1, h2, h3] = &self.history;
            let (mut e_const, mut e_ext) = (0.0_f64, 0.0_f64);
            for ((&a1, &a0), ((&p1, &p2), &p3)) in self
                .ta
                .iter()
                .zip(&self.a)
                .zip(h1.iter().zip(h2.iter()).zip(h3.iter()))
            {
                let next = c[0] * a0 + c[1] * p1 + c[2] * p2 + c[3] * p3;
                e_const = e_const.max((a1 - a0).abs());
                e_ext = e_ext.max((a1 - next).abs());
            }
            self.extrapolate = e_ext < e_const;
        }
        std::mem::swap(&mut self.q, &mut self.tq);
        std::mem::swap(&mut self.v, &mut self.tv);
        std::mem::swap(&mut self.a, &mut self.ta);
        std::mem::swap(&mut self.abar, &mut self.tabar);
        // `ta` now holds the acceleration at the step's start.
        self.history.rotate_right(1);
        self.history[0].copy_from_slice(&self.ta);
        self.history_len = if self.history_h == h {
            (self.history_len + 1).min(PREDICTOR_ORDER)
        } else {
            1
        };
        self.history_h = h;
        self.t = t1;
        self.stats.newton_iterations += iterations;
        Ok(iterations)
    }

    fn save(&mut self) {
        self.saved_q.copy_from_slice(&self.q);
        self.saved_v.copy_from_slice(&self.v);
        self.saved_a.copy_from_slice(&self.a);
        self.saved_abar.copy_from_slice(&self.abar);
        self.saved_t = self.t;
    }

    fn restore(&mut self) {
        self.q.copy_from_slice(&self.saved_q);
        self.v.copy_from_slice(&self.saved_v);
        self.a.copy_from_slice(&self.saved_a);
        self.abar.copy_from_slice(&self.saved_abar);
        self.t = self.saved_t;
        self.factor_valid = false;
        self.history_len = 0;
    }

    /// Advances one step of length `dt`; returns the Newton iterations it took.
    ///
    /// If Newton fails (divergence or a non-finite state), the step is retried from its start
    /// with full Newton, then split into 2, 4 and 8 equal sub-steps with full Newton (a
    /// contact that opens or closes within the step is the usual cause). A split step tells
    /// the system its sub-step length ([`DynamicSystem::begin_substeps`]) and commits every
    /// sub-step, so that stateful parts of the system (controllers) advance with the
    /// sub-step's length, not the full step's; a failed split is cancelled
    /// ([`DynamicSystem::cancel_substeps`]), which restores them. Only if every retry fails
    /// is the first error returned. Retries and splits are counted in [`SolverStats`].
    pub fn step<S: DynamicSystem>(&mut self, system: &mut S) -> Result<usize> {
        self.step_by(system, self.settings.dt)
    }

    /// Like [`step`](Self::step), with a step of length `h` instead of `dt` (the shortened
    /// last step that ends a run exactly at its end time). A kept factorization is renewed
    /// when `h` differs from the previous step's, since the iteration matrix depends on it.
    ///
    /// # Errors
    /// As [`step`](Self::step); [`AncfError::InvalidParameter`] if `h` is not finite and
    /// positive.
    pub fn step_by<S: DynamicSystem>(&mut self, system: &mut S, h: f64) -> Result<usize> {
        if !(h.is_finite() && h > 0.0) {
            return Err(AncfError::invalid(
                "step length",
                h,
                "a finite number > 0 s",
            ));
        }
        if h != self.last_h {
            self.factor_valid = false;
            self.last_h = h;
        }
        let step_index = self.step + 1;
        let t1 = self.t + h;
        system.begin_step(t1);
        let forced = self.forced_substeps;
        let first = if forced > 1 {
            None
        } else {
            Some(self.attempt(system, h, self.settings.modified_newton, step_index))
        };
        let mut n_sub = 1;
        let failed = match first {
            Some(Ok(it)) => Ok(it),
            Some(Err(e @ (AncfError::Divergence { .. } | AncfError::NonFinite { .. }))) => {
                self.stats.retried_steps += 1;
                Err(e)
            }
            Some(Err(e)) => return Err(e),
            None => Err(AncfError::Divergence {
                time: t1,
                step: step_index,
                residual: f64::NAN,
                iterations: 0,
            }),
        };
        let result = match failed {
            Ok(it) => Ok(it),
            Err(first_error) => {
                // The failed attempt left the state as it was; keep a copy of it, since
                // sub-steps advance it.
                self.save();
                self.factor_valid = false;
                let forced_levels = [forced];
                let levels: &[usize] = if forced > 1 {
                    &forced_levels
                } else {
                    &[1, 2, 4, 8]
                };
                let mut out = Err(first_error);
                for &n in levels {
                    match self.split(system, h, n, step_index) {
                        Ok(it) => {
                            n_sub = n;
                            out = Ok(it);
                            break;
                        }
                        Err(AncfError::Divergence { .. } | AncfError::NonFinite { .. }) => {}
                        Err(e) => return Err(e),
                    }
                }
                out
            }
        };
        let iterations = result?;
        self.step = step_index;
        self.stats.steps += 1;
        self.stats.max_iterations_in_step = self.stats.max_iterations_in_step.max(iterations);
        self.last_iterations = iterations;
        system.commit_step(t1, &self.q, &self.v, &self.a);
        if n_sub > 1 {
            self.stats.substepped_steps += 1;
            system.end_substeps();
        }
        Ok(iterations)
    }

    /// The step of length `h` from the saved start as `n` sub-steps with full Newton (one
    /// attempt for `n = 1`). On failure the state is restored to the step's start (and the
    /// system's split cancelled) and the error returned.
    fn split<S: DynamicSystem>(
        &mut self,
        system: &mut S,
        h: f64,
        n: usize,
        step_index: usize,
    ) -> Result<usize> {
        let hs = h / n as f64;
        let t0 = self.t;
        if n > 1 {
            system.begin_substeps(hs)?;
        }
        let mut total = 0;
        for i in 0..n {
            if n > 1 {
                system.begin_step(t0 + (i + 1) as f64 * hs);
            }
            match self.attempt(system, hs, false, step_index) {
                Ok(it) => {
                    total += it;
                    if i + 1 < n {
                        system.commit_step(self.t, &self.q, &self.v, &self.a);
                    }
                }
                Err(e) => {
                    self.restore();
                    if n > 1 {
                        system.cancel_substeps();
                    }
                    return Err(e);
                }
            }
        }
        // Sub-steps change the iteration matrix: refactorize on the next step.
        self.factor_valid = false;
        self.t = t0 + h;
        Ok(total)
    }

    /// A test hook: with `n > 1`, every following step is taken as `n` sub-steps of
    /// `dt/n` with full Newton, through the same path as a retried step; `0` or `1` restores
    /// the normal stepping.
    pub fn force_substeps(&mut self, n: usize) {
        self.forced_substeps = n;
    }

    /// Current time, s.
    pub fn time(&self) -> f64 {
        self.t
    }
    /// Steps taken since `initialize`.
    pub fn step_index(&self) -> usize {
        self.step
    }
    /// Coordinates.
    pub fn q(&self) -> &[f64] {
        &self.q
    }
    /// Velocities.
    pub fn v(&self) -> &[f64] {
        &self.v
    }
    /// Accelerations.
    pub fn a(&self) -> &[f64] {
        &self.a
    }
    /// Settings in use.
    pub fn settings(&self) -> &DynamicSettings {
        &self.settings
    }
    /// Work counters.
    pub fn stats(&self) -> SolverStats {
        let lu = self.lu.stats();
        SolverStats {
            factorizations: lu.numeric_factorizations,
            symbolic_analyses: lu.symbolic_analyses,
            band_fallbacks: lu.band_fallbacks,
            ..self.stats
        }
    }
    /// Iterations of the last step.
    pub fn last_iterations(&self) -> usize {
        self.last_iterations
    }
    /// Marks the kept factorization as stale (after a change the Jacobian does not know of).
    pub fn invalidate_factorization(&mut self) {
        self.factor_valid = false;
    }
}
