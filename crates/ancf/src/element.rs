//! Planar gradient-deficient ANCF cable element.
//!
//! # Kinematics
//!
//! The element has two nodes; each node carries four absolute coordinates
//! `[x, z, ∂x/∂s, ∂z/∂s]` (metres, and dimensionless slopes). The element vector is
//! `e = [x₁, z₁, x₁′, z₁′, x₂, z₂, x₂′, z₂′]`.
//!
//! `s` is the material arc length of the stress-free reference configuration, measured
//! from node 1; the element's reference length is `L` and `ξ = s/L ∈ [0, 1]`. The
//! position of the material point `ξ` is the cubic Hermite interpolation
//!
//! ```text
//! r(ξ) = S₁ r₁ + S₂ r₁′ + S₃ r₂ + S₄ r₂′,
//! S₁ = 1 − 3ξ² + 2ξ³,   S₂ = L (ξ − 2ξ² + ξ³),
//! S₃ = 3ξ² − 2ξ³,       S₄ = L (−ξ² + ξ³),
//! ```
//!
//! so that `r(ξ) = N(ξ) e` with the 2×8 matrix `N = [S₁I, S₂I, S₃I, S₄I]`. Primes
//! denote derivatives with respect to `s` (not `ξ`).
//!
//! # Strain measures and energy
//!
//! With `a = r′` and `b = r″`:
//!
//! * axial (engineering) strain `ε = |a| − 1`, so the axial force is exactly `N = EA ε`;
//! * exact planar curvature `κ = (a_x b_z − a_z b_x) / |a|³` (1/m, positive when the
//!   wire turns counter-clockwise in the x–z plane, i.e. towards +z while running in +x).
//!
//! The strain energy is `U = ∫₀ᴸ ½ EA ε² + ½ EI κ² ds` and the Kelvin–Voigt damping
//! (stress `σ = E ε + D ε̇`) adds the generalized force
//! `Q_d = ∫₀ᴸ (D A) ε̇ ∂ε/∂e + (D I) κ̇ ∂κ/∂e ds`.
//!
//! All integrals are evaluated with the same 5-point Gauss–Legendre rule, whose
//! shape-function values are precomputed in [`CableElement::new`]; the force and
//! Jacobian routines use fixed-size `nalgebra` types only and never allocate.
//!
//! # Sign convention
//!
//! Internal, damping and drag forces are returned with the sign of `∂U/∂e`: they
//! appear on the left-hand side of the equation of motion,
//! `M ë + f_int(e, ė) = f_ext`.

use nalgebra::{SMatrix, SVector, Vector2};

use crate::error::AncfError;

/// An 8-vector of element coordinates, velocities or generalized forces.
///
/// Order: `[x₁, z₁, x₁′, z₁′, x₂, z₂, x₂′, z₂′]` (positions in m, slopes dimensionless;
/// the corresponding generalized forces are in N for positions and N·m for slopes).
pub type Vec8 = SVector<f64, 8>;

/// An 8×8 element matrix (mass, stiffness or damping), in the order of [`Vec8`].
pub type Mat8 = SMatrix<f64, 8, 8>;

/// 4-vector `(a_x, a_z, b_x, b_z)` = `(r′, r″)` at a point.
type Vec4 = SVector<f64, 4>;
/// 4×4 matrix over `(a, b)`.
type Mat4 = SMatrix<f64, 4, 4>;
/// Maps `e` to `(r′, r″)`: rows are `S′` (two rows) and `S″` (two rows).
type Mat48 = SMatrix<f64, 4, 8>;

/// Number of Gauss–Legendre points per element.
///
/// Five points integrate polynomials of degree 9 exactly on the element:
/// * the consistent mass matrix (`S_i S_j`, degree 6) and the distributed load
///   (degree 3) are integrated exactly;
/// * the elastic integrands are not polynomial (`|a|`, `|a|⁻³`), but for the
///   near-inextensible, moderately curved states of a contact wire the axial energy
///   behaves like the Green strain `((|a|² − 1)/2)²`, a degree-8 polynomial for
///   a cubic `r`, which five points integrate exactly; the bending term `(a × b)²`
///   is degree 6. Fewer points would leave a noticeable quadrature error in the
///   dominant (EA) part of the stiffness;
/// * two strain measures at five points give ten constraints on the five
///   deformation modes of the element (8 coordinates − 3 rigid-body modes), so the
///   element has no spurious zero-energy modes.
pub const GAUSS_POINTS: usize = 5;

/// Gauss–Legendre abscissae on [−1, 1] (5 points).
const GAUSS_T: [f64; GAUSS_POINTS] = [
    -0.906_179_845_938_664,
    -0.538_469_310_105_683_1,
    0.0,
    0.538_469_310_105_683_1,
    0.906_179_845_938_664,
];

