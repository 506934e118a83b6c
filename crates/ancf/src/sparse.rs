//! Sparse linear algebra for the iteration matrices of the implicit solvers.
//!
//! # What this module provides
//!
//! * [`SparsityPattern`] — the compressed-sparse-column (CSC) pattern of a square
//!   matrix, built once from the assembly's list of `(row, col)` couplings. Row
//!   indices are sorted within each column and the diagonal is always present, so
//!   assembly code can look up the slot of an entry with [`SparsityPattern::find`]
//!   once and afterwards write values straight into a flat `values` array.
//! * [`SparseLu`] — the LU factorization of the iteration matrices, designed for the
//!   Newton loop: the pattern is fixed, each iteration writes new values in place and
//!   calls [`SparseLu::factorize`], then [`SparseLu::solve_in_place`]. It has two paths:
//!   a **bordered banded LU** ([`crate::banded`]) for the matrices of this crate, and
//!   **faer's simplicial sparse LU with partial pivoting** for everything else and as a
//!   fallback. [`SparseLu::kind`] tells which one holds the current factorization.
//! * [`spmv`] — `y = A x` for a pattern and its values (used by the tests' residual checks).
//!
//! # Why a bordered band
//!
//! The iteration matrices are a band (half-bandwidth 7 for one wire with its natural
//! node ordering; about 20 for a catenary after reverse Cuthill–McKee interleaves
//! messenger and contact wire) plus a few dense rows/columns: the "arrow" of each
//! pantograph DOF coupled to every contact-wire coordinate. faer's general sparse LU
//! handles this correctly but its per-entry bookkeeping dominates at these sizes; on the
//! paper case (n = 1607, 3 pantograph DOFs) the profile showed ≈ 38 µs per solve (13.5 % of
//! the run time) and 0.3–0.5 ms per numeric factorization. The band path factorizes the
//! band without pivoting in LAPACK-style storage and eliminates the border with a Schur
//! complement; see [`crate::banded`] for the algorithm, the thresholds and why they are
//! safe. Measured with `cargo bench -p pantors-bench --bench ancf_core -- lu_band_vs_faer` on the
//! paper-case coupled pattern (n = 1607, band 7/7, 3 border DOFs; 2-core VM whose speed
//! varies by up to 2x): band factorization 0.16–0.18 ms, solve 14–15 µs (by rows, the
//! newest unknown in a register, border products over the nonzero ranges of `C` and
//! `A⁻¹B`); faer on the same values 8–9 ms and 245–270 µs (faer's COLAMD order gives 350 k
//! factor entries for this benchmark's values; in the simulator's own profile faer needed
//! 0.3–0.5 ms and 38 µs). Flushing values below `1e-250` in the triangular solves of the
//! factorization (the columns of `A⁻¹B` decay into subnormals along the wire) was worth a
//! factor 1.6 there.
//!
//! # What is computed once and what is reused
//!
//! [`SparseLu::new`] performs one analysis: the band analysis (border selection, RCM
//! ordering, bandwidth, value-to-slot map; all buffers allocated) if the pattern is of the
//! bordered-band kind, otherwise faer's symbolic analysis — the fill-reducing COLAMD
//! column ordering (`faer::sparse::linalg::lu::factorize_symbolic_lu`, which also builds
//! the column elimination tree and column counts) plus its scratch buffers.
//!
//! [`SparseLu::factorize`] only runs a numeric factorization. On the band path it fails
//! over to faer when the unpivoted elimination is not safe for the values (a pivot below
//! `1e-10` times the largest entry of its row/column, element growth above `1e6`,
//! non-finite factors, or a singular Schur complement): this happens for indefinite
//! matrices (e.g. a stiffness matrix alone during a static Newton solve) or singular ones,
//! never for the mass-dominated dynamic matrices. faer's symbolic analysis is then run
//! once, on first need, kept for later fallbacks, and counted in
//! [`LuStats::symbolic_analyses`]; [`LuStats::band_fallbacks`] counts the fallbacks. Every
//! factorization tries the band path first, because the fallback is usually transient.
//!
//! On faer's path, because partial pivoting chooses rows from the values, the exact
//! nonzero structure of `L` and `U` is discovered column by column during the numeric
//! phase (a depth-first reach, linear in the flop count); that is intrinsic to pivoted
//! sparse LU and is not a repeated symbolic analysis.
//!
//! # Why LU and not Cholesky
//!
//! The pattern is structurally symmetric, but the values need not be. In the iteration
//! matrix `c_a·M + c_k·∂f/∂q + c_v·∂f/∂v` ([`crate::system`]) the Kelvin–Voigt rate terms
//! of the elements' tangent stiffness are unsymmetric while the wire moves (material
//! damping, [`CableElement::internal_force_jacobian`]); in the coupled pantograph system
//! of the `panto` crate so are the contact Jacobian `G·Wᵀ` (through the contact damper's
//! convective term) and the slope of a controller that feeds back a measured signal.
//! A static Newton solve factorizes the stiffness alone, which can be indefinite. The other
//! damping terms are symmetric: the wires' Rayleigh damping `α·M + β·K₀`
//! ([`Model::set_rayleigh_damping`]), the vertical dampers of the links and the air drag;
//! nothing in the crate models friction. Cholesky (`LLᵀ`/`LDLᵀ`) would silently use one
//! triangle only, so an LU is used (unpivoted in the band with the safety checks above,
//! the border and the fallback with partial pivoting).
//!
//! [`CableElement::internal_force_jacobian`]: crate::element::CableElement::internal_force_jacobian
//! [`Model::set_rayleigh_damping`]: crate::Model::set_rayleigh_damping
//!
//! # Why faer's simplicial kernel
//!
//! On the banded-plus-arrow structure faer's supernodal kernel is far slower than its
//! simplicial one (measured for n = 1600: simplicial ≈ 1 ms per factorization,
//! supernodal ≈ 54 ms; for n = 20 000 the supernodal kernel did not finish in minutes),
//! so the simplicial kernel is forced. It also exposes `U`, which is needed to check the
//! pivots: faer's simplicial LU reports only *structural* singularity and would
//! otherwise divide by a zero pivot.
//!
//! # Allocation
//!
//! * The band path allocates nothing in [`SparseLu::factorize`] and
//!   [`SparseLu::solve_in_place`]: all its buffers are allocated by [`SparseLu::new`].
//! * On faer's path [`SparseLu::solve_in_place`] does not allocate, and
//!   [`SparseLu::factorize`] uses only the preallocated scratch buffer, except for the
//!   storage of the `L` and `U` factors themselves, which lives in private `Vec`s inside
//!   faer's `SimplicialLu` that cannot be reserved in advance: the first factorization
//!   allocates them, later factorizations reuse them and only grow them if pivoting
//!   produces more fill than in any earlier factorization (the vectors never shrink). The
//!   first fallback from the band path also allocates faer's analysis. In the Newton loop
//!   on a fixed pattern this means no allocation after the first factorization (checked by
//!   the tests with a counting allocator).
//!
//! # Errors
//!
//! Numerical failures are reported as [`AncfError::SingularMatrix`] with
//! `time = NaN` and `step = 0`; the caller fills in the time and the step index.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::perm::PermRef;
use faer::sparse::linalg::lu::simplicial::{self, SimplicialLu};
use faer::sparse::linalg::lu::{factorize_symbolic_lu, LuSymbolicParams, SymbolicLu};
use faer::sparse::linalg::{LuError, SupernodalThreshold};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, MatMut, Par};

