//! A symmetric banded `LDLᵀ` solver for the constant iteration matrix of the linearized mode
//! (`panto::linearized`),
//! with a reverse Cuthill–McKee ordering and the matrices of the step's mat-vec stored by
//! diagonals in the same ordering.
//!
//! Why not the general sparse LU: the iteration matrix of the linearized mode is symmetric
//! positive definite (mass, Kelvin–Voigt damping, the tangent stiffness at a static
//! equilibrium, springs and dampers), and after the reordering it is a band of half-width
//! about 8 (single wire) to 20 (catenary: droppers join messenger and contact wire at the
//! same x). A band solve is then two `axpy` sweeps of length `bw` per row with contiguous,
//! vectorizable loops and no index indirection, which is several times faster per
//! back-substitution than a general sparse triangular solve with permutations (the step's
//! budget is about 20 µs). Pivoting is not needed for a symmetric positive definite matrix;
//! a non-positive pivot or an unsymmetric matrix is reported as `None`, and the caller then
//! uses the general sparse LU.
//!
//! The ordering (`super::reverse_cuthill_mckee`, kept by `super::prefer_rcm`), the
//! half-bandwidths and the storage ([`BandStorage`], `kl = ku` = the half-bandwidth padded
//! to a multiple of 8) are those of the bordered band LU ([`super::lu`]): the lower block
//! holds `L` by columns, the upper block `Lᵀ` by columns (`L` by rows), the diagonal `1/D`;
//! the fixed-width sweeps read the two blocks as two contiguous streams, and the general
//! width uses the column sweeps shared with the LU (`super::sweep_columns`).

use super::{
    half_bandwidths, inverse_permutation, prefer_rcm, reverse_cuthill_mckee, sweep_columns,
    BandStorage,
};

/// Largest half-bandwidth for which the band solver is used.
const MAX_BW: usize = 64;

/// `LDLᵀ` of a symmetric positive definite band matrix in a bandwidth-reducing ordering.
pub struct BandLdl {
    n: usize,
    /// Half-bandwidth padded to a multiple of 8 (`kl = ku` of the storage).
    bw: usize,
    /// `perm[new] = old`; `None` for the identity.
    perm: Option<Vec<usize>>,
    /// The factor in the shared band layout ([`BandStorage`], `kl = ku = bw`): `L` by
    /// columns in the lower block (`lc[j·bw + k − 1] = L[j + k, j]`), `Lᵀ` by columns, that
    /// is `L` by rows, in the upper block (`lr[i·bw + bw − k] = L[i, i − k]`), `1/D` on the
    /// diagonal; zeros beyond the true half-bandwidth.
    f: BandStorage,
    /// Work vector in the band ordering, padded by `bw` on both sides.
    work: Vec<f64>,
    /// Use the portable kernels even where the CPU has AVX2 and FMA (set by the tests, so
    /// that the path of other CPUs and of padded bandwidths 40-64 runs in CI too).
    portable: bool,
}

impl BandLdl {
    /// Factorizes the symmetric matrix given as CSR (`row_ptr`, `col_idx`, `vals`), or
    /// returns `None` if it is not symmetric, not positive definite, or too wide a band.
    pub fn new(n: usize, row_ptr: &[usize], col_idx: &[usize], vals: &[f64]) -> Option<Self> {
        Self::with_candidate(n, row_ptr, col_idx, vals, None)
    }

    /// [`BandLdl::new`] with a caller's ordering candidate (`candidate[new] = old`, for
    /// example the coordinates by position along the line, `ancf::Model::dofs_by_position`).
    /// The narrowest of the natural order, reverse Cuthill–McKee and the candidate is kept
    /// (at equal width the earlier of the three); a candidate that is not a permutation of
    /// `0..n` is ignored.
    pub fn with_candidate(
        n: usize,
        row_ptr: &[usize],
        col_idx: &[usize],
        vals: &[f64],
        candidate: Option<&[usize]>,
    ) -> Option<Self> {
        let natural_bw = bandwidth(n, row_ptr, col_idx, None);
        // The ordering of both band solvers (reverse Cuthill–McKee with George–Liu start
        // vertices, kept only when it narrows the band); a diagonal entry is a self-loop,
        // which it skips.
        let p = reverse_cuthill_mckee(row_ptr, col_idx);
        let ip = inverse_permutation(&p, n)?;
        let rcm_bw = bandwidth(n, row_ptr, col_idx, Some(&ip));
        let (mut perm, mut iperm, mut bw) =
            if prefer_rcm((natural_bw, natural_bw), (rcm_bw, rcm_bw)) {
                (Some(p), Some(ip), rcm_bw)
            } else {
                (None, None, natural_bw)
            };
        if let Some(c) = candidate {
            if let Some(ic) = inverse_permutation(c, n) {
                let c_bw = bandwidth(n, row_ptr, col_idx, Some(&ic));
                if c_bw < bw {
                    (perm, iperm, bw) = (Some(c.to_vec()), Some(ic), c_bw);
                }
            }
        }
        if bw > MAX_BW {
            return None;
        }
        let map = |i: usize| iperm.as_ref().map_or(i, |ip| ip[i]);
        // The band padded to a multiple of 8 (fixed-length inner loops of the sweeps).
        let bp = bw.div_ceil(8).max(1) * 8;
        let mut f = BandStorage::new(n, bp, bp, 0)?;
        // The lower triangle, mirrored: A[i, j] (i ≥ j) in the slot of (j, i), so that the
        // upper block holds the rows of the lower triangle and the factorization below
        // runs along contiguous rows.
        let mut max_abs = 0.0_f64;
        for r in 0..n {
            for k in row_ptr[r]..row_ptr[r + 1] {
                let c = col_idx[k];
                let v = vals[k];
                max_abs = max_abs.max(v.abs());
                let (i, j) = (map(r), map(c));
                if i >= j {
                    let s = f.slot(j, i)?;
                    f.data_mut()[s] += v;
                }
            }
        }
        // Symmetry check: A[r, c] against A[c, r].
        for r in 0..n {
            for k in row_ptr[r]..row_ptr[r + 1] {
                let c = col_idx[k];
                if c <= r {
                    continue;
                }
                let lo = row_ptr[c];
                let hi = row_ptr[c + 1];
                let t = col_idx[lo..hi]
                    .binary_search(&r)
                    .map_or(0.0, |m| vals[lo + m]);
                if (vals[k] - t).abs() > 1e-12 * max_abs {
                    return None;
                }
            }
        }
        // Band LDLᵀ in place, row-oriented (dot products along the rows of L in the upper
        // block): row i of L at `upper[i·bp + bp − (i − j)] = L[i, j]`, `diag[j] = D[j]`.
        let (diag, lower, upper, _) = f.parts_mut();
        let at = |i: usize, j: usize| i * bp + bp - (i - j);
        for j in 0..n {
            for i in j..(j + bw + 1).min(n) {
                let mut s = if i == j { diag[j] } else { upper[at(i, j)] };
                let k0 = i.saturating_sub(bw);
                for k in k0..j {
                    s -= upper[at(i, k)] * upper[at(j, k)] * diag[k];
                }
                if i == j {
                    if !(s.is_finite() && s > 1e-14 * max_abs) {
                        return None;
                    }
                    diag[j] = s;
                } else {
                    upper[at(i, j)] = s / diag[j];
                }
            }
        }
        // The columns of L (the lower block) and 1/D.
        for i in 0..n {
            diag[i] = 1.0 / diag[i];
            for k in 1..=bw.min(i) {
                lower[(i - k) * bp + k - 1] = upper[at(i, i - k)];
            }
        }
        let work = super::zeros(n.checked_add(2 * bp)?)?;
        Some(Self {
            n,
            bw: bp,
            perm,
            f,
            work,
            portable: false,
        })
    }

