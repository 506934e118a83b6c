//! The cable-element force kernel of the time loop, four elements at a time.
//!
//! [`CableElement::add_force`](crate::element::CableElement::add_force) evaluates one element;
//! its Gauss-point arithmetic is a long dependent chain (a square root and a division per
//! point), so a scalar loop leaves most of the core idle. Here the same formulas run on four
//! elements side by side, one per lane of [`Lanes`]: LLVM turns each `Lanes<4>` operation
//! into packed instructions (two SSE2 or one AVX register op), and [`add_wire_forces`]
//! switches to an AVX build of the same code when the CPU has it (detected at run time, so
//! the wheel stays portable). Every lane does the same IEEE operations as the scalar
//! kernel's formulas, so the result does not depend on the instruction set.
//!
//! The formulas are those of the [element module](crate::element), rewritten on the parent
//! coordinate `ξ ∈ [0, 1]` so that elements of different lengths share one table: with
//! `d = r₁ − r₂`, `φ₁ = 6(ξ² − ξ)`, `φ₂ = 1 − 4ξ + 3ξ²`, `φ₄ = 3ξ² − 2ξ`,
//!
//! ```text
//! r′ = φ₁ d / L + φ₂ r₁′ + φ₄ r₂′
//! r″ = φ₁′ d / L² + (φ₂′ r₁′ + φ₄′ r₂′) / L
//! ```
//!
//! and, because `∂r′/∂r₂ = −∂r′/∂r₁` (and likewise for `r″`), the elastic forces on the two
//! nodal positions are equal and opposite; only the drag breaks that symmetry.

use std::ops::{Add, AddAssign, Mul, Neg, Sub};

use crate::element::{CableSection, GAUSS_POINTS};
use crate::{AncfError, Result};

/// `N` `f64` lanes with element-wise arithmetic (one element per lane).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Lanes<const N: usize>(pub [f64; N]);

// Four lanes are used (one AVX register, two SSE2 ones). Eight lanes with AVX-512 were
// measured at 3 % less for the whole paper case on the project's machine: not worth a
// third code path.

impl<const N: usize> Lanes<N> {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Lanes([x; N])
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        Lanes(std::array::from_fn(|k| f(self.0[k])))
    }
    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        Lanes(std::array::from_fn(|k| f(self.0[k], o.0[k])))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.map(f64::abs)
    }
    #[inline(always)]
    fn recip(self) -> Self {
        self.map(|x| 1.0 / x)
    }
}

impl<const N: usize> Add for Lanes<N> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        self.zip(o, |a, b| a + b)
    }
}
impl<const N: usize> Sub for Lanes<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        self.zip(o, |a, b| a - b)
    }
}
impl<const N: usize> Mul for Lanes<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        self.zip(o, |a, b| a * b)
    }
}
impl<const N: usize> Mul<Lanes<N>> for f64 {
    type Output = Lanes<N>;
    #[inline(always)]
    fn mul(self, o: Lanes<N>) -> Lanes<N> {
        o.map(|b| self * b)
    }
}
impl<const N: usize> Neg for Lanes<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|a| -a)
    }
}
impl<const N: usize> AddAssign for Lanes<N> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

/// Parent-element values at one Gauss point (see the module documentation).
#[derive(Clone, Copy, Debug)]
struct ParentPoint {
    /// Weight on [0, 1] (sums to 1): `ds = w L`.
    w: f64,
    /// `φ₁, φ₂, φ₄` (first derivatives times L, on the d, r₁′, r₂′ groups).
    p1: f64,
    p2: f64,
    p4: f64,
    /// `φ₁′, φ₂′, φ₄′` (second derivatives times L², L, L).
    q1: f64,
    q2: f64,
    q4: f64,
    /// Shape functions `S₁`, `S₂/L`, `S₃`, `S₄/L`.
    s1: f64,
    s2: f64,
    s3: f64,
    s4: f64,
}

