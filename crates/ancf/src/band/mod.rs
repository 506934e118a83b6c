//! The band solvers of the crate, on one storage layout and one ordering:
//!
//! * [`lu`] (also at `ancf::banded`): the unsymmetric **bordered band LU** behind
//!   [`crate::SparseLu`], for the iteration matrices of the nonlinear mode;
//! * [`ldl`] (also at `ancf::band_ldl`): the symmetric positive definite **band `LDLᵀ`**
//!   for the constant matrix of the linearized mode (`panto::linearized`), with AVX2/FMA
//!   kernels chosen at run time and portable ones otherwise.
//!
//! What they share lives here: the storage [`BandStorage`] and its accessor
//! [`BandStorage::slot`], the half-bandwidths of a pattern under an ordering
//! (`half_bandwidths`), the ordering itself (`reverse_cuthill_mckee`, kept only when it
//! narrows the band: `prefer_rcm`) and the column-oriented substitution
//! (`sweep_columns`).
//!
//! # The layout
//!
//! A band matrix of order `n` with lower and upper half-bandwidths `kl`, `ku` is stored in
//! one buffer as three blocks, each contiguous:
//!
//! ```text
//! [ diagonal (n) | lower band by columns (n × kl) | upper band by columns (n × ku) | extra ]
//! lower column j: rows j+1 ..= j+kl      upper column j: rows j−ku ..= j−1
//! ```
//!
//! (zeros where the rows fall outside the matrix), and a caller may ask for `extra` values
//! after the band (the bordered LU keeps its border blocks there, so that one value map
//! addresses the whole buffer). This is LAPACK's column band storage with the diagonal and
//! the two triangles split into separate blocks. The split is what lets both solvers use it
//! without copies where they need speed:
//!
//! * The bordered LU factorizes right-looking, column by column (contiguous `axpy`s on the
//!   columns of both triangles), and solves its border columns `A⁻¹B` column-oriented.
//!   Its row-oriented solve wants the *rows* of `L` and `Û`; the rows of a factor are the
//!   columns of its transpose, so it keeps [`BandStorage::transpose_into`] of the factor, a
//!   second value of the same type (upper block: the rows of `L`, lower block: the rows of
//!   `Û`).
//! * The `LDLᵀ` stores `L` in the lower block and `Lᵀ` in the upper block: the lower block
//!   is `L` by columns and the upper block `L` by rows, the two streams its forward and
//!   backward sweeps read, each contiguous (the storage of a symmetric factor is its own
//!   transpose). Padded to a multiple of eight (`kl = ku`), every row of a sweep is one
//!   aligned run of eight values.
//!
//! Interleaving the two triangles per column (LAPACK's layout as it is, one record of
//! `kl + ku + 1` values per column) would make each sweep of the `LDLᵀ` stream both blocks,
//! about twice the memory traffic of its hot loop, and the LU would still need its row
//! copies; that is why the triangles are split.
//!
//! After a factorization the diagonal block holds the reciprocal pivots `1/d` (the
//! triangular factors are unit diagonal), as both solvers' sweeps use them.

pub mod ldl;
pub mod lu;

/// A band matrix (or its factor) in the layout of the [module documentation](self).
#[derive(Clone, Debug)]
pub struct BandStorage {
    n: usize,
    kl: usize,
    ku: usize,
    /// The buffer: up to 7 unused values so that the lower block starts on a 64-byte
    /// boundary, then `[diag (padded to a multiple of 8) | lower | upper | extra]`, 8 to
    /// 15 values in all beyond the band and the extra values. (A clone keeps the offsets, so
    /// its blocks need not be aligned; only speed depends on it.)
    data: Vec<f64>,
    /// Index of the diagonal's first value.
    d0: usize,
    /// Index of the lower block (64-byte aligned).
    l0: usize,
    /// Index of the upper block (64-byte aligned when `n·kl` is a multiple of 8).
    u0: usize,
    /// Index of the extra values.
    e0: usize,
    /// One past the last extra value.
    end: usize,
}

/// `vec![0.0; len]` that reports allocation failure instead of aborting.
pub(crate) fn zeros(len: usize) -> Option<Vec<f64>> {
    let mut v = Vec::new();
    v.try_reserve_exact(len).ok()?;
    v.resize(len, 0.0);
    Some(v)
}