    /// Half-bandwidth in the chosen ordering.
    pub fn bandwidth(&self) -> usize {
        self.bw
    }

    /// The ordering, `perm[new] = old` (`None`: natural).
    pub fn perm(&self) -> Option<&[usize]> {
        self.perm.as_deref()
    }

    /// Padding that [`BandLdl::solve_padded`] needs on both sides of the vector.
    pub fn padding(&self) -> usize {
        self.bw
    }

    /// From now on, solve with the portable kernels only (the path of CPUs without AVX2 and
    /// FMA).
    #[cfg(test)]
    fn force_portable(&mut self) {
        self.portable = true;
    }

    /// Solves in place on `z = [pad; b; pad]` with `pad = `[`BandLdl::padding`] entries on
    /// each side (their values are overwritten), without copies, if the ordering is natural
    /// and the band is one of the fixed widths; returns `false` (nothing done) otherwise.
    pub fn solve_padded(&mut self, z: &mut [f64]) -> bool {
        let n = self.n;
        if self.portable || self.perm.is_some() || self.bw != 8 || z.len() != n + 2 * self.bw {
            return false;
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("fma") && std::arch::is_x86_feature_detected!("avx2")
        {
            z[..8].iter_mut().for_each(|v| *v = 0.0);
            z[8 + n..].iter_mut().for_each(|v| *v = 0.0);
            // SAFETY: the CPU supports FMA and AVX2 (checked just above).
            unsafe { sweeps8_fma(n, self.f.lower(), self.f.upper(), self.f.diag(), z) };
            return true;
        }
        false
    }

    /// Solves `A x = b` for a right-hand side that is zero before index `start` (a column
    /// `A⁻¹e_j`), skipping the rows the solution does not reach: the forward sweep starts at
    /// `start` and both sweeps stop once the values have stayed below `1e-24` of their
    /// maximum for 32 rows (the columns decay geometrically along the wire; entries that
    /// small are below round-off of the solution and are trimmed by the caller anyway).
    /// Falls back to [`BandLdl::solve`] for a reordered or wider band.
    ///
    /// # Panics
    /// If `b.len()` is not the matrix's order (the linearized stepper's vectors always are).
    pub fn solve_local(&mut self, b: &mut [f64], start: usize) {
        let n = self.n;
        #[cfg(target_arch = "x86_64")]
        if !self.portable
            && self.perm.is_none()
            && self.bw == 8
            && b.len() == n
            && start < n
            && std::arch::is_x86_feature_detected!("fma")
            && std::arch::is_x86_feature_detected!("avx2")
        {
            self.work.iter_mut().for_each(|v| *v = 0.0);
            self.work[8..8 + n].copy_from_slice(b);
            // SAFETY: the CPU supports FMA and AVX2 (checked just above).
            unsafe {
                local_sweeps8_fma(
                    n,
                    self.f.lower(),
                    self.f.upper(),
                    self.f.diag(),
                    &mut self.work,
                    start,
                )
            };
            b.copy_from_slice(&self.work[8..8 + n]);
            return;
        }
        self.solve(b);
    }

    /// Solves `A x = b` in place (natural ordering of `b`).
    ///
    /// # Panics
    /// If `b.len()` is not the matrix's order.
    pub fn solve(&mut self, b: &mut [f64]) {
        match self.bw {
            8 => self.solve_fixed::<8>(b),
            16 => self.solve_fixed::<16>(b),
            24 => self.solve_fixed::<24>(b),
            32 => self.solve_fixed::<32>(b),
            _ => self.solve_any(b),
        }
    }

    fn solve_fixed<const B: usize>(&mut self, b: &mut [f64]) {
        let n = self.n;
        self.gather(b);
        #[cfg(target_arch = "x86_64")]
        if B == 8
            && !self.portable
            && std::arch::is_x86_feature_detected!("fma")
            && std::arch::is_x86_feature_detected!("avx2")
        {
            // SAFETY: the CPU supports FMA and AVX2 (checked just above).
            unsafe {
                sweeps8_fma(
                    n,
                    self.f.lower(),
                    self.f.upper(),
                    self.f.diag(),
                    &mut self.work,
                )
            };
            self.scatter(b);
            return;
        }
        #[cfg(target_arch = "x86_64")]
        if !self.portable && std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            unsafe {
                sweeps_avx2::<B>(
                    n,
                    self.f.lower(),
                    self.f.upper(),
                    self.f.diag(),
                    &mut self.work,
                )
            };
        } else {
            sweeps::<B>(
                n,
                self.f.lower(),
                self.f.upper(),
                self.f.diag(),
                &mut self.work,
            );
        }
        #[cfg(not(target_arch = "x86_64"))]
        sweeps::<B>(
            n,
            self.f.lower(),
            self.f.upper(),
            self.f.diag(),
            &mut self.work,
        );
        self.scatter(b);
    }