use crate::banded::{BandInfo, BandedLu};
use crate::error::{try_filled, try_with_capacity, AncfError, Result};

/// faer's error as ours: out of memory is [`AncfError::OutOfMemory`] (never a singular
/// matrix), anything else a [`AncfError::SingularMatrix`] with `context`.
fn faer_error(err: faer::sparse::FaerError, what: &str, bytes: usize) -> AncfError {
    match err {
        faer::sparse::FaerError::OutOfMemory => AncfError::OutOfMemory {
            what: what.to_string(),
            bytes,
        },
        other => singular(format!("{what} failed: {other:?}")),
    }
}

/// Builds a [`AncfError::SingularMatrix`] whose time and step the caller fills in.
fn singular(detail: String) -> AncfError {
    AncfError::SingularMatrix {
        time: f64::NAN,
        step: 0,
        detail,
    }
}

/// CSC pattern of a square matrix; row indices sorted within each column; diagonal
/// always present.
///
/// The values of a matrix with this pattern are stored in a flat `&[f64]` of length
/// [`nnz`](Self::nnz), column by column, in the order of [`row_idx`](Self::row_idx).
#[derive(Clone, Debug)]
pub struct SparsityPattern {
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
}

impl SparsityPattern {
    /// Builds the pattern of an `n × n` matrix from `(row, col)` pairs.
    ///
    /// Duplicates are merged, the diagonal `(i, i)` is added for every `i`, and the
    /// row indices of each column are sorted.
    ///
    /// # Errors
    /// [`AncfError::InvalidParameter`] if `n == 0` or if an entry has a row or column
    /// index `>= n`.
    pub fn from_entries(n: usize, entries: &[(usize, usize)]) -> Result<Self> {
        if n == 0 {
            return Err(AncfError::invalid(
                "pattern.n",
                n,
                "a matrix dimension >= 1",
            ));
        }
        if let Some(&(r, c)) = entries.iter().find(|&&(r, c)| r >= n || c >= n) {
            return Err(AncfError::invalid(
                "pattern.entry",
                format!("({r}, {c})"),
                &format!("row and column indices < n = {n}"),
            ));
        }

        // Counting sort by column: one slot per entry plus one for the diagonal.
        let what = "the sparsity pattern";
        let mut counts = try_filled(n, 1usize, what)?;
        for &(_, c) in entries {
            counts[c] += 1;
        }
        let mut start = try_with_capacity(n + 1, what)?;
        start.push(0usize);
        let mut total = 0usize;
        for &k in &counts {
            total += k;
            start.push(total);
        }
        let mut rows = try_filled(total, 0usize, what)?;
        let mut next: Vec<usize> = try_with_capacity(n, what)?;
        next.extend_from_slice(&start[..n]);
        for (j, slot) in next.iter_mut().enumerate() {
            rows[*slot] = j;
            *slot += 1;
        }
        for &(r, c) in entries {
            rows[next[c]] = r;
            next[c] += 1;
        }

        let col_ptr = sort_dedup_lists(&start, &mut rows);
        rows.shrink_to_fit();

        Ok(Self {
            n,
            col_ptr,
            row_idx: rows,
        })
    }