/// Gauss–Legendre weights on [−1, 1] (5 points, sum 2).
const GAUSS_W: [f64; GAUSS_POINTS] = [
    0.236_926_885_056_189_1,
    0.478_628_670_499_366_5,
    0.568_888_888_888_888_9,
    0.478_628_670_499_366_5,
    0.236_926_885_056_189_1,
];

/// Abscissa on [−1, 1] and weight of Gauss point `g` (`g < GAUSS_POINTS`).
pub(crate) const fn gauss_rule(g: usize) -> (f64, f64) {
    (GAUSS_T[g], GAUSS_W[g])
}

/// Cross-section properties of a cable, as stiffness and damping resultants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CableSection {
    /// Axial stiffness `EA`, N.
    pub axial_stiffness: f64,
    /// Bending stiffness `EI`, N·m².
    pub bending_stiffness: f64,
    /// Mass per unit reference length `ρA`, kg/m.
    pub mass_per_length: f64,
    /// Kelvin–Voigt axial damping `D·A`, N·s (axial force `D A ε̇`).
    pub axial_damping: f64,
    /// Kelvin–Voigt bending damping `D·I`, N·m²·s (bending moment `D I κ̇`).
    pub bending_damping: f64,
}

impl CableSection {
    /// Section of a solid circular wire.
    ///
    /// * `diameter` `d`, m: `A = π d²/4`, `I = π d⁴/64`;
    /// * `youngs_modulus` `E`, Pa;
    /// * `density` `ρ`, kg/m³;
    /// * `damping_parameter` `D` of the Kelvin–Voigt law `σ = E ε + D ε̇`, Pa·s.
    ///
    /// Gives `EA`, `EI`, `ρA`, `D·A`, `D·I`. The inputs are not checked here; call
    /// [`CableSection::validate`].
    pub fn circular(
        diameter: f64,
        youngs_modulus: f64,
        density: f64,
        damping_parameter: f64,
    ) -> Self {
        let area = std::f64::consts::PI * diameter * diameter / 4.0;
        let inertia = std::f64::consts::PI * diameter.powi(4) / 64.0;
        CableSection {
            axial_stiffness: youngs_modulus * area,
            bending_stiffness: youngs_modulus * inertia,
            mass_per_length: density * area,
            axial_damping: damping_parameter * area,
            bending_damping: damping_parameter * inertia,
        }
    }

    /// Checks that every property is finite, `EA > 0`, `ρA > 0`, and `EI`, `D·A`,
    /// `D·I ≥ 0`.
    ///
    /// # Errors
    /// [`AncfError::InvalidParameter`] naming the first offending field
    /// (`section.axial_stiffness`, ...).
    pub fn validate(&self) -> crate::Result<()> {
        let positive = [
            ("section.axial_stiffness", self.axial_stiffness),
            ("section.mass_per_length", self.mass_per_length),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(AncfError::invalid(name, value, "a finite value > 0"));
            }
        }
        let non_negative = [
            ("section.bending_stiffness", self.bending_stiffness),
            ("section.axial_damping", self.axial_damping),
            ("section.bending_damping", self.bending_damping),
        ];
        for (name, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(AncfError::invalid(name, value, "a finite value >= 0"));
            }
        }
        Ok(())
    }
}

/// Precomputed data of one Gauss point.
#[derive(Clone, Debug)]
struct GaussPoint {
    /// Integration weight in arc length, `w_g L / 2` (m).
    ds: f64,
    /// Shape functions `S₁..S₄` at the point.
    s: [f64; 4],
    /// First derivatives `dS_i/ds` at the point.
    d1: [f64; 4],
    /// Second derivatives `d²S_i/ds²` at the point.
    d2: [f64; 4],
    /// `B = [S′; S″]` expanded to 4×8, so that `(a, b) = B e`.
    b: Mat48,
}

/// A planar two-node gradient-deficient ANCF cable element of fixed reference
/// length (see the [module documentation](self) for the formulation).
///
/// The element stores only its reference length and the precomputed Gauss-point
/// data; the section is passed to each call, so one element value may serve all
/// elements of the same length.
#[derive(Clone, Debug)]
pub struct CableElement {
    length: f64,
    gauss: [GaussPoint; GAUSS_POINTS],
}

/// Strain measures and their gradients with respect to `(a, b)` at one point.
struct PointStrain {
    eps: f64,
    kappa: f64,
    d_eps: Vec4,
    d_kappa: Vec4,
}