    fn gather(&mut self, b: &[f64]) {
        let (n, bw) = (self.n, self.bw);
        let z = &mut self.work;
        match &self.perm {
            Some(p) => {
                for (i, &o) in p.iter().enumerate() {
                    z[bw + i] = b[o];
                }
            }
            None => z[bw..bw + n].copy_from_slice(b),
        }
    }

    fn scatter(&self, b: &mut [f64]) {
        let (n, bw) = (self.n, self.bw);
        let z = &self.work;
        match &self.perm {
            Some(p) => {
                for (i, &o) in p.iter().enumerate() {
                    b[o] = z[bw + i];
                }
            }
            None => b.copy_from_slice(&z[bw..bw + n]),
        }
    }

    fn solve_any(&mut self, b: &mut [f64]) {
        let (n, bw) = (self.n, self.bw);
        let z = &mut self.work;
        match &self.perm {
            Some(p) => {
                for (i, &o) in p.iter().enumerate() {
                    z[bw + i] = b[o];
                }
            }
            None => z[bw..bw + n].copy_from_slice(b),
        }
        // The column-oriented sweeps shared with the bordered LU (its lower block is L by
        // columns, its upper block Lᵀ by columns), skipping nothing but exact zeros.
        sweep_columns(self.f.as_band_ref(), &mut z[bw..bw + n], 0, 0.0);
        match &self.perm {
            Some(p) => {
                for (i, &o) in p.iter().enumerate() {
                    b[o] = z[bw + i];
                }
            }
            None => b.copy_from_slice(&z[bw..bw + n]),
        }
    }
}

/// Half-bandwidth of a CSR pattern under an ordering (`iperm[old] = new`): the larger of
/// the shared `half_bandwidths`.
fn bandwidth(n: usize, row_ptr: &[usize], col_idx: &[usize], iperm: Option<&[usize]>) -> usize {
    let identity: Vec<usize>;
    let pos = match iperm {
        Some(ip) => ip,
        None => {
            identity = (0..n).collect();
            &identity
        }
    };
    let (below, above) = half_bandwidths(row_ptr, col_idx, pos);
    below.max(above)
}

/// `y = M·p + C·s` for two matrices stored by diagonals in a band ordering.
pub struct DiagPair {
    n: usize,
    bw: usize,
    /// The diagonals of `M` that are not all zero: `m[k·n + i] = M[i, i + m_off[k] − bw]`
    /// (zero outside the matrix); same for `C`. (The ANCF mass matrix couples only
    /// coordinates of the same direction, so half of its diagonals are empty.)
    m: Vec<f64>,
    m_off: Vec<usize>,
    c: Vec<f64>,
    c_off: Vec<usize>,
    /// The same diagonals (those of `M`, then those of `C`) interleaved by groups of
    /// [`GROUP`] rows: `blk[((g·nd + k)·GROUP + r)] = diagonal k at row g·GROUP + r`, so
    /// that one group's accumulators stay in registers while one contiguous stream of
    /// values passes (complete groups only; the last rows use `m`, `c`).
    blk: Vec<f64>,
    /// Index of `blk`'s first value (64-byte aligned).
    blk_start: usize,
    /// Offsets of `blk`'s diagonals (`m_off`, then `c_off`).
    off: Vec<usize>,
    perm: Option<Vec<usize>>,
    p: Vec<f64>,
    s: Vec<f64>,
    y: Vec<f64>,
    /// Use the portable loops even where the CPU has AVX2 (see [`BandLdl`]).
    portable: bool,
}

impl DiagPair {
    /// From CSR matrices (natural ordering) and the band ordering `perm[new] = old`.
    pub fn new(
        n: usize,
        row_ptr: &[usize],
        col_idx: &[usize],
        mc: &[[f64; 2]],
        perm: Option<&[usize]>,
    ) -> Self {
        let mut iperm: Vec<usize> = (0..n).collect();
        if let Some(p) = perm {
            for (new, &old) in p.iter().enumerate() {
                iperm[old] = new;
            }
        }
        let bw = bandwidth(n, row_ptr, col_idx, Some(&iperm));
        let nd = 2 * bw + 1;
        let mut m = vec![0.0; nd * n];
        let mut c = vec![0.0; nd * n];
        for r in 0..n {
            for k in row_ptr[r]..row_ptr[r + 1] {
                let (i, j) = (iperm[r], iperm[col_idx[k]]);
                let d = j + bw - i;
                m[d * n + i] += mc[k][0];
                c[d * n + i] += mc[k][1];
            }
        }
        let compact = |full: Vec<f64>| {
            let mut vals = Vec::new();
            let mut off = Vec::new();
            for d in 0..nd {
                let diag = &full[d * n..(d + 1) * n];
                if diag.iter().any(|&v| v != 0.0) {
                    vals.extend_from_slice(diag);
                    off.push(d);
                }
            }
            (vals, off)
        };
        let (m, m_off) = compact(m);
        let (c, c_off) = compact(c);
        let off: Vec<usize> = m_off.iter().chain(&c_off).copied().collect();
        let nd = off.len();
        let ng = n / GROUP;
        // Eight spare values, so that the groups can start on a 64-byte boundary (the
        // vector loads of the values then never straddle a cache line).
        let mut blk = vec![0.0; ng * nd * GROUP + 8];
        let blk_start = blk.as_ptr().align_offset(64).min(8);
        let blk_vals = &mut blk[blk_start..];
        for g in 0..ng {
            for k in 0..nd {
                let (vals, kk) = if k < m_off.len() {
                    (&m, k)
                } else {
                    (&c, k - m_off.len())
                };
                let src = &vals[kk * n + g * GROUP..kk * n + (g + 1) * GROUP];
                blk_vals[(g * nd + k) * GROUP..(g * nd + k + 1) * GROUP].copy_from_slice(src);
            }
        }
        Self {
            n,
            bw,
            m,
            m_off,
            c,
            c_off,
            blk,
            blk_start,
            off,
            perm: perm.map(<[usize]>::to_vec),
            p: vec![0.0; n + 2 * bw],
            s: vec![0.0; n + 2 * bw],
            y: vec![0.0; n],
            portable: false,
        }
    }

