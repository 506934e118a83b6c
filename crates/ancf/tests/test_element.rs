//! Tests of the planar ANCF cable element (`ancf::element`).
//!
//! Each test states its reference and the tolerance with the reason for it.

use super::common;

use ancf::element::{CableElement, CableSection, Mat8, Vec8};
use nalgebra::Vector2;

/// The contact-wire section of the reference paper: d = 15.49 mm, E = 130 GPa,
/// ρ = 8920 kg/m³, Kelvin–Voigt D = 3.239e7 Pa·s.
fn paper_section() -> CableSection {
    CableSection::circular(15.49e-3, 130e9, 8920.0, 3.239e7)
}

/// A section with only one non-zero stiffness/damping term (`which` = 0..4 for EA,
/// EI, DA, DI), used to check each contribution on its own scale.
fn single_term_section(which: usize) -> CableSection {
    let mut v = [0.0; 4];
    v[which] = 1.0;
    CableSection {
        axial_stiffness: v[0],
        bending_stiffness: v[1],
        mass_per_length: 1.0,
        axial_damping: v[2],
        bending_damping: v[3],
    }
}

/// Element vector of a straight element of reference length `l` whose node 1 is
/// at `origin`, rotated by `angle` (rad, counter-clockwise from +x) and uniformly
/// stretched so that `|r′| = stretch`.
fn straight(l: f64, origin: Vector2<f64>, angle: f64, stretch: f64) -> Vec8 {
    let t = Vector2::new(angle.cos(), angle.sin()) * stretch;
    let p2 = origin + t * l;
    Vec8::from_column_slice(&[origin.x, origin.y, t.x, t.y, p2.x, p2.y, t.x, t.y])
}

/// Element vector sampling a circle of radius `r` (centre above node 1, unit
/// stretch): node 1 at the origin with tangent +x, node 2 at arc length `l`.
fn arc(l: f64, r: f64) -> Vec8 {
    let phi = l / r;
    Vec8::from_column_slice(&[
        0.0,
        0.0,
        1.0,
        0.0,
        r * phi.sin(),
        r * (1.0 - phi.cos()),
        phi.cos(),
        phi.sin(),
    ])
}

/// A generic state: an arc (R = 6 m) of a 2 m element, stretched by 0.2 %, rotated
/// by 25°, translated, and perturbed so that no symmetry remains; plus a generic
/// velocity. Returns `(element, e, ė)`.
fn generic_state() -> (CableElement, Vec8, Vec8) {
    let l = 2.0;
    let el = CableElement::new(l).unwrap();
    let base = arc(l, 6.0);
    let (c, s) = (25f64.to_radians().cos(), 25f64.to_radians().sin());
    let stretch = 1.002;
    let mut e = Vec8::zeros();
    for node in 0..2 {
        let p = Vector2::new(base[4 * node], base[4 * node + 1]) * stretch;
        let d = Vector2::new(base[4 * node + 2], base[4 * node + 3]) * stretch;
        let rot = |v: Vector2<f64>| Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y);
        let (p, d) = (rot(p), rot(d));
        e[4 * node] = p.x + 1.3;
        e[4 * node + 1] = p.y - 0.4;
        e[4 * node + 2] = d.x;
        e[4 * node + 3] = d.y;
    }
    let perturb = Vec8::from_column_slice(&[1e-3, -2e-3, 3e-3, -1e-3, -2e-3, 1e-3, -2e-3, 4e-3]);
    let ed = Vec8::from_column_slice(&[0.3, -0.5, 0.02, 0.04, -0.2, 0.7, -0.03, 0.01]);
    (el, e + perturb, ed)
}

fn max_abs(m: &Mat8) -> f64 {
    m.iter().fold(0.0_f64, |acc, v| acc.max(v.abs()))
}

fn force(el: &CableElement, sec: &CableSection, e: &Vec8, ed: &Vec8) -> Vec8 {
    let mut f = Vec8::zeros();
    el.internal_force(sec, e, ed, &mut f);
    f
}

/// Central finite-difference Jacobian of `g` at `x` with step `h`.
fn fd_jacobian(g: impl Fn(&Vec8) -> Vec8, x: &Vec8, h: f64) -> Mat8 {
    let mut j = Mat8::zeros();
    for col in 0..8 {
        let mut xp = *x;
        let mut xm = *x;
        xp[col] += h;
        xm[col] -= h;
        j.set_column(col, &((g(&xp) - g(&xm)) / (2.0 * h)));
    }
    j
}

