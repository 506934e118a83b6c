//! Bordered banded LU: a band matrix plus a few dense rows and columns, factorized by a
//! band LU without pivoting and a Schur complement for the border.
//!
//! # The structure it exploits
//!
//! The iteration matrices of the simulator are finite-element matrices of wires: with the
//! natural node ordering an ANCF element couples the 4 coordinates of node `i` with those of
//! node `i + 1`, so a single wire is a band of half-bandwidth 7. On top of that every
//! pantograph mass has a row and a column coupling it to *every* contact-wire coordinate
//! (the contact point moves along the wire, and the pattern is fixed), a dense "arrow". A
//! general sparse LU handles the arrow well but pays for its generality on every
//! factorization and solve (index arrays, depth-first reaches, scattered memory access);
//! here the whole structure is known after one analysis and the numeric work is dense
//! kernels on contiguous storage.
//!
//! With the core `A` (band), border columns `B`, border rows `C` and corner `D`,
//!
//! ```text
//! [ A  B ] [x]   [r]          S = D − C·A⁻¹·B        (nb × nb Schur complement)
//! [ C  D ] [z] = [s]    ⇒     z = S⁻¹ (s − C·A⁻¹ r),  x = A⁻¹ r − (A⁻¹B)·z
//! ```
//!
//! # Analysis ([`BandedLu::analyze`], once per pattern)
//!
//! 1. The graph of the pattern is symmetrized (an entry `(i, j)` makes `i` and `j`
//!    neighbours whichever triangle it is in), so an unsymmetric pattern is handled
//!    correctly, merely with a possibly wider band.
//! 2. **Border.** A vertex is *dense* when its degree exceeds
//!    `max(`[`MIN_DENSE_DEGREE`]` = 64, n / 16)`. A wire coordinate has fewer than 40
//!    neighbours whatever the model (an element gives 7 + 4, a dropper or holder link adds a
//!    16-coordinate block), while a pantograph coordinate has as many as the contact wire
//!    has coordinates (hundreds to tens of thousands). The absolute floor keeps small
//!    finite-element matrices entirely in the band; the `n / 16` part keeps the border to
//!    vertices whose elimination inside the band would widen it by a large fraction of `n`.
//!    More than [`MAX_BORDER`] dense vertices means the matrix is not of the bordered-band
//!    kind (the corner and the `A⁻¹B` solves would dominate), so the band path is declined.
//! 3. **Ordering of the core.** Reverse Cuthill–McKee, the one ordering of both band
//!    solvers (`super::reverse_cuthill_mckee`): for each connected
//!    component a pseudo-peripheral start vertex is found (George–Liu: repeat a
//!    breadth-first search from a minimum-degree vertex of the last level while the
//!    eccentricity grows), vertices are numbered level by level with the neighbours of each
//!    vertex taken in increasing degree, and the whole numbering is reversed. Components
//!    follow one another. RCM is what makes a catenary banded: its two wires are numbered
//!    one after the other, so the droppers couple coordinates `~n/2` apart, and RCM
//!    interleaves the wires. The natural order of the core is kept instead when its band
//!    is not wider (a single wire is already optimal in the natural order;
//!    `super::prefer_rcm`, the rule of the `LDLᵀ` too).
//! 4. **Profitability.** The band path is taken when the half-bandwidths are at most
//!    [`MAX_BANDWIDTH`] and the band storage `n_core·(kl + ku + 1)` is at most
//!    [`MAX_STORAGE_RATIO`]` = 10` times `nnz(A)`. A sparse LU with a fill-reducing ordering
//!    typically needs a small multiple of `nnz(A)` for its factors; when the band would
//!    store (and compute on) more than ten times that, the zeros inside the band cost more
//!    than the sparse bookkeeping saves (2-D or 3-D meshes, long-range couplings).
//! 5. **Value map.** For every position of the pattern's values array the slot in the
//!    band ([`BandStorage::slot`]), border or corner storage (the band storage's extra
//!    values) is precomputed, together with the two entries of the
//!    per-row scale array it contributes to, so that loading values is a single pass.
//!
//! # Numeric factorization ([`BandedLu::factorize`])
//!
//! The core is factorized without pivoting (pivoting would widen the upper band by `kl`)
//! as `A = L·D·Û`, `L` unit lower, `Û` unit upper, stored in place in the band layout
//! shared with the `LDLᵀ` ([`BandStorage`]: the diagonal, the lower band by columns and the
//! upper band by columns, three contiguous blocks; LAPACK's column band storage with the
//! triangles split apart), so every inner loop is a contiguous axpy that auto-vectorizes.
//! Step `k` scales row `k` of `U` by `1/d_k`, applies the rank-1 update to the `kl × ku`
//! trailing block column by column (each column's update in up to three contiguous pieces:
//! above its diagonal, the diagonal, below it), and scales column `k` of `L`; the diagonal
//! slot then holds `1/d_k`. Keeping both triangles unit diagonal makes the dependency chain of the
//! triangular solves one fused multiply-add per row; the `1/d` scaling is a separate,
//! vectorized pass between them.
//!
//! Without pivoting the factorization is only accepted when it is safe:
//!
//! * every pivot must satisfy `|d_k| > `[`PIVOT_TOL`]` · s_k`, with `s_k` the largest
//!   absolute entry of row `k` or column `k` of the core (a zero or tiny pivot relative
//!   to its own row and column means breakdown, or an indefinite matrix that needs row
//!   exchanges). `1e-10` is far below the pivot ratios of the mass-dominated dynamic
//!   matrices (order 0.1–1) and of positive definite stiffness matrices, and far above
//!   round-off (`1e-16`): an exactly singular core gives pivots of order `1e-16 · s_k`;
//! * the growth factor `max |finalized entry of L·D or U| / max |A_core|` must stay below
//!   [`MAX_GROWTH`]` = 1e6`. The backward error of LU without pivoting is bounded by a
//!   small multiple of `ε·‖|L||U|‖`, so a bounded growth keeps it near `1e-10` at worst;
//!   for diagonally dominant or positive definite matrices the growth is `≤ 1`–`2`;
//! * every factor entry must be finite.
//!
//! Otherwise [`BandedLu::factorize`] returns a [`BandFailure`] and the caller
//! (`SparseLu`) factorizes with faer's pivoting LU instead.
//!
//! The border is then eliminated: `X = A⁻¹B` by `nb` band solves (leading zeros of each
//! column of `B` are skipped: the contact-force Jacobian is nonzero only at the contact
//! element although the pattern is dense), `S = D − C·X` by dot products, and `S` is
//! factorized by a dense LU with partial pivoting. A (numerically) singular `S` is also
//! reported as a [`BandFailure`].
//!
//! # Solve ([`BandedLu::solve_in_place`])
//!
//! The right-hand side is gathered into the permuted order, `y = A⁻¹ r` (unit-lower
//! forward substitution, diagonal scaling, unit-upper back substitution, row-oriented: they
//! read the rows of `L` and `Û`, which are the columns of the transposed factor, kept after
//! each factorization by [`BandStorage::transpose_into`] in a second value of the same
//! type), `z = S⁻¹(s − C·y)`,
//! `x = y − X·z`, and the result scattered back. Nothing allocates: every buffer is sized
//! in [`BandedLu::analyze`].

