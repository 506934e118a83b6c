//! Lumped-mass pantograph: a vertical chain of masses joined by springs and dampers,
//! the bottom one (the frame) tied to the car-body roof.
//!
//! # Model
//!
//! Mass `0` is the contact strip (it touches the wire), mass `n-1` the frame. For
//! `i < n-1`, spring `k[i]` and damper `c[i]` join masses `i` and `i+1`; `k[n-1]`,
//! `c[n-1]` join the frame to the roof, whose vertical motion is `y_B(t)`. With
//! displacements `y_i` (positive up, measured from the static position):
//!
//! ```text
//! m_0 ÿ_0 + c_0(ẏ_0 − ẏ_1) + k_0(y_0 − y_1)                                 = f_1
//! m_i ÿ_i + c_{i−1}(ẏ_i − ẏ_{i−1}) + k_{i−1}(y_i − y_{i−1})
//!         + c_i(ẏ_i − ẏ_{i+1}) + k_i(y_i − y_{i+1})                        = 0
//! m_{n−1} ÿ_{n−1} + c_{n−2}(ẏ_{n−1} − ẏ_{n−2}) + k_{n−2}(y_{n−1} − y_{n−2})
//!         + c_{n−1} ẏ_{n−1} + k_{n−1} y_{n−1}
//!                          = k_{n−1} y_B + c_{n−1} ẏ_B + f_c + F_0 + c_a v²
//! ```
//!
//! that is `M ÿ + C ẏ + K y = F`, where `M`, `C`, `K` are the matrices of the chain with
//! the roof spring and damper grounded (body at rest), `f_1` is the contact force on
//! the strip, `f_c` the control force on the frame (positive up), `F_0` the static
//! uplift and `c_a v²` the optional aerodynamic uplift. This generalises the paper's
//! eqs. (4)–(6) (Abdullah et al. 2013), which omit the body motion and the
//! damper `c_2` in eq. (6); for `n = 1` the single mass is both strip and frame.
//!
//! Gravity is not modelled separately: `static_force` is the net static uplift, so at
//! rest the contact force equals `static_force` (54 N for the paper).

use nalgebra::DMatrix;

use crate::error::PantoError;
use ancf::schema::{self, Field};

/// Largest number of masses accepted by [`PantographParams::validate`].
pub const MAX_MASSES: usize = 6;
/// Range of each mass, kg. Real pantograph masses are 1-30 kg; below 1e-3 kg the strip's
/// frequency under the contact spring leaves any time step (a run at 1e-300 kg gave a NaN
/// state), and 1e6 kg is far beyond any pantograph.
pub const MASS_RANGE: (f64, f64) = (1e-3, 1e6);
/// Largest spring stiffness, N/m. Real pantograph springs are 1e2-1e5 N/m; at 1e300 N/m
/// the static iteration matrix lost the other springs to round-off (a zero pivot), and the
/// transfer-function coefficients (products of up to 3n of them) leave the `f64` range.
pub const MAX_STIFFNESS: f64 = 1e9;
/// Largest |aerodynamic uplift coefficient|, N/(m/s)^2. Measured aerodynamic uplifts are
/// some tens of newtons at 300 km/h (about 0.005 N/(m/s)^2); 10 N/(m/s)^2 asked for 69 kN of
/// uplift at 300 km/h and the static solve did not converge.
pub const MAX_AERO: f64 = 0.1;

/// Parameters of the lumped pantograph chain.
///
/// Valid ranges (checked by [`PantographParams::validate`]):
/// - `masses`: 1 to [`MAX_MASSES`] entries, each in [`MASS_RANGE`] (kg);
/// - `stiffnesses`: same length, each in `(0, MAX_STIFFNESS]` (N/m);
/// - `dampings`: same length, each finite and `>= 0` (N s/m);
/// - `static_force`: finite, `>= 0` (N);
/// - `aero_coefficient`: in `[−MAX_AERO, MAX_AERO]` (N s²/m²).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PantographParams {
    /// Masses in kg; index 0 = contact strip (top, touches the wire), last = frame (bottom).
    pub masses: Vec<f64>,
    /// Stiffnesses in N/m; `[i]` joins mass `i` and `i+1` for `i < n-1`; the last joins
    /// the frame to the car-body roof.
    pub stiffnesses: Vec<f64>,
    /// Damping coefficients in N s/m, same layout as `stiffnesses`.
    pub dampings: Vec<f64>,
    /// Static uplift on the frame in N, equal to the nominal contact force at rest.
    pub static_force: f64,
    /// Optional aerodynamic uplift coefficient `c_a` in N/(m/s)²: the frame receives
    /// `c_a·v²` at train speed `v` (m/s). Default 0.
    pub aero_coefficient: f64,
}