/// `ε`, `κ` and their gradients with respect to `w = (a_x, a_z, b_x, b_z)`.
///
/// `∇ε = (a/|a|, 0)`; with `c = a × b`, `m = |a|⁻³`:
/// `∇κ = m ∇c + c ∇m`, `∇c = (b_z, −b_x, −a_z, a_x)`, `∇m = (−3 a/|a|⁵, 0)`.
/// A vanishing slope `|a| = 0` yields non-finite values (never a panic).
fn point_strain(w: &Vec4) -> PointStrain {
    let (ax, az, bx, bz) = (w[0], w[1], w[2], w[3]);
    let n2 = ax * ax + az * az;
    let n = n2.sqrt();
    let m = 1.0 / (n2 * n);
    let c = ax * bz - az * bx;
    let kappa = c * m;
    let d_eps = Vec4::new(ax / n, az / n, 0.0, 0.0);
    let k3 = 3.0 * kappa / n2;
    let d_kappa = Vec4::new(m * bz - k3 * ax, -m * bx - k3 * az, -m * az, m * ax);
    PointStrain {
        eps: n - 1.0,
        kappa,
        d_eps,
        d_kappa,
    }
}

/// Hessians of `ε` and `κ` with respect to `w = (a, b)`.
///
/// `Hε = [(I − t tᵀ)/|a|, 0; 0, 0]` with `t = a/|a|`;
/// `Hκ = m Hc + ∇c ∇mᵀ + ∇m ∇cᵀ + c Hm`, where `Hc` has `+1` at (a_x, b_z) and
/// `−1` at (a_z, b_x) (and symmetric), and `Hm = [−3 I/|a|⁵ + 15 a aᵀ/|a|⁷, 0; 0, 0]`.
fn point_hessians(w: &Vec4) -> (Mat4, Mat4) {
    let (ax, az, bx, bz) = (w[0], w[1], w[2], w[3]);
    let n2 = ax * ax + az * az;
    let n = n2.sqrt();
    let n5 = n2 * n2 * n;
    let m = 1.0 / (n2 * n);
    let c = ax * bz - az * bx;

    let mut he = Mat4::zeros();
    let inv_n3 = m;
    he[(0, 0)] = (n2 - ax * ax) * inv_n3;
    he[(1, 1)] = (n2 - az * az) * inv_n3;
    he[(0, 1)] = -ax * az * inv_n3;
    he[(1, 0)] = he[(0, 1)];

    let dc = Vec4::new(bz, -bx, -az, ax);
    let dm = Vec4::new(-3.0 * ax / n5, -3.0 * az / n5, 0.0, 0.0);
    let mut hk = dc * dm.transpose() + dm * dc.transpose();
    // m · Hc
    hk[(0, 3)] += m;
    hk[(3, 0)] += m;
    hk[(1, 2)] -= m;
    hk[(2, 1)] -= m;
    // c · Hm
    let n7 = n5 * n2;
    let diag = -3.0 / n5;
    hk[(0, 0)] += c * (diag + 15.0 * ax * ax / n7);
    hk[(1, 1)] += c * (diag + 15.0 * az * az / n7);
    let off = c * 15.0 * ax * az / n7;
    hk[(0, 1)] += off;
    hk[(1, 0)] += off;
    (he, hk)
}

impl CableElement {
    /// Creates an element of stress-free reference length `length` (m) and
    /// precomputes the shape-function values at its Gauss points.
    ///
    /// # Errors
    /// [`AncfError::InvalidParameter`] (`element.length`) unless `length` is finite
    /// and `> 0`.
    pub fn new(length: f64) -> crate::Result<Self> {
        if !(length.is_finite() && length > 0.0) {
            return Err(AncfError::invalid(
                "element.length",
                length,
                "a finite length > 0 m",
            ));
        }
        let proto = CableElement {
            length,
            gauss: std::array::from_fn(|_| GaussPoint {
                ds: 0.0,
                s: [0.0; 4],
                d1: [0.0; 4],
                d2: [0.0; 4],
                b: Mat48::zeros(),
            }),
        };
        let gauss = std::array::from_fn(|g| {
            let xi = 0.5 * (1.0 + GAUSS_T[g]);
            let d1 = proto.shape_ds(xi);
            let d2 = proto.shape_ds2(xi);
            let mut b = Mat48::zeros();
            for i in 0..4 {
                b[(0, 2 * i)] = d1[i];
                b[(1, 2 * i + 1)] = d1[i];
                b[(2, 2 * i)] = d2[i];
                b[(3, 2 * i + 1)] = d2[i];
            }
            GaussPoint {
                ds: 0.5 * GAUSS_W[g] * length,
                s: proto.shape(xi),
                d1,
                d2,
                b,
            }
        });
        Ok(CableElement { length, gauss })
    }