use super::{
    axpy_sub, half_bandwidths, inverse_permutation, prefer_rcm, reverse_cuthill_mckee,
    sweep_columns, zeros, BandStorage,
};
use crate::sparse::SparsityPattern;

/// Absolute floor of the degree above which a vertex goes to the border.
pub const MIN_DENSE_DEGREE: usize = 64;
/// Largest number of border (dense) rows/columns for which the band path is used.
pub const MAX_BORDER: usize = 32;
/// Largest lower or upper half-bandwidth of the ordered core for the band path.
pub const MAX_BANDWIDTH: usize = 200;
/// Largest ratio of band storage `n_core·(kl + ku + 1)` to the pattern's `nnz`.
pub const MAX_STORAGE_RATIO: usize = 10;
/// Relative pivot tolerance of the unpivoted band factorization.
pub const PIVOT_TOL: f64 = 1e-10;
/// Largest accepted growth factor of the unpivoted band factorization.
pub const MAX_GROWTH: f64 = 1e6;

/// Shape of an analysed bordered band matrix.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BandInfo {
    /// Matrix dimension.
    pub n: usize,
    /// Rows/columns in the band (core).
    pub n_core: usize,
    /// Dense border rows/columns.
    pub n_border: usize,
    /// Lower half-bandwidth of the ordered core.
    pub lower: usize,
    /// Upper half-bandwidth of the ordered core.
    pub upper: usize,
    /// Whether the core is in reverse Cuthill–McKee order (otherwise its natural order or
    /// the caller's candidate).
    pub rcm: bool,
    /// Whether the core is in the order of the caller's candidate
    /// ([`BandedLu::analyze_with`]).
    pub candidate: bool,
    /// Stored factor entries: band, `A⁻¹B`, `C` and the corner.
    pub storage: usize,
}

