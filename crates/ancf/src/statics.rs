//! Static equilibrium `f(q, 0) = 0` by Newton's method with a backtracking line search and,
//! when a full-load solve fails, load stepping on the static loads (gravity, preloads and
//! applied loads; see [`DynamicSystem::set_load_factor`]).

use crate::sparse::SparseLu;
use crate::system::{norm_inf, DynamicSystem, FixedDofFilter};
use crate::{AncfError, Result};

/// Settings of the static solver.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StaticSettings {
    /// Tolerance on the maximum residual relative to the system's force scale.
    pub tolerance: f64,
    /// Newton iterations per load step.
    pub max_iterations: usize,
    /// Smallest load increment before giving up, as a fraction of the full load.
    pub min_load_increment: f64,
}

impl Default for StaticSettings {
    fn default() -> Self {
        Self {
            tolerance: 1e-9,
            max_iterations: 40,
            min_load_increment: 1.0 / 1024.0,
        }
    }
}

/// What the static solve did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StaticReport {
    /// Newton iterations over all load steps.
    pub iterations: usize,
    /// Load steps taken (1 when the full load converged at once).
    pub load_steps: usize,
    /// Final scaled residual.
    pub residual: f64,
    /// Numeric factorizations.
    pub factorizations: usize,
    /// Newton solves accepted on stagnation: the correction fell below the round-off of
    /// the coordinates while the residual was still above the tolerance (but within 1000
    /// times it). The caller should report them; `residual` is the accepted residual.
    pub stagnations: usize,
}

/// Solves for static equilibrium starting from `q` (overwritten with the solution).
///
/// Builds a [`StaticSolver`] (one symbolic analysis) for this one solve; to solve the same
/// system repeatedly (e.g. at several pantograph positions), keep a [`StaticSolver`].
pub fn solve_static<S: DynamicSystem>(
    system: &mut S,
    q: &mut [f64],
    settings: &StaticSettings,
) -> Result<StaticReport> {
    StaticSolver::new(system)?.solve(system, q, settings)
}

/// A static solver bound to one system's sparsity pattern: the symbolic factorization is
/// computed once in [`StaticSolver::new`] and reused by every [`StaticSolver::solve`].
pub struct StaticSolver {
    newton: Newton,
}

impl StaticSolver {
    /// Prepares the solver (symbolic analysis, buffers) for `system`.
    pub fn new<S: DynamicSystem>(system: &S) -> Result<Self> {
        Ok(Self {
            newton: Newton::new(system)?,
        })
    }

    /// Symbolic analyses and numeric factorizations so far.
    pub fn lu_stats(&self) -> crate::sparse::LuStats {
        self.newton.lu.stats()
    }

    /// Solves for static equilibrium starting from `q` (overwritten with the solution):
    /// Newton with a backtracking line search at the full load; if that fails, load stepping.
    ///
    /// Within a solve the factorization of the last iteration is kept: a step with it is
    /// taken first and kept if it halves the residual (modified Newton); otherwise the
    /// Jacobian is assembled and factorized again. It is not carried from one solve to the
    /// next: the system may have changed in ways that the old matrix does not know (a contact
    /// point moved to another element, where a step with the old coupling can open the
    /// contact and leave the strip unsupported).
    pub fn solve<S: DynamicSystem>(
        &mut self,
        system: &mut S,
        q: &mut [f64],
        settings: &StaticSettings,
    ) -> Result<StaticReport> {
        let n = system.n_dofs();
        if q.len() != n {
            return Err(AncfError::Internal(format!(
                "static start has {} entries, the system {n}",
                q.len()
            )));
        }
        let solver = &mut self.newton;
        solver.factor_valid = false;
        let before = solver.lu.stats().numeric_factorizations;
        let mut report = StaticReport::default();
        let backup = q.to_vec();
        system.set_load_factor(1.0);
        match solver.solve(system, q, settings, &mut report) {
            Ok(()) => {
                report.load_steps = 1;
                report.factorizations = solver.lu.stats().numeric_factorizations - before;
                return Ok(report);
            }
            Err(AncfError::Divergence { .. }) | Err(AncfError::NonFinite { .. }) => {
                q.copy_from_slice(&backup);
            }
            Err(e) => return Err(e),
        }
        let mut lambda: f64 = 0.0;
        let mut dl: f64 = 0.25;
        let mut good = q.to_vec();
        while lambda < 1.0 {
            let target = (lambda + dl).min(1.0);
            system.set_load_factor(target);
            match solver.solve(system, q, settings, &mut report) {
                Ok(()) => {
                    lambda = target;
                    good.copy_from_slice(q);
                    report.load_steps += 1;
                    dl *= 1.5;
                }
                Err(AncfError::Divergence { residual, .. })
                | Err(AncfError::NonFinite { residual, .. }) => {
                    q.copy_from_slice(&good);
                    dl *= 0.5;
                    if dl < settings.min_load_increment {
                        system.set_load_factor(1.0);
                        return Err(AncfError::Divergence {
                            time: 0.0,
                            step: 0,
                            residual,
                            iterations: report.iterations,
                        });
                    }
                }
                Err(e) => {
                    system.set_load_factor(1.0);
                    return Err(e);
                }
            }
        }
        system.set_load_factor(1.0);
        report.factorizations = solver.lu.stats().numeric_factorizations - before;
        Ok(report)
    }
}

struct Newton {
    lu: SparseLu,
    filter: FixedDofFilter,
    values: Vec<f64>,
    r: Vec<f64>,
    dq: Vec<f64>,
    trial: Vec<f64>,
    base: Vec<f64>,
    zero: Vec<f64>,
    scale: f64,
    /// Smallest attainable scaled residual: a few times the round-off of the force.
    floor: f64,
    /// Whether `lu` holds a factorization of this system (from an earlier iteration or solve)
    /// that may serve as a modified-Newton iteration matrix.
    factor_valid: bool,
}

