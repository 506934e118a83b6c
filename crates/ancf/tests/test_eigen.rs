//! `ancf::eigen::lowest_modes` against the closed-form spectrum of a discrete taut string.

use ancf::eigen::{lowest_modes, EigenSettings};

/// Solves `(a·tridiag(−1, 2, −1) − σ·m·I)·x = b` in place (Thomas algorithm).
fn thomas(n: usize, a: f64, m: f64, shift: f64, b: &mut [f64]) {
    let diag = 2.0 * a - shift * m;
    let off = -a;
    let mut c = vec![0.0; n];
    c[0] = off / diag;
    b[0] /= diag;
    for i in 1..n {
        let d = diag - off * c[i - 1];
        c[i] = off / d;
        b[i] = (b[i] - off * b[i - 1]) / d;
    }
    for i in (0..n - 1).rev() {
        b[i] -= c[i] * b[i + 1];
    }
}

/// A string of n interior masses m = ρA·h on springs T/h, fixed ends: its eigenvalues are
/// `λ_k = 4T/(ρA·h²)·sin²(kπ/(2(n+1)))` (the discrete string, e.g. Strang, *Computational
/// Science and Engineering*, §1.5). Every eigenvalue below the cut is found, in order, to
/// 1e-9 relative; the vectors are M-orthonormal to 1e-10 and satisfy `K·φ = λ·M·φ` to 1e-8
/// of `‖K·φ‖`; the count equals the closed-form count.
#[test]
fn discrete_string_spectrum() {
    let (n, tension, rho_a, length) = (400usize, 2.0e4, 1.35, 100.0);
    let h = length / (n + 1) as f64;
    let (a, m) = (tension / h, rho_a * h);
    let exact = |k: usize| {
        let s = (k as f64 * std::f64::consts::PI / (2.0 * (n + 1) as f64)).sin();
        4.0 * tension / (rho_a * h * h) * s * s
    };
    // Cut between modes 60 and 61.
    let cut = 0.5 * (exact(60) + exact(61));
    let shift = -0.5 * exact(1);
    let modes = lowest_modes(
        n,
        |x, y| {
            for (yi, xi) in y.iter_mut().zip(x) {
                *yi = m * xi;
            }
        },
        |b| {
            thomas(n, a, m, shift, b);
            Ok(())
        },
        || false,
        EigenSettings {
            shift,
            max_value: cut,
            max_steps: n,
            tolerance: 1e-12,
        },
    )
    .expect("eigen solution")
    .expect("not interrupted");
    assert_eq!(modes.len(), 60, "count below the cut");
    for (k, &lam) in modes.values().iter().enumerate() {
        let e = exact(k + 1);
        assert!(((lam - e) / e).abs() < 1e-9, "mode {}: {lam} vs {e}", k + 1);
    }
    for i in 0..modes.len() {
        let phi = modes.vector(i);
        // K·φ − λ·M·φ.
        let mut r = 0.0_f64;
        let mut kn = 0.0_f64;
        for j in 0..n {
            let left = if j > 0 { phi[j - 1] } else { 0.0 };
            let right = if j + 1 < n { phi[j + 1] } else { 0.0 };
            let kphi = a * (2.0 * phi[j] - left - right);
            r = r.max((kphi - modes.values()[i] * m * phi[j]).abs());
            kn = kn.max(kphi.abs());
        }
        assert!(r <= 1e-8 * kn, "mode {i}: residual {r:e} of {kn:e}");
        for k in 0..=i {
            let g: f64 = phi
                .iter()
                .zip(modes.vector(k))
                .map(|(x, y)| m * x * y)
                .sum();
            let want = if i == k { 1.0 } else { 0.0 };
            assert!((g - want).abs() < 1e-10, "φ{i}ᵀMφ{k} = {g}");
        }
    }
}

/// A cut that the step limit cannot reach is an error naming the cut, not a short list.
#[test]
fn too_few_steps_is_an_error() {
    let n = 200;
    let err = lowest_modes(
        n,
        |x, y| y.copy_from_slice(x),
        |b| {
            thomas(n, 1.0, 1.0, -1e-3, b);
            Ok(())
        },
        || false,
        EigenSettings {
            shift: -1e-3,
            max_value: 3.9,
            max_steps: 20,
            tolerance: 1e-12,
        },
    )
    .expect_err("20 steps cannot give ~190 modes");
    assert!(err.to_string().contains("max_value"), "{err}");
}

/// A stop request is answered within one Lanczos step with `Ok(None)`.
#[test]
fn a_stop_request_ends_the_solution() {
    let n = 300;
    let mut polls = 0;
    let out = lowest_modes(
        n,
        |x, y| y.copy_from_slice(x),
        |b| {
            thomas(n, 1.0, 1.0, -1e-3, b);
            Ok(())
        },
        || {
            polls += 1;
            polls > 5
        },
        EigenSettings {
            shift: -1e-3,
            max_value: 3.9,
            max_steps: n,
            tolerance: 1e-12,
        },
    )
    .expect("no error");
    assert!(out.is_none());
    assert_eq!(polls, 6);
}