/// Why a numeric band factorization was not accepted.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BandFailure {
    /// `values` has the wrong length.
    Dimension,
    /// A band pivot is zero, non-finite or tiny relative to its row and column.
    SmallPivot {
        /// Original row/column index of the pivot.
        index: usize,
        /// The pivot.
        pivot: f64,
        /// Largest absolute entry of that row or column of the core.
        scale: f64,
    },
    /// The elimination grew the entries too much (or produced non-finite entries).
    Growth {
        /// Largest absolute factor entry over the largest absolute core entry.
        growth: f64,
    },
    /// The Schur complement of the border is numerically singular.
    SingularBorder {
        /// Original row/column index of the border vertex.
        index: usize,
    },
}

/// The bordered band LU of one pattern; see the [module documentation](self).
#[derive(Clone, Debug)]
pub struct BandedLu {
    n: usize,
    /// Core size.
    m: usize,
    /// Border size.
    nb: usize,
    kl: usize,
    ku: usize,
    /// New index -> original index; core first, then the border.
    perm: Vec<usize>,
    /// Per pattern value: `[slot in band.data(), scale slot of its row, scale slot of its
    /// column]`; border rows/columns use the dummy scale slot `m`.
    map: Vec<[u32; 3]>,
    /// The band (`L·D·Û` after a factorization, `1/d` on the diagonal), with the border
    /// blocks as its extra values: `[B, then X = A⁻¹B (m × nb, column-major) | C (nb × m,
    /// row-major) | D, then LU of S (nb × nb, column-major)]`.
    band: BandStorage,
    /// The transpose of the band factor, for the row-oriented solve (`solve_rows`): its
    /// upper block holds the rows of `L`, its lower block the rows of `Û`.
    rows: BandStorage,
    /// Largest |entry| of each core row or column (+ one dummy slot).
    scale: Vec<f64>,
    /// Row interchanges of the LU of `S`.
    schur_piv: Vec<usize>,
    /// First row of each column of `B` holding a nonzero.
    first_nz: Vec<usize>,
    /// Nonzero row range of each column of `X = A⁻¹B` (it decays away from the contact
    /// element and is flushed to zero far from it).
    x_range: Vec<(usize, usize)>,
    /// Nonzero column range of each border row of `C`.
    c_range: Vec<(usize, usize)>,
    /// Permuted right-hand side / solution.
    work: Vec<f64>,
    rcm: bool,
    candidate: bool,
}

/// Symmetrized adjacency (CSR) of the pattern's graph, diagonal excluded, each list
/// sorted and without duplicates.
fn symmetric_adjacency(pattern: &SparsityPattern) -> (Vec<usize>, Vec<usize>) {
    let n = pattern.n();
    let col_ptr = pattern.col_ptr();
    let row_idx = pattern.row_idx();
    let mut count = vec![0usize; n];
    for j in 0..n {
        for &i in &row_idx[col_ptr[j]..col_ptr[j + 1]] {
            if i != j {
                count[i] += 1;
                count[j] += 1;
            }
        }
    }
    let mut start = Vec::with_capacity(n + 1);
    start.push(0usize);
    for &c in &count {
        let last = start[start.len() - 1];
        start.push(last + c);
    }
    let mut adj = vec![0usize; start[n]];
    let mut next: Vec<usize> = start[..n].to_vec();
    for j in 0..n {
        for &i in &row_idx[col_ptr[j]..col_ptr[j + 1]] {
            if i != j {
                adj[next[i]] = j;
                next[i] += 1;
                adj[next[j]] = i;
                next[j] += 1;
            }
        }
    }
    let ptr = crate::sparse::sort_dedup_lists(&start, &mut adj);
    (ptr, adj)
}

/// Largest absolute value of a slice (0 for an empty one).
fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// `Σ a_i b_i` with four independent accumulators (vectorizable, short dependency chain).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 4];
    let mut ca = a.chunks_exact(4);
    let mut cb = b.chunks_exact(4);
    for (x, y) in (&mut ca).zip(&mut cb) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        tail += x * y;
    }
    (acc[0] + acc[2]) + (acc[1] + acc[3]) + tail
}

/// Entries of a triangular solve below this magnitude are set to zero. The columns of
/// `A⁻¹B` decay exponentially away from the contact element (a wire is a chain), so
/// without this they run into subnormal numbers, which cost ~100 cycles per operation on
/// x86 and made the factorization and the solve several times slower. `1e-250` is far
/// below any meaningful value of these systems (forces, displacements and stiffnesses in
/// SI units) and far above the subnormal range (`< 2.2e-308`); the perturbation is an
/// absolute `< 1e-250` per entry.
const FLUSH: f64 = 1e-250;

/// `[first, last + 1)` of the nonzero entries of `v` (`(0, 0)` if there are none).
fn nonzero_range(v: &[f64]) -> (usize, usize) {
    match v.iter().position(|&x| x != 0.0) {
        Some(lo) => {
            let hi = v.iter().rposition(|&x| x != 0.0).map_or(lo, |h| h + 1);
            (lo, hi)
        }
        None => (0, 0),
    }
}

