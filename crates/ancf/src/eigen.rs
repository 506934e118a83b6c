//! The lowest eigenpairs of `K·φ = λ·M·φ` (`K` symmetric, `M` symmetric positive definite)
//! by shift-invert Lanczos with full reorthogonalization.
//!
//! # Method
//! With a shift `σ` below the spectrum (so that `K − σM` is positive definite and has a
//! band `LDLᵀ`), the operator `A = (K − σM)⁻¹M` is self-adjoint in the `M` inner product
//! and its largest eigenvalues `ν = 1/(λ − σ)` belong to the lowest `λ`. The Lanczos
//! recurrence in that inner product (Ericsson & Ruhe, "The spectral transformation Lanczos
//! method", Math. Comp. 35, 1980; Parlett, *The Symmetric Eigenvalue Problem*, ch. 13)
//! builds an `M`-orthonormal basis `Q` and a tridiagonal `T = QᵀM·A·Q`; every new vector is
//! reorthogonalized against the whole basis by classical Gram–Schmidt, a second time only
//! when the first pass removed more than 30 % of its norm (Kahan–Parlett, "twice is
//! enough"), so no copies of converged Ritz values appear. A Ritz pair `(θ, y = Q·s)` of `A`
//! has the residual `‖A·y − θ·y‖_M = β_j·|s_j|`, the Lanczos error bound; it is taken as
//! converged when that bound is below `tolerance·θ`.
//!
//! The recurrence stops when every Ritz value with `λ ≤ max_value` and the first one above
//! it have converged (so that the cut is settled), or at `max_steps`, or when the Krylov
//! space is exhausted (then every eigenpair of the space is exact). The eigenvectors are
//! returned `M`-orthonormal (`φᵢᵀMφⱼ = δᵢⱼ`) in ascending order of `λ`.

use crate::error::{try_filled, try_with_capacity};
use crate::{AncfError, Result};
use faer::{Accum, MatMut, MatRef, Par, Side};
use rand_xoshiro::rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256StarStar;

/// Settings of [`lowest_modes`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EigenSettings {
    /// The shift `σ`, below the lowest eigenvalue (`K − σM` positive definite).
    pub shift: f64,
    /// Eigenvalues up to this one are wanted (`λ = ω²` in (rad/s)²).
    pub max_value: f64,
    /// Largest number of Lanczos steps (bounds the basis: `n·(max_steps + 1)` numbers).
    pub max_steps: usize,
    /// Relative residual `β_j·|s_j|/θ` below which a Ritz pair has converged.
    pub tolerance: f64,
}

/// Eigenpairs of `K·φ = λ·M·φ`, `M`-orthonormal, ascending.
#[derive(Clone, Debug, Default)]
pub struct Modes {
    n: usize,
    values: Vec<f64>,
    vectors: Vec<f64>,
    steps: usize,
    solves: usize,
}

impl Modes {
    /// Order of the problem.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Number of eigenpairs.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// Whether there is no eigenpair.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// The eigenvalues `λ = ω²`, ascending.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// Eigenvector `k` (length [`Modes::n`]).
    pub fn vector(&self, k: usize) -> &[f64] {
        &self.vectors[k * self.n..(k + 1) * self.n]
    }

    /// All eigenvectors, column after column (`n × len`, column-major).
    pub fn vectors(&self) -> &[f64] {
        &self.vectors
    }

    /// Lanczos steps taken.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Solves with `K − σM` (one per step, plus one for the start vector).
    pub fn solves(&self) -> usize {
        self.solves
    }
}

/// `aᵀb` with four partial sums, so that the loop vectorizes (the shared dot product of
/// the eigen solver and the modal stepper).
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut s = [0.0; 4];
    let (ca, ra) = a.as_chunks::<4>();
    let (cb, rb) = b.as_chunks::<4>();
    for (x, y) in ca.iter().zip(cb) {
        for l in 0..4 {
            s[l] += x[l] * y[l];
        }
    }
    let mut t = (s[0] + s[1]) + (s[2] + s[3]);
    for (x, y) in ra.iter().zip(rb) {
        t += x * y;
    }
    t
}

