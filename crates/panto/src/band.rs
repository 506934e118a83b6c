//! A symmetric banded `LDLᵀ` solver for the constant iteration matrix of the linearized mode,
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

/// Largest half-bandwidth for which the band solver is used.
const MAX_BW: usize = 64;

/// `LDLᵀ` of a symmetric positive definite band matrix in a bandwidth-reducing ordering.
pub(crate) struct BandLdl {
    n: usize,
    bw: usize,
    /// `perm[new] = old`; `None` for the identity.
    perm: Option<Vec<usize>>,
    /// Column storage of `L`: `lc[j·bw + k − 1] = L[j + k, j]`.
    lc: Vec<f64>,
    /// Row storage of `L`: `lr[i·bw + k − 1] = L[i, i − k]`.
    lr: Vec<f64>,
    dinv: Vec<f64>,
    /// Work vector in the band ordering, padded by `bw` on both sides.
    work: Vec<f64>,
}

/// Reverse Cuthill–McKee ordering of the graph of a structurally symmetric CSR pattern;
/// `perm[new] = old`.
pub(crate) fn rcm(n: usize, row_ptr: &[usize], col_idx: &[usize]) -> Vec<usize> {
    let degree: Vec<usize> = (0..n).map(|i| row_ptr[i + 1] - row_ptr[i]).collect();
    let mut visited = vec![false; n];
    let mut order = Vec::with_capacity(n);
    let mut nbrs = Vec::new();
    let bfs =
        |start: usize, visited: &mut Vec<bool>, order: &mut Vec<usize>, nbrs: &mut Vec<usize>| {
            let first = order.len();
            visited[start] = true;
            order.push(start);
            let mut head = first;
            while head < order.len() {
                let i = order[head];
                head += 1;
                nbrs.clear();
                for &c in &col_idx[row_ptr[i]..row_ptr[i + 1]] {
                    if !visited[c] {
                        visited[c] = true;
                        nbrs.push(c);
                    }
                }
                nbrs.sort_by_key(|&c| degree[c]);
                order.extend_from_slice(nbrs);
            }
            first
        };
    while order.len() < n {
        // Start of a component: a pseudo-peripheral node (end of a BFS from the
        // lowest-degree unvisited node).
        let Some(seed) = (0..n).filter(|&i| !visited[i]).min_by_key(|&i| degree[i]) else {
            break;
        };
        let mut trial = visited.clone();
        let mut tmp = Vec::new();
        bfs(seed, &mut trial, &mut tmp, &mut nbrs);
        let start = tmp.last().copied().unwrap_or(seed);
        bfs(start, &mut visited, &mut order, &mut nbrs);
    }
    order.reverse();
    order
}