    /// Reference (stress-free) length `L` of the element, m.
    pub fn length(&self) -> f64 {
        self.length
    }

    /// Shape functions `[S₁, S₂, S₃, S₄]` at `ξ` (`S₂`, `S₄` in m, the others
    /// dimensionless). Values outside `[0, 1]` extrapolate the cubics.
    pub fn shape(&self, xi: f64) -> [f64; 4] {
        let l = self.length;
        let x2 = xi * xi;
        let x3 = x2 * xi;
        [
            1.0 - 3.0 * x2 + 2.0 * x3,
            l * (xi - 2.0 * x2 + x3),
            3.0 * x2 - 2.0 * x3,
            l * (x3 - x2),
        ]
    }

    /// First derivatives `dS_i/ds = (dS_i/dξ)/L` at `ξ` (`dS₁/ds`, `dS₃/ds` in 1/m,
    /// the others dimensionless).
    pub fn shape_ds(&self, xi: f64) -> [f64; 4] {
        let inv_l = 1.0 / self.length;
        let x2 = xi * xi;
        [
            6.0 * (x2 - xi) * inv_l,
            1.0 - 4.0 * xi + 3.0 * x2,
            6.0 * (xi - x2) * inv_l,
            3.0 * x2 - 2.0 * xi,
        ]
    }

    /// Second derivatives `d²S_i/ds² = (d²S_i/dξ²)/L²` at `ξ` (`d²S₁/ds²`,
    /// `d²S₃/ds²` in 1/m², the others in 1/m).
    pub fn shape_ds2(&self, xi: f64) -> [f64; 4] {
        let inv_l = 1.0 / self.length;
        let inv_l2 = inv_l * inv_l;
        [
            (12.0 * xi - 6.0) * inv_l2,
            (6.0 * xi - 4.0) * inv_l,
            (6.0 - 12.0 * xi) * inv_l2,
            (6.0 * xi - 2.0) * inv_l,
        ]
    }

    /// `Σ c_i (e[2i], e[2i+1])`: interpolates the nodal 2-vectors with weights `c`.
    fn combine(c: &[f64; 4], e: &Vec8) -> Vector2<f64> {
        let mut r = Vector2::zeros();
        for (i, ci) in c.iter().enumerate() {
            r.x += ci * e[2 * i];
            r.y += ci * e[2 * i + 1];
        }
        r
    }

    /// Position `r(ξ) = (x, z)` of the material point `ξ` on the configuration `e`, m.
    pub fn position(&self, e: &Vec8, xi: f64) -> Vector2<f64> {
        Self::combine(&self.shape(xi), e)
    }

    /// Slope `r′(ξ) = dr/ds` (dimensionless; its length is `1 + ε`).
    pub fn slope(&self, e: &Vec8, xi: f64) -> Vector2<f64> {
        Self::combine(&self.shape_ds(xi), e)
    }

    /// `(r′, r″)` at `ξ` as the 4-vector `w`.
    fn slope_and_second(&self, e: &Vec8, xi: f64) -> Vec4 {
        let a = self.slope(e, xi);
        let b = Self::combine(&self.shape_ds2(xi), e);
        Vec4::new(a.x, a.y, b.x, b.y)
    }

    /// Consistent mass matrix `M = ρA ∫₀ᴸ Nᵀ N ds` (kg, kg·m, kg·m² blocks), for
    /// `mass_per_length` `ρA` in kg/m. Constant (independent of the configuration),
    /// symmetric, and integrated exactly by the Gauss rule.
    pub fn mass_matrix(&self, mass_per_length: f64) -> Mat8 {
        let mut m = Mat8::zeros();
        for gp in &self.gauss {
            let w = mass_per_length * gp.ds;
            for i in 0..4 {
                for j in 0..4 {
                    // `s_i s_j` first, so that the result is exactly symmetric.
                    let v = w * (gp.s[i] * gp.s[j]);
                    m[(2 * i, 2 * j)] += v;
                    m[(2 * i + 1, 2 * j + 1)] += v;
                }
            }
        }
        m
    }

    /// Generalized force `∫₀ᴸ Nᵀ q ds` of a uniform load `q = (q_x, q_z)` per unit
    /// reference length (N/m), e.g. gravity `q = (0, −ρA g)`. Entries are N at the
    /// position coordinates (`q L/2` each) and N·m at the slopes (`±q L²/12`).
    ///
    /// This is an *external* force (right-hand side of the equation of motion).
    pub fn distributed_load(&self, q: Vector2<f64>) -> Vec8 {
        let mut f = Vec8::zeros();
        for gp in &self.gauss {
            for i in 0..4 {
                f[2 * i] += gp.ds * gp.s[i] * q.x;
                f[2 * i + 1] += gp.ds * gp.s[i] * q.y;
            }
        }
        f
    }