    /// Dimension of the (square) matrix.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Number of stored entries, i.e. the length of a values array.
    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    /// Column pointers, length `n + 1`: column `j` occupies
    /// `col_ptr[j]..col_ptr[j + 1]` of [`row_idx`](Self::row_idx) and of the values.
    pub fn col_ptr(&self) -> &[usize] {
        &self.col_ptr
    }

    /// Row index of every stored entry, sorted within each column.
    pub fn row_idx(&self) -> &[usize] {
        &self.row_idx
    }

    /// Position of entry `(row, col)` in the values array, or `None` if the entry is
    /// not in the pattern (or out of range). Binary search within the column.
    pub fn find(&self, row: usize, col: usize) -> Option<usize> {
        if row >= self.n || col >= self.n {
            return None;
        }
        let lo = self.col_ptr[col];
        let hi = self.col_ptr[col + 1];
        self.row_idx[lo..hi]
            .binary_search(&row)
            .ok()
            .map(|k| lo + k)
    }
}

/// Sorts and deduplicates each list `items[start[k]..start[k + 1]]`, compacts them in place
/// (`items` is truncated) and returns the new list boundaries (length `start.len()`).
pub(crate) fn sort_dedup_lists(start: &[usize], items: &mut Vec<usize>) -> Vec<usize> {
    let mut ptr = Vec::with_capacity(start.len());
    ptr.push(0usize);
    let mut write = 0usize;
    for w in start.windows(2) {
        let (lo, hi) = (w[0], w[1]);
        items[lo..hi].sort_unstable();
        let mut last = usize::MAX;
        for read in lo..hi {
            let v = items[read];
            if v != last {
                items[write] = v;
                write += 1;
                last = v;
            }
        }
        ptr.push(write);
    }
    items.truncate(write);
    ptr
}