/// Relative max-norm difference `max|a − b| / max|b|`.
fn rel_err(a: &Mat8, b: &Mat8) -> f64 {
    max_abs(&(a - b)) / max_abs(b)
}

// Reference: central finite differences of `internal_force` w.r.t. e and ė.
// Tolerance 1e-6 relative (max norm): with h = 1e-6 (coordinates ~1 m, slopes ~1)
// the truncation error O(h²) and the round-off error O(ε_mach |f| / h) are both
// below ~1e-9 relative, so 1e-6 leaves a wide margin while any wrong term (which
// would be O(1) relative) fails. The paper section is dominated by EA, so each of
// the four terms (EA, EI, DA, DI) is also checked alone on its own scale.
#[test]
fn jacobians_match_finite_differences() {
    let (el, e, ed) = generic_state();
    let mut sections = vec![("paper", paper_section())];
    for (i, name) in ["EA", "EI", "DA", "DI"].iter().enumerate() {
        sections.push((name, single_term_section(i)));
    }
    for (name, sec) in sections {
        let mut f = Vec8::zeros();
        let mut k = Mat8::zeros();
        let mut c = Mat8::zeros();
        el.internal_force_jacobian(&sec, &e, &ed, &mut f, &mut k, &mut c);

        let f_ref = force(&el, &sec, &e, &ed);
        assert!(
            (f - f_ref).amax() <= 1e-14 * f_ref.amax(),
            "{name}: f of the Jacobian routine differs from internal_force"
        );

        let k_fd = fd_jacobian(|x| force(&el, &sec, x, &ed), &e, 1e-6);
        let ek = rel_err(&k, &k_fd);
        println!("{name}: K rel err {ek:.3e}");
        assert!(ek < 1e-6, "{name}: K relative error {ek:.3e}");

        if sec.axial_damping > 0.0 || sec.bending_damping > 0.0 {
            // f is linear in ė: the central difference is exact up to round-off.
            let c_fd = fd_jacobian(|v| force(&el, &sec, &e, v), &ed, 1e-4);
            let ec = rel_err(&c, &c_fd);
            println!("{name}: C rel err {ec:.3e}");
            assert!(ec < 1e-6, "{name}: C relative error {ec:.3e}");
            assert_eq!(c, c.transpose(), "C must be exactly symmetric");
        } else {
            assert_eq!(max_abs(&c), 0.0);
        }
    }
}

// Reference: central FD of `add_drag`'s force w.r.t. ė; tolerance 1e-6 relative
// (|ż|ż is C¹ and smooth away from ż = 0; the generic velocity keeps ż ≠ 0 at the
// Gauss points, so the FD error is O(h²) ≈ 1e-10 relative).
// Sign: a uniform upward velocity must give a positive (resisting) resultant
// coeff·ż²·L, exact for a constant ż (Gauss rule exact for the cubic S).
#[test]
fn drag_jacobian_and_sign() {
    let (el, _e, ed) = generic_state();
    // ½ ρ_air C_D d with ρ_air = 1.225 kg/m³, C_D = 1.0, d = 15.49 mm.
    let coeff = 0.5 * 1.225 * 1.0 * 15.49e-3;
    let drag = |v: &Vec8| {
        let mut f = Vec8::zeros();
        el.add_drag(coeff, v, &mut f, None);
        f
    };
    let mut f = Vec8::from_element(1.0);
    let mut c = Mat8::from_element(1.0);
    el.add_drag(coeff, &ed, &mut f, Some(&mut c));
    // add_drag must add, not overwrite.
    assert!((f - Vec8::from_element(1.0) - drag(&ed)).amax() <= 1e-15);
    let c = c - Mat8::from_element(1.0);
    let c_fd = fd_jacobian(drag, &ed, 1e-6);
    let err = rel_err(&c, &c_fd);
    println!("drag C rel err {err:.3e}");
    assert!(err < 1e-6, "drag C relative error {err:.3e}");

    let zd = 0.8;
    let up = Vec8::from_column_slice(&[0.0, zd, 0.0, 0.0, 0.0, zd, 0.0, 0.0]);
    let f = drag(&up);
    let total = f[1] + f[5];
    let expected = coeff * zd * zd * el.length();
    assert!(
        (total - expected).abs() <= 1e-12 * expected,
        "{total} vs {expected}"
    );
    assert_eq!(f[0] + f[4], 0.0, "drag has no horizontal component");
}

