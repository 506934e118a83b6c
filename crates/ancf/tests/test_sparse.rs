//! Tests of the sparse LU layer (`ancf::sparse`).
//!
//! Reference solutions come from nalgebra's dense LU with partial pivoting on the
//! same matrix. Test matrices imitate the iteration matrices of the simulator:
//! banded (half-bandwidth 8) with an "arrow" of a few DOFs coupled to a large subset
//! of all DOFs, unsymmetric values on a structurally symmetric pattern.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::time::Instant;

use ancf::sparse::{spmv, LuKind, LuStats, SparseLu, SparsityPattern};
use ancf::{AncfError, CatenaryParams, DynamicSystem, Model, TrolleyWireParams, WireSystem};
use nalgebra::{DMatrix, DVector};

// ---------------------------------------------------------------------------
// Counting allocator: counts allocations made by the current thread only, so
// tests running in parallel do not disturb each other.
// ---------------------------------------------------------------------------

struct CountingAlloc;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn bump() {
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

fn allocations() -> usize {
    ALLOCATIONS.with(|c| c.get())
}

// ---------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------

/// SplitMix64: deterministic pseudo-random numbers without a dependency.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [-1, 1).
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

/// Pattern of a banded (half-bandwidth `bw`) matrix plus an arrow: DOFs
/// `n/2`, `n-2`, `n-1` are coupled (row and column) to every DOF `j` with
/// `j % 3 != 2` (the "contact-wire DOFs").
fn banded_arrow_pattern(n: usize, bw: usize) -> SparsityPattern {
    let mut entries = Vec::new();
    for j in 0..n {
        for i in j.saturating_sub(bw)..(j + bw + 1).min(n) {
            entries.push((i, j));
        }
    }
    for &a in &[n / 2, n - 2, n - 1] {
        for j in (0..n).filter(|j| j % 3 != 2) {
            entries.push((a, j));
            entries.push((j, a));
        }
    }
    SparsityPattern::from_entries(n, &entries).expect("valid pattern")
}

/// Random unsymmetric values in [-1, 1) on `pattern`. If `dominance` is `Some(s)`
/// the diagonal is set to `s * (row sum + column sum of |off-diagonal|) + 1`
/// (strictly diagonally dominant by rows and by columns for `s >= 1`); with
/// `None` the diagonal stays random and partial pivoting has work to do.
fn random_values(pattern: &SparsityPattern, seed: u64, dominance: Option<f64>) -> Vec<f64> {
    let n = pattern.n();
    let mut rng = Rng(seed);
    let mut values: Vec<f64> = (0..pattern.nnz()).map(|_| rng.uniform()).collect();
    if let Some(s) = dominance {
        let mut row_sum = vec![0.0; n];
        let mut col_sum = vec![0.0; n];
        for (j, cs) in col_sum.iter_mut().enumerate() {
            let range = pattern.col_ptr()[j]..pattern.col_ptr()[j + 1];
            for (&i, v) in pattern.row_idx()[range.clone()].iter().zip(&values[range]) {
                if i != j {
                    row_sum[i] += v.abs();
                    *cs += v.abs();
                }
            }
        }
        for j in 0..n {
            let d = pattern.find(j, j).expect("diagonal present");
            let sign = if values[d] < 0.0 { -1.0 } else { 1.0 };
            values[d] = sign * (s * (row_sum[j] + col_sum[j]) + 1.0);
        }
    }
    values
}

fn to_dense(pattern: &SparsityPattern, values: &[f64]) -> DMatrix<f64> {
    let n = pattern.n();
    let mut a = DMatrix::zeros(n, n);
    for j in 0..n {
        for p in pattern.col_ptr()[j]..pattern.col_ptr()[j + 1] {
            a[(pattern.row_idx()[p], j)] += values[p];
        }
    }
    a
}

fn random_rhs(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = Rng(seed);
    (0..n).map(|_| rng.uniform()).collect()
}

fn norm2(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn norm_inf(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// ‖A x − b‖₂ / ‖b‖₂ computed with `spmv`.
fn relative_residual(pattern: &SparsityPattern, values: &[f64], x: &[f64], b: &[f64]) -> f64 {
    let mut ax = vec![0.0; b.len()];
    spmv(pattern, values, x, &mut ax);
    let r: Vec<f64> = ax.iter().zip(b).map(|(p, q)| p - q).collect();
    norm2(&r) / norm2(b)
}

/// Dense reference solution by nalgebra's LU with partial pivoting.
fn dense_solve(pattern: &SparsityPattern, values: &[f64], b: &[f64]) -> Vec<f64> {
    let a = to_dense(pattern, values);
    let x = a
        .lu()
        .solve(&DVector::from_column_slice(b))
        .expect("reference matrix is nonsingular");
    x.as_slice().to_vec()
}

fn sparse_solve(lu: &mut SparseLu, values: &[f64], b: &[f64]) -> Vec<f64> {
    lu.factorize(values).expect("factorization succeeds");
    let mut x = b.to_vec();
    lu.solve_in_place(&mut x).expect("solve succeeds");
    x
}

fn relative_difference(x: &[f64], reference: &[f64]) -> f64 {
    let d: Vec<f64> = x.iter().zip(reference).map(|(p, q)| p - q).collect();
    norm_inf(&d) / norm_inf(reference)
}

fn is_singular(r: ancf::Result<()>) -> bool {
    matches!(r, Err(AncfError::SingularMatrix { .. }))
}

// ---------------------------------------------------------------------------
// Pattern
// ---------------------------------------------------------------------------

/// Reference: hand-built CSC of a 4×4 pattern (exact integer comparison).
#[test]
fn pattern_is_sorted_deduplicated_with_diagonal() {
    // Unsorted, duplicated, diagonal only partly given.
    let entries = [(3, 0), (1, 0), (3, 0), (0, 2), (2, 2), (1, 3), (0, 2)];
    let p = SparsityPattern::from_entries(4, &entries).unwrap();
    assert_eq!(p.n(), 4);
    assert_eq!(p.col_ptr(), &[0, 3, 4, 6, 8]);
    assert_eq!(p.row_idx(), &[0, 1, 3, 1, 0, 2, 1, 3]);
    assert_eq!(p.nnz(), 8);
}

/// Reference: the CSC arrays themselves; `find` must return the slot whose row index
/// is `row` inside column `col`, and `None` for entries absent from the pattern.
#[test]
fn find_returns_slot_or_none() {
    let p = SparsityPattern::from_entries(4, &[(3, 0), (1, 0), (0, 2), (1, 3)]).unwrap();
    assert_eq!(p.find(0, 0), Some(0));
    assert_eq!(p.find(1, 0), Some(1));
    assert_eq!(p.find(3, 0), Some(2));
    assert_eq!(p.find(1, 1), Some(3));
    assert_eq!(p.find(0, 2), Some(4));
    assert_eq!(p.find(2, 2), Some(5));
    assert_eq!(p.find(1, 3), Some(6));
    assert_eq!(p.find(3, 3), Some(7));
    // Absent entries and out-of-range indices.
    assert_eq!(p.find(2, 0), None);
    assert_eq!(p.find(0, 1), None);
    assert_eq!(p.find(3, 2), None);
    assert_eq!(p.find(0, 3), None);
    assert_eq!(p.find(4, 0), None);
    assert_eq!(p.find(0, 4), None);

    // Larger pattern: every slot is found at its own position, absent ones are None.
    let p = banded_arrow_pattern(200, 8);
    for j in 0..p.n() {
        for k in p.col_ptr()[j]..p.col_ptr()[j + 1] {
            assert_eq!(p.find(p.row_idx()[k], j), Some(k));
        }
    }
    assert_eq!(p.find(0, 20), None); // outside band, 20 % 3 == 2 is not an arrow column
    assert_eq!(p.find(20, 0), None);
    assert!(p.find(199, 0).is_some()); // arrow row n-1
}

/// Reference: the error contract (exact variant).
#[test]
fn from_entries_rejects_out_of_range() {
    assert!(matches!(
        SparsityPattern::from_entries(3, &[(0, 3)]),
        Err(AncfError::InvalidParameter { .. })
    ));
    assert!(matches!(
        SparsityPattern::from_entries(3, &[(1, 1), (3, 0)]),
        Err(AncfError::InvalidParameter { .. })
    ));
    assert!(matches!(
        SparsityPattern::from_entries(0, &[]),
        Err(AncfError::InvalidParameter { .. })
    ));
    // Empty entry list: diagonal only.
    let p = SparsityPattern::from_entries(3, &[]).unwrap();
    assert_eq!(p.row_idx(), &[0, 1, 2]);
}

/// Reference: dense matrix–vector product by nalgebra; tolerance 1e-14 relative
/// (same sums, possibly in a different order).
#[test]
fn spmv_matches_dense_product() {
    let p = banded_arrow_pattern(120, 8);
    let v = random_values(&p, 7, None);
    let x = random_rhs(120, 8);
    let mut y = vec![0.0; 120];
    spmv(&p, &v, &x, &mut y);
    let y_ref = to_dense(&p, &v) * DVector::from_column_slice(&x);
    assert!(relative_difference(&y, y_ref.as_slice()) < 1e-14);
}

// ---------------------------------------------------------------------------
// Factorization and solve
// ---------------------------------------------------------------------------

/// Reference: nalgebra dense LU solve of the same system; tolerance 1e-10 relative
/// (∞-norm) on the solution and 1e-12 on the relative residual ‖Ax − b‖₂/‖b‖₂.
/// The matrices are diagonally dominant, hence well conditioned.
#[test]
fn banded_arrow_matches_dense_lu() {
    let n = 500;
    let pattern = banded_arrow_pattern(n, 8);
    let mut lu = SparseLu::new(&pattern).unwrap();
    for seed in [1u64, 2, 3] {
        let values = random_values(&pattern, seed, Some(1.0));
        let b = random_rhs(n, 100 + seed);
        let x = sparse_solve(&mut lu, &values, &b);
        let x_ref = dense_solve(&pattern, &values, &b);
        let diff = relative_difference(&x, &x_ref);
        let res = relative_residual(&pattern, &values, &x, &b);
        assert!(diff < 1e-10, "seed {seed}: relative difference {diff:e}");
        assert!(res < 1e-12, "seed {seed}: relative residual {res:e}");
    }
}

/// Random diagonal (no dominance), so partial pivoting must swap rows. Reference:
/// nalgebra dense LU; tolerance 1e-10 relative (∞-norm) on the solution (observed
/// ~1e-13 for these seeds; the conditioning is not controlled, so this is looser than
/// the dominant case) and a backward error ‖Ax − b‖₂ / (‖A‖_F ‖x‖₂) < 1e-14, which a
/// stable LU meets regardless of conditioning (observed ~3e-17).
#[test]
fn pivoting_matches_dense_lu() {
    let n = 500;
    let pattern = banded_arrow_pattern(n, 8);
    let mut lu = SparseLu::new(&pattern).unwrap();
    for seed in [11u64, 12] {
        let values = random_values(&pattern, seed, None);
        let b = random_rhs(n, 200 + seed);
        let x = sparse_solve(&mut lu, &values, &b);
        let x_ref = dense_solve(&pattern, &values, &b);
        let diff = relative_difference(&x, &x_ref);
        assert!(diff < 1e-10, "seed {seed}: relative difference {diff:e}");
        let mut ax = vec![0.0; n];
        spmv(&pattern, &values, &x, &mut ax);
        let r: Vec<f64> = ax.iter().zip(&b).map(|(p, q)| p - q).collect();
        let backward = norm2(&r) / (norm2(&values) * norm2(&x));
        assert!(backward < 1e-14, "seed {seed}: backward error {backward:e}");
    }
}

/// Five refactorizations with new values on the same pattern. Reference: nalgebra
/// dense LU each time, tolerance 1e-10 relative; the symbolic analysis must be done
/// once (exact counter comparison).
#[test]
fn refactorization_reuses_symbolic_analysis() {
    let n = 500;
    let pattern = banded_arrow_pattern(n, 8);
    let mut lu = SparseLu::new(&pattern).unwrap();
    assert_eq!(
        lu.stats(),
        LuStats {
            symbolic_analyses: 1,
            numeric_factorizations: 0,
            solves: 0,
            band_fallbacks: 0
        }
    );
    assert!(!lu.is_factorized());
    for k in 0..5u64 {
        let values = random_values(&pattern, 1000 + k, Some(1.0));
        let b = random_rhs(n, 2000 + k);
        let x = sparse_solve(&mut lu, &values, &b);
        assert!(lu.is_factorized());
        let x_ref = dense_solve(&pattern, &values, &b);
        let diff = relative_difference(&x, &x_ref);
        assert!(
            diff < 1e-10,
            "refactorization {k}: relative difference {diff:e}"
        );
        assert!(relative_residual(&pattern, &values, &x, &b) < 1e-12);
    }
    let stats = lu.stats();
    assert_eq!(stats.symbolic_analyses, 1);
    assert_eq!(stats.numeric_factorizations, 5);
    assert_eq!(stats.solves, 5);
}

/// After the first factorization, refactorizing and solving on the same pattern
/// performs no heap allocation (exact count with a per-thread counting allocator).
/// Column diagonal dominance means partial pivoting keeps the diagonal pivots, so the
/// fill is the same every time and faer's factor storage is reused.
#[test]
fn refactorize_and_solve_do_not_allocate() {
    let n = 500;
    let pattern = banded_arrow_pattern(n, 8);
    let value_sets: Vec<Vec<f64>> = (0..5)
        .map(|k| random_values(&pattern, 300 + k, Some(1.0)))
        .collect();
    let mut rhs = random_rhs(n, 400);
    let mut lu = SparseLu::new(&pattern).unwrap();
    lu.factorize(&value_sets[0]).unwrap();
    lu.solve_in_place(&mut rhs).unwrap();

    let before = allocations();
    for values in &value_sets[1..] {
        lu.factorize(values).unwrap();
        lu.solve_in_place(&mut rhs).unwrap();
    }
    let during = allocations() - before;
    assert_eq!(during, 0, "factorize/solve allocated {during} times");
}

// ---------------------------------------------------------------------------
// Failure modes: errors, never panics
// ---------------------------------------------------------------------------

/// Reference: a matrix with an all-zero column is exactly singular; the expected
/// result is Err(SingularMatrix) (exact variant), and the factorization is then
/// unusable.
#[test]
fn zero_column_is_singular() {
    let n = 60;
    let pattern = banded_arrow_pattern(n, 8);
    let mut lu = SparseLu::new(&pattern).unwrap();
    let good = random_values(&pattern, 5, Some(1.0));
    lu.factorize(&good).unwrap();
    assert!(lu.is_factorized());

    for zero_col in [0usize, 17, n / 2, n - 1] {
        let mut values = good.clone();
        values[pattern.col_ptr()[zero_col]..pattern.col_ptr()[zero_col + 1]].fill(0.0);
        let r = lu.factorize(&values);
        assert!(is_singular(r.clone()), "column {zero_col}: {r:?}");
        if let Err(AncfError::SingularMatrix { time, step, .. }) = r {
            assert!(time.is_nan());
            assert_eq!(step, 0);
        }
        assert!(!lu.is_factorized());
        let mut b = vec![1.0; n];
        assert!(is_singular(lu.solve_in_place(&mut b)));
    }
    // A good matrix afterwards factorizes again.
    lu.factorize(&good).unwrap();
    assert!(lu.is_factorized());
}

/// Reference: a rank-deficient 3×3 dense matrix (column 2 = column 0 + column 1,
/// entries exactly representable) and a zero row; expected Err(SingularMatrix).
#[test]
fn rank_deficient_is_singular() {
    let entries: Vec<(usize, usize)> = (0..3).flat_map(|i| (0..3).map(move |j| (i, j))).collect();
    let pattern = SparsityPattern::from_entries(3, &entries).unwrap();
    let dense = [[2.0, 1.0, 3.0], [4.0, 3.0, 7.0], [1.0, 5.0, 6.0]];
    let mut values = vec![0.0; pattern.nnz()];
    for (i, row) in dense.iter().enumerate() {
        for (j, &v) in row.iter().enumerate() {
            values[pattern.find(i, j).unwrap()] = v;
        }
    }
    let mut lu = SparseLu::new(&pattern).unwrap();
    let r = lu.factorize(&values);
    assert!(is_singular(r.clone()), "{r:?}");

    // Zero row.
    for j in 0..3 {
        values[pattern.find(1, j).unwrap()] = 0.0;
    }
    values[pattern.find(0, 2).unwrap()] = -1.0;
    let r = lu.factorize(&values);
    assert!(is_singular(r.clone()), "{r:?}");
}

/// Reference: the error contract; NaN or infinite values must give
/// Err(SingularMatrix), not a factorization of garbage.
#[test]
fn non_finite_values_are_rejected() {
    let pattern = banded_arrow_pattern(50, 8);
    let mut lu = SparseLu::new(&pattern).unwrap();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut values = random_values(&pattern, 9, Some(1.0));
        values[pattern.find(10, 12).unwrap()] = bad;
        let r = lu.factorize(&values);
        assert!(is_singular(r.clone()), "{bad}: {r:?}");
        assert!(!lu.is_factorized());
    }
    assert_eq!(lu.stats().numeric_factorizations, 0);

    // A non-finite right-hand side is rejected too.
    lu.factorize(&random_values(&pattern, 9, Some(1.0)))
        .unwrap();
    let mut b = vec![1.0; 50];
    b[3] = f64::NAN;
    assert!(matches!(
        lu.solve_in_place(&mut b),
        Err(AncfError::NonFinite { .. })
    ));
}

/// Reference: the error contract (exact variants).
#[test]
fn misuse_returns_errors() {
    let pattern = banded_arrow_pattern(50, 8);
    let mut lu = SparseLu::new(&pattern).unwrap();
    let mut b = vec![1.0; 50];
    // Solve before factorize.
    assert!(is_singular(lu.solve_in_place(&mut b)));
    assert_eq!(lu.stats().solves, 0);
    // Wrong number of values.
    let values = random_values(&pattern, 3, Some(1.0));
    assert!(matches!(
        lu.factorize(&values[1..]),
        Err(AncfError::InvalidParameter { .. })
    ));
    // Wrong rhs length.
    lu.factorize(&values).unwrap();
    let mut short = vec![1.0; 49];
    assert!(matches!(
        lu.solve_in_place(&mut short),
        Err(AncfError::InvalidParameter { .. })
    ));
    lu.solve_in_place(&mut b).unwrap();
}

/// The solver can be moved to another thread (e.g. behind a Python object).
#[test]
fn sparse_lu_is_send() {
    fn assert_send<T: Send>() {}
    assert_send::<SparseLu>();
    assert_send::<SparsityPattern>();
}

// ---------------------------------------------------------------------------
// Bordered band path (`ancf::banded`) versus faer's pivoting LU
// ---------------------------------------------------------------------------

/// Tolerances of the band-path comparisons. All test matrices below are strictly
/// diagonally dominant by rows and columns (random ones) or mass-dominated iteration
/// matrices `β'M + γ'C + K` (real ones), so they are well conditioned (κ ≲ 1e3-1e5) and
/// both LUs (unpivoted band with growth ≤ ~2, pivoted faer) are backward stable: the
/// relative residual ‖Ax − b‖₂/‖b‖₂ is a few ε (observed ~1e-16) whatever the
/// conditioning, so 1e-12 leaves orders of magnitude of margin while still catching any
/// wrong slot, permutation or Schur-complement term (those give O(1) errors). The two
/// solutions then agree to about κ·ε; 1e-9 (∞-norm, relative) covers κ up to ~1e6.
const RESIDUAL_TOL: f64 = 1e-12;
const AGREEMENT_TOL: f64 = 1e-9;

/// Factorizes and solves with the band path (asserting it is used) and with faer, and
/// checks the residuals and the agreement.
fn check_band_against_faer(pattern: &SparsityPattern, values: &[f64], b: &[f64], what: &str) {
    check_band_against_faer_with(pattern, None, values, b, what);
}

/// [`check_band_against_faer`] for the band LU analysed with an ordering candidate.
fn check_band_against_faer_with(
    pattern: &SparsityPattern,
    candidate: Option<&[usize]>,
    values: &[f64],
    b: &[f64],
    what: &str,
) {
    let mut band = SparseLu::with_candidate(pattern, candidate).unwrap();
    assert_eq!(band.kind(), LuKind::Banded, "{what}: band path not chosen");
    let x = sparse_solve(&mut band, values, b);
    assert_eq!(band.kind(), LuKind::Banded, "{what}: band path fell back");
    assert_eq!(band.stats().band_fallbacks, 0, "{what}");
    let mut faer = SparseLu::new_faer(pattern).unwrap();
    assert_eq!(faer.kind(), LuKind::Faer);
    let x_faer = sparse_solve(&mut faer, values, b);
    let res = relative_residual(pattern, values, &x, b);
    let res_faer = relative_residual(pattern, values, &x_faer, b);
    let diff = relative_difference(&x, &x_faer);
    println!(
        "{what}: n = {}, band {:?}, residual band {res:.1e} / faer {res_faer:.1e}, \
         difference {diff:.1e}",
        pattern.n(),
        band.band_info().unwrap()
    );
    assert!(res < RESIDUAL_TOL, "{what}: band relative residual {res:e}");
    assert!(
        res_faer < RESIDUAL_TOL,
        "{what}: faer relative residual {res_faer:e}"
    );
    assert!(
        diff < AGREEMENT_TOL,
        "{what}: band vs faer difference {diff:e}"
    );
}

/// Pattern of a band with `lower`/`upper` half-bandwidths (structurally unsymmetric if
/// they differ) plus `border` dense rows/columns at scattered positions, each coupled to
/// every other vertex.
fn band_border_pattern(n: usize, lower: usize, upper: usize, border: &[usize]) -> SparsityPattern {
    let mut entries = Vec::new();
    for j in 0..n {
        for i in j.saturating_sub(upper)..(j + lower + 1).min(n) {
            entries.push((i, j));
        }
    }
    for &a in border {
        for j in 0..n {
            entries.push((a, j));
            entries.push((j, a));
        }
    }
    SparsityPattern::from_entries(n, &entries).unwrap()
}

/// Reference: faer's pivoting LU and nalgebra's dense LU on random diagonally dominant
/// matrices with unsymmetric values (and an unsymmetric band for one case), for several
/// sizes and border counts. Tolerances: see [`RESIDUAL_TOL`]; dense agreement 1e-10.
#[test]
fn band_border_random_matches_faer_and_dense() {
    let cases: &[(usize, usize, usize, &[usize])] = &[
        (200, 3, 3, &[0, 77, 199]),
        (700, 7, 7, &[5, 350, 698, 699]),
        (1000, 4, 9, &[123]),
        (1607, 7, 7, &[1604, 1605, 1606]),
        (900, 12, 12, &[]),
    ];
    for (k, &(n, lower, upper, border)) in cases.iter().enumerate() {
        let pattern = band_border_pattern(n, lower, upper, border);
        for seed in [1u64, 2] {
            let values = random_values(&pattern, 31 * k as u64 + seed, Some(1.0));
            let b = random_rhs(n, 17 + seed);
            check_band_against_faer(&pattern, &values, &b, &format!("random case {k}"));
            let info = SparseLu::new(&pattern).unwrap().band_info().unwrap();
            assert_eq!(info.n_border, border.len(), "case {k}");
            assert!(info.lower <= lower.max(upper) && info.upper <= lower.max(upper));
            if n <= 1000 {
                let mut lu = SparseLu::new(&pattern).unwrap();
                let x = sparse_solve(&mut lu, &values, &b);
                let x_ref = dense_solve(&pattern, &values, &b);
                assert!(relative_difference(&x, &x_ref) < 1e-10, "case {k}");
            }
        }
    }
}

/// The existing arrow test pattern (n = 500) takes the band path: 3 border vertices and
/// the half-bandwidth 8 of the band (exact comparison of the analysis).
#[test]
fn banded_arrow_pattern_is_analysed_as_band() {
    let pattern = banded_arrow_pattern(500, 8);
    let lu = SparseLu::new(&pattern).unwrap();
    let info = lu.band_info().expect("band path");
    assert_eq!(info.n_border, 3);
    assert_eq!(info.n_core, 497);
    assert!(info.lower <= 8 && info.upper <= 8, "{info:?}");
    // A small matrix whose arrow is below the dense threshold (degree 40 < 64): no
    // border; the whole matrix is one (wide) band, still correct.
    let small = banded_arrow_pattern(60, 8);
    let mut lu = SparseLu::new(&small).unwrap();
    if let Some(info) = lu.band_info() {
        assert_eq!(info.n_border, 0);
    }
    let values = random_values(&small, 3, Some(1.0));
    let b = random_rhs(60, 4);
    let x = sparse_solve(&mut lu, &values, &b);
    assert!(relative_residual(&small, &values, &x, &b) < RESIDUAL_TOL);
}

/// Iteration matrix `β'M + γ'C + K` (β' = 4e8, γ' = 2e4: generalized α with h = 1e-4) of
/// a wire model on its own pattern, with the fixed coordinates filtered (zero row and
/// column, 1 on the diagonal) as the solvers do.
fn iteration_matrix(system: &mut WireSystem) -> Vec<f64> {
    let (beta_p, gamma_p) = (4.0e8, 2.0e4);
    let n = system.n_dofs();
    let q = system.model.initial_coordinates().to_vec();
    let v = vec![0.0; n];
    let mut values: Vec<f64> = system.mass_values().iter().map(|m| beta_p * m).collect();
    system
        .add_force_jacobian(0.0, &q, &v, 1.0, gamma_p, &mut values)
        .unwrap();
    let pattern = system.pattern().clone();
    let mut fixed = vec![false; n];
    for &j in system.fixed_dofs() {
        fixed[j] = true;
    }
    for j in 0..n {
        let range = pattern.col_ptr()[j]..pattern.col_ptr()[j + 1];
        for (&i, v) in pattern.row_idx()[range.clone()]
            .iter()
            .zip(&mut values[range])
        {
            if fixed[i] || fixed[j] {
                *v = if i == j { 1.0 } else { 0.0 };
            }
        }
    }
    values
}

/// The coupled pattern of `panto::coupled`: the wire model's entries plus, for each of
/// `n_panto` pantograph masses, a dense 3×3 block and a row and a column coupling it to
/// every coordinate of the contact wire (`contact` = first coordinate, `len`). Values:
/// the wire's iteration matrix, a pantograph block `β'm + k` (m = 5..15 kg, k ~ 1e4 N/m,
/// coupled to its neighbour) and a contact stiffness 5e4·g·gᵀ on the 8 coordinates of
/// one contact-wire element (nonzero only there, as in the simulator).
fn coupled_system(model: Model, contact: usize, len: usize) -> (SparsityPattern, Vec<f64>) {
    let mut system = WireSystem::new(model).unwrap();
    let wire_values = iteration_matrix(&mut system);
    let nw = system.n_dofs();
    let np = 3;
    let n = nw + np;
    let mut entries = system.model.pattern_entries();
    for a in 0..np {
        for b in 0..np {
            entries.push((nw + a, nw + b));
        }
        for j in contact..contact + len {
            entries.push((nw + a, j));
            entries.push((j, nw + a));
        }
    }
    let pattern = SparsityPattern::from_entries(n, &entries).unwrap();
    let mut values = vec![0.0; pattern.nnz()];
    let wp = system.pattern();
    for j in 0..nw {
        for k in wp.col_ptr()[j]..wp.col_ptr()[j + 1] {
            values[pattern.find(wp.row_idx()[k], j).unwrap()] = wire_values[k];
        }
    }
    let beta_p = 4.0e8;
    let masses = [5.0, 10.0, 15.0];
    for a in 0..np {
        values[pattern.find(nw + a, nw + a).unwrap()] = beta_p * masses[a] + 2.0e4;
        if a + 1 < np {
            values[pattern.find(nw + a, nw + a + 1).unwrap()] = -1.0e4;
            values[pattern.find(nw + a + 1, nw + a).unwrap()] = -1.0e4;
        }
    }
    // Contact at the middle element of the contact wire: g = shape-function-like weights
    // on its vertical coordinates, G = [−g; 1] couples the strip (nw) to the wire.
    let first = contact + 4 * (len / 8);
    let g = [0.0, 0.5, 0.0, 0.06, 0.0, 0.5, 0.0, -0.06];
    let kc = 5.0e4;
    for (r, &gr) in g.iter().enumerate() {
        for (c, &gc) in g.iter().enumerate() {
            values[pattern.find(first + r, first + c).unwrap()] += kc * gr * gc;
        }
        values[pattern.find(first + r, nw).unwrap()] -= kc * gr;
        values[pattern.find(nw, first + r).unwrap()] -= kc * gr;
    }
    values[pattern.find(nw, nw).unwrap()] += kc;
    (pattern, values)
}

/// The paper's wire (2 spans, 400 elements, n = 1604 + 3) with a 3-DOF arrow over the
/// whole contact wire. Reference: faer's pivoting LU; tolerances see [`RESIDUAL_TOL`].
/// The band path must be chosen with the 3 pantograph DOFs as border and the natural
/// half-bandwidth 7 (4 coordinates per node, elements couple neighbouring nodes).
#[test]
fn paper_wire_with_arrow_uses_band_and_matches_faer() {
    let wire = TrolleyWireParams::default().build().unwrap();
    let len = wire.model.n_dofs();
    let (pattern, values) = coupled_system(wire.model, 0, len);
    assert_eq!(pattern.n(), 1607);
    let info = SparseLu::new(&pattern)
        .unwrap()
        .band_info()
        .expect("band path");
    assert_eq!(info.n_border, 3);
    assert_eq!((info.lower, info.upper), (7, 7), "{info:?}");
    let b = random_rhs(pattern.n(), 5);
    check_band_against_faer(&pattern, &values, &b, "paper wire + arrow");
}

/// The 2-span catenary of the two tests below (0.5 m elements) with the 3-coordinate arrow
/// over its contact wire, and the coordinates by position along the line followed by the
/// arrow's (`Model::dofs_by_position`), an ordering candidate.
fn two_span_catenary_with_arrow() -> (SparsityPattern, Vec<f64>, Vec<usize>) {
    let cat = CatenaryParams {
        n_spans: 2,
        element_length: 0.5,
        ..CatenaryParams::default()
    }
    .build()
    .unwrap();
    let contact = cat.model.wire_offset(cat.contact_wire).unwrap();
    let len = 4 * cat.model.node_positions(cat.contact_wire).unwrap().len();
    let mut candidate = cat.model.dofs_by_position();
    let nw = cat.model.n_dofs();
    candidate.extend(nw..nw + 3);
    let (pattern, values) = coupled_system(cat.model, contact, len);
    (pattern, values, candidate)
}

/// A 2-span catenary (contact wire + messenger + droppers, 0.5 m elements) with the
/// arrow over the contact wire. The two wires are numbered one after the other, so the
/// natural band is ~n/2 wide; RCM must interleave them into a narrow band. Reference:
/// faer; tolerances see [`RESIDUAL_TOL`].
#[test]
fn catenary_with_arrow_uses_rcm_band_and_matches_faer() {
    let (pattern, values, _) = two_span_catenary_with_arrow();
    let info = SparseLu::new(&pattern)
        .unwrap()
        .band_info()
        .expect("band path");
    assert_eq!(info.n_border, 3, "{info:?}");
    assert!(info.rcm, "{info:?}");
    assert!(info.lower.max(info.upper) < 40, "{info:?}");
    let b = random_rhs(pattern.n(), 6);
    check_band_against_faer(&pattern, &values, &b, "catenary + arrow");
}

/// The same catenary and arrow analysed with the coordinates by position along the line
/// (`Model::dofs_by_position`, then the 3 arrow coordinates) as candidate. Counted by hand:
/// in that order an element's block spans 12 consecutive coordinates (node k of its wire
/// and node k + 1, eight positions on) and a dropper couples two heights four positions
/// apart, so both half-bandwidths are 11, narrower than RCM's;
/// the candidate must be kept, the border taken out of it, and the solution must match
/// faer (tolerances see [`RESIDUAL_TOL`]). A candidate that is not a permutation is
/// ignored (RCM again).
#[test]
fn catenary_with_arrow_keeps_the_position_candidate() {
    let (pattern, values, candidate) = two_span_catenary_with_arrow();
    let rcm = SparseLu::new(&pattern).unwrap().band_info().expect("band");
    let info = SparseLu::with_candidate(&pattern, Some(&candidate))
        .unwrap()
        .band_info()
        .expect("band path");
    assert_eq!(info.n_border, 3, "{info:?}");
    assert!(info.candidate && !info.rcm, "{info:?}");
    assert_eq!((info.lower, info.upper), (11, 11), "{info:?}");
    assert!(rcm.lower + rcm.upper > 22, "RCM {rcm:?}");
    let b = random_rhs(pattern.n(), 6);
    check_band_against_faer_with(&pattern, Some(&candidate), &values, &b, "by position");
    let mut bad = candidate.clone();
    bad.pop();
    let ignored = SparseLu::with_candidate(&pattern, Some(&bad))
        .unwrap()
        .band_info()
        .expect("band path");
    assert_eq!(ignored, rcm);
}

/// A matrix that needs row exchanges: the diagonal-dominant arrow matrix with a zero
/// diagonal on its first two rows, made nonsingular by a dominant 2×2 off-diagonal block
/// [[0, t], [−t, 0]] (the first pivot is exactly zero, so no elimination without row
/// exchanges exists). The band path must reject it and faer's LU, analysed lazily, must
/// solve it. Reference: nalgebra dense LU, 1e-10 relative; afterwards a good matrix goes
/// through the band path again without a new analysis.
#[test]
fn indefinite_matrix_falls_back_to_faer() {
    let n = 500;
    let pattern = banded_arrow_pattern(n, 8);
    let mut lu = SparseLu::new(&pattern).unwrap();
    assert_eq!(lu.kind(), LuKind::Banded);
    let good = random_values(&pattern, 41, Some(1.0));
    let mut values = good.clone();
    let k = 0;
    let t = 2.0 * values[pattern.find(k, k).unwrap()].abs();
    values[pattern.find(k, k).unwrap()] = 0.0;
    values[pattern.find(k + 1, k + 1).unwrap()] = 0.0;
    values[pattern.find(k, k + 1).unwrap()] = t;
    values[pattern.find(k + 1, k).unwrap()] = -t;
    let b = random_rhs(n, 42);
    let x = sparse_solve(&mut lu, &values, &b);
    assert_eq!(lu.kind(), LuKind::Faer);
    let x_ref = dense_solve(&pattern, &values, &b);
    assert!(relative_difference(&x, &x_ref) < 1e-10);
    assert!(relative_residual(&pattern, &values, &x, &b) < RESIDUAL_TOL);
    let s = lu.stats();
    assert_eq!((s.symbolic_analyses, s.band_fallbacks), (2, 1));

    let x = sparse_solve(&mut lu, &good, &b);
    assert_eq!(lu.kind(), LuKind::Banded);
    assert!(relative_residual(&pattern, &good, &x, &b) < RESIDUAL_TOL);
    // A second indefinite matrix reuses faer's analysis.
    sparse_solve(&mut lu, &values, &b);
    let s = lu.stats();
    assert_eq!(s.symbolic_analyses, 2);
    assert_eq!(s.band_fallbacks, 2);
    assert_eq!(s.numeric_factorizations, 3);
}

/// Singular matrices on the band path's pattern still give Err(SingularMatrix) (exact
/// variant) through the fallback: a zero column in the core, a zero border column, and
/// a border row equal to a core row.
#[test]
fn singular_matrix_on_band_pattern_is_singular() {
    let n = 500;
    let pattern = banded_arrow_pattern(n, 8);
    let mut lu = SparseLu::new(&pattern).unwrap();
    let good = random_values(&pattern, 51, Some(1.0));
    for zero_col in [0usize, 17, n - 1, n / 2] {
        let mut values = good.clone();
        values[pattern.col_ptr()[zero_col]..pattern.col_ptr()[zero_col + 1]].fill(0.0);
        let r = lu.factorize(&values);
        assert!(is_singular(r.clone()), "column {zero_col}: {r:?}");
        assert!(!lu.is_factorized());
        assert!(is_singular(lu.solve_in_place(&mut vec![1.0; n])));
    }
    lu.factorize(&good).unwrap();
    assert_eq!(lu.kind(), LuKind::Banded);
}

/// Many factorizations on the band path: one analysis, no fallback, no allocation
/// (exact counts), every solve with residual < RESIDUAL_TOL.
#[test]
fn band_path_reuses_analysis_and_does_not_allocate() {
    let wire = TrolleyWireParams::default().build().unwrap();
    let len = wire.model.n_dofs();
    let (pattern, values) = coupled_system(wire.model, 0, len);
    let n = pattern.n();
    let mut lu = SparseLu::new(&pattern).unwrap();
    let b = random_rhs(n, 61);
    let mut x = b.clone();
    let mut scaled = values.clone();
    let before = allocations();
    for k in 0..30 {
        let f = 1.0 + 0.01 * k as f64;
        for (s, v) in scaled.iter_mut().zip(&values) {
            *s = f * v;
        }
        lu.factorize(&scaled).unwrap();
        x.copy_from_slice(&b);
        lu.solve_in_place(&mut x).unwrap();
    }
    let during = allocations() - before;
    assert_eq!(during, 0, "band factorize/solve allocated {during} times");
    assert!(relative_residual(&pattern, &scaled, &x, &b) < RESIDUAL_TOL);
    assert_eq!(lu.kind(), LuKind::Banded);
    assert_eq!(
        lu.stats(),
        LuStats {
            symbolic_analyses: 1,
            numeric_factorizations: 30,
            solves: 30,
            band_fallbacks: 0
        }
    );
}

// ---------------------------------------------------------------------------
// Timing (printed, not asserted): run with `--nocapture` to see it.
// ---------------------------------------------------------------------------

/// Timing of new (symbolic), factorize and solve on banded+arrow matrices.
/// Correctness reference: relative residual < 1e-12 (as above).
#[test]
fn timing_banded_arrow() {
    for (n, faer) in [
        (1600usize, false),
        (1600, true),
        (20_000, false),
        (20_000, true),
    ] {
        let pattern = banded_arrow_pattern(n, 8);
        let value_sets: Vec<Vec<f64>> = (0..10)
            .map(|k| random_values(&pattern, 50 + k, Some(1.0)))
            .collect();
        let b = random_rhs(n, 60);

        let t = Instant::now();
        let mut lu = if faer {
            SparseLu::new_faer(&pattern).unwrap()
        } else {
            SparseLu::new(&pattern).unwrap()
        };
        let t_new = t.elapsed();

        lu.factorize(&value_sets[0]).unwrap(); // warm-up (allocates the factors)
        let t = Instant::now();
        for values in &value_sets {
            lu.factorize(values).unwrap();
        }
        let t_fact = t.elapsed() / value_sets.len() as u32;

        let reps = 20u32;
        let mut x = b.clone();
        let t = Instant::now();
        for _ in 0..reps {
            x.copy_from_slice(&b);
            lu.solve_in_place(&mut x).unwrap();
        }
        let t_solve = t.elapsed() / reps;

        let res = relative_residual(&pattern, value_sets.last().unwrap(), &x, &b);
        assert!(res < 1e-12, "n = {n}: relative residual {res:e}");
        println!(
            "sparse LU ({:?}) n = {n}: nnz(A) = {}, nnz(L+U) = {}, new (symbolic) {:.3} ms, \
             factorize {:.3} ms, solve {:.1} µs, residual {res:.1e}",
            lu.kind(),
            pattern.nnz(),
            lu.factor_nnz(),
            t_new.as_secs_f64() * 1e3,
            t_fact.as_secs_f64() * 1e3,
            t_solve.as_secs_f64() * 1e6,
        );
    }
}