    /// Generalized force `N(ξ)ᵀ f` of a point force `f = (f_x, f_z)` (N) acting on
    /// the material point `ξ` (an *external* force, like [`Self::distributed_load`]).
    pub fn point_load(&self, xi: f64, f: Vector2<f64>) -> Vec8 {
        let s = self.shape(xi);
        let mut q = Vec8::zeros();
        for i in 0..4 {
            q[2 * i] = s[i] * f.x;
            q[2 * i + 1] = s[i] * f.y;
        }
        q
    }

    /// Elastic strain energy `U = ∫₀ᴸ ½ EA ε² + ½ EI κ² ds`, J.
    pub fn strain_energy(&self, sec: &CableSection, e: &Vec8) -> f64 {
        let mut u = 0.0;
        for gp in &self.gauss {
            let p = point_strain(&(gp.b * e));
            u += gp.ds
                * 0.5
                * (sec.axial_stiffness * p.eps * p.eps + sec.bending_stiffness * p.kappa * p.kappa);
        }
        u
    }

    /// Axial engineering strain `ε = |r′(ξ)| − 1` (dimensionless, positive in tension).
    pub fn axial_strain(&self, e: &Vec8, xi: f64) -> f64 {
        self.slope(e, xi).norm() - 1.0
    }

    /// Curvature `κ = (x′ z″ − z′ x″)/|r′|³` at `ξ`, 1/m (positive when the tangent
    /// turns counter-clockwise with increasing `s`, e.g. a sagging wire running in
    /// +x has `κ > 0`).
    pub fn curvature(&self, e: &Vec8, xi: f64) -> f64 {
        point_strain(&self.slope_and_second(e, xi)).kappa
    }

    /// Elastic plus Kelvin–Voigt internal force at coordinates `e` and velocities
    /// `ed`, written (not added) into `f`:
    ///
    /// `f = ∫₀ᴸ Bᵀ [ (EA ε + DA ε̇) ∇ε + (EI κ + DI κ̇) ∇κ ] ds`,
    ///
    /// where `B = [S′; S″]` maps `e` to `(r′, r″)`, `∇` is the gradient with respect
    /// to `(r′, r″)`, `ε̇ = ∇ε · B ė` and `κ̇ = ∇κ · B ė`. Units: N at positions, N·m at
    /// slopes; sign of `∂U/∂e` (left-hand side of `M ë + f = f_ext`).
    ///
    /// A configuration with `r′ = 0` at a Gauss point gives non-finite output.
    pub fn internal_force(&self, sec: &CableSection, e: &Vec8, ed: &Vec8, f: &mut Vec8) {
        f.fill(0.0);
        let mut out = [0.0; 8];
        let (e8, ed8): ([f64; 8], [f64; 8]) = ((*e).into(), (*ed).into());
        self.add_force(sec, 0.0, &e8, &ed8, &mut out);
        f.copy_from_slice(&out);
    }