// Reference: central FD of `strain_energy` (undamped: ė = 0). Tolerance 1e-6
// relative to max|f|: with h = 1e-6 the truncation error is O(h²) and the round-off
// O(ε_mach U / h) ≈ 1e-8 N against forces of ~1e4 N (paper section); the EI-only
// section checks the bending part on its own scale.
#[test]
fn force_is_gradient_of_strain_energy() {
    let (el, e, _) = generic_state();
    let zero = Vec8::zeros();
    for sec in [paper_section(), single_term_section(1)] {
        let f = force(&el, &sec, &e, &zero);
        let h = 1e-6;
        let mut g = Vec8::zeros();
        for j in 0..8 {
            let mut ep = e;
            let mut em = e;
            ep[j] += h;
            em[j] -= h;
            g[j] = (el.strain_energy(&sec, &ep) - el.strain_energy(&sec, &em)) / (2.0 * h);
        }
        let err = (f - g).amax() / f.amax();
        println!("grad U rel err {err:.3e}");
        assert!(err < 1e-6, "force vs dU/de relative error {err:.3e}");
    }
}

// Reference: a rigid-body placement of a straight, unstretched element has ε = κ = 0
// exactly, and a rigid-body velocity (translation + rotation rate) has ε̇ = κ̇ = 0, so
// the internal force must vanish. Tolerance 1e-9·EA: the only error is round-off in
// |r′| − 1 (~1e-16) times EA, far below the tolerance.
#[test]
fn rigid_body_motion_gives_zero_force() {
    let sec = paper_section();
    let l = 1.7;
    let el = CableElement::new(l).unwrap();
    for (origin, angle) in [
        (Vector2::new(0.0, 0.0), 0.0),
        (Vector2::new(3.7, -1.2), 0.0),
        (Vector2::new(-12.5, 5.3), 37f64.to_radians()),
        (Vector2::new(100.0, 0.0), -2.4),
    ] {
        let e = straight(l, origin, angle, 1.0);
        // Rigid velocity: translation (0.4, -1.1) plus rotation ω = 0.7 rad/s about node 1.
        let w = 0.7;
        let (v0x, v0z) = (0.4, -1.1);
        let mut ed = Vec8::zeros();
        for node in 0..2 {
            let dx = e[4 * node] - origin.x;
            let dz = e[4 * node + 1] - origin.y;
            ed[4 * node] = v0x - w * dz;
            ed[4 * node + 1] = v0z + w * dx;
            ed[4 * node + 2] = -w * e[4 * node + 3];
            ed[4 * node + 3] = w * e[4 * node + 2];
        }
        let f = force(&el, &sec, &e, &ed);
        let rel = f.amax() / sec.axial_stiffness;
        println!("rigid angle {angle:.3}: max|f|/EA = {rel:.3e}");
        assert!(rel < 1e-9, "rigid-body force {rel:.3e}·EA");
        assert!(el.strain_energy(&sec, &e) < 1e-9 * sec.axial_stiffness * l);
    }
}

// Reference: a straight element uniformly stretched to |r′| = 1 + ε0 carries N = EA ε0,
// so the end forces are ∓EA ε0 t (node 1 / node 2, t the unit axis) and the slope
// entries vanish (∫S₂′ = ∫S₄′ = 0). Tolerance 1e-10 relative to EA ε0: the Gauss
// rule integrates the (quadratic) S′ exactly, leaving only round-off.
#[test]
fn uniform_stretch_gives_axial_end_forces() {
    let sec = paper_section();
    let l = 2.5;
    let el = CableElement::new(l).unwrap();
    let eps0 = 1.5e-3;
    let angle: f64 = 0.3;
    let t = Vector2::new(angle.cos(), angle.sin());
    let e = straight(l, Vector2::new(4.0, 1.0), angle, 1.0 + eps0);
    let f = force(&el, &sec, &e, &Vec8::zeros());
    let n = sec.axial_stiffness * eps0;
    let expected =
        Vec8::from_column_slice(&[-n * t.x, -n * t.y, 0.0, 0.0, n * t.x, n * t.y, 0.0, 0.0]);
    let err = (f - expected).amax() / n;
    println!("uniform stretch rel err {err:.3e}");
    assert!(err < 1e-10, "end forces relative error {err:.3e}");
    for xi in [0.0, 0.2, 0.5, 0.9, 1.0] {
        assert!((el.axial_strain(&e, xi) - eps0).abs() < 1e-14);
        assert!(el.curvature(&e, xi).abs() < 1e-12);
    }
}