/// With a kept (stale) factorization, a step is accepted only if it brings the residual
/// below this fraction of the last one; otherwise the Jacobian is refactorized.
const STALE_CONTRACTION: f64 = 0.5;

/// A Newton solve that stagnates at round-off is accepted if its residual is within this
/// factor of the tolerance (and counted in [`StaticReport::stagnations`]).
pub const STAGNATION_FACTOR: f64 = 1e3;

/// The residual tests are floored at this multiple of the force's round-off
/// ([`DynamicSystem::force_round_off`]).
pub(crate) const ROUND_OFF_MARGIN: f64 = 4.0;

impl Newton {
    fn with_floor<S: DynamicSystem>(mut self, system: &S) -> Self {
        self.floor = ROUND_OFF_MARGIN * system.force_round_off() / self.scale;
        self
    }

    fn new<S: DynamicSystem>(system: &S) -> Result<Self> {
        let n = system.n_dofs();
        let pattern = system.pattern();
        let lu = SparseLu::with_candidate(pattern, system.ordering_candidate().as_deref())?;
        Ok(Self {
            lu,
            filter: FixedDofFilter::new(pattern, system.fixed_dofs())?,
            values: vec![0.0; pattern.nnz()],
            r: vec![0.0; n],
            dq: vec![0.0; n],
            trial: vec![0.0; n],
            base: vec![0.0; n],
            zero: vec![0.0; n],
            scale: system.force_scale().max(f64::MIN_POSITIVE),
            floor: 0.0,
            factor_valid: false,
        }
        .with_floor(system))
    }

    fn residual<S: DynamicSystem>(
        &mut self,
        system: &mut S,
        q: &[f64],
        out_trial: bool,
    ) -> Result<f64> {
        let r = if out_trial {
            &mut self.trial
        } else {
            &mut self.r
        };
        system.force(0.0, q, &self.zero, r)?;
        self.filter.apply_vector(r);
        Ok(norm_inf(r) / self.scale)
    }

    fn solve<S: DynamicSystem>(
        &mut self,
        system: &mut S,
        q: &mut [f64],
        settings: &StaticSettings,
        report: &mut StaticReport,
    ) -> Result<()> {
        // The tolerance, floored at the residual's round-off level.
        let tol = settings.tolerance.max(self.floor);
        let mut res = self.residual(system, q, false)?;
        for _ in 0..settings.max_iterations {
            if !res.is_finite() {
                return Err(AncfError::NonFinite {
                    time: 0.0,
                    step: 0,
                    residual: res,
                });
            }
            report.residual = res;
            if res <= tol {
                return Ok(());
            }
            if self.factor_valid {
                // Modified Newton: try the kept factorization first (cheap: one solve and
                // one residual); keep the step only if it contracts the residual well.
                self.dq.iter_mut().zip(&self.r).for_each(|(d, r)| *d = -r);
                self.lu.solve_in_place(&mut self.dq)?;
                self.base.copy_from_slice(q);
                for (qi, d) in q.iter_mut().zip(&self.dq) {
                    *qi += d;
                }
                let trial = self.residual(system, q, true)?;
                report.iterations += 1;
                if trial.is_finite() && trial < STALE_CONTRACTION * res {
                    std::mem::swap(&mut self.r, &mut self.trial);
                    res = trial;
                    continue;
                }
                q.copy_from_slice(&self.base);
                self.factor_valid = false;
            }
            self.values.iter_mut().for_each(|x| *x = 0.0);
            system.add_force_jacobian(0.0, q, &self.zero, 1.0, 0.0, &mut self.values)?;
            self.filter.apply_matrix(&mut self.values);
            self.factor_valid = false;
            self.lu.factorize(&self.values).map_err(|e| match e {
                AncfError::SingularMatrix { detail, .. } => AncfError::SingularMatrix {
                    time: 0.0,
                    step: 0,
                    detail,
                },
                other => other,
            })?;
            self.factor_valid = true;
            self.dq.iter_mut().zip(&self.r).for_each(|(d, r)| *d = -r);
            self.lu.solve_in_place(&mut self.dq)?;
            report.iterations += 1;
            // Stagnation at round-off: the correction is below machine precision of q.
            let qmax = norm_inf(q).max(1.0);
            if norm_inf(&self.dq) <= 1e-14 * qmax && res <= STAGNATION_FACTOR * tol {
                report.stagnations += 1;
                return Ok(());
            }
            // Backtracking line search on the maximum residual.
            let mut alpha = 1.0;
            let mut accepted = false;
            self.base.copy_from_slice(q);
            for _ in 0..8 {
                for ((qi, b), d) in q.iter_mut().zip(&self.base).zip(&self.dq) {
                    *qi = b + alpha * d;
                }
                let trial = self.residual(system, q, true)?;
                if trial.is_finite() && trial < (1.0 - 1e-4 * alpha) * res {
                    std::mem::swap(&mut self.r, &mut self.trial);
                    res = trial;
                    accepted = true;
                    break;
                }
                alpha *= 0.5;
            }
            if !accepted {
                // Take the full step anyway: Newton may need to pass a hump.
                for ((qi, b), d) in q.iter_mut().zip(&self.base).zip(&self.dq) {
                    *qi = b + d;
                }
                res = self.residual(system, q, false)?;
            }
        }
        report.residual = res;
        if res <= tol {
            return Ok(());
        }
        Err(AncfError::Divergence {
            time: 0.0,
            step: 0,
            residual: res,
            iterations: settings.max_iterations,
        })
    }
}