    /// ADDS the internal force of [`Self::internal_force`] plus the air drag of
    /// [`Self::add_drag`] (coefficient `drag`, 0 for none) into `f`, for the element
    /// coordinates `e` and velocities `ed`.
    ///
    /// This is the kernel of the time loop. It works on plain slices (the element's
    /// coordinates are contiguous in the global vectors), expands `B = [S′; S″]` by hand
    /// (half of its entries are zero), and evaluates the elastic, Kelvin–Voigt and drag
    /// terms in one pass over the Gauss points with one square root and one division per
    /// point. It does not allocate.
    #[inline]
    pub fn add_force(
        &self,
        sec: &CableSection,
        drag: f64,
        e: &[f64; 8],
        ed: &[f64; 8],
        f: &mut [f64; 8],
    ) {
        let (ea, da) = (sec.axial_stiffness, sec.axial_damping);
        let (ei, di) = (sec.bending_stiffness, sec.bending_damping);
        let mut acc = [0.0f64; 8];
        for gp in &self.gauss {
            let (p, s) = (&gp.d1, &gp.d2);
            // (a, b) = (r′, r″) and their rates.
            let ax = p[0] * e[0] + p[1] * e[2] + p[2] * e[4] + p[3] * e[6];
            let az = p[0] * e[1] + p[1] * e[3] + p[2] * e[5] + p[3] * e[7];
            let bx = s[0] * e[0] + s[1] * e[2] + s[2] * e[4] + s[3] * e[6];
            let bz = s[0] * e[1] + s[1] * e[3] + s[2] * e[5] + s[3] * e[7];
            let vax = p[0] * ed[0] + p[1] * ed[2] + p[2] * ed[4] + p[3] * ed[6];
            let vaz = p[0] * ed[1] + p[1] * ed[3] + p[2] * ed[5] + p[3] * ed[7];
            let vbx = s[0] * ed[0] + s[1] * ed[2] + s[2] * ed[4] + s[3] * ed[6];
            let vbz = s[0] * ed[1] + s[1] * ed[3] + s[2] * ed[5] + s[3] * ed[7];
            // Strains and their gradients (see `point_strain`).
            let n2 = ax * ax + az * az;
            let n = n2.sqrt();
            let inv_n = 1.0 / n;
            let m = inv_n * inv_n * inv_n;
            let c = ax * bz - az * bx;
            let kappa = c * m;
            let (tx, tz) = (ax * inv_n, az * inv_n);
            let k3 = 3.0 * kappa * inv_n * inv_n;
            let dk = [m * bz - k3 * ax, -m * bx - k3 * az, -m * az, m * ax];
            let eps_dot = tx * vax + tz * vaz;
            let kap_dot = dk[0] * vax + dk[1] * vaz + dk[2] * vbx + dk[3] * vbz;
            let axial = gp.ds * (ea * (n - 1.0) + da * eps_dot);
            let moment = gp.ds * (ei * kappa + di * kap_dot);
            let g = [
                tx * axial + dk[0] * moment,
                tz * axial + dk[1] * moment,
                dk[2] * moment,
                dk[3] * moment,
            ];
            // Drag on the vertical velocity of the material point.
            let sh = &gp.s;
            let zd = sh[0] * ed[1] + sh[1] * ed[3] + sh[2] * ed[5] + sh[3] * ed[7];
            let pd = drag * zd.abs() * zd * gp.ds;
            for i in 0..4 {
                acc[2 * i] += p[i] * g[0] + s[i] * g[2];
                acc[2 * i + 1] += p[i] * g[1] + s[i] * g[3] + pd * sh[i];
            }
        }
        for (fi, ai) in f.iter_mut().zip(acc) {
            *fi += ai;
        }
    }

    /// The internal force `f` of [`Self::internal_force`], together with its
    /// Jacobians `k = ∂f/∂e` (N/m-type stiffness) and `c = ∂f/∂ė` (damping); all
    /// three are written, not added.
    ///
    /// At each Gauss point, with `v = B ė` and Hessians `Hε`, `Hκ` with respect to
    /// `(r′, r″)`:
    ///
    /// ```text
    /// k = ∫ Bᵀ [ EA ∇ε∇εᵀ + (EA ε + DA ε̇) Hε + DA ∇ε (Hε v)ᵀ
    ///          + EI ∇κ∇κᵀ + (EI κ + DI κ̇) Hκ + DI ∇κ (Hκ v)ᵀ ] B ds
    /// c = ∫ Bᵀ [ DA ∇ε∇εᵀ + DI ∇κ∇κᵀ ] B ds
    /// ```
    ///
    /// `c` is symmetric; `k` is symmetric when `ė = 0` (the damping terms make it
    /// unsymmetric otherwise).
    pub fn internal_force_jacobian(
        &self,
        sec: &CableSection,
        e: &Vec8,
        ed: &Vec8,
        f: &mut Vec8,
        k: &mut Mat8,
        c: &mut Mat8,
    ) {
        f.fill(0.0);
        k.fill(0.0);
        c.fill(0.0);
        let (ea, ei) = (sec.axial_stiffness, sec.bending_stiffness);
        let (da, di) = (sec.axial_damping, sec.bending_damping);
        for gp in &self.gauss {
            let w = gp.b * e;
            let v = gp.b * ed;
            let p = point_strain(&w);
            let (he, hk) = point_hessians(&w);
            let eps_dot = p.d_eps.dot(&v);
            let kap_dot = p.d_kappa.dot(&v);
            let n = ea * p.eps + da * eps_dot;
            let m = ei * p.kappa + di * kap_dot;
            let g = p.d_eps * n + p.d_kappa * m;

            let ee = p.d_eps * p.d_eps.transpose();
            let kk = p.d_kappa * p.d_kappa.transpose();
            let gc = ee * da + kk * di;
            let gk = ee * ea
                + he * n
                + (p.d_eps * (he * v).transpose()) * da
                + kk * ei
                + hk * m
                + (p.d_kappa * (hk * v).transpose()) * di;

            f.gemv_tr(gp.ds, &gp.b, &g, 1.0);
            let kb = gk * gp.b;
            let cb = gc * gp.b;
            k.gemm_tr(gp.ds, &gp.b, &kb, 1.0);
            c.gemm_tr(gp.ds, &gp.b, &cb, 1.0);
        }
        // `c` is symmetric in exact arithmetic; remove the round-off asymmetry.
        for i in 0..8 {
            for j in (i + 1)..8 {
                let avg = 0.5 * (c[(i, j)] + c[(j, i)]);
                c[(i, j)] = avg;
                c[(j, i)] = avg;
            }
        }
    }