impl BandStorage {
    /// Zero storage of order `n`, half-bandwidths `kl`, `ku`, and `extra` values after the
    /// band; `None` if the size overflows or cannot be allocated.
    pub fn new(n: usize, kl: usize, ku: usize, extra: usize) -> Option<Self> {
        let dpad = n.checked_next_multiple_of(8)?;
        let lower = n.checked_mul(kl)?;
        let upper = n.checked_mul(ku)?;
        let len = dpad
            .checked_add(lower)?
            .checked_add(upper)?
            .checked_add(extra)?
            .checked_add(8)?;
        let data = zeros(len)?;
        // The lower block (and, for widths that are multiples of 8, every column of both
        // blocks) on a cache-line boundary: a sweep's row is then one line, not two.
        let d0 = data.as_ptr().align_offset(64).min(8) % 8;
        let l0 = d0 + dpad;
        let u0 = l0 + lower;
        let e0 = u0 + upper;
        let end = e0 + extra;
        Some(Self {
            n,
            kl,
            ku,
            data,
            d0,
            l0,
            u0,
            e0,
            end,
        })
    }

    /// Order of the matrix.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Lower half-bandwidth.
    pub fn kl(&self) -> usize {
        self.kl
    }

    /// Upper half-bandwidth.
    pub fn ku(&self) -> usize {
        self.ku
    }

    /// Values of the band proper, `n·(kl + ku + 1)` (without padding or extra values).
    pub fn band_len(&self) -> usize {
        self.n * (self.kl + self.ku + 1)
    }

    /// Index in [`BandStorage::data`] of entry `(i, j)`, or `None` outside the band.
    #[inline]
    pub fn slot(&self, i: usize, j: usize) -> Option<usize> {
        let n = self.n;
        if i >= n || j >= n {
            None
        } else if i == j {
            Some(self.d0 + j)
        } else if i > j {
            (i - j <= self.kl).then(|| self.l0 + j * self.kl + (i - j - 1))
        } else {
            (j - i <= self.ku).then(|| self.u0 + j * self.ku + self.ku - (j - i))
        }
    }

    /// Index in [`BandStorage::data`] of the first extra value.
    pub fn extra_start(&self) -> usize {
        self.e0
    }

    /// The whole buffer (padding, band, extra values), addressed by
    /// [`BandStorage::slot`] and [`BandStorage::extra_start`].
    pub fn data(&self) -> &[f64] {
        &self.data
    }

    /// The whole buffer, mutable.
    pub fn data_mut(&mut self) -> &mut [f64] {
        &mut self.data
    }

    /// The diagonal block (`n`).
    pub fn diag(&self) -> &[f64] {
        &self.data[self.d0..self.d0 + self.n]
    }

    /// The lower block, by columns (`n × kl`).
    pub fn lower(&self) -> &[f64] {
        &self.data[self.l0..self.u0]
    }

    /// The upper block, by columns (`n × ku`).
    pub fn upper(&self) -> &[f64] {
        &self.data[self.u0..self.e0]
    }

    /// The extra values.
    pub fn extra(&self) -> &[f64] {
        &self.data[self.e0..self.end]
    }

    /// The factor (diagonal and both blocks) read-only, and the extra values mutable.
    pub fn split_extra_mut(&mut self) -> (BandRef<'_>, &mut [f64]) {
        let (n, kl, ku) = (self.n, self.kl, self.ku);
        let (band, extra) = self.data.split_at_mut(self.e0);
        (
            BandRef {
                n,
                kl,
                ku,
                diag: &band[self.d0..self.d0 + n],
                lower: &band[self.l0..self.u0],
                upper: &band[self.u0..],
            },
            &mut extra[..self.end - self.e0],
        )
    }