/// One parent-element Gauss point from the element module's rule.
const fn parent_point(g: usize) -> ParentPoint {
    let (t, w) = crate::element::gauss_rule(g);
    let xi = 0.5 * (1.0 + t);
    let x2 = xi * xi;
    let x3 = x2 * xi;
    ParentPoint {
        w: 0.5 * w,
        p1: 6.0 * (x2 - xi),
        p2: 1.0 - 4.0 * xi + 3.0 * x2,
        p4: 3.0 * x2 - 2.0 * xi,
        q1: 12.0 * xi - 6.0,
        q2: 6.0 * xi - 4.0,
        q4: 6.0 * xi - 2.0,
        s1: 1.0 - 3.0 * x2 + 2.0 * x3,
        s2: xi - 2.0 * x2 + x3,
        s3: 3.0 * x2 - 2.0 * x3,
        s4: x3 - x2,
    }
}

/// The Gauss table on the parent element.
const PARENT: [ParentPoint; GAUSS_POINTS] = {
    let mut t = [parent_point(0); GAUSS_POINTS];
    let mut g = 1;
    while g < GAUSS_POINTS {
        t[g] = parent_point(g);
        g += 1;
    }
    t
};

/// Four elements' inputs: coordinates and velocities (`[coordinate][lane]`) and lengths.
struct Batch<const N: usize> {
    e: [Lanes<N>; 8],
    ed: [Lanes<N>; 8],
    length: Lanes<N>,
}

/// Internal (elastic + Kelvin–Voigt) plus drag forces of four elements of one section, in
/// the order and sign of [`CableElement::add_force`](crate::element::CableElement::add_force).
#[inline(always)]
fn kernel<const N: usize>(sec: &CableSection, drag: f64, b: &Batch<N>) -> [Lanes<N>; 8] {
    let (ea, da) = (sec.axial_stiffness, sec.axial_damping);
    let (ei, di) = (sec.bending_stiffness, sec.bending_damping);
    let e = &b.e;
    let ed = &b.ed;
    let len = b.length;
    let inv_l = len.recip();
    let inv_l2 = inv_l * inv_l;
    let (dx, dz) = (e[0] - e[4], e[1] - e[5]);
    let (vdx, vdz) = (ed[0] - ed[4], ed[1] - ed[5]);
    let zero = Lanes::splat(0.0);
    // Elastic force on r₁ (that on r₂ is its opposite), r₁′, r₂′; drag on z₁, z₁′, z₂, z₂′.
    let (mut f1x, mut f1z, mut f2x, mut f2z, mut f4x, mut f4z) =
        (zero, zero, zero, zero, zero, zero);
    let (mut d1, mut d2, mut d3, mut d4) = (zero, zero, zero, zero);
    for gp in PARENT {
        let c1 = gp.p1 * inv_l;
        let c1b = gp.q1 * inv_l2;
        let c2b = gp.q2 * inv_l;
        let c4b = gp.q4 * inv_l;
        let ax = c1 * dx + gp.p2 * e[2] + gp.p4 * e[6];
        let az = c1 * dz + gp.p2 * e[3] + gp.p4 * e[7];
        let bx = c1b * dx + c2b * e[2] + c4b * e[6];
        let bz = c1b * dz + c2b * e[3] + c4b * e[7];
        let vax = c1 * vdx + gp.p2 * ed[2] + gp.p4 * ed[6];
        let vaz = c1 * vdz + gp.p2 * ed[3] + gp.p4 * ed[7];
        let vbx = c1b * vdx + c2b * ed[2] + c4b * ed[6];
        let vbz = c1b * vdz + c2b * ed[3] + c4b * ed[7];
        let n2 = ax * ax + az * az;
        let n = n2.sqrt();
        let inv_n = n.recip();
        let inv_n2 = inv_n * inv_n;
        let m = inv_n2 * inv_n;
        let kappa = (ax * bz - az * bx) * m;
        let (tx, tz) = (ax * inv_n, az * inv_n);
        let k3 = 3.0 * (kappa * inv_n2);
        let dk0 = m * bz - k3 * ax;
        let dk1 = -(m * bx) - k3 * az;
        let dk2 = -(m * az);
        let dk3 = m * ax;
        let ds = gp.w * len;
        let eps_dot = tx * vax + tz * vaz;
        let kap_dot = dk0 * vax + dk1 * vaz + dk2 * vbx + dk3 * vbz;
        let axial = ds * (ea * (n - Lanes::splat(1.0)) + da * eps_dot);
        let moment = ds * (ei * kappa + di * kap_dot);
        let gax = tx * axial + dk0 * moment;
        let gaz = tz * axial + dk1 * moment;
        let gbx = dk2 * moment;
        let gbz = dk3 * moment;
        f1x += c1 * gax + c1b * gbx;
        f1z += c1 * gaz + c1b * gbz;
        f2x += gp.p2 * gax + c2b * gbx;
        f2z += gp.p2 * gaz + c2b * gbz;
        f4x += gp.p4 * gax + c4b * gbx;
        f4z += gp.p4 * gaz + c4b * gbz;
        // Vertical velocity of the material point and its quadratic drag.
        let s2 = gp.s2 * len;
        let s4 = gp.s4 * len;
        let zd = gp.s1 * ed[1] + s2 * ed[3] + gp.s3 * ed[5] + s4 * ed[7];
        let pd = drag * (zd.abs() * zd * ds);
        d1 += gp.s1 * pd;
        d2 += s2 * pd;
        d3 += gp.s3 * pd;
        d4 += s4 * pd;
    }
    [f1x, f1z + d1, f2x, f2z + d2, -f1x, d3 - f1z, f4x, f4z + d4]
}