    /// From now on, multiply with the portable loops only.
    #[cfg(test)]
    fn force_portable(&mut self) {
        self.portable = true;
    }

    /// Padding of the vectors of [`DiagPair::apply_padded`] on each side.
    pub fn padding(&self) -> usize {
        self.bw
    }

    /// `out = M·p + C·s − f0` with `p`, `s` given padded (`padding` zeros on each side) in
    /// the natural ordering, without copies; returns `false` (nothing done) for a reordered
    /// band or mismatched lengths.
    pub fn apply_padded(&mut self, p: &[f64], s: &[f64], f0: &[f64], out: &mut [f64]) -> bool {
        let n = self.n;
        if self.perm.is_some()
            || p.len() != n + 2 * self.bw
            || s.len() != p.len()
            || f0.len() != n
            || out.len() != n
        {
            return false;
        }
        self.madd(p, s, Some(f0), out);
        true
    }

    /// `y = M·p + C·s (− f0)` on padded `p`, `s` of length `n + 2·bw` and `y` of length `n`
    /// (checked by the callers).
    fn madd(&self, p: &[f64], s: &[f64], f0: Option<&[f64]>, y: &mut [f64]) {
        let n = self.n;
        let (m, c) = (
            (&self.m[..], &self.m_off[..]),
            (&self.c[..], &self.c_off[..]),
        );
        #[cfg(target_arch = "x86_64")]
        if !self.portable && std::arch::is_x86_feature_detected!("avx2") {
            let done = n / GROUP * GROUP;
            // SAFETY: the CPU supports AVX2 (checked just above); the lengths are those the
            // kernel requires (`p`, `s`: `n + 2·bw` with every offset ≤ 2·bw; `blk` holds
            // the complete groups; `y`, `f0`: `n`).
            unsafe {
                diag_groups_avx2(
                    n,
                    self.m_off.len(),
                    &self.off,
                    &self.blk[self.blk_start..],
                    p,
                    s,
                    f0,
                    y,
                )
            };
            for (i, yi) in y.iter_mut().enumerate().take(n).skip(done) {
                *yi = diag_row(i, n, m, c, p, s) - f0.map_or(0.0, |f| f[i]);
            }
            return;
        }
        diag_madd(n, m, c, p, s, y);
        if let Some(f0) = f0 {
            for (v, f) in y.iter_mut().zip(f0) {
                *v -= f;
            }
        }
    }

    /// `out = M·p + C·s` (natural ordering).
    ///
    /// # Panics
    /// If `p`, `s` or `out` is not of the matrices' order.
    pub fn apply(&mut self, p: &[f64], s: &[f64], out: &mut [f64]) {
        let (n, bw) = (self.n, self.bw);
        match &self.perm {
            Some(pm) => {
                for (i, &o) in pm.iter().enumerate() {
                    self.p[bw + i] = p[o];
                    self.s[bw + i] = s[o];
                }
            }
            None => {
                self.p[bw..bw + n].copy_from_slice(p);
                self.s[bw..bw + n].copy_from_slice(s);
            }
        }
        let mut y = std::mem::take(&mut self.y);
        self.madd(&self.p, &self.s, None, &mut y);
        self.y = y;
        match &self.perm {
            Some(pm) => {
                for (i, &o) in pm.iter().enumerate() {
                    out[o] = self.y[i];
                }
            }
            None => out.copy_from_slice(&self.y),
        }
    }
}

/// `y = Σ_d M_d ∘ p_d + Σ_d C_d ∘ s_d` over the stored diagonals (plain loops the compiler
/// vectorizes; the portable version); `m = (values, offsets)`, likewise `c`.
fn diag_madd(
    n: usize,
    m: (&[f64], &[usize]),
    c: (&[f64], &[usize]),
    p: &[f64],
    s: &[f64],
    y: &mut [f64],
) {
    // Tiles of rows, so that the partial sums stay in L1 while all diagonals pass.
    const TILE: usize = 256;
    let mut lo = 0;
    while lo < n {
        let hi = (lo + TILE).min(n);
        let yt = &mut y[lo..hi];
        yt.iter_mut().for_each(|v| *v = 0.0);
        for ((vals, offs), x) in [(m.0, m.1, p), (c.0, c.1, s)].map(|(v, o, x)| ((v, o), x)) {
            for (k, &d) in offs.iter().enumerate() {
                // Column i + d − bw of row i sits at padded index i + d.
                let md = &vals[k * n + lo..k * n + hi];
                let xd = &x[lo + d..hi + d];
                for ((y, &mv), &xv) in yt.iter_mut().zip(md).zip(xd) {
                    *y += mv * xv;
                }
            }
        }
        lo = hi;
    }
}

/// Rows per group of [`DiagPair`]'s interleaved storage (four AVX2 vectors).
const GROUP: usize = 16;

/// Row `i` of `M·p + C·s` in the order of [`diag_madd`] (the rows after the last group).
fn diag_row(
    i: usize,
    n: usize,
    m: (&[f64], &[usize]),
    c: (&[f64], &[usize]),
    p: &[f64],
    s: &[f64],
) -> f64 {
    let mut acc = 0.0;
    for (k, &d) in m.1.iter().enumerate() {
        acc += m.0[k * n + i] * p[i + d];
    }
    for (k, &d) in c.1.iter().enumerate() {
        acc += c.0[k * n + i] * s[i + d];
    }
    acc
}