/// The eigenvalues (unsorted) of the symmetric tridiagonal with diagonal `diag` and
/// off-diagonal `off` (one shorter), and the last component of each eigenvector: implicit
/// QL with Wilkinson shifts (the EISPACK `tql2` iteration; Wilkinson & Reinsch, *Handbook
/// for Automatic Computation II*, 1971), the rotations applied to the last row of the
/// eigenvector matrix only.
fn tridiagonal_last_row(diag: &[f64], off: &[f64]) -> Result<(Vec<f64>, Vec<f64>)> {
    let n = diag.len();
    let mut d = diag.to_vec();
    let mut e = vec![0.0; n];
    e[..off.len().min(n)].copy_from_slice(&off[..off.len().min(n)]);
    let mut z = vec![0.0; n];
    if n == 0 {
        return Ok((d, z));
    }
    z[n - 1] = 1.0;
    for l in 0..n {
        let mut iterations = 0;
        loop {
            let mut m = l;
            while m + 1 < n {
                let dd = d[m].abs() + d[m + 1].abs();
                if e[m].abs() <= f64::EPSILON * dd {
                    break;
                }
                m += 1;
            }
            if m == l {
                break;
            }
            iterations += 1;
            if iterations > 100 {
                return Err(AncfError::internal("tridiagonal QL did not converge"));
            }
            let mut g = (d[l + 1] - d[l]) / (2.0 * e[l]);
            let mut r = g.hypot(1.0);
            g = d[m] - d[l] + e[l] / (g + r.copysign(g));
            let (mut s, mut c, mut p) = (1.0, 1.0, 0.0);
            let mut i = m;
            let mut deflated = false;
            while i > l {
                i -= 1;
                let f = s * e[i];
                let b = c * e[i];
                r = f.hypot(g);
                e[i + 1] = r;
                if r == 0.0 {
                    d[i + 1] -= p;
                    e[m] = 0.0;
                    deflated = true;
                    break;
                }
                s = f / r;
                c = g / r;
                g = d[i + 1] - p;
                r = (d[i] - g) * s + 2.0 * c * b;
                p = s * r;
                d[i + 1] = g + p;
                g = c * r - b;
                let zf = z[i + 1];
                z[i + 1] = s * z[i] + c * zf;
                z[i] = c * z[i] - s * zf;
            }
            if deflated {
                continue;
            }
            d[l] -= p;
            e[l] = g;
            e[m] = 0.0;
        }
    }
    Ok((d, z))
}

/// The eigenvalues (ascending) and eigenvectors of the leading `k × k` block of the
/// tridiagonal `(alpha, beta)`.
fn tridiagonal_eigen(alpha: &[f64], beta: &[f64], k: usize) -> Result<(Vec<f64>, faer::Mat<f64>)> {
    let mut t = faer::Mat::<f64>::zeros(k, k);
    for i in 0..k {
        t[(i, i)] = alpha[i];
        if i + 1 < k {
            t[(i + 1, i)] = beta[i];
            t[(i, i + 1)] = beta[i];
        }
    }
    let evd = t
        .self_adjoint_eigen(Side::Lower)
        .map_err(|e| AncfError::internal(format!("tridiagonal eigen solver: {e:?}")))?;
    let s = evd.S();
    let theta: Vec<f64> = (0..k).map(|i| s[i]).collect();
    Ok((theta, evd.U().to_owned()))
}