impl BandLdl {
    /// Factorizes the symmetric matrix given as CSR (`row_ptr`, `col_idx`, `vals`), or
    /// returns `None` if it is not symmetric, not positive definite, or too wide a band.
    pub(crate) fn new(
        n: usize,
        row_ptr: &[usize],
        col_idx: &[usize],
        vals: &[f64],
    ) -> Option<Self> {
        let natural_bw = bandwidth(n, row_ptr, col_idx, None);
        let p = rcm(n, row_ptr, col_idx);
        let mut ip = vec![0usize; n];
        for (new, &old) in p.iter().enumerate() {
            ip[old] = new;
        }
        let rcm_bw = bandwidth(n, row_ptr, col_idx, Some(&ip));
        let (perm, iperm, bw) = if natural_bw <= rcm_bw {
            (None, None, natural_bw)
        } else {
            (Some(p), Some(ip), rcm_bw)
        };
        if bw > MAX_BW {
            return None;
        }
        let map = |i: usize| iperm.as_ref().map_or(i, |ip| ip[i]);
        // Dense lower band: ab[i·(bw+1) + (i − j)] = A[i, j] for 0 ≤ i − j ≤ bw.
        let w = bw + 1;
        let mut ab = vec![0.0; n * w];
        let mut max_abs = 0.0_f64;
        for r in 0..n {
            for k in row_ptr[r]..row_ptr[r + 1] {
                let c = col_idx[k];
                let v = vals[k];
                max_abs = max_abs.max(v.abs());
                let (i, j) = (map(r), map(c));
                if i >= j {
                    ab[i * w + (i - j)] += v;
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
        // Band LDLᵀ in place: ab[i·w + (i − j)] becomes L[i, j] (j < i) and D[i] (j = i).
        for j in 0..n {
            for i in j..(j + w).min(n) {
                let mut s = ab[i * w + (i - j)];
                let k0 = i.saturating_sub(bw);
                for k in k0..j {
                    s -= ab[i * w + (i - k)] * ab[j * w + (j - k)] * ab[k * w];
                }
                if i == j {
                    if !(s.is_finite() && s > 1e-14 * max_abs) {
                        return None;
                    }
                    ab[j * w] = s;
                } else {
                    ab[i * w + (i - j)] = s / ab[j * w];
                }
            }
        }
        // Solve storage with the band padded to a multiple of 8 (fixed-length inner loops).
        let bp = bw.div_ceil(8).max(1) * 8;
        let mut lc = vec![0.0; n * bp];
        let mut lr = vec![0.0; n * bp];
        let mut dinv = vec![0.0; n];
        for i in 0..n {
            dinv[i] = 1.0 / ab[i * w];
            for k in 1..=bw.min(i) {
                let l = ab[i * w + k];
                // lr[i·bp + bp − k] = L[i, i − k]: row i's entries in ascending column order.
                lr[i * bp + bp - k] = l;
                lc[(i - k) * bp + k - 1] = l;
            }
        }
        Some(Self {
            n,
            bw: bp,
            perm,
            lc,
            lr,
            dinv,
            work: vec![0.0; n + 2 * bp],
        })
    }

    /// Half-bandwidth in the chosen ordering.
    pub(crate) fn bandwidth(&self) -> usize {
        self.bw
    }

    /// The ordering, `perm[new] = old` (`None`: natural).
    pub(crate) fn perm(&self) -> Option<&[usize]> {
        self.perm.as_deref()
    }

    /// Padding that [`BandLdl::solve_padded`] needs on both sides of the vector.
    pub(crate) fn padding(&self) -> usize {
        self.bw
    }

    /// Solves in place on `z = [pad; b; pad]` with `pad = `[`BandLdl::padding`] entries on
    /// each side (their values are overwritten), without copies, if the ordering is natural
    /// and the band is one of the fixed widths; returns `false` (nothing done) otherwise.
    pub(crate) fn solve_padded(&mut self, z: &mut [f64]) -> bool {
        let n = self.n;
        if self.perm.is_some() || self.bw != 8 || z.len() != n + 2 * self.bw {
            return false;
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("fma") && std::arch::is_x86_feature_detected!("avx2")
        {
            z[..8].iter_mut().for_each(|v| *v = 0.0);
            z[8 + n..].iter_mut().for_each(|v| *v = 0.0);
            // SAFETY: the CPU supports FMA and AVX2 (checked just above).
            unsafe { sweeps8_fma(n, &self.lc, &self.lr, &self.dinv, z) };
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
    pub(crate) fn solve_local(&mut self, b: &mut [f64], start: usize) {
        let n = self.n;
        #[cfg(target_arch = "x86_64")]
        if self.perm.is_none()
            && self.bw == 8
            && b.len() == n
            && start < n
            && std::arch::is_x86_feature_detected!("fma")
            && std::arch::is_x86_feature_detected!("avx2")
        {
            self.work.iter_mut().for_each(|v| *v = 0.0);
            self.work[8..8 + n].copy_from_slice(b);
            // SAFETY: the CPU supports FMA and AVX2 (checked just above).
            unsafe { local_sweeps8_fma(n, &self.lc, &self.lr, &self.dinv, &mut self.work, start) };
            b.copy_from_slice(&self.work[8..8 + n]);
            return;
        }
        self.solve(b);
    }

    /// Solves `A x = b` in place (natural ordering of `b`).
    pub(crate) fn solve(&mut self, b: &mut [f64]) {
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
            && std::arch::is_x86_feature_detected!("fma")
            && std::arch::is_x86_feature_detected!("avx2")
        {
            // SAFETY: the CPU supports FMA and AVX2 (checked just above).
            unsafe { sweeps8_fma(n, &self.lc, &self.lr, &self.dinv, &mut self.work) };
            self.scatter(b);
            return;
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            unsafe { sweeps_avx2::<B>(n, &self.lc, &self.lr, &self.dinv, &mut self.work) };
        } else {
            sweeps::<B>(n, &self.lc, &self.lr, &self.dinv, &mut self.work);
        }
        #[cfg(not(target_arch = "x86_64"))]
        sweeps::<B>(n, &self.lc, &self.lr, &self.dinv, &mut self.work);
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
        // Forward: z_i −= L[i, j]·z_j, column by column.
        for j in 0..n {
            let zj = z[bw + j];
            if zj != 0.0 {
                let col = &self.lc[j * bw..(j + 1) * bw];
                let dst = &mut z[bw + j + 1..bw + j + 1 + bw];
                for (d, &l) in dst.iter_mut().zip(col) {
                    *d -= l * zj;
                }
            }
        }
        for (zi, &d) in z[bw..bw + n].iter_mut().zip(&self.dinv) {
            *zi *= d;
        }
        // Backward: z_j −= L[i, j]·x_i, row by row from the end; row[m] = L[i, i − bw + m].
        for i in (0..n).rev() {
            let xi = z[bw + i];
            let row = &self.lr[i * bw..(i + 1) * bw];
            for (d, &l) in z[i..i + bw].iter_mut().zip(row) {
                *d -= l * xi;
            }
        }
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

/// Half-bandwidth of a CSR pattern under an ordering (`iperm[old] = new`).
fn bandwidth(n: usize, row_ptr: &[usize], col_idx: &[usize], iperm: Option<&[usize]>) -> usize {
    let map = |i: usize| iperm.map_or(i, |ip| ip[i]);
    let mut bw = 0;
    for r in 0..n {
        for &c in &col_idx[row_ptr[r]..row_ptr[r + 1]] {
            bw = bw.max(map(r).abs_diff(map(c)));
        }
    }
    bw
}

/// `y = M·p + C·s` for two matrices stored by diagonals in a band ordering.
pub(crate) struct DiagPair {
    n: usize,
    bw: usize,
    /// The diagonals of `M` that are not all zero: `m[k·n + i] = M[i, i + m_off[k] − bw]`
    /// (zero outside the matrix); same for `C`. (The ANCF mass matrix couples only
    /// coordinates of the same direction, so half of its diagonals are empty.)
    m: Vec<f64>,
    m_off: Vec<usize>,
    c: Vec<f64>,
    c_off: Vec<usize>,
    perm: Option<Vec<usize>>,
    p: Vec<f64>,
    s: Vec<f64>,
    y: Vec<f64>,
}

impl DiagPair {
    /// From CSR matrices (natural ordering) and the band ordering `perm[new] = old`.
    pub(crate) fn new(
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
        Self {
            n,
            bw,
            m,
            m_off,
            c,
            c_off,
            perm: perm.map(<[usize]>::to_vec),
            p: vec![0.0; n + 2 * bw],
            s: vec![0.0; n + 2 * bw],
            y: vec![0.0; n],
        }
    }

    /// Padding of the vectors of [`DiagPair::apply_padded`] on each side.
    pub(crate) fn padding(&self) -> usize {
        self.bw
    }

    /// `out = M·p + C·s` with `p`, `s` given padded (`padding` zeros on each side) in the
    /// natural ordering, without copies; returns `false` (nothing done) for a reordered band.
    pub(crate) fn apply_padded(&mut self, p: &[f64], s: &[f64], out: &mut [f64]) -> bool {
        let n = self.n;
        if self.perm.is_some() || p.len() != n + 2 * self.bw || s.len() != p.len() {
            return false;
        }
        let (m, c) = (
            (&self.m[..], &self.m_off[..]),
            (&self.c[..], &self.c_off[..]),
        );
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            unsafe { diag_madd_avx2(n, m, c, p, s, out) };
            return true;
        }
        diag_madd(n, m, c, p, s, out);
        true
    }

    /// `out = M·p + C·s` (natural ordering).
    pub(crate) fn apply(&mut self, p: &[f64], s: &[f64], out: &mut [f64]) {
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
        let (m, c) = (
            (&self.m[..], &self.m_off[..]),
            (&self.c[..], &self.c_off[..]),
        );
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            unsafe { diag_madd_avx2(n, m, c, &self.p, &self.s, &mut self.y) };
        } else {
            diag_madd(n, m, c, &self.p, &self.s, &mut self.y);
        }
        #[cfg(not(target_arch = "x86_64"))]
        diag_madd(n, m, c, &self.p, &self.s, &mut self.y);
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
/// vectorizes); `m = (values, offsets)`, likewise `c`.
#[inline(always)]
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

/// [`diag_madd`] compiled for AVX2 (4-wide vectors), chosen at run time.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn diag_madd_avx2(
    n: usize,
    m: (&[f64], &[usize]),
    c: (&[f64], &[usize]),
    p: &[f64],
    s: &[f64],
    y: &mut [f64],
) {
    diag_madd(n, m, c, p, s, y);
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
    // Eight named locals (not an array, which the compiler would shift through memory).
    let (mut w0, mut w1, mut w2, mut w3, mut w4, mut w5, mut w6, mut w7) =
        (0.0_f64, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for (i, r) in lr.chunks_exact(B).enumerate().take(n) {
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
        // The window keeps L⁻¹b; the vector gets D⁻¹L⁻¹b for the backward sweep.
        z[B + i] = acc * dinv[i];
    }
    // Backward: w7 = x_{j+1}, w6 = x_{j+2}, …; c[k − 1] = L[j + k, j].
    let (mut w0, mut w1, mut w2, mut w3, mut w4, mut w5, mut w6, mut w7) =
        (0.0_f64, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for (j, c) in lc.chunks_exact(B).enumerate().take(n).rev() {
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