/// [`solve_rows`] compiled for AVX where the CPU has it (wider registers for the same four
/// accumulators: no fused multiply-add, so the same bits as the baseline build), else the
/// baseline build.
fn solve_rows_dispatch(rows: &BandStorage, y: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU supports AVX (checked just above).
        unsafe { solve_rows_avx(rows, y) };
        return;
    }
    solve_rows(rows, y);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
fn solve_rows_avx(rows: &BandStorage, y: &mut [f64]) {
    solve_rows(rows, y);
}

/// The older part of a row's dot product in [`solve_rows`]. Short parts (a single wire's
/// band of 7: 6 entries) run as one chain, which the processor overlaps across rows; from 8
/// entries on (a catenary's band of 11: 10) with the four accumulators of [`dot`], which cut
/// the chain (EN 50318 nonlinear, band 24 then: 0.82 of the time of one chain; band 11 with
/// the bound at 12 instead of 8: 0.971, side by side; paper case unchanged).
#[inline(always)]
fn row_dot(a: &[f64], b: &[f64]) -> f64 {
    if a.len() >= 8 {
        dot(a, b)
    } else {
        let mut s = 0.0;
        for (x, y) in a.iter().zip(b) {
            s += x * y;
        }
        s
    }
}

/// Solves `L·D·Û y = y` in place with `rows`, the transpose of the factor: its upper
/// block is `L` by rows (`lrow`, row `i` holds `L(i, i−kl) … L(i, i−1)`, zero-padded), its
/// lower block `Û` by rows (`urow`, row `i` holds `Û(i, i+1) … Û(i, i+ku)`), its diagonal
/// the reciprocal pivots.
///
/// Row-oriented: each unknown is a short dot product with the `kl` (or `ku`) unknowns just
/// computed, minus the newest one, which is kept in a register. The dependency from one row
/// to the next is then a single multiply and subtract; the rest of the dot product can be
/// computed ahead by the processor.
#[inline(always)]
fn solve_rows(rows: &BandStorage, y: &mut [f64]) {
    let (kl, ku) = (rows.ku(), rows.kl());
    let (lrow, urow, dinv) = (rows.upper(), rows.lower(), rows.diag());
    let m = dinv.len().min(y.len());
    let y = &mut y[..m];
    // Forward: y_i −= Σ_k L(i, i−k) y_{i−k}.
    if kl > 0 {
        let head = kl.min(m);
        for i in 0..head {
            let row = &lrow[i * kl..(i + 1) * kl];
            let mut s = 0.0;
            for k in 1..=i {
                s += row[kl - k] * y[i - k];
            }
            y[i] -= s;
        }
        let mut prev = if head > 0 { y[head - 1] } else { 0.0 };
        for i in head..m {
            let row = &lrow[i * kl..(i + 1) * kl];
            let (rest, newest) = row.split_at(kl - 1);
            let s = row_dot(rest, &y[i - kl..i - 1]);
            let yi = (y[i] - s) - newest[0] * prev;
            y[i] = yi;
            prev = yi;
        }
    }
    // Back: x_i = y_i/d_i − Σ_k Û(i, i+k) x_{i+k}.
    if ku == 0 {
        for (v, &d) in y.iter_mut().zip(dinv) {
            *v *= d;
        }
        return;
    }
    let tail = ku.min(m);
    for i in (m - tail..m).rev() {
        let row = &urow[i * ku..(i + 1) * ku];
        let mut s = 0.0;
        for k in 1..m - i {
            s += row[k - 1] * y[i + k];
        }
        y[i] = y[i] * dinv[i] - s;
    }
    let mut next = if m > tail { y[m - tail] } else { 0.0 };
    for i in (0..m - tail).rev() {
        let row = &urow[i * ku..(i + 1) * ku];
        let (newest, rest) = row.split_at(1);
        let s = row_dot(rest, &y[i + 2..i + 1 + ku]);
        let xi = (y[i] * dinv[i] - s) - newest[0] * next;
        y[i] = xi;
        next = xi;
    }
}

impl BandedLu {
    /// Analyses `pattern` (border selection, RCM, bandwidth, value map; see the module
    /// documentation) and allocates every buffer. Returns `None` when the matrix is not of
    /// the bordered-band kind, or when the buffers cannot be allocated; the caller then
    /// uses a general sparse LU.
    pub fn analyze(pattern: &SparsityPattern) -> Option<Self> {
        Self::analyze_with(pattern, None)
    }