// Reference: the exact curvature of a circle, κ = 1/R (positive: the arc turns
// counter-clockwise). The element only interpolates the circle by a cubic Hermite
// polynomial; the classical error bound for cubic Hermite interpolation of the
// second derivative, |f″ − p″| ≤ h²/12·max|f⁗|, with |x⁗|, |z⁗| ≤ 1/R³, bounds the
// relative curvature error by √2/12·(L/R)² (the O((L/R)³) slope error is smaller).
// For L/R = 0.1 this is 1.18e-3; the test also checks the O((L/R)²) convergence by
// halving L (error ratio ≈ 4, accepted in [3, 5]).
#[test]
fn circular_arc_curvature() {
    let r = 10.0;
    let mut max_err = [0.0_f64; 2];
    for (k, l) in [1.0, 0.5].into_iter().enumerate() {
        let el = CableElement::new(l).unwrap();
        let e = arc(l, r);
        let bound = 2f64.sqrt() / 12.0 * (l / r).powi(2);
        for i in 0..=20 {
            let xi = i as f64 / 20.0;
            let kappa = el.curvature(&e, xi);
            let err = (kappa * r - 1.0).abs();
            assert!(err <= bound, "L = {l}, ξ = {xi}: κR = {}", kappa * r);
            max_err[k] = max_err[k].max(err);
            // Positions are reproduced to O((L/R)⁴): check against the circle.
            let p = el.position(&e, xi);
            let phi = xi * l / r;
            let d = (p - Vector2::new(r * phi.sin(), r * (1.0 - phi.cos()))).norm();
            assert!(d <= (l / r).powi(4) * r / 384.0 * 2f64.sqrt() * 1.01);
        }
        println!(
            "L/R = {}: max |κR − 1| = {:.3e} (bound {bound:.3e})",
            l / r,
            max_err[k]
        );
    }
    let ratio = max_err[0] / max_err[1];
    println!("convergence ratio {ratio:.3}");
    assert!((3.0..5.0).contains(&ratio), "curvature error ratio {ratio}");
}

// Reference: the closed-form consistent mass matrix of the cubic Hermite element,
// ρA L/420 · [156, 22L, 54, −13L; 4L², 13L, −3L²; 156, −22L; 4L²] per direction; the
// total mass Σ M_ij over the translational x (or z) entries equals ρA L. The Gauss
// rule integrates the degree-6 integrand exactly, so the tolerance is round-off
// (1e-13 relative). Positive definiteness: Cholesky must succeed.
#[test]
fn mass_matrix_properties() {
    let rho_a = paper_section().mass_per_length;
    let l = 1.3;
    let el = CableElement::new(l).unwrap();
    let m = el.mass_matrix(rho_a);
    let total_x = m[(0, 0)] + m[(0, 4)] + m[(4, 0)] + m[(4, 4)];
    let total_z = m[(1, 1)] + m[(1, 5)] + m[(5, 1)] + m[(5, 5)];
    let mass = rho_a * l;
    assert!(
        (total_x - mass).abs() <= 1e-13 * mass,
        "{total_x} vs {mass}"
    );
    assert!((total_z - mass).abs() <= 1e-13 * mass);
    assert_eq!(m, m.transpose());
    assert!(m.cholesky().is_some(), "mass matrix not positive definite");
    let c = rho_a * l / 420.0;
    let reference = [
        [156.0, 22.0 * l, 54.0, -13.0 * l],
        [22.0 * l, 4.0 * l * l, 13.0 * l, -3.0 * l * l],
        [54.0, 13.0 * l, 156.0, -22.0 * l],
        [-13.0 * l, -3.0 * l * l, -22.0 * l, 4.0 * l * l],
    ];
    for i in 0..4 {
        for j in 0..4 {
            for d in 0..2 {
                let v = m[(2 * i + d, 2 * j + d)];
                assert!((v - c * reference[i][j]).abs() <= 1e-13 * c * 156.0);
                // No coupling between x and z coordinates.
                assert_eq!(m[(2 * i + d, 2 * j + 1 - d)], 0.0);
            }
        }
    }
}