    /// The band read-only, as its three blocks.
    pub fn as_band_ref(&self) -> BandRef<'_> {
        BandRef {
            n: self.n,
            kl: self.kl,
            ku: self.ku,
            diag: self.diag(),
            lower: self.lower(),
            upper: self.upper(),
        }
    }

    /// `(diag, lower, upper, extra)`, disjoint and mutable.
    pub fn parts_mut(&mut self) -> (&mut [f64], &mut [f64], &mut [f64], &mut [f64]) {
        let n = self.n;
        let (head, rest) = self.data.split_at_mut(self.l0);
        let diag = &mut head[self.d0..self.d0 + n];
        let (lower, rest) = rest.split_at_mut(self.u0 - self.l0);
        let (upper, extra) = rest.split_at_mut(self.e0 - self.u0);
        (diag, lower, upper, &mut extra[..self.end - self.e0])
    }

    /// Writes the band of the transpose into `t` (order `n`, `kl` and `ku` exchanged;
    /// otherwise nothing is done): its diagonal is this diagonal, its lower block the rows
    /// of this upper triangle, its upper block the rows of this lower triangle. Entries
    /// outside the matrix are zero.
    pub fn transpose_into(&self, t: &mut BandStorage) {
        let (n, kl, ku) = (self.n, self.kl, self.ku);
        if t.n != n || t.kl != ku || t.ku != kl {
            return;
        }
        let (lower, upper) = (self.lower(), self.upper());
        let (td, tl, tu, _) = t.parts_mut();
        td.copy_from_slice(&self.data[self.d0..self.d0 + n]);
        // Transposed upper column i (rows i−kl ..= i−1) = row i of the lower triangle:
        // entry (i − k, i) of the transpose is (i, i − k), in lower column i − k at k − 1.
        for i in 0..n {
            let col = &mut tu[i * kl..(i + 1) * kl];
            for (t_idx, v) in col.iter_mut().enumerate() {
                let k = kl - t_idx;
                *v = if i >= k {
                    lower[(i - k) * kl + k - 1]
                } else {
                    0.0
                };
            }
        }
        // Transposed lower column i (rows i+1 ..= i+ku) = row i of the upper triangle:
        // entry (i + k, i) of the transpose is (i, i + k), in upper column i + k at ku − k.
        for i in 0..n {
            let col = &mut tl[i * ku..(i + 1) * ku];
            for (t_idx, v) in col.iter_mut().enumerate() {
                let k = t_idx + 1;
                *v = if i + k < n {
                    upper[(i + k) * ku + ku - k]
                } else {
                    0.0
                };
            }
        }
    }
}

/// The three blocks of a [`BandStorage`], borrowed (so that a sweep can read the factor
/// while its owner's extra values are written).
#[derive(Clone, Copy, Debug)]
pub struct BandRef<'a> {
    n: usize,
    kl: usize,
    ku: usize,
    diag: &'a [f64],
    lower: &'a [f64],
    upper: &'a [f64],
}

/// Lower and upper half-bandwidths of a compressed pattern (`ptr`, `idx`: the entries
/// `(idx[p], j)` for `p` in `ptr[j]..ptr[j + 1]`, i.e. compressed columns; compressed rows
/// give the half-bandwidths of the transpose) under `pos[old] = new`, skipping the indices
/// with `pos == usize::MAX` (the border of the bordered LU).
pub(crate) fn half_bandwidths(ptr: &[usize], idx: &[usize], pos: &[usize]) -> (usize, usize) {
    let (mut kl, mut ku) = (0usize, 0usize);
    for (j, &jn) in pos.iter().enumerate().take(ptr.len().saturating_sub(1)) {
        if jn == usize::MAX {
            continue;
        }
        for &i in &idx[ptr[j]..ptr[j + 1]] {
            let inew = pos[i];
            if inew == usize::MAX {
                continue;
            }
            if inew > jn {
                kl = kl.max(inew - jn);
            } else {
                ku = ku.max(jn - inew);
            }
        }
    }
    (kl, ku)
}

/// The rule of both solvers for the ordering: reverse Cuthill–McKee is kept only when its
/// band (`kl + ku`) is strictly narrower than the natural one's.
pub(crate) fn prefer_rcm(natural: (usize, usize), rcm: (usize, usize)) -> bool {
    rcm.0 + rcm.1 < natural.0 + natural.1
}

/// `inv[order[new]] = new`, or `None` if `order` is not a permutation of `0..n`.
pub(crate) fn inverse_permutation(order: &[usize], n: usize) -> Option<Vec<usize>> {
    if order.len() != n {
        return None;
    }
    let mut inv = vec![usize::MAX; n];
    for (new, &old) in order.iter().enumerate() {
        if old >= n || inv[old] != usize::MAX {
            return None;
        }
        inv[old] = new;
    }
    Some(inv)
}

