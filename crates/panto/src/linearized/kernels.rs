//! The linearized stepper's kernels: the short sparse vectors of the rank-one terms, the
//! fused end-of-step update (with the generalized-α formulas of [`ancf::AlphaStep`]), the
//! trimming of cached columns and the small dense solve of the capacity system.

use super::{Column, TRIM};
use crate::error::PantoError;
use ancf::AlphaStep;

/// A short sparse vector: at most `N` entries `val[m]` at `idx[m]`, `m < n` (entries
/// beyond `N` are dropped; the callers' counts stay below it).
#[derive(Clone, Copy)]
pub(super) struct Sparse<const N: usize> {
    pub(super) idx: [usize; N],
    pub(super) val: [f64; N],
    pub(super) n: usize,
}

/// The gradient `w` of a functional: at most 18 entries (two elements, strip and frame).
pub(super) type SVec = Sparse<18>;

/// `u = Σ val·column idx` in terms of cached columns: at most 10 (an element, strip, frame).
pub(super) type UVec = Sparse<10>;

impl<const N: usize> Sparse<N> {
    pub(super) const fn new() -> Self {
        Self {
            idx: [0; N],
            val: [0.0; N],
            n: 0,
        }
    }
    pub(super) fn push(&mut self, i: usize, v: f64) {
        if self.n < N {
            self.idx[self.n] = i;
            self.val[self.n] = v;
            self.n += 1;
        }
    }
    /// [`Sparse::push`], skipping a zero.
    pub(super) fn push_nonzero(&mut self, i: usize, v: f64) {
        if v != 0.0 {
            self.push(i, v);
        }
    }
    pub(super) fn dot(&self, x: &[f64]) -> f64 {
        (0..self.n).map(|k| self.val[k] * x[self.idx[k]]).sum()
    }
    pub(super) fn dot_diff(&self, a: &[f64], b: &[f64]) -> f64 {
        (0..self.n)
            .map(|k| self.val[k] * (a[self.idx[k]] - b[self.idx[k]]))
            .sum()
    }
}

/// The vectors of [`update`], all of one length.
pub(super) struct UpdateVecs<'a> {
    pub(super) x1: &'a [f64],
    pub(super) x: &'a mut [f64],
    pub(super) v: &'a mut [f64],
    pub(super) a: &'a mut [f64],
    pub(super) abar: &'a mut [f64],
    pub(super) xs: &'a mut [f64],
    pub(super) vs: &'a mut [f64],
    pub(super) pv: &'a mut [f64],
    pub(super) sv: &'a mut [f64],
}

/// The end of a step: the state from the solution `x1` and the predictor `(xs, vs)`, and the
/// next step's predictor and mat-vec inputs in the same pass, with the generalized-α
/// formulas of [`AlphaStep`] (those of [`ancf::GeneralizedAlpha`]).
#[inline(always)]
pub(super) fn update(c: &AlphaStep, u: UpdateVecs<'_>) {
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
        let (v_new, a_new) = c.correct(x_new - xs[i], vs[i], a[i]);
        let abar_new = c.averaged_acceleration(a[i], a_new, abar[i]);
        v[i] = v_new;
        abar[i] = abar_new;
        a[i] = a_new;
        x[i] = x_new;
        let (p0, p1, p2, p3) = predict(c, x_new, v_new, a_new, abar_new);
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
pub(super) fn update_avx2(c: &AlphaStep, u: UpdateVecs<'_>) {
    update(c, u);
}

/// The predictor of one coordinate ([`AlphaStep::predict`]) and the mat-vec inputs:
/// `(x*, v*, β'x* − a, γ'x* − v*)`.
#[inline(always)]
pub(super) fn predict(c: &AlphaStep, x: f64, v: f64, a: f64, abar: f64) -> (f64, f64, f64, f64) {
    let (xs, vs) = c.predict(x, v, a, abar);
    (xs, vs, c.beta_p * xs - a, c.gamma_p * xs - vs)
}

/// Whether every entry is finite, in independent lanes without an early exit (vectorized):
/// `v·0` is zero for a finite `v` and NaN otherwise.
pub(super) fn all_finite(v: &[f64]) -> bool {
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
pub(super) fn trim(c: &mut Column) {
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
pub(super) fn dense_solve(a: &mut [f64], b: &mut [f64], m: usize) -> Result<(), PantoError> {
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