    /// [`BandedLu::analyze`] with a caller's ordering candidate of all `n` coordinates
    /// (`candidate[new] = old`; the border is taken out of it): it is kept when its band
    /// (`kl + ku`) is strictly narrower than the one of the natural or RCM order. A
    /// candidate that is not a permutation of `0..n` is ignored.
    pub fn analyze_with(pattern: &SparsityPattern, candidate: Option<&[usize]>) -> Option<Self> {
        let n = pattern.n();
        if n == 0 || u32::try_from(n).is_err() {
            return None;
        }
        let (ptr, adj) = symmetric_adjacency(pattern);
        let threshold = MIN_DENSE_DEGREE.max(n / 16);
        let border: Vec<usize> = (0..n)
            .filter(|&v| ptr[v + 1] - ptr[v] > threshold)
            .collect();
        let nb = border.len();
        if nb > MAX_BORDER {
            return None;
        }
        let m = n - nb;

        // Core numbering in natural order, and the core graph.
        let mut core_id = vec![usize::MAX; n];
        let mut core_vertices = Vec::with_capacity(m);
        for v in 0..n {
            if ptr[v + 1] - ptr[v] <= threshold {
                core_id[v] = core_vertices.len();
                core_vertices.push(v);
            }
        }
        let mut cptr = Vec::with_capacity(m + 1);
        cptr.push(0usize);
        let mut cadj = Vec::with_capacity(adj.len());
        for &v in &core_vertices {
            cadj.extend(
                adj[ptr[v]..ptr[v + 1]]
                    .iter()
                    .map(|&w| core_id[w])
                    .filter(|&c| c != usize::MAX),
            );
            cptr.push(cadj.len());
        }

        // RCM order versus natural order of the core: keep the narrower band.
        let (col_ptr, row_idx) = (pattern.col_ptr(), pattern.row_idx());
        let natural = half_bandwidths(col_ptr, row_idx, &core_id);
        let order = reverse_cuthill_mckee(&cptr, &cadj);
        let mut rcm_pos = vec![usize::MAX; n];
        for (new, &c) in order.iter().enumerate() {
            rcm_pos[core_vertices[c]] = new;
        }
        let by_rcm = half_bandwidths(col_ptr, row_idx, &rcm_pos);
        let rcm = prefer_rcm(natural, by_rcm);
        let ((mut kl, mut ku), mut pos) = if rcm {
            (by_rcm, rcm_pos)
        } else {
            (natural, core_id)
        };
        let mut by_candidate = false;
        if let Some(c) = candidate.filter(|c| inverse_permutation(c, n).is_some()) {
            let mut c_pos = vec![usize::MAX; n];
            let mut next = 0usize;
            for &v in c {
                // A core vertex (the border is the dense ones, as above).
                if ptr[v + 1] - ptr[v] <= threshold {
                    c_pos[v] = next;
                    next += 1;
                }
            }
            let (cl, cu) = half_bandwidths(col_ptr, row_idx, &c_pos);
            if cl + cu < kl + ku {
                (kl, ku, pos, by_candidate) = (cl, cu, c_pos, true);
            }
        }
        let rcm = rcm && !by_candidate;

        // Profitability.
        let ld = kl + ku + 1;
        let band_len = m.checked_mul(ld)?;
        if kl.max(ku) > MAX_BANDWIDTH || band_len > MAX_STORAGE_RATIO.checked_mul(pattern.nnz())? {
            return None;
        }
        let border_len = m.checked_mul(nb)?;
        let extra = border_len.checked_mul(2)?.checked_add(nb * nb)?;
        let band = BandStorage::new(m, kl, ku, extra)?;
        if u32::try_from(band.data().len()).is_err() {
            return None;
        }
        let rows = BandStorage::new(m, ku, kl, 0)?;

        // Full permutation: core, then border.
        for (k, &v) in border.iter().enumerate() {
            pos[v] = m + k;
        }
        let mut perm = vec![0usize; n];
        for (v, &p) in pos.iter().enumerate() {
            perm[p] = v;
        }

        // Value map.
        let off_b = band.extra_start();
        let off_c = off_b + border_len;
        let off_d = off_c + border_len;
        let mut map = Vec::new();
        map.try_reserve_exact(pattern.nnz()).ok()?;
        for j in 0..n {
            let jn = pos[j];
            for &i in &row_idx[col_ptr[j]..col_ptr[j + 1]] {
                let inew = pos[i];
                let slot = match (inew < m, jn < m) {
                    // Inside the band (checked by the bandwidths above).
                    (true, true) => band.slot(inew, jn)?,
                    (true, false) => off_b + (jn - m) * m + inew,
                    (false, true) => off_c + (inew - m) * m + jn,
                    (false, false) => off_d + (jn - m) * nb + (inew - m),
                };
                // Border rows/columns feed the dummy scale slot m. All fit in u32
                // (checked above: slot < band.data().len(), indices <= n).
                let si = inew.min(m);
                let sj = jn.min(m);
                map.push([slot as u32, si as u32, sj as u32]);
            }
        }

        Some(Self {
            n,
            m,
            nb,
            kl,
            ku,
            perm,
            map,
            band,
            rows,
            scale: zeros(m + 1)?,
            schur_piv: vec![0; nb],
            first_nz: vec![0; nb],
            x_range: vec![(0, 0); nb],
            c_range: vec![(0, 0); nb],
            work: zeros(n)?,
            rcm,
            candidate: by_candidate,
        })
    }