/// `y = M·p + C·s (− f0)` for the complete groups of [`GROUP`] rows: per group, four
/// accumulators in registers and one pass over the group's interleaved diagonals (`nm` of
/// `M` on `p`, then those of `C` on `s`), each row summed in the same order as
/// [`diag_madd`] (a product, then a sum: the same round-off).
///
/// # Safety
/// The CPU supports AVX2; `p.len() = s.len() ≥ n + max(off)`, `blk.len() ≥
/// (n / GROUP)·off.len()·GROUP`, `y.len() ≥ n`, and `f0.len() ≥ n` if given.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn diag_groups_avx2(
    n: usize,
    nm: usize,
    off: &[usize],
    blk: &[f64],
    p: &[f64],
    s: &[f64],
    f0: Option<&[f64]>,
    y: &mut [f64],
) {
    use std::arch::x86_64::{
        _mm256_add_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_setzero_pd, _mm256_storeu_pd,
        _mm256_sub_pd, _mm_prefetch, _MM_HINT_T0,
    };
    /// Prefetch distance in values (eight diagonals ahead).
    const PREFETCH: usize = 8 * GROUP;
    let nd = off.len();
    let ng = n / GROUP;
    debug_assert!(blk.len() >= ng * nd * GROUP && y.len() >= n && s.len() == p.len());
    debug_assert!(off.iter().all(|&d| n + d <= p.len()));
    let (m_off, c_off) = off.split_at(nm.min(nd));
    let (pp, sp, bp) = (p.as_ptr(), s.as_ptr(), blk.as_ptr());
    for g in 0..ng {
        let r0 = g * GROUP;
        let mut a = [_mm256_setzero_pd(); 4];
        // SAFETY (all loads): row r0 + 15 < n and offset d: index r0 + 15 + d < n + d ≤
        // len of p, s; the group's values end at (g + 1)·nd·GROUP ≤ blk.len().
        let mut v = unsafe { bp.add(g * nd * GROUP) };
        // One diagonal at offset `d` on the vector at `x` (a macro, not a closure, so that
        // it is compiled with the function's target features).
        macro_rules! diagonal {
            ($x:expr, $d:expr) => {
                for (j, aj) in a.iter_mut().enumerate() {
                    // SAFETY: see above.
                    let (mv, xv) = unsafe {
                        (
                            _mm256_loadu_pd(v.add(4 * j)),
                            _mm256_loadu_pd($x.add(r0 + $d + 4 * j)),
                        )
                    };
                    *aj = _mm256_add_pd(*aj, _mm256_mul_pd(mv, xv));
                }
                // The values of the next groups, into L1 ahead of use (a hint: `wrapping_add`
                // may point past the end, which a prefetch does not fault on).
                _mm_prefetch::<_MM_HINT_T0>(v.wrapping_add(PREFETCH).cast());
                _mm_prefetch::<_MM_HINT_T0>(v.wrapping_add(PREFETCH + 8).cast());
                // SAFETY: stays within the group's values (or one past their end).
                v = unsafe { v.add(GROUP) };
            };
        }
        for &d in m_off {
            diagonal!(pp, d);
        }
        for &d in c_off {
            diagonal!(sp, d);
        }
        for (j, aj) in a.iter().enumerate() {
            let i = r0 + 4 * j;
            // SAFETY: i + 3 < n ≤ y.len() (and ≤ f0.len()).
            unsafe {
                let r = match f0 {
                    Some(f) => _mm256_sub_pd(*aj, _mm256_loadu_pd(f.as_ptr().add(i))),
                    None => *aj,
                };
                _mm256_storeu_pd(y.as_mut_ptr().add(i), r);
            }
        }
    }
}

/// Forward and backward band sweeps with a fixed padded bandwidth `B` on `z` (padded by `B`
/// in front): `lc` and `lr` as in [`BandLdl`].
#[inline(always)]
fn sweeps<const B: usize>(n: usize, lc: &[f64], lr: &[f64], dinv: &[f64], z: &mut [f64]) {
    // Forward, row by row: z_i −= Σ_m L[i, i − B + m]·z_{i−B+m} (scalar loads of values
    // stored earlier, so that no vector load waits on a fresh store).
    for (i, row) in lr.chunks_exact(B).enumerate().take(n) {
        let win = &z[i..i + B];
        let mut acc = 0.0;
        for (&l, &v) in row.iter().zip(win) {
            acc += l * v;
        }
        z[B + i] -= acc;
    }
    for (zi, &d) in z[B..B + n].iter_mut().zip(dinv) {
        *zi *= d;
    }
    // Backward: x_j = z_j − Σ_k L[j + k, j]·x_{j+k}.
    for (j, col) in lc.chunks_exact(B).enumerate().take(n).rev() {
        let win = &z[B + j + 1..B + j + 1 + B];
        let mut acc = 0.0;
        for (&l, &v) in col.iter().rev().zip(win.iter().rev()) {
            acc += l * v;
        }
        z[B + j] -= acc;
    }
}

/// [`sweeps`] compiled for AVX2, chosen at run time.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn sweeps_avx2<const B: usize>(n: usize, lc: &[f64], lr: &[f64], dinv: &[f64], z: &mut [f64]) {
    sweeps::<B>(n, lc, lr, dinv, z);
}

