//! The interface between mechanical models and the solvers.
//!
//! A model is a set of second-order equations
//!
//! ```text
//! M·a + f(t, q, v) = 0
//! ```
//!
//! with a constant mass matrix `M`, generalized coordinates `q`, velocities `v = q̇` and
//! accelerations `a = q̈`. Every term other than inertia (elastic and damping forces, drag,
//! gravity, applied loads, springs, contact) is in `f`, with the sign of an internal force:
//! an applied load `F` enters as `−F`. Some coordinates can be fixed (Dirichlet conditions).
//!
//! The iteration matrix of an implicit method is `c_a·M + c_k·∂f/∂q + c_v·∂f/∂v`, stored in
//! one fixed [`SparsityPattern`] for the whole run, so that the symbolic factorization is
//! computed once. Couplings that appear and disappear (a moving contact point, a slack
//! dropper) must have their entries in the pattern from the start.

use crate::sparse::SparsityPattern;
use crate::Result;

/// A mechanical system that the static and dynamic solvers can advance.
pub trait DynamicSystem {
    /// Number of generalized coordinates.
    fn n_dofs(&self) -> usize;
    /// The fixed sparsity pattern of the iteration matrix.
    fn pattern(&self) -> &SparsityPattern;
    /// An ordering of the coordinates (`order[new] = old`) that the band solvers try next
    /// to their own (reverse Cuthill–McKee) and keep when its band is narrower; `None` (the
    /// default) for none. A model with geometry gives its coordinates by position along
    /// the line ([`crate::Model::dofs_by_position`]).
    fn ordering_candidate(&self) -> Option<Vec<usize>> {
        None
    }
    /// Weights of the coordinates in the integrator's Newton increment test, in metres per
    /// unit of each coordinate (`None`, the default: every coordinate counts as a length).
    /// A wire's slope coordinates are dimensionless; [`crate::Model::increment_weights`]
    /// weighs them by a quarter of their elements' length, what a slope increment moves the
    /// wire's position field at most.
    fn increment_weights(&self) -> Option<Vec<f64>> {
        None
    }
    /// Values of the constant mass matrix on [`DynamicSystem::pattern`].
    fn mass_values(&self) -> &[f64];
    /// Indices of fixed coordinates (their increments are zero).
    fn fixed_dofs(&self) -> &[usize];
    /// Writes (not adds) `f(t, q, v)` into `f`.
    fn force(&mut self, t: f64, q: &[f64], v: &[f64], f: &mut [f64]) -> Result<()>;
    /// Adds `ck·∂f/∂q + cv·∂f/∂v` into `values` (on [`DynamicSystem::pattern`]).
    fn add_force_jacobian(
        &mut self,
        t: f64,
        q: &[f64],
        v: &[f64],
        ck: f64,
        cv: f64,
        values: &mut [f64],
    ) -> Result<()>;
    /// A representative force magnitude, N, used to scale the residual test.
    fn force_scale(&self) -> f64;
    /// An estimate of the round-off error of `f`, N: the residual cannot be made smaller than
    /// this, whatever the tolerance (the solvers floor their tests at a few times it).
    fn force_round_off(&self) -> f64 {
        0.0
    }

    /// Scales the static loads (gravity, preloads, applied loads) for load stepping in the
    /// static solver. `1.0` is the full load; the default ignores the factor.
    fn set_load_factor(&mut self, _lambda: f64) {}
    /// Called once before the Newton iterations of a step that ends at `t_next`.
    fn begin_step(&mut self, _t_next: f64) {}
    /// Called when a step has converged, with the accepted state at its end time `t`. A
    /// step split into sub-steps commits every sub-step (between
    /// [`begin_substeps`](Self::begin_substeps) and [`end_substeps`](Self::end_substeps)).
    fn commit_step(&mut self, _t: f64, _q: &[f64], _v: &[f64], _a: &[f64]) {}
    /// Called before a failed step is split into sub-steps of length `h`: the system saves
    /// the state that its commits advance (controllers, ...) and sets up for steps of `h`.
    /// Sub-step commits then follow; [`cancel_substeps`](Self::cancel_substeps) or
    /// [`end_substeps`](Self::end_substeps) closes the split.
    fn begin_substeps(&mut self, _h: f64) -> Result<()> {
        Ok(())
    }
    /// The split failed: restore the state saved by [`begin_substeps`](Self::begin_substeps)
    /// and return to the full step length.
    fn cancel_substeps(&mut self) {}
    /// The split succeeded (its last sub-step committed): return to the full step length.
    fn end_substeps(&mut self) {}
}

/// Work counters shared by the solvers.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SolverStats {
    /// Time steps taken.
    pub steps: usize,
    /// Newton iterations (linear solves) over all steps.
    pub newton_iterations: usize,
    /// Evaluations of `f`.
    pub residual_evaluations: usize,
    /// Assemblies of the iteration matrix.
    pub jacobian_evaluations: usize,
    /// Numeric LU factorizations.
    pub factorizations: usize,
    /// Symbolic analyses (should stay at one per solver).
    pub symbolic_analyses: usize,
    /// Largest number of Newton iterations in one step.
    pub max_iterations_in_step: usize,
    /// Steps whose first Newton attempt failed and that were retried (full Newton, sub-steps).
    pub retried_steps: usize,
    /// Of those, steps that needed sub-steps (2, 4 or 8).
    pub substepped_steps: usize,
    /// Factorizations where the band LU rejected the values and faer's pivoting LU was used
    /// (see [`crate::sparse::LuStats::band_fallbacks`]).
    pub band_fallbacks: usize,
}