/// Counters of the work done by a [`SparseLu`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LuStats {
    /// Symbolic analyses: 1 for the analysis in [`SparseLu::new`] (band analysis or faer's
    /// COLAMD ordering), plus 1 if faer's analysis had to be run later for a fallback.
    pub symbolic_analyses: usize,
    /// Successful numeric factorizations (either path).
    pub numeric_factorizations: usize,
    /// Successful solves.
    pub solves: usize,
    /// Factorizations where the band path rejected the values (small pivot, growth,
    /// singular border) and faer's pivoting LU was used instead.
    pub band_fallbacks: usize,
}

/// Which factorization a [`SparseLu`] uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LuKind {
    /// The bordered banded LU of [`crate::banded`] (no pivoting in the band).
    Banded,
    /// faer's simplicial sparse LU with partial pivoting.
    Faer,
}

/// faer's simplicial LU with partial pivoting on a fixed pattern.
struct FaerLu {
    /// Symbolic analysis: the fill-reducing column permutation.
    symbolic: SymbolicLu<usize>,
    /// Numeric factors of the last factorization.
    lu: SimplicialLu<usize, f64>,
    row_perm_fwd: Vec<usize>,
    row_perm_inv: Vec<usize>,
    /// Scratch for both the numeric factorization and the solve.
    mem: MemBuffer,
}

impl FaerLu {
    fn new(a: &SymbolicSparseColMat<usize>) -> Result<Self> {
        let n = a.nrows();
        // faer's COLAMD calls a row or column dense when its degree exceeds
        // max(16, knob·n) (not knob·√n as its doc comment says); with the default knob 0.5 the
        // pantograph's coupling rows/columns of a catenary (degree just under n/2) were not
        // treated as dense, were ordered early and filled the factors densely (3.8 M entries
        // instead of 0.25 M, 1.3 s per factorization). A knob of 0.05 orders such coupling
        // rows and columns last; a wire column has fewer than 40 entries.
        let params = LuSymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SIMPLICIAL,
            colamd_params: faer::sparse::linalg::colamd::Control {
                dense_row: 0.05,
                dense_col: 0.05,
                aggressive: true,
            },
            ..Default::default()
        };
        let symbolic = factorize_symbolic_lu(a.as_ref(), params).map_err(|e| {
            faer_error(
                e,
                "the symbolic sparse LU analysis",
                a.row_idx().len().saturating_mul(16),
            )
        })?;