    /// Shape of the analysed matrix.
    pub fn info(&self) -> BandInfo {
        BandInfo {
            n: self.n,
            n_core: self.m,
            n_border: self.nb,
            lower: self.kl,
            upper: self.ku,
            rcm: self.rcm,
            candidate: self.candidate,
            storage: self.band.band_len() + self.band.extra().len(),
        }
    }

    /// Matrix dimension.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Numeric factorization of the matrix with the analysed pattern and `values` (in the
    /// pattern's order, all finite: the caller checks). No allocation.
    ///
    /// # Errors
    /// A [`BandFailure`] when the unpivoted factorization is not safe for these values
    /// (see the module documentation); the factors are then unusable.
    pub fn factorize(&mut self, values: &[f64]) -> Result<(), BandFailure> {
        if values.len() != self.map.len() {
            return Err(BandFailure::Dimension);
        }
        let (m, nb, kl, ku) = (self.m, self.nb, self.kl, self.ku);

        // Load: one pass over the values, no searching.
        self.band.data_mut().fill(0.0);
        self.scale.fill(0.0);
        {
            let store = self.band.data_mut();
            let scale = &mut self.scale[..];
            for (e, &v) in self.map.iter().zip(values) {
                store[e[0] as usize] = v;
                let a = v.abs();
                let si = &mut scale[e[1] as usize];
                if a > *si {
                    *si = a;
                }
                let sj = &mut scale[e[2] as usize];
                if a > *sj {
                    *sj = a;
                }
            }
        }

        // Band factorization A = L·D·Û without pivoting (right-looking, by columns). Step
        // k scales row k of U (the top entries of the next `ku` upper columns), subtracts
        // the rank-1 update from the rows k+1 ..= k+nl of each of those columns (the part
        // above their diagonal, the diagonal and the part below it, each contiguous), and
        // scales column k of L; the diagonal slot k then holds 1/d_k.
        let scale = &self.scale[..m];
        let a_max = max_abs(scale);
        let mut g_max = 0.0f64;
        let mut sum = 0.0f64;
        {
            let (diag, lower, upper, _) = self.band.parts_mut();
            for k in 0..m {
                let nl = kl.min(m - 1 - k);
                let nu = ku.min(m - 1 - k);
                let pivot = diag[k];
                if !pivot.is_finite() || pivot.abs() <= PIVOT_TOL * scale[k] {
                    return Err(BandFailure::SmallPivot {
                        index: self.perm[k],
                        pivot,
                        scale: scale[k],
                    });
                }
                let d = 1.0 / pivot;
                diag[k] = d;
                let (lower_k, lower_right) = lower.split_at_mut((k + 1) * kl);
                let lcol = &mut lower_k[k * kl..k * kl + nl];
                let mut g = pivot.abs();
                for &l in lcol.iter() {
                    g = g.max(l.abs());
                    sum += l.abs();
                }
                for jj in 1..=nu {
                    let c = k + jj;
                    let ucol = &mut upper[c * ku..(c + 1) * ku];
                    let off = ku - jj;
                    let u = ucol[off];
                    g = g.max(u.abs());
                    sum += u.abs();
                    if u != 0.0 {
                        let uh = u * d;
                        ucol[off] = uh;
                        // Rows k+1 ..= c−1 of column c (above its diagonal).
                        let n_up = (jj - 1).min(nl);
                        axpy_sub(&mut ucol[off + 1..off + 1 + n_up], uh, &lcol[..n_up]);
                        if nl >= jj {
                            // Row c (the diagonal) and rows c+1 ..= k+nl (below it).
                            diag[c] -= uh * lcol[jj - 1];
                            let lc = &mut lower_right[(jj - 1) * kl..(jj - 1) * kl + nl - jj];
                            axpy_sub(lc, uh, &lcol[jj..nl]);
                        }
                    }
                }
                for l in lcol.iter_mut() {
                    *l *= d;
                }
                g_max = g_max.max(g);
            }
        }
        if !sum.is_finite() || !g_max.is_finite() || g_max > MAX_GROWTH * a_max {
            return Err(BandFailure::Growth {
                growth: if a_max > 0.0 {
                    g_max / a_max
                } else {
                    f64::INFINITY
                },
            });
        }

        // The rows of the triangles for the solve (see `solve_rows`).
        self.band.transpose_into(&mut self.rows);

        let (factor, extra) = self.band.split_extra_mut();
        let (xb, rest) = extra.split_at_mut(m * nb);
        let (c, s) = rest.split_at_mut(m * nb);

        // Border: X = A⁻¹B, S = D − C·X, dense LU of S with partial pivoting.
        for b in 0..nb {
            let col = &mut xb[b * m..(b + 1) * m];
            let start = col.iter().position(|&v| v != 0.0).unwrap_or(m);
            self.first_nz[b] = start;
            if start < m {
                sweep_columns(factor, col, start, FLUSH);
            }
        }
        for b in 0..nb {
            self.x_range[b] = nonzero_range(&xb[b * m..(b + 1) * m]);
            self.c_range[b] = nonzero_range(&c[b * m..(b + 1) * m]);
        }
        for b in 0..nb {
            let xcol = &xb[b * m..(b + 1) * m];
            for a in 0..nb {
                s[b * nb + a] -= dot(&c[a * m..(a + 1) * m], xcol);
            }
        }
        let s_max = max_abs(s);
        for k in 0..nb {
            // Pivot: largest |S[i, k]|, i >= k.
            let mut p = k;
            let mut best = s[k * nb + k].abs();
            for i in k + 1..nb {
                let v = s[k * nb + i].abs();
                if v > best {
                    best = v;
                    p = i;
                }
            }
            self.schur_piv[k] = p;
            if !best.is_finite() || best <= f64::EPSILON * s_max {
                return Err(BandFailure::SingularBorder {
                    index: self.perm[m + k],
                });
            }
            if p != k {
                for j in 0..nb {
                    s.swap(j * nb + k, j * nb + p);
                }
            }
            let d = 1.0 / s[k * nb + k];
            for i in k + 1..nb {
                s[k * nb + i] *= d;
            }
            for j in k + 1..nb {
                let u = s[j * nb + k];
                if u != 0.0 {
                    for i in k + 1..nb {
                        s[j * nb + i] -= s[k * nb + i] * u;
                    }
                }
            }
        }
        Ok(())
    }