/// [`sweeps`] for `B = 8` with the last eight values kept in registers and one fused
/// multiply-add chain per row in the order of the columns: the value computed `k` rows
/// earlier enters the chain `k` operations before its end, so the latency is one FMA per row
/// (instead of a store, a load, a product and a sum).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn sweeps8_fma(n: usize, lc: &[f64], lr: &[f64], dinv: &[f64], z: &mut [f64]) {
    const B: usize = 8;
    let (lr, lc, dinv, z) = (&lr[..n * B], &lc[..n * B], &dinv[..n], &mut z[B..B + n]);
    // One row of the forward sweep: `r` its entries, `zi` its value, `w0` (oldest) … `w7`
    // (newest) the window; the result replaces the oldest, so that the caller rotates the
    // names instead of moving the values (eight rows per pass of the unrolled loop).
    macro_rules! fwd {
        ($r:expr, $zi:expr, $d:expr, $w0:ident, $w1:ident, $w2:ident, $w3:ident,
         $w4:ident, $w5:ident, $w6:ident, $w7:ident) => {{
            let r = $r;
            let mut acc = *$zi;
            acc = (-r[0]).mul_add($w0, acc);
            acc = (-r[1]).mul_add($w1, acc);
            acc = (-r[2]).mul_add($w2, acc);
            acc = (-r[3]).mul_add($w3, acc);
            acc = (-r[4]).mul_add($w4, acc);
            acc = (-r[5]).mul_add($w5, acc);
            acc = (-r[6]).mul_add($w6, acc);
            acc = (-r[7]).mul_add($w7, acc);
            $w0 = acc;
            // The window keeps L⁻¹b; the vector gets D⁻¹L⁻¹b for the backward sweep.
            *$zi = acc * $d;
        }};
    }
    // Backward: `w7` = x_{j+1}, `w6` = x_{j+2}, …; c[k − 1] = L[j + k, j].
    macro_rules! bwd {
        ($c:expr, $zj:expr, $w0:ident, $w1:ident, $w2:ident, $w3:ident,
         $w4:ident, $w5:ident, $w6:ident, $w7:ident) => {{
            let c = $c;
            let mut acc = *$zj;
            acc = (-c[7]).mul_add($w0, acc);
            acc = (-c[6]).mul_add($w1, acc);
            acc = (-c[5]).mul_add($w2, acc);
            acc = (-c[4]).mul_add($w3, acc);
            acc = (-c[3]).mul_add($w4, acc);
            acc = (-c[2]).mul_add($w5, acc);
            acc = (-c[1]).mul_add($w6, acc);
            acc = (-c[0]).mul_add($w7, acc);
            $w0 = acc;
            *$zj = acc;
        }};
    }
    // Eight named locals (not an array, which the compiler would shift through memory).
    let (mut w0, mut w1, mut w2, mut w3, mut w4, mut w5, mut w6, mut w7) =
        (0.0_f64, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let rows = lr.chunks_exact(8 * B);
    let tail = rows.remainder();
    let zs = z.chunks_exact_mut(8);
    let ds = dinv.chunks_exact(8);
    let done = n / 8 * 8;
    for ((r, zc), d) in rows.zip(zs).zip(ds) {
        fwd!(&r[0..8], &mut zc[0], d[0], w0, w1, w2, w3, w4, w5, w6, w7);
        fwd!(&r[8..16], &mut zc[1], d[1], w1, w2, w3, w4, w5, w6, w7, w0);
        fwd!(&r[16..24], &mut zc[2], d[2], w2, w3, w4, w5, w6, w7, w0, w1);
        fwd!(&r[24..32], &mut zc[3], d[3], w3, w4, w5, w6, w7, w0, w1, w2);
        fwd!(&r[32..40], &mut zc[4], d[4], w4, w5, w6, w7, w0, w1, w2, w3);
        fwd!(&r[40..48], &mut zc[5], d[5], w5, w6, w7, w0, w1, w2, w3, w4);
        fwd!(&r[48..56], &mut zc[6], d[6], w6, w7, w0, w1, w2, w3, w4, w5);
        fwd!(&r[56..64], &mut zc[7], d[7], w7, w0, w1, w2, w3, w4, w5, w6);
    }
    for ((r, zi), &d) in tail.chunks_exact(B).zip(&mut z[done..]).zip(&dinv[done..]) {
        fwd!(r, zi, d, w0, w1, w2, w3, w4, w5, w6, w7);
        (w0, w1, w2, w3, w4, w5, w6, w7) = (w1, w2, w3, w4, w5, w6, w7, w0);
    }
    // Backward from the last row: the rows after the last complete group of eight first.
    let (mut w0, mut w1, mut w2, mut w3, mut w4, mut w5, mut w6, mut w7) =
        (0.0_f64, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let (z_head, z_tail) = z.split_at_mut(done);
    for (c, zj) in lc[done * B..].chunks_exact(B).zip(z_tail.iter_mut()).rev() {
        bwd!(c, zj, w0, w1, w2, w3, w4, w5, w6, w7);
        (w0, w1, w2, w3, w4, w5, w6, w7) = (w1, w2, w3, w4, w5, w6, w7, w0);
    }
    for (c, zc) in lc[..done * B]
        .chunks_exact(8 * B)
        .zip(z_head.chunks_exact_mut(8))
        .rev()
    {
        bwd!(&c[56..64], &mut zc[7], w0, w1, w2, w3, w4, w5, w6, w7);
        bwd!(&c[48..56], &mut zc[6], w1, w2, w3, w4, w5, w6, w7, w0);
        bwd!(&c[40..48], &mut zc[5], w2, w3, w4, w5, w6, w7, w0, w1);
        bwd!(&c[32..40], &mut zc[4], w3, w4, w5, w6, w7, w0, w1, w2);
        bwd!(&c[24..32], &mut zc[3], w4, w5, w6, w7, w0, w1, w2, w3);
        bwd!(&c[16..24], &mut zc[2], w5, w6, w7, w0, w1, w2, w3, w4);
        bwd!(&c[8..16], &mut zc[1], w6, w7, w0, w1, w2, w3, w4, w5);
        bwd!(&c[0..8], &mut zc[0], w7, w0, w1, w2, w3, w4, w5, w6);
    }
}

/// [`sweeps8_fma`] for a right-hand side that is zero before `start`, with early stops
/// (see [`BandLdl::solve_local`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn local_sweeps8_fma(n: usize, lc: &[f64], lr: &[f64], dinv: &[f64], z: &mut [f64], start: usize) {
    const B: usize = 8;
    const QUIET: usize = 32;
    const REL: f64 = 1e-24;
    let (mut w0, mut w1, mut w2, mut w3, mut w4, mut w5, mut w6, mut w7) =
        (0.0_f64, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut max = 0.0_f64;
    let mut quiet = 0;
    let mut hi = n;
    for i in start..n {
        let r = &lr[i * B..i * B + B];
        let mut acc = z[B + i];
        acc = (-r[0]).mul_add(w0, acc);
        acc = (-r[1]).mul_add(w1, acc);
        acc = (-r[2]).mul_add(w2, acc);
        acc = (-r[3]).mul_add(w3, acc);
        acc = (-r[4]).mul_add(w4, acc);
        acc = (-r[5]).mul_add(w5, acc);
        acc = (-r[6]).mul_add(w6, acc);
        acc = (-r[7]).mul_add(w7, acc);
        (w0, w1, w2, w3, w4, w5, w6, w7) = (w1, w2, w3, w4, w5, w6, w7, acc);
        z[B + i] = acc * dinv[i];
        max = max.max(acc.abs());
        quiet = if acc.abs() <= REL * max { quiet + 1 } else { 0 };
        if quiet >= QUIET {
            hi = i + 1;
            break;
        }
    }
    for v in &mut z[B + hi..B + n] {
        *v = 0.0;
    }
    let (mut w0, mut w1, mut w2, mut w3, mut w4, mut w5, mut w6, mut w7) =
        (0.0_f64, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut max = 0.0_f64;
    let mut quiet = 0;
    let mut lo = 0;
    for j in (0..hi).rev() {
        let c = &lc[j * B..j * B + B];
        let mut acc = z[B + j];
        acc = (-c[7]).mul_add(w0, acc);
        acc = (-c[6]).mul_add(w1, acc);
        acc = (-c[5]).mul_add(w2, acc);
        acc = (-c[4]).mul_add(w3, acc);
        acc = (-c[3]).mul_add(w4, acc);
        acc = (-c[2]).mul_add(w5, acc);
        acc = (-c[1]).mul_add(w6, acc);
        acc = (-c[0]).mul_add(w7, acc);
        (w0, w1, w2, w3, w4, w5, w6, w7) = (w1, w2, w3, w4, w5, w6, w7, acc);
        z[B + j] = acc;
        max = max.max(acc.abs());
        quiet = if j < start && acc.abs() <= REL * max {
            quiet + 1
        } else {
            0
        };
        if quiet >= QUIET {
            lo = j;
            break;
        }
    }
    for v in &mut z[B..B + lo] {
        *v = 0.0;
    }
}

#[cfg(test)]
mod tests {
    //! The band `LDLᵀ` and the diagonal mat-vec on their own, against dense references
    //! (nalgebra's LU and a plain double loop), on the detected kernels and on the portable
    //! ones forced (the path of CPUs without AVX2/FMA and of padded bandwidths 40-64).
    use super::{BandLdl, DiagPair};
    use nalgebra::{DMatrix, DVector};

    use crate::band::test_rng::{rel_err, Rng};

    /// A symmetric, strictly diagonally dominant (so positive definite) band matrix of
    /// half-bandwidth `hb`, as CSR with sorted columns, with its dense copy; `perm` renumbers
    /// the unknowns (`perm[new] = old`) so that the band is hidden in the natural ordering.
    fn spd_band(
        n: usize,
        hb: usize,
        seed: u64,
        perm: Option<&[usize]>,
    ) -> (Vec<usize>, Vec<usize>, Vec<f64>, DMatrix<f64>) {
        let mut rng = Rng(seed);
        let mut a = DMatrix::<f64>::zeros(n, n);
        for i in 0..n {
            for j in i + 1..(i + hb + 1).min(n) {
                let v = rng.next();
                a[(i, j)] = v;
                a[(j, i)] = v;
            }
        }
        for i in 0..n {
            let off: f64 = (0..n).filter(|&j| j != i).map(|j| a[(i, j)].abs()).sum();
            a[(i, i)] = off + 1.0 + rng.next().abs();
        }
        if let Some(p) = perm {
            a = DMatrix::from_fn(n, n, |i, j| a[(p[i], p[j])]);
        }
        let (mut row_ptr, mut col_idx, mut vals) = (vec![0], Vec::new(), Vec::new());
        for i in 0..n {
            for j in 0..n {
                if a[(i, j)] != 0.0 {
                    col_idx.push(j);
                    vals.push(a[(i, j)]);
                }
            }
            row_ptr.push(col_idx.len());
        }
        (row_ptr, col_idx, vals, a)
    }

    fn rhs(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = Rng(seed);
        (0..n).map(|_| rng.next()).collect()
    }

    fn dense_solve(a: &DMatrix<f64>, b: &[f64]) -> Vec<f64> {
        let x = a
            .clone()
            .lu()
            .solve(&DVector::from_column_slice(b))
            .unwrap_or_else(|| DVector::zeros(b.len()));
        x.as_slice().to_vec()
    }

    /// Every fixed width (8, 16, 24, 32 after padding to a multiple of 8) and the general
    /// kernel (40-64), on both kernel sets: the solution matches the dense LU to 1e-14 of
    /// its largest entry (measured up to 8.6e-16; these matrices are diagonally dominant,
    /// condition numbers below 10). The AVX2 kernels of widths 16-32 sum in the portable
    /// order and agree exactly; the FMA kernel of width 8 rounds each product-sum once
    /// instead of twice and differs by a few ulps (measured up to 2.8e-16 of the largest
    /// entry, bound 1e-15): the one place where linearized results depend on the CPU.
    #[test]
    fn ldlt_matches_the_dense_lu_on_both_kernel_sets() {
        let n = 300;
        for hb in [1, 3, 8, 11, 16, 20, 24, 29, 32, 40, 57, 64] {
            let (rp, ci, v, a) = spd_band(n, hb, 7 + hb as u64, None);
            let b = rhs(n, 99);
            let reference = dense_solve(&a, &b);
            let mut fast = BandLdl::new(n, &rp, &ci, &v).expect("SPD band within MAX_BW");
            assert_eq!(
                fast.bandwidth(),
                hb.div_ceil(8) * 8,
                "padded bandwidth, hb {hb}"
            );
            let mut portable = BandLdl::new(n, &rp, &ci, &v).expect("SPD band within MAX_BW");
            portable.force_portable();
            let (mut x1, mut x2) = (b.clone(), b.clone());
            fast.solve(&mut x1);
            portable.solve(&mut x2);
            assert!(
                rel_err(&x1, &reference) < 1e-14,
                "hb {hb}: {}",
                rel_err(&x1, &reference)
            );
            assert!(
                rel_err(&x2, &reference) < 1e-14,
                "hb {hb}: {}",
                rel_err(&x2, &reference)
            );
            if fast.bandwidth() == 8 {
                assert!(
                    rel_err(&x1, &x2) < 1e-15,
                    "hb {hb}: kernels {}",
                    rel_err(&x1, &x2)
                );
            } else {
                assert_eq!(
                    x1, x2,
                    "hb {hb}: AVX2 and portable sweeps sum in the same order"
                );
            }
        }
    }

    /// A band hidden by a random renumbering: the reverse Cuthill–McKee ordering finds a
    /// band again (half-width at most 3·hb; the hidden one is hb), and the solution in the
    /// caller's numbering matches the dense LU.
    #[test]
    fn rcm_recovers_a_hidden_band() {
        let (n, hb) = (240, 4);
        let mut perm: Vec<usize> = (0..n).collect();
        let mut rng = Rng(5);
        for i in (1..n).rev() {
            let j = ((rng.next() + 1.0) * 0.5 * (i + 1) as f64) as usize % (i + 1);
            perm.swap(i, j);
        }
        let (rp, ci, v, a) = spd_band(n, hb, 3, Some(&perm));
        let mut f = BandLdl::new(n, &rp, &ci, &v).expect("RCM brings the band under MAX_BW");
        let order = f
            .perm()
            .expect("the natural ordering is not a band")
            .to_vec();
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert_eq!(
            sorted,
            (0..n).collect::<Vec<_>>(),
            "RCM gives a permutation"
        );
        assert!(
            f.bandwidth() <= (3 * hb).div_ceil(8) * 8,
            "bandwidth {}",
            f.bandwidth()
        );
        let b = rhs(n, 11);
        let mut x = b.clone();
        f.solve(&mut x);
        assert!(rel_err(&x, &dense_solve(&a, &b)) < 1e-14);
    }

    /// The fast entry points of the linearized stepper give the plain solve's answer: the
    /// padded solve exactly (the same kernel), the local solve of a right-hand side that is
    /// zero before `start` to 1e-20 of the largest entry (it stops once the values have
    /// decayed below 1e-24 of their maximum); with the portable kernels forced, the padded
    /// solve declines (returns false) and the local one falls back to the plain solve.
    #[test]
    fn padded_and_local_solves_equal_the_plain_solve() {
        let n = 400;
        let (rp, ci, v, _) = spd_band(n, 8, 21, None);
        for portable in [false, true] {
            let mut f = BandLdl::new(n, &rp, &ci, &v).expect("SPD band");
            if portable {
                f.force_portable();
            }
            let b = rhs(n, 4);
            let mut plain = b.clone();
            f.solve(&mut plain);
            let pad = f.padding();
            let mut z = vec![7.0; n + 2 * pad];
            z[pad..pad + n].copy_from_slice(&b);
            let done = f.solve_padded(&mut z);
            let fast_kernels = cfg!(target_arch = "x86_64")
                && std::arch::is_x86_feature_detected!("fma")
                && std::arch::is_x86_feature_detected!("avx2");
            assert_eq!(done, fast_kernels && !portable);
            if done {
                assert_eq!(&z[pad..pad + n], &plain[..]);
            }
            let start = 150;
            let mut e = vec![0.0; n];
            e[start] = 1.0;
            let mut reference = e.clone();
            f.solve(&mut reference);
            let mut local = e.clone();
            f.solve_local(&mut local, start);
            assert!(
                rel_err(&local, &reference) < 1e-20,
                "{}",
                rel_err(&local, &reference)
            );
        }
    }

    /// What the band solver must refuse (the caller then uses the general sparse LU): an
    /// unsymmetric matrix, one that is not positive definite, and a band wider than 64.
    #[test]
    fn unsymmetric_indefinite_and_wide_matrices_are_refused() {
        let n = 50;
        let (rp, ci, mut v, _) = spd_band(n, 2, 1, None);
        v[1] += 0.5; // A[0, 1] ≠ A[1, 0]
        assert!(BandLdl::new(n, &rp, &ci, &v).is_none(), "unsymmetric");
        let (rp, ci, mut v, _) = spd_band(n, 2, 1, None);
        let d = (rp[10]..rp[11]).find(|&k| ci[k] == 10).unwrap_or(0);
        v[d] = -v[d]; // a negative diagonal entry: indefinite
        assert!(BandLdl::new(n, &rp, &ci, &v).is_none(), "indefinite");
        let (rp, ci, v, _) = spd_band(200, 65, 1, None);
        assert!(
            BandLdl::new(200, &rp, &ci, &v).is_none(),
            "half-bandwidth 65 > 64"
        );
    }

    /// `M·p + C·s` by diagonals (natural and reordered) against a dense double loop, on the
    /// AVX2 kernel and the portable loops; the two sum each row in the same order, so they
    /// agree exactly.
    #[test]
    fn diagonal_matvec_matches_the_dense_product_on_both_kernel_sets() {
        let n = 203; // 12 complete groups of 16 rows and 11 rows after them
        let (rp, ci, _, _) = spd_band(n, 6, 2, None);
        let mut rng = Rng(8);
        let mc: Vec<[f64; 2]> = (0..ci.len()).map(|_| [rng.next(), rng.next()]).collect();
        let (p, s) = (rhs(n, 31), rhs(n, 32));
        let mut reference = vec![0.0; n];
        for r in 0..n {
            for k in rp[r]..rp[r + 1] {
                reference[r] += mc[k][0] * p[ci[k]] + mc[k][1] * s[ci[k]];
            }
        }
        let reversed: Vec<usize> = (0..n).rev().collect();
        for perm in [None, Some(&reversed[..])] {
            let mut fast = DiagPair::new(n, &rp, &ci, &mc, perm);
            let mut portable = DiagPair::new(n, &rp, &ci, &mc, perm);
            portable.force_portable();
            let (mut y1, mut y2) = (vec![0.0; n], vec![0.0; n]);
            fast.apply(&p, &s, &mut y1);
            portable.apply(&p, &s, &mut y2);
            assert!(
                rel_err(&y1, &reference) < 1e-15,
                "{}",
                rel_err(&y1, &reference)
            );
            assert_eq!(y1, y2, "AVX2 and portable loops sum in the same order");
        }
    }
}