/// The eigenpairs of `K·φ = λ·M·φ` with `λ ≤ settings.max_value` (see the module docs).
///
/// `mass(x, y)` writes `y = M·x`; `solve(b)` overwrites `b` with `(K − σM)⁻¹·b`; `stop()` is
/// polled once per Lanczos step, and `Ok(None)` is returned when it answers `true` (an
/// interruption, Ctrl-C).
///
/// # Errors
/// Invalid settings; a failed solve; the basis does not fit in memory
/// ([`AncfError::OutOfMemory`]); not every wanted eigenvalue converged within `max_steps`
/// ([`AncfError::InvalidParameter`] naming the cut, with the count reached).
pub fn lowest_modes<FM, FS, FP>(
    n: usize,
    mut mass: FM,
    mut solve: FS,
    mut stop: FP,
    settings: EigenSettings,
) -> Result<Option<Modes>>
where
    FM: FnMut(&[f64], &mut [f64]),
    FS: FnMut(&mut [f64]) -> Result<()>,
    FP: FnMut() -> bool,
{
    let EigenSettings {
        shift,
        max_value,
        max_steps,
        tolerance,
    } = settings;
    if n == 0 {
        return Ok(Some(Modes::default()));
    }
    if !(shift.is_finite() && max_value.is_finite() && max_value > shift) {
        return Err(AncfError::invalid(
            "max_value",
            max_value,
            "finite and above the shift",
        ));
    }
    if !(tolerance.is_finite() && tolerance > 0.0 && tolerance < 1.0) {
        return Err(AncfError::invalid("tolerance", tolerance, "in (0, 1)"));
    }
    let max_steps = max_steps.clamp(1, n);
    let cols = max_steps + 1;
    let mut q = try_with_capacity::<f64>(n.saturating_mul(cols), "the Lanczos basis")?;
    let mut w = try_filled(n, 0.0, "a Lanczos vector")?;
    let mut mw = try_filled(n, 0.0, "a Lanczos vector")?;
    let mut c = try_filled(cols, 0.0, "the Lanczos coefficients")?;
    let mut alpha: Vec<f64> = Vec::with_capacity(cols);
    let mut beta: Vec<f64> = Vec::with_capacity(cols);
    let mut solves = 0usize;

    // Start: a fixed pseudo-random vector through the operator once (so that it lies in
    // the range of A), M-normalized.
    let mut rng = Xoshiro256StarStar::seed_from_u64(0x5eed_1a2c);
    for x in w.iter_mut() {
        *x = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
    }
    mass(&w, &mut mw);
    w.copy_from_slice(&mw);
    solve(&mut w)?;
    solves += 1;
    mass(&w, &mut mw);
    let norm = dot(&w, &mw).sqrt();
    if !(norm.is_finite() && norm > 0.0) {
        return Err(AncfError::internal(
            "Lanczos start vector is zero or not finite",
        ));
    }
    q.extend(w.iter().map(|x| x / norm));

    let mut next_check = 40.min(max_steps);
    let mut result: Option<(Vec<f64>, faer::Mat<f64>, Vec<usize>)> = None;
    let mut steps = 0;
    for j in 0..max_steps {
        if stop() {
            return Ok(None);
        }
        // w = A q_j, with M q_j kept for the coefficients.
        let qj_range = j * n..(j + 1) * n;
        mass(&q[qj_range.clone()], &mut mw);
        w.copy_from_slice(&mw);
        solve(&mut w)?;
        solves += 1;
        let a = dot(&w, &mw);
        alpha.push(a);
        // The three-term recurrence, then reorthogonalization against q_0 .. q_j by classical
        // Gram–Schmidt, repeated once only if it removed much of the vector (Kahan–Parlett:
        // "twice is enough"; Parlett, ch. 6.9).
        let b_prev = beta.last().copied().unwrap_or(0.0);
        for (i, x) in w.iter_mut().enumerate() {
            *x -= a * q[j * n + i];
        }
        if j > 0 {
            for (i, x) in w.iter_mut().enumerate() {
                *x -= b_prev * q[(j - 1) * n + i];
            }
        }
        mass(&w, &mut mw);
        let mut norm = dot(&w, &mw).max(0.0).sqrt();
        for _ in 0..2 {
            let basis = MatRef::from_column_major_slice(&q[..(j + 1) * n], n, j + 1);
            {
                let cm = MatMut::from_column_major_slice_mut(&mut c[..=j], j + 1, 1);
                faer::linalg::matmul::matmul(
                    cm,
                    Accum::Replace,
                    basis.transpose(),
                    MatRef::from_column_major_slice(&mw, n, 1),
                    1.0,
                    Par::Seq,
                );
            }
            let wm = MatMut::from_column_major_slice_mut(&mut w, n, 1);
            faer::linalg::matmul::matmul(
                wm,
                Accum::Add,
                basis,
                MatRef::from_column_major_slice(&c[..=j], j + 1, 1),
                -1.0,
                Par::Seq,
            );
            mass(&w, &mut mw);
            let after = dot(&w, &mw).max(0.0).sqrt();
            let enough = after >= 0.7 * norm;
            norm = after;
            if enough {
                break;
            }
        }
        let b = norm;
        steps = j + 1;
        let exhausted =
            !(b.is_finite() && b > 1e-14 * a.abs().max(f64::MIN_POSITIVE)) || steps == n;
        beta.push(if exhausted { 0.0 } else { b });
        if steps == next_check || exhausted || steps == max_steps {
            // The check needs the Ritz values and the last components of their vectors
            // only: implicit QL on the tridiagonal, carrying one row (O(steps²)).
            let (theta, last) = tridiagonal_last_row(&alpha, &beta[..steps - 1])?;
            let mut order: Vec<usize> = (0..steps).collect();
            order.sort_by(|&x, &y| theta[x].total_cmp(&theta[y]));
            let bj = beta[steps - 1];
            // Ritz values of A in descending θ: ascending λ.
            let mut n_wanted = 0;
            let mut settled = exhausted;
            let mut all_conv = true;
            for &i in order.iter().rev() {
                let th = theta[i];
                if th <= 0.0 {
                    break;
                }
                let lambda = shift + 1.0 / th;
                let conv = bj * last[i].abs() <= tolerance * th;
                if lambda <= max_value {
                    n_wanted += 1;
                    all_conv &= conv;
                } else {
                    settled |= conv;
                    break;
                }
            }
            if exhausted || (all_conv && settled) {
                let (theta, s) = tridiagonal_eigen(&alpha, &beta, steps)?;
                let wanted: Vec<usize> = (0..steps)
                    .rev()
                    .take_while(|&i| theta[i] > 0.0 && shift + 1.0 / theta[i] <= max_value)
                    .collect();
                result = Some((theta, s, wanted));
                break;
            }
            if steps == max_steps {
                return Err(AncfError::invalid(
                    "max_value",
                    max_value,
                    &format!(
                        "a cut whose eigenvalues converge within {max_steps} Lanczos steps \
                         ({n_wanted} Ritz values below it, not all converged)"
                    ),
                ));
            }
            next_check = (steps + steps / 4 + 20).min(max_steps);
        }
        if exhausted {
            break;
        }
        q.extend(w.iter().map(|x| x / b));
    }
    let Some((theta, s, wanted)) = result else {
        return Err(AncfError::internal("Lanczos ended without a check"));
    };
    // Ritz vectors y_i = Q s_i of the wanted pairs, ascending λ.
    let m = wanted.len();
    let mut sel = faer::Mat::<f64>::zeros(steps, m);
    let mut values = Vec::with_capacity(m);
    for (col, &i) in wanted.iter().enumerate() {
        values.push(shift + 1.0 / theta[i]);
        for r in 0..steps {
            sel[(r, col)] = s[(r, i)];
        }
    }
    let mut vectors = try_filled(n.saturating_mul(m), 0.0, "the eigenvectors")?;
    faer::linalg::matmul::matmul(
        MatMut::from_column_major_slice_mut(&mut vectors, n, m),
        Accum::Replace,
        MatRef::from_column_major_slice(&q[..steps * n], n, steps),
        sel.as_ref(),
        1.0,
        Par::Seq,
    );
    Ok(Some(Modes {
        n,
        values,
        vectors,
        steps,
        solves,
    }))
}