    /// ADDS `ck·∂f/∂e + cv·∂f/∂ė` of the internal force plus the air drag (coefficient
    /// `drag`, 0 for none) into `out`: the element's contribution to an iteration matrix.
    ///
    /// Same Jacobians as [`Self::internal_force_jacobian`] and [`Self::add_drag`], assembled
    /// differently: the two are combined at each Gauss point into one 4×4 matrix `G` over
    /// `(r′, r″)`, and `Bᵀ G B` is expanded by hand. `B` maps the nodal vectors through the
    /// scalars `S′_i`, `S″_i` (the x and z components do not mix), so entry
    /// `(2i + α, 2j + β)` is `Σ_{p,q} c_p(i) G[(p, α), (q, β)] c_q(j)` with `c = (S′, S″)`:
    /// about a fifth of the work of the general products, and the damping matrix is
    /// not formed when `cv = 0` (statics).
    #[allow(clippy::too_many_arguments)]
    pub fn add_scaled_jacobian(
        &self,
        sec: &CableSection,
        drag: f64,
        ck: f64,
        cv: f64,
        e: &[f64; 8],
        ed: &[f64; 8],
        out: &mut Mat8,
    ) {
        let (ea, ei) = (sec.axial_stiffness, sec.bending_stiffness);
        let (da, di) = (sec.axial_damping, sec.bending_damping);
        let e8 = Vec8::from_column_slice(e);
        let ed8 = Vec8::from_column_slice(ed);
        // At rest (statics) the rate terms vanish; skip them.
        let moving = ed.iter().any(|&x| x != 0.0);
        for gp in &self.gauss {
            let w = gp.b * e8;
            let p = point_strain(&w);
            let ee = p.d_eps * p.d_eps.transpose();
            let kk = p.d_kappa * p.d_kappa.transpose();
            let mut g = if cv != 0.0 {
                (ee * da + kk * di) * cv
            } else {
                Mat4::zeros()
            };
            if ck != 0.0 {
                let (he, hk) = point_hessians(&w);
                let mut gk = ee * ea + kk * ei + he * (ea * p.eps) + hk * (ei * p.kappa);
                if moving {
                    let v = gp.b * ed8;
                    let eps_dot = p.d_eps.dot(&v);
                    let kap_dot = p.d_kappa.dot(&v);
                    gk += he * (da * eps_dot)
                        + (p.d_eps * (he * v).transpose()) * da
                        + hk * (di * kap_dot)
                        + (p.d_kappa * (hk * v).transpose()) * di;
                }
                g += gk * ck;
            }
            g *= gp.ds;
            let (d1, d2) = (&gp.d1, &gp.d2);
            for alpha in 0..2 {
                for beta in 0..2 {
                    let h = [
                        [g[(alpha, beta)], g[(alpha, 2 + beta)]],
                        [g[(2 + alpha, beta)], g[(2 + alpha, 2 + beta)]],
                    ];
                    for i in 0..4 {
                        let t0 = d1[i] * h[0][0] + d2[i] * h[1][0];
                        let t1 = d1[i] * h[0][1] + d2[i] * h[1][1];
                        for j in 0..4 {
                            out[(2 * i + alpha, 2 * j + beta)] += t0 * d1[j] + t1 * d2[j];
                        }
                    }
                }
            }
            if drag > 0.0 && cv != 0.0 {
                let sh = &gp.s;
                let zd = sh[0] * ed[1] + sh[1] * ed[3] + sh[2] * ed[5] + sh[3] * ed[7];
                let dp = cv * 2.0 * drag * zd.abs() * gp.ds;
                for i in 0..4 {
                    for j in 0..4 {
                        out[(2 * i + 1, 2 * j + 1)] += dp * (sh[i] * sh[j]);
                    }
                }
            }
        }
    }