        let req = StackReq::any_of(&[
            simplicial::factorize_simplicial_numeric_lu_scratch::<usize, f64>(n, n),
            simplicial::solve_in_place_scratch::<usize, f64>(n, 1, Par::Seq),
        ]);
        let mem = MemBuffer::try_new(req).map_err(|_| AncfError::OutOfMemory {
            what: "the sparse LU scratch buffer".to_string(),
            bytes: req.unaligned_bytes_required(),
        })?;
        Ok(Self {
            symbolic,
            lu: SimplicialLu::new(),
            row_perm_fwd: vec![0; n],
            row_perm_inv: vec![0; n],
            mem,
        })
    }

    fn factor_nnz(&self) -> usize {
        self.lu.l_factor_unsorted().row_idx().len() + self.lu.u_factor_unsorted().row_idx().len()
    }

    fn factorize(&mut self, a: &SymbolicSparseColMat<usize>, values: &[f64]) -> Result<()> {
        let a = SparseColMatRef::new(a.as_ref(), values);
        let col_perm = self.symbolic.col_perm();
        simplicial::factorize_simplicial_numeric_lu(
            &mut self.row_perm_fwd,
            &mut self.row_perm_inv,
            &mut self.lu,
            a,
            col_perm,
            MemStack::new(&mut self.mem),
        )
        .map_err(|e| match e {
            LuError::SymbolicSingular { index } => singular(format!(
                "structurally singular: no pivot for column {} (elimination step {index})",
                col_perm.arrays().0[index]
            )),
            LuError::Generic(err) => faer_error(
                err,
                "the numeric sparse LU factorization",
                a.row_idx().len().saturating_mul(16),
            ),
        })?;
        self.check_pivots(col_perm.arrays().0)
    }

    /// Checks every pivot `U[j, j]` against the largest entry of column `j` of `U`.
    /// With partial pivoting `|L| <= 1`, so finite, well-sized pivots and a finite
    /// `U` mean finite factors.
    fn check_pivots(&self, col_perm_fwd: &[usize]) -> Result<()> {
        let u = self.lu.u_factor_unsorted();
        let col_ptr = u.symbolic().col_ptr();
        let rows = u.symbolic().row_idx();
        let vals = u.val();
        for j in 0..col_ptr.len() - 1 {
            let mut pivot = 0.0f64;
            let mut col_max = 0.0f64;
            let mut finite = true;
            for p in col_ptr[j]..col_ptr[j + 1] {
                let v = vals[p];
                finite &= v.is_finite();
                col_max = col_max.max(v.abs());
                if rows[p] == j {
                    pivot = v;
                }
            }
            let original_col = col_perm_fwd[j];
            if !finite || !pivot.is_finite() {
                return Err(singular(format!(
                    "non-finite LU factor in column {original_col} (elimination step {j})"
                )));
            }
            if pivot == 0.0 || pivot.abs() <= f64::EPSILON * col_max {
                return Err(singular(format!(
                    "zero pivot {pivot:e} for column {original_col} (elimination step {j}, \
                     largest entry of the U column {col_max:e})"
                )));
            }
        }
        Ok(())
    }

    fn solve_in_place(&mut self, rhs: &mut [f64]) {
        let n = rhs.len();
        let row_perm = PermRef::new_checked(&self.row_perm_fwd, &self.row_perm_inv, n);
        let col_perm = self.symbolic.col_perm();
        self.lu.solve_in_place_with_conj(
            row_perm,
            col_perm,
            Conj::No,
            MatMut::from_column_major_slice_mut(rhs, n, 1),
            Par::Seq,
            MemStack::new(&mut self.mem),
        );
    }
}

/// Sparse LU factorization of the iteration matrices: a bordered banded LU when the
/// pattern allows it, faer's pivoting sparse LU otherwise or as a fallback; the analysis
/// is done once and reused by every factorization (see the [module documentation](self)).
///
/// ```
/// use ancf::sparse::{SparseLu, SparsityPattern};
/// // [[4, 1], [2, 3]] x = [1, 2]
/// let pattern = SparsityPattern::from_entries(2, &[(0, 1), (1, 0)])?;
/// let mut values = vec![0.0; pattern.nnz()];
/// for &(r, c, v) in &[(0, 0, 4.0), (0, 1, 1.0), (1, 0, 2.0), (1, 1, 3.0)] {
///     values[pattern.find(r, c).unwrap()] = v;
/// }
/// let mut lu = SparseLu::new(&pattern)?;
/// lu.factorize(&values)?;
/// let mut x = vec![1.0, 2.0];
/// lu.solve_in_place(&mut x)?;
/// assert!((x[0] - 0.1).abs() < 1e-14 && (x[1] - 0.6).abs() < 1e-14);
/// # Ok::<(), ancf::AncfError>(())
/// ```
pub struct SparseLu {
    /// Owned copy of the pattern in faer's form (checked once, in `new`).
    a: SymbolicSparseColMat<usize>,
    /// The band path, if the analysis found the pattern suitable.
    band: Option<BandedLu>,
    /// faer's path: created in `new` when there is no band path, else lazily at the
    /// first band failure, and kept.
    faer: Option<FaerLu>,
    /// The path holding the current factorization (`None`: no valid factorization).
    current: Option<LuKind>,
    stats: LuStats,
}

impl std::fmt::Debug for SparseLu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SparseLu")
            .field("n", &self.n())
            .field("nnz", &self.a.row_idx().len())
            .field("kind", &self.kind())
            .field("band", &self.band_info())
            .field("factorized", &self.is_factorized())
            .field("factor_nnz", &self.factor_nnz())
            .field("stats", &self.stats)
            .finish()
    }
}