    /// Solves `A x = rhs` in place with the last successful factorization. `rhs` must have
    /// length `n` (otherwise nothing is done). No allocation.
    pub fn solve_in_place(&mut self, rhs: &mut [f64]) {
        if rhs.len() != self.n {
            return;
        }
        let (m, nb) = (self.m, self.nb);
        let w = &mut self.work[..];
        for (t, &p) in w.iter_mut().zip(&self.perm) {
            *t = rhs[p];
        }
        let extra = self.band.extra();
        let (x, rest) = extra.split_at(m * nb);
        let (c, s) = rest.split_at(m * nb);
        let (y, z) = w.split_at_mut(m);
        solve_rows_dispatch(&self.rows, y);
        if nb > 0 {
            for (a, za) in z.iter_mut().enumerate() {
                let (lo, hi) = self.c_range[a];
                *za -= dot(&c[a * m + lo..a * m + hi], &y[lo..hi]);
            }
            // z = S⁻¹ z with the pivoted dense LU.
            for k in 0..nb {
                z.swap(k, self.schur_piv[k]);
            }
            for k in 0..nb {
                let zk = z[k];
                for i in k + 1..nb {
                    z[i] -= s[k * nb + i] * zk;
                }
            }
            for k in (0..nb).rev() {
                z[k] /= s[k * nb + k];
                let zk = z[k];
                for i in 0..k {
                    z[i] -= s[k * nb + i] * zk;
                }
            }
            for (b, &zb) in z.iter().enumerate() {
                let (lo, hi) = self.x_range[b];
                if zb != 0.0 && lo < hi {
                    axpy_sub(&mut y[lo..hi], zb, &x[b * m + lo..b * m + hi]);
                }
            }
        }
        for (&t, &p) in w.iter().zip(&self.perm) {
            rhs[p] = t;
        }
    }
}

#[cfg(test)]
mod tests {
    //! The bordered band LU on its own (without `SparseLu` around it), against nalgebra's
    //! dense LU. It has one kernel set: portable Rust that the compiler vectorizes for the
    //! baseline target, no run-time dispatch, so these tests run the path of every CPU.
    use super::{BandFailure, BandedLu};
    use crate::sparse::SparsityPattern;
    use nalgebra::{DMatrix, DVector};

    use crate::band::test_rng::{rel_err, Rng};