    /// Quadratic air drag resisting the vertical velocity of the wire.
    ///
    /// The drag force per unit reference length is `coeff·|ż|·ż` opposing `ż`, with
    /// `coeff = ½ ρ_f C_D d` (kg/m², fluid density × drag coefficient × diameter / 2)
    /// and `ż = N_z(ξ) ė` the vertical velocity of the material point. ADDS
    ///
    /// `f += ∫₀ᴸ coeff |ż| ż N_zᵀ ds`
    ///
    /// to `f` (same sign convention as an internal force: a positive `ż` gives a
    /// positive entry, which resists the motion on the left-hand side), and, when `c`
    /// is given, ADDS its velocity Jacobian `∫₀ᴸ 2 coeff |ż| N_zᵀ N_z ds`.
    pub fn add_drag(&self, coeff: f64, ed: &Vec8, f: &mut Vec8, mut c: Option<&mut Mat8>) {
        for gp in &self.gauss {
            let zd: f64 = (0..4).map(|i| gp.s[i] * ed[2 * i + 1]).sum();
            let p = coeff * zd.abs() * zd * gp.ds;
            for i in 0..4 {
                f[2 * i + 1] += p * gp.s[i];
            }
            if let Some(c) = c.as_deref_mut() {
                let dp = 2.0 * coeff * zd.abs() * gp.ds;
                for i in 0..4 {
                    for j in 0..4 {
                        c[(2 * i + 1, 2 * j + 1)] += dp * (gp.s[i] * gp.s[j]);
                    }
                }
            }
        }
    }

    /// Finds the material coordinate `ξ ∈ [0, 1]` whose deformed abscissa is
    /// `r_x(ξ) = x` (m, absolute).
    ///
    /// Returns `None` when `x` (or a nodal `x`) is not finite, or when `x` lies
    /// outside the interval spanned by the nodal abscissae `e[0]`, `e[4]` by more than
    /// a round-off tolerance (`8 ε_mach · max(L, |x|, |x₁|, |x₂|)`); within the
    /// tolerance of a node it returns exactly `0` or `1`. Inside, a safeguarded
    /// Newton iteration on the cubic `r_x(ξ) − x` keeps a sign-change bracket and
    /// falls back to bisection whenever a Newton step leaves it, so it always
    /// converges (to one of the roots, should `r_x` not be monotonic).
    pub fn find_xi_at_x(&self, e: &Vec8, x: f64) -> Option<f64> {
        let (x1, x2) = (e[0], e[4]);
        if !(x.is_finite() && x1.is_finite() && x2.is_finite()) {
            return None;
        }
        let tol = 8.0 * f64::EPSILON * self.length.max(x.abs()).max(x1.abs()).max(x2.abs());
        let g0 = x1 - x;
        let g1 = x2 - x;
        if g0.abs() <= tol {
            return Some(0.0);
        }
        if g1.abs() <= tol {
            return Some(1.0);
        }
        if g0.signum() == g1.signum() {
            return None;
        }
        // Invariant: g(lo) has the sign of g0, g(hi) the sign of g1.
        let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
        let mut xi = g0 / (g0 - g1);
        for _ in 0..100 {
            let g = self.position(e, xi).x - x;
            if g.abs() <= tol {
                return Some(xi);
            }
            if g.signum() == g0.signum() {
                lo = xi;
            } else {
                hi = xi;
            }
            if hi - lo <= 4.0 * f64::EPSILON {
                return Some(0.5 * (lo + hi));
            }
            let dg = self.slope(e, xi).x * self.length;
            let newton = xi - g / dg;
            xi = if newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
        }
        Some(0.5 * (lo + hi))
    }

    /// Height of the wire at a fixed absolute abscissa, for the material point `ξ`
    /// returned by [`Self::find_xi_at_x`] (so that `r_x(ξ) = x`).
    ///
    /// Returns `(z, dz/dx, g)`:
    /// * `z = r_z(ξ)`, m;
    /// * `dz/dx = z′/x′`, the slope of the deformed wire in the x–z plane;
    /// * `g = ∂z/∂e` at fixed `x` (the point slides along the wire as `e` changes):
    ///   differentiating `r_x(ξ(e), e) = x` gives `∂ξ/∂e = −N_x/(∂r_x/∂ξ)`, hence
    ///   `g = N_z(ξ) − (z′/x′) N_x(ξ)`, with `N_x`, `N_z` the rows of `N`.
    ///
    /// A vertical tangent (`x′ = 0`) gives non-finite slope and `g`.
    pub fn height_at_x(&self, e: &Vec8, xi: f64) -> (f64, f64, Vec8) {
        let s = self.shape(xi);
        let z = Self::combine(&s, e).y;
        let a = self.slope(e, xi);
        let dzdx = a.y / a.x;
        let mut g = Vec8::zeros();
        for i in 0..4 {
            g[2 * i] = -dzdx * s[i];
            g[2 * i + 1] = s[i];
        }
        (z, dzdx, g)
    }
}