/// Adds the element forces of one wire into `f`: `lengths[i]` is the reference length of
/// element `i`, whose coordinates are `q[4i..4i + 8]` (velocities likewise in `v`); `q`, `v`
/// and `f` start at the wire's first coordinate.
#[inline(always)]
fn wire_forces<const N: usize>(
    sec: &CableSection,
    drag: f64,
    lengths: &[f64],
    q: &[f64],
    v: &[f64],
    f: &mut [f64],
) {
    let n_el = lengths.len();
    let mut start = 0;
    while start < n_el {
        let lanes = N.min(n_el - start);
        // A short last batch repeats its last element in the spare lanes (discarded).
        let el = |j: usize| start + j.min(lanes - 1);
        let mut b: Batch<N> = Batch {
            e: [Lanes::splat(0.0); 8],
            ed: [Lanes::splat(0.0); 8],
            length: Lanes::splat(0.0),
        };
        for j in 0..N {
            let o = 4 * el(j);
            for k in 0..8 {
                b.e[k].0[j] = q[o + k];
                b.ed[k].0[j] = v[o + k];
            }
            b.length.0[j] = lengths[el(j)];
        }
        let out = kernel(sec, drag, &b);
        for j in 0..lanes {
            let o = 4 * (start + j);
            for k in 0..8 {
                f[o + k] += out[k].0[j];
            }
        }
        start += N;
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
fn wire_forces_avx(
    sec: &CableSection,
    drag: f64,
    lengths: &[f64],
    q: &[f64],
    v: &[f64],
    f: &mut [f64],
) {
    wire_forces::<4>(sec, drag, lengths, q, v, f);
}

/// Adds the internal (elastic and Kelvin–Voigt) and drag forces of a wire's elements into
/// `f`, with the widest instructions the CPU has. `lengths[i]` is the reference length of
/// element `i`; its 8 coordinates are `q[4i..4i + 8]`, its velocities `v[4i..4i + 8]`.
///
/// # Errors
/// [`AncfError::InvalidModel`] if `q`, `v` or `f` is shorter than `4·lengths.len() + 4`.
pub(crate) fn add_wire_forces(
    sec: &CableSection,
    drag: f64,
    lengths: &[f64],
    q: &[f64],
    v: &[f64],
    f: &mut [f64],
) -> Result<()> {
    let need = 4 * lengths.len() + 4;
    if lengths.is_empty() {
        return Ok(());
    }
    if q.len() < need || v.len() < need || f.len() < need {
        return Err(AncfError::InvalidModel(format!(
            "wire state has {} / {} / {} entries, {need} needed",
            q.len(),
            v.len(),
            f.len()
        )));
    }
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the CPU supports AVX (checked just above), the only requirement of
            // `wire_forces_avx`, which is otherwise safe Rust.
            unsafe { wire_forces_avx(sec, drag, lengths, q, v, f) };
            return Ok(());
        }
    }
    wire_forces::<4>(sec, drag, lengths, q, v, f);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::element::CableElement;

    /// Reference: the scalar kernel, element by element. Same formulas, different grouping
    /// of the shape-function products, so agreement to round-off (1e-12 of the largest
    /// force entry) is expected.
    #[test]
    fn batched_forces_match_the_scalar_kernel() {
        let sec = CableSection::circular(0.0128, 1.2e11, 8900.0, 2.0e5);
        let drag = 0.8;
        // 7 elements (one full batch and a short one) of different lengths, a sagging,
        // stretched, moving configuration.
        let lengths = [0.25, 0.3, 0.2, 0.25, 0.27, 0.22, 0.25];
        let n_nodes = lengths.len() + 1;
        let mut q = vec![0.0; 4 * n_nodes];
        let mut v = vec![0.0; 4 * n_nodes];
        let mut x = 0.0;
        for i in 0..n_nodes {
            let s = i as f64;
            q[4 * i] = x * 1.001;
            q[4 * i + 1] = -0.01 * (0.7 * s).sin();
            q[4 * i + 2] = 1.001 + 1e-4 * s;
            q[4 * i + 3] = 0.02 * (0.5 * s).cos();
            v[4 * i] = 1e-3 * s;
            v[4 * i + 1] = 0.3 * (1.3 * s).sin();
            v[4 * i + 2] = 1e-4;
            v[4 * i + 3] = -0.05 * s;
            if i < lengths.len() {
                x += lengths[i];
            }
        }
        let mut batched = vec![0.0; q.len()];
        add_wire_forces(&sec, drag, &lengths, &q, &v, &mut batched).expect("lengths fit");
        let mut scalar = vec![0.0; q.len()];
        for (i, &l) in lengths.iter().enumerate() {
            let el = CableElement::new(l).expect("valid length");
            let e: [f64; 8] = q[4 * i..4 * i + 8].try_into().expect("8 entries");
            let ed: [f64; 8] = v[4 * i..4 * i + 8].try_into().expect("8 entries");
            let mut f = [0.0; 8];
            el.add_force(&sec, drag, &e, &ed, &mut f);
            for k in 0..8 {
                scalar[4 * i + k] += f[k];
            }
        }
        let scale = scalar.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for (k, (a, b)) in batched.iter().zip(&scalar).enumerate() {
            assert!(
                (a - b).abs() <= 1e-12 * scale,
                "entry {k}: batched {a}, scalar {b} (scale {scale})"
            );
        }
    }

    /// The one run-time choice of the nonlinear mode: the AVX build of the batched kernel
    /// (no fused multiply-add) gives the same bits as the portable build, so the nonlinear
    /// results do not depend on the x86-64 CPU. Exact comparison.
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn avx_and_portable_kernels_give_the_same_bits() {
        if !std::arch::is_x86_feature_detected!("avx") {
            return; // nothing to compare on this CPU
        }
        let sec = CableSection::circular(0.0128, 1.2e11, 8900.0, 2.0e5);
        let lengths = [0.25, 0.3, 0.2, 0.25, 0.27, 0.22, 0.25, 0.31, 0.24];
        let n = 4 * (lengths.len() + 1);
        let q: Vec<f64> = (0..n)
            .map(|i| match i % 4 {
                0 => 0.25 * (i / 4) as f64 * 1.001,
                2 => 1.0005,
                _ => 0.01 * (0.37 * i as f64).sin(),
            })
            .collect();
        let v: Vec<f64> = (0..n).map(|i| 0.2 * (1.1 * i as f64).cos()).collect();
        let mut portable = vec![0.0; n];
        super::wire_forces::<4>(&sec, 0.8, &lengths, &q, &v, &mut portable);
        let mut avx = vec![0.0; n];
        // SAFETY: AVX is available (checked above).
        unsafe { super::wire_forces_avx(&sec, 0.8, &lengths, &q, &v, &mut avx) };
        assert_eq!(portable, avx);
    }

    #[test]
    fn short_state_is_an_error() {
        let sec = CableSection::circular(0.0128, 1.2e11, 8900.0, 0.0);
        let q = vec![0.0; 7];
        let mut f = vec![0.0; 7];
        assert!(add_wire_forces(&sec, 0.0, &[0.25], &q, &q, &mut f).is_err());
    }
}