impl SparseLu {
    /// Analyses `pattern` once and allocates all scratch: the bordered-band analysis
    /// ([`BandedLu::analyze`]); if the pattern is not of that kind, faer's symbolic
    /// analysis (COLAMD ordering) instead.
    ///
    /// # Errors
    /// [`AncfError::OutOfMemory`] if faer's symbolic analysis or the scratch cannot be
    /// allocated; [`AncfError::SingularMatrix`] if the analysis fails otherwise.
    pub fn new(pattern: &SparsityPattern) -> Result<Self> {
        Self::with_candidate(pattern, None)
    }

    /// [`new`](Self::new) with a caller's ordering candidate for the band analysis
    /// ([`BandedLu::analyze_with`], for example [`DynamicSystem::ordering_candidate`]).
    ///
    /// [`DynamicSystem::ordering_candidate`]: crate::DynamicSystem::ordering_candidate
    ///
    /// # Errors
    /// As [`new`](Self::new).
    pub fn with_candidate(pattern: &SparsityPattern, candidate: Option<&[usize]>) -> Result<Self> {
        let mut lu = Self::without_analysis(pattern);
        lu.band = BandedLu::analyze_with(pattern, candidate);
        if lu.band.is_none() {
            lu.faer = Some(FaerLu::new(&lu.a)?);
        }
        Ok(lu)
    }

    /// Like [`new`](Self::new) but always uses faer's pivoting LU (reference solutions,
    /// benchmarks).
    ///
    /// # Errors
    /// As [`new`](Self::new).
    pub fn new_faer(pattern: &SparsityPattern) -> Result<Self> {
        let mut lu = Self::without_analysis(pattern);
        lu.faer = Some(FaerLu::new(&lu.a)?);
        Ok(lu)
    }

    fn without_analysis(pattern: &SparsityPattern) -> Self {
        let n = pattern.n();
        let a = SymbolicSparseColMat::new_checked(
            n,
            n,
            pattern.col_ptr().to_vec(),
            None,
            pattern.row_idx().to_vec(),
        );
        Self {
            a,
            band: None,
            faer: None,
            current: None,
            stats: LuStats {
                symbolic_analyses: 1,
                ..LuStats::default()
            },
        }
    }

    /// Dimension of the matrix.
    pub fn n(&self) -> usize {
        self.a.nrows()
    }

    /// The path of the current factorization; before the first factorization (or after
    /// a failed one) the path that will be tried first.
    pub fn kind(&self) -> LuKind {
        match (self.current, &self.band) {
            (Some(kind), _) => kind,
            (None, Some(_)) => LuKind::Banded,
            (None, None) => LuKind::Faer,
        }
    }

    /// Shape of the bordered band (`None` if the band path is not available).
    pub fn band_info(&self) -> Option<BandInfo> {
        self.band.as_ref().map(BandedLu::info)
    }

    /// Stored entries of the factors of the current factorization (0 if none); a
    /// measure of the fill. For the band path: the band, `A⁻¹B`, `C` and the corner.
    pub fn factor_nnz(&self) -> usize {
        match (self.current, &self.band, &self.faer) {
            (Some(LuKind::Banded), Some(b), _) => b.info().storage,
            (Some(LuKind::Faer), _, Some(f)) => f.factor_nnz(),
            _ => 0,
        }
    }