/// Zeroes the rows and columns of fixed coordinates and puts 1 on their diagonal.
///
/// `mask[k]` tells whether value `k` lies in a fixed row or column; `diag` lists the value
/// positions of the fixed diagonal entries.
pub(crate) struct FixedDofFilter {
    mask: Vec<bool>,
    diag: Vec<usize>,
    fixed: Vec<usize>,
}

impl FixedDofFilter {
    pub(crate) fn new(pattern: &SparsityPattern, fixed: &[usize]) -> Result<Self> {
        let n = pattern.n();
        let mut is_fixed = vec![false; n];
        for &j in fixed {
            if j >= n {
                return Err(crate::AncfError::InvalidModel(format!(
                    "fixed coordinate {j} out of range (n = {n})"
                )));
            }
            is_fixed[j] = true;
        }
        let mut mask = vec![false; pattern.nnz()];
        let col_ptr = pattern.col_ptr();
        let row_idx = pattern.row_idx();
        for col in 0..n {
            for k in col_ptr[col]..col_ptr[col + 1] {
                mask[k] = is_fixed[col] || is_fixed[row_idx[k]];
            }
        }
        let mut diag = Vec::with_capacity(fixed.len());
        for &j in fixed {
            match pattern.find(j, j) {
                Some(k) => diag.push(k),
                None => {
                    return Err(crate::AncfError::InvalidModel(format!(
                        "pattern lacks the diagonal entry of coordinate {j}"
                    )))
                }
            }
        }
        let mut fixed = fixed.to_vec();
        fixed.sort_unstable();
        fixed.dedup();
        Ok(Self { mask, diag, fixed })
    }

    pub(crate) fn apply_matrix(&self, values: &mut [f64]) {
        for (v, &m) in values.iter_mut().zip(&self.mask) {
            if m {
                *v = 0.0;
            }
        }
        for &k in &self.diag {
            values[k] = 1.0;
        }
    }

    pub(crate) fn apply_vector(&self, r: &mut [f64]) {
        for &j in &self.fixed {
            r[j] = 0.0;
        }
    }
}

/// `max_i |w_i·x_i|` ([`norm_inf`] without weights); NaN if any product is NaN, infinite
/// if any is infinite. Four running maxima and a running sum, as in [`norm_inf`].
pub(crate) fn weighted_norm_inf(x: &[f64], w: Option<&[f64]>) -> f64 {
    let Some(w) = w else {
        return norm_inf(x);
    };
    let mut m = [0.0_f64; 4];
    let mut sum = 0.0_f64;
    let (xc, wc) = (x.chunks_exact(4), w.chunks_exact(4));
    let (xr, wr) = (xc.remainder(), wc.remainder());
    for (c, d) in xc.zip(wc) {
        for k in 0..4 {
            let a = (c[k] * d[k]).abs();
            m[k] = if a > m[k] { a } else { m[k] };
            sum += a;
        }
    }
    for (&v, &d) in xr.iter().zip(wr) {
        let a = (v * d).abs();
        m[0] = if a > m[0] { a } else { m[0] };
        sum += a;
    }
    if sum.is_finite() {
        m[0].max(m[1]).max(m[2].max(m[3]))
    } else if x.iter().zip(w).any(|(v, d)| (v * d).is_nan()) {
        f64::NAN
    } else {
        f64::INFINITY
    }
}

/// Maximum norm; NaN if any entry is NaN, infinite if any is infinite.
pub(crate) fn norm_inf(x: &[f64]) -> f64 {
    // Four independent running maxima (no NaN branch in the loop); a NaN or infinity makes
    // the running sum non-finite, and only then is the vector searched for a NaN.
    let mut m = [0.0_f64; 4];
    let mut sum = 0.0_f64;
    let chunks = x.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        for k in 0..4 {
            let a = c[k].abs();
            m[k] = if a > m[k] { a } else { m[k] };
            sum += a;
        }
    }
    for &v in rest {
        m[0] = m[0].max(v.abs());
        sum += v.abs();
    }
    if !sum.is_finite() && x.iter().any(|v| v.is_nan()) {
        return f64::NAN;
    }
    m[0].max(m[1]).max(m[2].max(m[3]))
}

#[cfg(test)]
mod tests {
    use super::{norm_inf, weighted_norm_inf};

    /// Both norms against the one-line definition `max |w_i·x_i|` on lengths that exercise
    /// the four lanes and the remainder (exact: a maximum of products involves no rounding
    /// but that of each product), and the NaN and infinity rules.
    #[test]
    fn norms_match_their_definition() {
        for n in [0, 1, 3, 4, 7, 8, 13] {
            let x: Vec<f64> = (0..n).map(|i| ((i * 7 % 11) as f64 - 5.0) * 0.3).collect();
            let w: Vec<f64> = (0..n).map(|i| 0.0625 + (i % 3) as f64).collect();
            let plain = x.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            let weighted = x
                .iter()
                .zip(&w)
                .fold(0.0_f64, |m, (v, d)| m.max((v * d).abs()));
            assert_eq!(norm_inf(&x), plain, "n {n}");
            assert_eq!(weighted_norm_inf(&x, None), plain, "n {n}");
            assert_eq!(weighted_norm_inf(&x, Some(&w)), weighted, "n {n}");
        }
        let w = [1.0, 0.25, 1.0, 1.0, 0.5];
        assert!(weighted_norm_inf(&[1.0, f64::NAN, 0.0, 0.0, 2.0], Some(&w)).is_nan());
        assert_eq!(
            weighted_norm_inf(&[1.0, 0.0, 0.0, 0.0, f64::INFINITY], Some(&w)),
            f64::INFINITY
        );
    }
}