    /// An unsymmetric, diagonally dominant band (`kl`, `ku`) of order `n − nb` plus `nb`
    /// border unknowns coupled to every core unknown, the border spread through the
    /// numbering so that the analysis has to find and move it. Pattern, values and dense
    /// copy.
    fn bordered(
        n: usize,
        nb: usize,
        kl: usize,
        ku: usize,
        seed: u64,
    ) -> (SparsityPattern, Vec<f64>, DMatrix<f64>) {
        let mut rng = Rng(seed);
        let m = n - nb;
        // Border unknowns spread through the numbering: every (m / nb)-th index.
        let border: Vec<usize> = (0..nb).map(|b| b * (n / nb.max(1)) + 1).collect();
        let core: Vec<usize> = (0..n).filter(|v| !border.contains(v)).collect();
        let mut a = DMatrix::<f64>::zeros(n, n);
        for i in 0..m {
            for j in i.saturating_sub(ku)..(i + kl + 1).min(m) {
                if i != j {
                    a[(core[j], core[i])] = rng.next();
                }
            }
        }
        for &b in &border {
            for &c in &core {
                a[(b, c)] = 0.1 * rng.next();
                a[(c, b)] = 0.1 * rng.next();
            }
            for &b2 in &border {
                a[(b, b2)] = 0.1 * rng.next();
            }
        }
        for i in 0..n {
            let off: f64 = (0..n).filter(|&j| j != i).map(|j| a[(i, j)].abs()).sum();
            a[(i, i)] = off + 1.0 + rng.next().abs();
        }
        let mut entries = Vec::new();
        for j in 0..n {
            for i in 0..n {
                if a[(i, j)] != 0.0 {
                    entries.push((i, j));
                }
            }
        }
        let pattern = SparsityPattern::from_entries(n, &entries).expect("valid pattern");
        let mut values = vec![0.0; pattern.nnz()];
        for &(i, j) in &entries {
            values[pattern.find(i, j).expect("entry")] = a[(i, j)];
        }
        (pattern, values, a)
    }

    /// Bands wider below than above, wider above than below, one-sided, and with and
    /// without a border (the step of the factorization splits each column update at the
    /// diagonal, and the split differs in each case): the analysis finds the border and
    /// the band, and the solution matches the dense LU to 1e-13 of its largest entry.
    #[test]
    fn bordered_band_lu_matches_the_dense_lu() {
        let n = 300;
        for (nb, kl, ku) in [
            (3, 4, 7),
            (2, 7, 4),
            (0, 5, 5),
            (1, 0, 6),
            (4, 6, 0),
            (0, 1, 1),
        ] {
            let (pattern, values, a) = bordered(n, nb, kl, ku, 11 + (7 * kl + ku) as u64);
            let mut lu = BandedLu::analyze(&pattern).expect("a bordered band");
            let info = lu.info();
            assert_eq!(info.n_border, nb, "({nb}, {kl}, {ku})");
            assert_eq!((info.lower, info.upper), (kl, ku), "({nb}, {kl}, {ku})");
            assert_eq!(
                info.storage,
                (n - nb) * (kl + ku + 1) + 2 * (n - nb) * nb + nb * nb
            );
            lu.factorize(&values).expect("diagonally dominant");
            let mut rng = Rng(5);
            let b: Vec<f64> = (0..n).map(|_| rng.next()).collect();
            let reference = a
                .clone()
                .lu()
                .solve(&DVector::from_column_slice(&b))
                .unwrap_or_else(|| DVector::zeros(n));
            let mut x = b.clone();
            lu.solve_in_place(&mut x);
            let err = rel_err(&x, reference.as_slice());
            assert!(err < 1e-13, "({nb}, {kl}, {ku}): {err}");
            // Refactorizing the same values gives the same bits.
            lu.factorize(&values).expect("again");
            let mut x2 = b.clone();
            lu.solve_in_place(&mut x2);
            assert_eq!(x, x2);
        }
    }

    /// A zero pivot is reported (the caller then uses the pivoting sparse LU), with the
    /// original index of its row.
    #[test]
    fn a_zero_pivot_is_refused() {
        let (pattern, mut values, _) = bordered(120, 1, 2, 2, 3);
        let mut lu = BandedLu::analyze(&pattern).expect("a bordered band");
        let d = pattern.find(0, 0).expect("diagonal");
        values[d] = 0.0;
        match lu.factorize(&values) {
            Err(BandFailure::SmallPivot { pivot, .. }) => assert_eq!(pivot, 0.0),
            other => panic!("expected a small pivot, got {other:?}"),
        }
        assert_eq!(lu.factorize(&values[1..]), Err(BandFailure::Dimension));
    }
}