    /// Numeric LU factorization of the matrix with the analysed pattern and the
    /// given values (in the order of [`SparsityPattern::row_idx`]), reusing the
    /// analysis. The band path is tried first (if available); if it rejects the values,
    /// faer's pivoting LU is used (its symbolic analysis is run on first need and kept).
    ///
    /// On error the previous factorization is invalidated, so a following
    /// [`solve_in_place`](Self::solve_in_place) fails too.
    ///
    /// # Errors
    /// * [`AncfError::InvalidParameter`] if `values.len() != nnz`.
    /// * [`AncfError::SingularMatrix`] if a value is NaN or infinite, if the matrix
    ///   is structurally singular, or if a pivot of faer's LU is zero, non-finite, or
    ///   smaller than `f64::EPSILON` times the largest entry of its column of `U`
    ///   (numerically singular).
    pub fn factorize(&mut self, values: &[f64]) -> Result<()> {
        self.current = None;
        let nnz = self.a.row_idx().len();
        if values.len() != nnz {
            return Err(AncfError::invalid(
                "values.len()",
                values.len(),
                &format!("the pattern's nnz = {nnz}"),
            ));
        }
        if let Some(p) = values.iter().position(|v| !v.is_finite()) {
            let col = self.a.col_ptr().partition_point(|&s| s <= p) - 1;
            let row = self.a.row_idx()[p];
            return Err(singular(format!(
                "non-finite matrix entry {} at ({row}, {col})",
                values[p]
            )));
        }

        if let Some(band) = &mut self.band {
            if band.factorize(values).is_ok() {
                self.current = Some(LuKind::Banded);
                self.stats.numeric_factorizations += 1;
                return Ok(());
            }
            self.stats.band_fallbacks += 1;
        }
        let faer = match &mut self.faer {
            Some(f) => f,
            None => {
                self.stats.symbolic_analyses += 1;
                self.faer.insert(FaerLu::new(&self.a)?)
            }
        };
        faer.factorize(&self.a, values)?;
        self.current = Some(LuKind::Faer);
        self.stats.numeric_factorizations += 1;
        Ok(())
    }

    /// Solves `A x = rhs` with the current factorization, overwriting `rhs` with `x`.
    ///
    /// # Errors
    /// * [`AncfError::SingularMatrix`] if there is no valid factorization (never
    ///   factorized, or the last [`factorize`](Self::factorize) failed), or if the
    ///   solution overflows.
    /// * [`AncfError::InvalidParameter`] if `rhs.len() != n`.
    /// * [`AncfError::NonFinite`] if `rhs` contains NaN or infinity (`residual` holds
    ///   the offending value).
    pub fn solve_in_place(&mut self, rhs: &mut [f64]) -> Result<()> {
        let Some(kind) = self.current else {
            return Err(singular(
                "no valid LU factorization: factorize() was not called or failed".to_string(),
            ));
        };
        let n = self.n();
        if rhs.len() != n {
            return Err(AncfError::invalid(
                "rhs.len()",
                rhs.len(),
                &format!("the matrix dimension n = {n}"),
            ));
        }
        if let Some(&bad) = rhs.iter().find(|v| !v.is_finite()) {
            return Err(AncfError::NonFinite {
                time: f64::NAN,
                step: 0,
                residual: bad,
            });
        }
        match (kind, &mut self.band, &mut self.faer) {
            (LuKind::Banded, Some(b), _) => b.solve_in_place(rhs),
            (LuKind::Faer, _, Some(f)) => f.solve_in_place(rhs),
            _ => {
                return Err(singular(
                    "internal error: the factorization path is missing".to_string(),
                ))
            }
        }
        if rhs.iter().any(|v| !v.is_finite()) {
            return Err(singular(
                "the LU solution overflowed: the matrix is numerically singular".to_string(),
            ));
        }
        self.stats.solves += 1;
        Ok(())
    }

    /// Whether a valid factorization is available for [`solve_in_place`](Self::solve_in_place).
    pub fn is_factorized(&self) -> bool {
        self.current.is_some()
    }

    /// Work counters.
    pub fn stats(&self) -> LuStats {
        self.stats
    }
}

/// `y = A x` for the matrix with the given pattern and values.
///
/// # Panics
/// If `values.len() != pattern.nnz()`, `x.len() != n` or `y.len() != n`; these are
/// programming errors (dimension mismatches), not data errors.
pub fn spmv(pattern: &SparsityPattern, values: &[f64], x: &[f64], y: &mut [f64]) {
    let n = pattern.n();
    assert_eq!(values.len(), pattern.nnz(), "spmv: values.len() != nnz");
    assert_eq!(x.len(), n, "spmv: x.len() != n");
    assert_eq!(y.len(), n, "spmv: y.len() != n");
    y.fill(0.0);
    let rows = pattern.row_idx();
    for (j, &xj) in x.iter().enumerate() {
        let range = pattern.col_ptr[j]..pattern.col_ptr[j + 1];
        for (&i, &v) in rows[range.clone()].iter().zip(&values[range]) {
            y[i] += v * xj;
        }
    }
}