impl Default for PantographParams {
    /// The paper's pantograph ([`PantographParams::paper2013`]).
    fn default() -> Self {
        Self::paper2013()
    }
}

impl PantographParams {
    /// The three-mass pantograph of Table 2 of Abdullah et al. (2013):
    /// contact strip `m_1T = 12 kg`, pan head `m_2 = 5 kg`, frame `m_3 = 10.38 kg`;
    /// `k = [32992, 14544, 611.85] N/m`, `c = [12.31, 0.11, 50.92] N s/m`; 54 N static
    /// uplift, no aerodynamic uplift.
    pub fn paper2013() -> Self {
        PantographParams {
            masses: vec![12.0, 5.0, 10.38],
            stiffnesses: vec![32992.0, 14544.0, 611.85],
            dampings: vec![12.31, 0.11, 50.92],
            static_force: 54.0,
            aero_coefficient: 0.0,
        }
    }

    /// Two-mass reference pantograph in the form used by the EN 50318 reference case:
    /// head `7.2 kg` on `4200 N/m`, `10 N s/m`; frame `15 kg` on `50 N/m`, `90 N s/m`.
    ///
    /// **Placeholder:** the static force of 120 N and the absence of aerodynamic uplift
    /// are provisional values, to be confirmed by the EN 50318 scenario work against the
    /// standard's text.
    pub fn en50318_reference() -> Self {
        PantographParams {
            masses: vec![7.2, 15.0],
            stiffnesses: vec![4200.0, 50.0],
            dampings: vec![10.0, 90.0],
            static_force: 120.0,
            aero_coefficient: 0.0,
        }
    }