#[cfg(test)]
mod tests {
    use super::{tridiagonal_eigen, tridiagonal_last_row};

    /// The QL iteration's eigenvalues and last eigenvector components against faer's dense
    /// self-adjoint eigen solver, on a 200 × 200 tridiagonal with a cluster of close
    /// diagonal entries: values to 1e-12 of the largest, |last components| to 1e-9.
    #[test]
    fn ql_last_row_matches_the_dense_solver() {
        let n = 200;
        let alpha: Vec<f64> = (0..n)
            .map(|i| {
                if i % 7 == 0 {
                    1.0
                } else {
                    (i as f64 * 0.37).sin()
                }
            })
            .collect();
        let beta: Vec<f64> = (0..n).map(|i| 0.5 + 0.4 * (i as f64 * 1.3).cos()).collect();
        let (d, z) = tridiagonal_last_row(&alpha, &beta[..n - 1]).expect("QL");
        let (theta, s) = tridiagonal_eigen(&alpha, &beta, n).expect("dense");
        let mut idx: Vec<usize> = (0..n).collect();
        idx.sort_by(|&a, &b| d[a].total_cmp(&d[b]));
        let scale = theta.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        for (k, &i) in idx.iter().enumerate() {
            assert!((d[i] - theta[k]).abs() <= 1e-12 * scale, "value {k}");
            assert!(
                (z[i].abs() - s[(n - 1, k)].abs()).abs() <= 1e-9,
                "last component {k}: {} vs {}",
                z[i],
                s[(n - 1, k)]
            );
        }
    }
}