/// Breadth-first search from `root` over the graph `(ptr, adj)`; the visited vertices are
/// left in `buf` in level order. Returns the number of levels and the start of the last
/// level in `buf`. `mark[v] == stamp` flags visited vertices.
fn bfs(
    root: usize,
    ptr: &[usize],
    adj: &[usize],
    mark: &mut [usize],
    stamp: usize,
    buf: &mut Vec<usize>,
) -> (usize, usize) {
    buf.clear();
    buf.push(root);
    mark[root] = stamp;
    let mut level_start = 0;
    let mut levels = 0;
    loop {
        let level_end = buf.len();
        levels += 1;
        for idx in level_start..level_end {
            let v = buf[idx];
            for &w in &adj[ptr[v]..ptr[v + 1]] {
                if mark[w] != stamp {
                    mark[w] = stamp;
                    buf.push(w);
                }
            }
        }
        if buf.len() == level_end {
            return (levels, level_start);
        }
        level_start = level_end;
    }
}

/// Reverse Cuthill–McKee ordering of the graph `(ptr, adj)`: `order[new] = old`. The one
/// ordering of both band solvers. For each connected component a pseudo-peripheral start
/// vertex is found (George–Liu: repeat a breadth-first search from a minimum-degree vertex
/// of the last level while the eccentricity grows), vertices are numbered level by level
/// with the neighbours of each vertex taken in increasing degree, and the whole numbering
/// is reversed. A self-loop (a diagonal entry of a matrix pattern) counts in the degree and
/// is otherwise skipped.
pub(crate) fn reverse_cuthill_mckee(ptr: &[usize], adj: &[usize]) -> Vec<usize> {
    let m = ptr.len() - 1;
    let degree = |v: usize| ptr[v + 1] - ptr[v];
    let min_degree = |vs: &[usize]| vs.iter().copied().min_by_key(|&v| (degree(v), v));
    let mut order = Vec::with_capacity(m);
    let mut placed = vec![false; m];
    let mut mark = vec![usize::MAX; m];
    let mut stamp = 0usize;
    let mut buf = Vec::with_capacity(m);
    for seed in 0..m {
        if placed[seed] {
            continue;
        }
        // Pseudo-peripheral start vertex of the component of `seed` (George–Liu).
        bfs(seed, ptr, adj, &mut mark, stamp, &mut buf);
        stamp += 1;
        let mut root = min_degree(&buf).unwrap_or(seed);
        let (mut eccentricity, mut last) = bfs(root, ptr, adj, &mut mark, stamp, &mut buf);
        stamp += 1;
        for _ in 0..16 {
            let Some(candidate) = min_degree(&buf[last..]) else {
                break;
            };
            let (e, l) = bfs(candidate, ptr, adj, &mut mark, stamp, &mut buf);
            stamp += 1;
            if e > eccentricity {
                root = candidate;
                eccentricity = e;
                last = l;
            } else {
                break;
            }
        }
        // Cuthill–McKee numbering of the component, neighbours by increasing degree.
        let mut head = order.len();
        order.push(root);
        placed[root] = true;
        while head < order.len() {
            let v = order[head];
            head += 1;
            let first_new = order.len();
            for &w in &adj[ptr[v]..ptr[v + 1]] {
                if !placed[w] {
                    placed[w] = true;
                    order.push(w);
                }
            }
            order[first_new..].sort_unstable_by_key(|&w| (degree(w), w));
        }
    }
    order.reverse();
    order
}

/// `y -= alpha · x`.
#[inline]
pub(crate) fn axpy_sub(y: &mut [f64], alpha: f64, x: &[f64]) {
    for (t, &v) in y.iter_mut().zip(x) {
        *t -= alpha * v;
    }
}

/// Solves `L·D·Û y = y` in place, column-oriented, with the factor in `f` (unit `L` in the
/// lower block, unit `Û` in the upper block, `1/d` on the diagonal), for a `y` of length
/// `f.n()` that is zero before `start`. Each step is a contiguous `axpy` on one column, so
/// the only dependency from one unknown to the next is one multiply-add.
///
/// An unknown whose magnitude is below `flush` is set to zero and its column skipped (the
/// bordered LU passes `1e-250` to keep decaying columns out of the subnormal range; `0.0`
/// skips nothing but exact zeros in the forward sweep, whose columns would subtract
/// nothing).
pub(crate) fn sweep_columns(f: BandRef<'_>, y: &mut [f64], start: usize, flush: f64) {
    let (m, kl, ku) = (f.n, f.kl, f.ku);
    let (dinv, lower, upper) = (f.diag, f.lower, f.upper);
    let y = &mut y[..m];
    // Forward substitution with unit L.
    for j in start..m {
        let nl = kl.min(m - 1 - j);
        let (head, tail) = y.split_at_mut(j + 1);
        let yj = head[j];
        if yj.abs() < flush || yj == 0.0 {
            head[j] = 0.0;
            continue;
        }
        axpy_sub(&mut tail[..nl], yj, &lower[j * kl..j * kl + nl]);
    }
    for (v, &d) in y.iter_mut().zip(dinv).skip(start) {
        *v *= d;
    }
    // Back substitution with unit Û.
    for j in (0..m).rev() {
        let nu = ku.min(j);
        let (head, tail) = y.split_at_mut(j);
        let xj = tail[0];
        if xj.abs() < flush {
            tail[0] = 0.0;
            continue;
        }
        axpy_sub(
            &mut head[j - nu..],
            xj,
            &upper[j * ku + ku - nu..j * ku + ku],
        );
    }
}

