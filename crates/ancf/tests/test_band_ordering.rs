//! The band solvers' ordering candidate by position along the line
//! (`Model::dofs_by_position`) on a catenary, where messenger and contact wire share their
//! node x and droppers join them.
//!
//! References:
//! * the half-bandwidth is counted by hand: in the node-interleaved order (contact wire
//!   node k, messenger node k, contact wire node k + 1, ...) an element couples the four
//!   coordinates of node k of its wire with those of node k + 1, eight positions on: the
//!   block spans positions 8k..8k + 11, so no entry lies more than 11 from the diagonal. A
//!   dropper sits at a node of both wires (the mesh has a node at each) and couples the two
//!   heights there, four positions apart;
//! * the solution of the `LDLᵀ` in the candidate ordering against the same solver in its
//!   reverse Cuthill–McKee ordering (the ordering changes only the rounding; tolerance
//!   1e-12 relative on a matrix with condition number below 10).

use ancf::band_ldl::BandLdl;
use ancf::{CatenaryParams, SparsityPattern};

/// A 3-span catenary of 0.5 m elements (the EN 50318 line's sections and droppers).
fn catenary_pattern() -> (ancf::Model, SparsityPattern) {
    let params = CatenaryParams {
        n_spans: 3,
        element_length: 0.5,
        ..CatenaryParams::default()
    };
    let cat = params.build().expect("the default catenary builds");
    let n = cat.model.n_dofs();
    let pattern =
        SparsityPattern::from_entries(n, &cat.model.pattern_entries()).expect("a pattern");
    (cat.model, pattern)
}

/// Largest `|pos[i] − pos[j]|` over the entries of the pattern.
fn half_bandwidth(p: &SparsityPattern, pos: &[usize]) -> usize {
    let mut bw = 0;
    for j in 0..p.n() {
        for &i in &p.row_idx()[p.col_ptr()[j]..p.col_ptr()[j + 1]] {
            bw = bw.max(pos[i].abs_diff(pos[j]));
        }
    }
    bw
}

#[test]
fn the_position_order_is_a_permutation_that_interleaves_the_wires() {
    let (model, pattern) = catenary_pattern();
    let n = model.n_dofs();
    let order = model.dofs_by_position();
    let mut pos = vec![usize::MAX; n];
    for (new, &old) in order.iter().enumerate() {
        assert_eq!(pos[old], usize::MAX, "coordinate {old} twice");
        pos[old] = new;
    }
    assert_eq!(order.len(), n);
    // Node by node: contact wire (wire 0) node k, messenger (wire 1) node k, ...
    let off = model.wire_offset(1).expect("two wires");
    assert_eq!(&order[..8], &[0, 1, 2, 3, off, off + 1, off + 2, off + 3]);
    // The bound counted in the module documentation, met exactly.
    assert_eq!(half_bandwidth(&pattern, &pos), 11);
    // The natural order (wire after wire) is as wide as a wire.
    let natural: Vec<usize> = (0..n).collect();
    assert!(half_bandwidth(&pattern, &natural) >= off);
}

#[test]
fn the_ldlt_keeps_the_narrower_candidate_and_solves_alike() {
    let (model, pattern) = catenary_pattern();
    let n = model.n_dofs();
    // A symmetric, strictly diagonally dominant matrix on the catenary's pattern, as CSR
    // (the pattern is structurally symmetric: the columns are the rows).
    let (cp, ri) = (pattern.col_ptr(), pattern.row_idx());
    let mut vals = vec![0.0; ri.len()];
    for j in 0..n {
        for (k, &i) in ri[cp[j]..cp[j + 1]].iter().enumerate() {
            let (a, b) = (i.min(j) as f64, i.max(j) as f64);
            vals[cp[j] + k] = if i == j {
                0.0
            } else {
                -0.5 - 0.4 * (0.37 * a + 0.11 * b).sin()
            };
        }
    }
    for j in 0..n {
        let off: f64 = (cp[j]..cp[j + 1])
            .filter(|&k| ri[k] != j)
            .map(|k| vals[k].abs())
            .sum();
        let d = (cp[j]..cp[j + 1]).find(|&k| ri[k] == j).expect("diagonal");
        vals[d] = 1.25 * off + 1.0;
    }
    let candidate = model.dofs_by_position();
    let rcm = BandLdl::new(n, cp, ri, &vals).expect("SPD band");
    let mut by_x = BandLdl::with_candidate(n, cp, ri, &vals, Some(&candidate)).expect("SPD band");
    // 11 padded to a multiple of 8; reverse Cuthill–McKee is wider on this line.
    assert_eq!(by_x.bandwidth(), 16);
    assert!(rcm.bandwidth() > 16, "RCM {}", rcm.bandwidth());
    assert_eq!(by_x.perm(), Some(&candidate[..]));
    let mut rcm = rcm;
    let b: Vec<f64> = (0..n).map(|i| (0.013 * i as f64).cos()).collect();
    let (mut x1, mut x2) = (b.clone(), b.clone());
    rcm.solve(&mut x1);
    by_x.solve(&mut x2);
    let scale = x1.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let err = x1
        .iter()
        .zip(&x2)
        .fold(0.0_f64, |m, (a, c)| m.max((a - c).abs()));
    assert!(err < 1e-12 * scale, "orderings differ by {err:e}");
    // A candidate that is not a permutation is ignored: the choice of `new` again.
    let mut bad = candidate.clone();
    bad[1] = bad[0];
    let ignored = BandLdl::with_candidate(n, cp, ri, &vals, Some(&bad)).expect("SPD band");
    assert_eq!(ignored.bandwidth(), rcm.bandwidth());
    assert_eq!(ignored.perm(), rcm.perm());
    let short = BandLdl::with_candidate(n, cp, ri, &vals, Some(&candidate[1..])).expect("SPD");
    assert_eq!(short.perm(), rcm.perm());
}