    /// The fields of the `[pantograph]` section: range, unit and meaning (defaults: the
    /// paper's pantograph, [`Default`]).
    pub const SCHEMA: &'static [Field] = &[
        Field::floats(
            "masses",
            1,
            "kg",
            "chain of masses from the contact strip (first) to the frame (last)",
        )
        .min(MASS_RANGE.0)
        .max(MASS_RANGE.1),
        Field::floats(
            "stiffnesses",
            1,
            "N/m",
            "spring below each mass; the last connects the frame to the roof",
        )
        .positive()
        .max(MAX_STIFFNESS),
        Field::floats(
            "dampings",
            1,
            "N s/m",
            "damper below each mass; the last connects the frame to the roof",
        )
        .non_negative(),
        Field::float("static_force", "N", "static uplift force on the frame").non_negative(),
        Field::float(
            "aero_coefficient",
            "N/(m/s)^2",
            "aerodynamic uplift = coefficient * v^2",
        )
        .min(-MAX_AERO)
        .max(MAX_AERO),
    ];

    /// Checks every field (ranges from [`Self::SCHEMA`], then the lengths). Errors name
    /// the field as `pantograph.<field>` or `pantograph.<field>[<index>]`.
    pub fn validate(&self) -> Result<(), PantoError> {
        let n = self.masses.len();
        if n > MAX_MASSES {
            return Err(PantoError::invalid(
                "pantograph.masses",
                format!("{n} entries"),
                &format!("1 to {MAX_MASSES} masses"),
            ));
        }
        schema::check_typed("pantograph", self, Self::SCHEMA)?;
        for (field, v) in [
            ("stiffnesses", &self.stiffnesses),
            ("dampings", &self.dampings),
        ] {
            if v.len() != n {
                return Err(PantoError::invalid(
                    &format!("pantograph.{field}"),
                    format!("{} entries", v.len()),
                    &format!("{n} entries, one per mass (the same length as `pantograph.masses`)"),
                ));
            }
        }
        Ok(())
    }

    /// Number of masses.
    pub fn n(&self) -> usize {
        self.masses.len()
    }

    /// `k[i]`, or 0 if missing (only for unvalidated input; never panics).
    pub(crate) fn k(&self, i: usize) -> f64 {
        self.stiffnesses.get(i).copied().unwrap_or(0.0)
    }

    /// `c[i]`, or 0 if missing.
    pub(crate) fn c(&self, i: usize) -> f64 {
        self.dampings.get(i).copied().unwrap_or(0.0)
    }

    /// `m[i]`, or 0 if missing.
    pub(crate) fn m(&self, i: usize) -> f64 {
        self.masses.get(i).copied().unwrap_or(0.0)
    }

    /// Stiffness of the roof spring (frame to car body), `k[n-1]`.
    pub fn roof_stiffness(&self) -> f64 {
        self.n().checked_sub(1).map_or(0.0, |i| self.k(i))
    }

    /// Damping of the roof damper (frame to car body), `c[n-1]`.
    pub fn roof_damping(&self) -> f64 {
        self.n().checked_sub(1).map_or(0.0, |i| self.c(i))
    }

    /// Force that the body motion exerts on the frame through the roof spring and
    /// damper, `k[n-1]·y_B + c[n-1]·ẏ_B` (N, positive up).
    pub fn roof_force(&self, body_displacement: f64, body_velocity: f64) -> f64 {
        self.roof_stiffness() * body_displacement + self.roof_damping() * body_velocity
    }

    /// Constant uplift on the frame at train speed `speed_m_s` (m/s):
    /// `static_force + aero_coefficient·v²` (N).
    pub fn uplift(&self, speed_m_s: f64) -> f64 {
        self.static_force + self.aero_coefficient * speed_m_s * speed_m_s
    }

    /// Diagonal mass matrix `M` (n×n, kg).
    pub fn mass_matrix(&self) -> DMatrix<f64> {
        let n = self.n();
        DMatrix::from_fn(n, n, |i, j| if i == j { self.m(i) } else { 0.0 })
    }

    /// Damping matrix `C` (n×n) of the chain with the roof damper grounded.
    pub fn damping_matrix(&self) -> DMatrix<f64> {
        chain_matrix(self.n(), |i| self.c(i))
    }

    /// Stiffness matrix `K` (n×n) of the chain with the roof spring grounded.
    pub fn stiffness_matrix(&self) -> DMatrix<f64> {
        chain_matrix(self.n(), |i| self.k(i))
    }

    /// First-order state matrix `A` (2n×2n) for the state `[y; ẏ]`:
    /// `A = [[0, I], [−M⁻¹K, −M⁻¹C]]`. Its eigenvalues are the poles of the
    /// pantograph with the body at rest. Meaningful for validated parameters (masses
    /// > 0); never panics.
    pub fn state_matrix(&self) -> DMatrix<f64> {
        let n = self.n();
        let k = self.stiffness_matrix();
        let c = self.damping_matrix();
        let mut a = DMatrix::zeros(2 * n, 2 * n);
        for i in 0..n {
            a[(i, n + i)] = 1.0;
            let m = self.m(i);
            for j in 0..n {
                a[(n + i, j)] = -k[(i, j)] / m;
                a[(n + i, n + j)] = -c[(i, j)] / m;
            }
        }
        a
    }
}

/// Tridiagonal matrix of a grounded chain: element `i < n-1` joins `i` and `i+1`,
/// element `n-1` joins node `n-1` to ground.
fn chain_matrix(n: usize, coef: impl Fn(usize) -> f64) -> DMatrix<f64> {
    let mut a = DMatrix::zeros(n, n);
    for e in 0..n {
        let v = coef(e);
        if e + 1 < n {
            a[(e, e)] += v;
            a[(e + 1, e + 1)] += v;
            a[(e, e + 1)] -= v;
            a[(e + 1, e)] -= v;
        } else {
            a[(e, e)] += v;
        }
    }
    a
}