// Reference: the consistent load of a uniform q is q·[L/2, L²/12, L/2, −L²/12] per
// direction (closed form; the positions sum to qL); a point load at ξ is S(ξ)ᵀ f,
// whose position entries sum to f (S₁ + S₃ = 1) and whose virtual work equals
// f · δr(ξ) for any δe. Tolerance: round-off, 1e-13 relative.
#[test]
fn distributed_and_point_loads() {
    let l = 2.2;
    let el = CableElement::new(l).unwrap();
    let q = Vector2::new(1.5, -paper_section().mass_per_length * 9.81);
    let f = el.distributed_load(q);
    let tol = 1e-13 * q.norm() * l;
    assert!((f[0] + f[4] - q.x * l).abs() <= tol);
    assert!((f[1] + f[5] - q.y * l).abs() <= tol);
    for d in 0..2 {
        assert!((f[d] - q[d] * l / 2.0).abs() <= tol);
        assert!((f[2 + d] - q[d] * l * l / 12.0).abs() <= tol * l);
        assert!((f[4 + d] - q[d] * l / 2.0).abs() <= tol);
        assert!((f[6 + d] + q[d] * l * l / 12.0).abs() <= tol * l);
    }

    let p = Vector2::new(-3.0, 120.0);
    let start = el.point_load(0.0, p);
    assert_eq!(
        start,
        Vec8::from_column_slice(&[p.x, p.y, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    );
    let end = el.point_load(1.0, p);
    assert!(
        (end - Vec8::from_column_slice(&[0.0, 0.0, 0.0, 0.0, p.x, p.y, 0.0, 0.0])).amax()
            < 1e-13 * p.norm()
    );
    let xi = 0.3;
    let fp = el.point_load(xi, p);
    assert!((fp[0] + fp[4] - p.x).abs() <= 1e-13 * p.norm());
    assert!((fp[1] + fp[5] - p.y).abs() <= 1e-13 * p.norm());
    let (_, e, de) = generic_state();
    let el2 = CableElement::new(l).unwrap();
    let dr = el2.position(&(e + de), xi) - el2.position(&e, xi);
    assert!((fp.dot(&de) - p.dot(&dr)).abs() <= 1e-12 * p.norm() * de.amax());
}

// Reference: the defining equation r_x(ξ) = x (to 1e-12 m) and central FD (h = 1e-6)
// of z at fixed x, re-solving ξ for each perturbed e (g, truncation O(h²) ≈ 1e-12,
// round-off ~1e-10 relative; tolerance 1e-6), and of z(x ± h) for dz/dx.
#[test]
fn find_xi_and_height_at_fixed_x() {
    let (el, e, _) = generic_state();
    let (x1, x2) = (e[0], e[4]);
    assert!(x2 > x1);
    assert_eq!(el.find_xi_at_x(&e, x1), Some(0.0));
    assert_eq!(el.find_xi_at_x(&e, x2), Some(1.0));
    assert_eq!(el.find_xi_at_x(&e, x1 - 1e-6), None);
    assert_eq!(el.find_xi_at_x(&e, x2 + 1e-6), None);
    assert_eq!(el.find_xi_at_x(&e, f64::NAN), None);

    for frac in [0.05, 0.31, 0.5, 0.77, 0.98] {
        let x = x1 + frac * (x2 - x1);
        let xi = el.find_xi_at_x(&e, x).expect("x inside the element");
        assert!((0.0..=1.0).contains(&xi));
        assert!((el.position(&e, xi).x - x).abs() < 1e-12);
        let (z, dzdx, g) = el.height_at_x(&e, xi);
        assert!((z - el.position(&e, xi).y).abs() < 1e-15);

        let z_at = |ee: &Vec8, xx: f64| {
            let s = el.find_xi_at_x(ee, xx).expect("inside");
            el.height_at_x(ee, s).0
        };
        let h = 1e-6;
        let slope_fd = (z_at(&e, x + h) - z_at(&e, x - h)) / (2.0 * h);
        assert!(
            (slope_fd - dzdx).abs() < 1e-6 * dzdx.abs().max(1.0),
            "dz/dx {dzdx} vs {slope_fd}"
        );
        let mut g_fd = Vec8::zeros();
        for j in 0..8 {
            let mut ep = e;
            let mut em = e;
            ep[j] += h;
            em[j] -= h;
            g_fd[j] = (z_at(&ep, x) - z_at(&em, x)) / (2.0 * h);
        }
        let err = (g - g_fd).amax() / g_fd.amax();
        println!("ξ = {xi:.4}: g rel err {err:.3e}");
        assert!(err < 1e-6, "g relative error {err:.3e}");
    }

    // A strongly curved element whose x(ξ) is far from linear still converges.
    let el3 = CableElement::new(1.0).unwrap();
    let e3 = Vec8::from_column_slice(&[0.0, 0.0, 0.2, 1.0, 1.0, 0.0, 2.5, -0.4]);
    for x in [0.01, 0.2, 0.6, 0.99] {
        let xi = el3.find_xi_at_x(&e3, x).expect("inside");
        assert!((el3.position(&e3, xi).x - x).abs() < 1e-12);
    }
}

// Invalid inputs are rejected with errors, never panics.
#[test]
fn invalid_inputs_are_errors() {
    for l in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(CableElement::new(l).is_err(), "length {l} accepted");
    }
    assert!(paper_section().validate().is_ok());
    let mut s = paper_section();
    s.axial_stiffness = 0.0;
    assert!(s.validate().is_err());
    let mut s = paper_section();
    s.bending_damping = -1.0;
    assert!(s.validate().is_err());
    let mut s = paper_section();
    s.mass_per_length = f64::NAN;
    assert!(s.validate().is_err());
    let el = CableElement::new(1.0).unwrap();
    assert!((el.length() - 1.0).abs() == 0.0);
}

// Reference: Bisshopp & Drucker (1945), "Large deflection of cantilever beams",
// Q. Appl. Math. 3, 272–275, table of tip deflections for a tip load transverse to
// the undeformed beam: vertical δ/L = 0.3017 (α = PL²/EI = 1), 0.6033 (α = 3),
// 0.8106 (α = 10). Tolerance 1e-3, the precision of the four-digit published values
// with margin. Small-load limit: linear beam theory δ/L = α/3, with a relative
// nonlinear correction O(α²) (≈ 1e-5 at α = 0.01, tolerance 1e-4 relative).
#[test]
fn elastica_reference_matches_published_values() {
    for (alpha, v_ref) in [(1.0, 0.3017), (3.0, 0.6033), (10.0, 0.8106)] {
        let (h, v) = common::elastica::elastica_tip(alpha);
        println!("α = {alpha}: horizontal {h:.5}, vertical {v:.5}");
        assert!(
            (v - v_ref).abs() < 1e-3,
            "α = {alpha}: δ/L = {v} vs {v_ref}"
        );
        assert!(h > 0.0 && h < v);
    }
    let alpha = 0.01;
    let (h, v) = common::elastica::elastica_tip(alpha);
    assert!((v / (alpha / 3.0) - 1.0).abs() < 1e-4, "linear limit {v}");
    assert!(h < v * v, "shortening is second order: {h}");
    assert_eq!(common::elastica::elastica_tip(0.0), (0.0, 0.0));
}

// Reference: `internal_force_jacobian` and `add_drag` (themselves checked against central
// differences above), combined as ck·K + cv·C. The two routines group the same products
// differently, so agreement to round-off (1e-12 of the largest entry) is expected.
#[test]
fn scaled_jacobian_matches_the_separate_jacobians() {
    let (el, e, ed) = generic_state();
    let sec = paper_section();
    let drag = 0.9;
    let (e8, ed8): ([f64; 8], [f64; 8]) = (e.into(), ed.into());
    for &(ck, cv) in &[(1.0, 0.0), (0.0, 1.0), (1.0, 3.7e3), (2.5, -0.4)] {
        let (mut f, mut k, mut c) = (Vec8::zeros(), Mat8::zeros(), Mat8::zeros());
        el.internal_force_jacobian(&sec, &e, &ed, &mut f, &mut k, &mut c);
        el.add_drag(drag, &ed, &mut f, Some(&mut c));
        let reference = k * ck + c * cv;
        let mut scaled = Mat8::zeros();
        el.add_scaled_jacobian(&sec, drag, ck, cv, &e8, &ed8, &mut scaled);
        let err = max_abs(&(scaled - reference)) / max_abs(&reference);
        assert!(
            err <= 1e-12,
            "ck = {ck}, cv = {cv}: relative difference {err:e}"
        );
    }
}