/// The deterministic generator of the band solvers' test matrices, and their error measure.
#[cfg(test)]
pub(crate) mod test_rng {
    /// xorshift64* (Marsaglia; Vigna's multiplier): values in [-1, 1).
    pub(crate) struct Rng(pub(crate) u64);
    impl Rng {
        pub(crate) fn next(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            let u = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11;
            2.0 * (u as f64 / (1u64 << 53) as f64) - 1.0
        }
    }

    /// Largest |x − reference| relative to the largest |reference|.
    pub(crate) fn rel_err(x: &[f64], reference: &[f64]) -> f64 {
        let scale = reference.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        x.iter()
            .zip(reference)
            .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()))
            / scale
    }
}

#[cfg(test)]
mod tests {
    //! The storage on its own: the accessor, the transpose, and the bandwidth rule.
    use super::{half_bandwidths, prefer_rcm, BandStorage};

    /// Every entry of a 7 × 7 band (kl 2, ku 3) has its own slot, entries outside the band
    /// have none, and the transpose moves `(i, j)` to `(j, i)`.
    #[test]
    fn slots_are_distinct_and_the_transpose_mirrors_them() {
        let (n, kl, ku) = (7, 2, 3);
        let mut a = BandStorage::new(n, kl, ku, 5).expect("small");
        assert_eq!(a.extra().len(), 5);
        assert_eq!(
            a.lower().as_ptr().align_offset(64),
            0,
            "lower block aligned"
        );
        let mut seen = vec![false; a.data().len()];
        for i in 0..n {
            for j in 0..n {
                let inside = i <= j + kl && j <= i + ku;
                match a.slot(i, j) {
                    Some(s) => {
                        assert!(inside, "({i}, {j})");
                        assert!(!seen[s], "slot {s} twice");
                        seen[s] = true;
                        a.data_mut()[s] = (10 * i + j) as f64 + 1.0;
                    }
                    None => assert!(!inside, "({i}, {j})"),
                }
            }
        }
        assert_eq!(a.slot(n, 0), None);
        let mut t = BandStorage::new(n, ku, kl, 0).expect("small");
        a.transpose_into(&mut t);
        for i in 0..n {
            for j in 0..n {
                if let Some(s) = a.slot(i, j) {
                    let st = t.slot(j, i).expect("mirrored slot");
                    assert_eq!(t.data()[st], a.data()[s], "({i}, {j})");
                }
            }
        }
        // Slots of entries outside the matrix stay zero.
        let used: f64 = t.data().iter().filter(|&&v| v != 0.0).count() as f64;
        let inside = seen.iter().filter(|&&s| s).count() as f64;
        assert_eq!(used, inside);
    }

    /// Half-bandwidths of a compressed pattern, with a skipped index, and the rule that
    /// keeps the natural ordering unless RCM is strictly narrower.
    #[test]
    fn half_bandwidths_and_the_ordering_rule() {
        // Columns: 0: rows {0, 2}; 1: rows {1}; 2: rows {0, 2, 3}; 3: rows {3}.
        let ptr = [0, 2, 3, 6, 7];
        let idx = [0, 2, 1, 0, 2, 3, 3];
        assert_eq!(half_bandwidths(&ptr, &idx, &[0, 1, 2, 3]), (2, 2));
        assert_eq!(half_bandwidths(&ptr, &idx, &[0, 1, usize::MAX, 2]), (0, 0));
        assert_eq!(half_bandwidths(&ptr, &idx, &[3, 2, 1, 0]), (2, 2));
        assert!(!prefer_rcm((3, 3), (3, 3)));
        assert!(prefer_rcm((3, 3), (2, 3)));
    }
}
