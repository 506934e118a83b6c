//! The paper's contact line as a preset: a single contact wire ("trolley" wire) over
//! `n_spans` spans, fixed vertically at the supports and hung from `holders_per_span`
//! vertical spring-damper holders per span (Abdullah et al. 2013, Table 1).
//!
//! # Choices the paper leaves open (documented defaults)
//! - **Holder positions**: evenly spaced, `holders_per_span` per span, at
//!   `(i + ½)·S/n_h` from each support, so none sits on a support and the layout is
//!   symmetric about mid-span: 2.5, 7.5, …, 47.5 m for 50 m spans with 10 holders.
//! - **Holder stiffness** 5 000 N/m, damping 0 (the paper gives neither). A holder stands
//!   for the elastic suspension above the contact wire; 5 kN/m per 5 m of wire gives a
//!   point stiffness of the wire between holders of the order of 2·√(T·k_h/a) ≈ 8.9 kN/m,
//!   i.e. about 6 mm of static uplift under the 54 N pantograph, the order of real lines.
//! - **Holder preload**: the force a rigid holder would carry with the wire at its design
//!   height (z = 0) at every holder, in the line's static state under its own weight
//!   (substructuring, as for the catenary's droppers; see [`crate::catenary`]). The wire
//!   alone, held at every holder and support, is solved under gravity; the holder reactions
//!   are the preloads. The static wire therefore sits at its design height at every holder
//!   (to the static solver's tolerance, whatever the holder stiffness) and sags only between
//!   them, and the supports carry the wire next to them. For the paper's wire (5 m holder
//!   pitch, 2.5 m from each support) a holder next to a support carries about 3.75 m of
//!   wire (62-63 N) and the others about 5 m (82.4 N); the supports about 2.5 m. The
//!   pantograph's static force is not part of it: the preload is set for the line alone, the
//!   pantograph then lifts it.
//! - **Structural damping**: Rayleigh damping `α·M + β·K` of the wire
//!   ([`TrolleyWireParams::rayleigh_alpha`], [`TrolleyWireParams::rayleigh_beta`], default 0:
//!   the paper gives none), with `K` the wire's tangent stiffness at that static state.
//! - **Ends**: anchored at `x = 0`, balance-weight tensioned (constant force `T`) at the
//!   far end; the intermediate supports fix the height only (the wire slides through).

use crate::element::CableSection;
use crate::irregularity::Irregularity;
use crate::model::{LinkSpec, LinkTop, Model, WireEnd, WirePoint, WireSpec};
use crate::schema::{self, Field};
use crate::substructure::{reactions, set_preloads_to_forces, solve};
use crate::{AncfError, Result};
use serde::{Deserialize, Serialize};

/// Parameters of the paper's single contact wire on holders (Table 1 and the documented
/// choices above). Field names are those of the `[wire]` section of a scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrolleyWireParams {
    /// Span length S, m.
    pub span_length: f64,
    /// Number of spans n_s.
    pub n_spans: usize,
    /// Holders per span n_h.
    pub holders_per_span: usize,
    /// Wire diameter d, m.
    pub diameter: f64,
    /// Young's modulus E, Pa.
    pub youngs_modulus: f64,
    /// Mass density ρ, kg/m³.
    pub density: f64,
    /// Kelvin–Voigt damping parameter D, Pa·s (stress = E·ε + D·ε̇).
    pub damping_parameter: f64,
    /// Drag coefficient C_D.
    pub drag_coefficient: f64,
    /// Air density ρ_f, kg/m³.
    pub fluid_density: f64,
    /// Gravity g, m/s².
    pub gravity: f64,
    /// Wire tension T, N.
    pub tension: f64,
    /// Target element length, m.
    pub element_length: f64,
    /// Holder stiffness, N/m.
    pub holder_stiffness: f64,
    /// Holder damping, N·s/m.
    pub holder_damping: f64,
    /// Whether holders go slack in compression.
    pub holder_slack: bool,
    /// Rayleigh damping of the wire, mass-proportional coefficient α, 1/s (0 = none; see
    /// [`Model::set_rayleigh_damping`] and [`crate::rayleigh_coefficients`]).
    pub rayleigh_alpha: f64,
    /// Rayleigh damping of the wire, stiffness-proportional coefficient β, s (0 = none).
    pub rayleigh_beta: f64,
    /// Installation irregularities (height deviations at the holders, holder stiffness
    /// scatter); default none. See [`crate::irregularity`].
    pub irregularity: Irregularity,
}

impl Default for TrolleyWireParams {
    fn default() -> Self {
        Self {
            span_length: 50.0,
            n_spans: 2,
            holders_per_span: 10,
            diameter: 15.49e-3,
            youngs_modulus: 130e9,
            density: 8920.0,
            damping_parameter: 3.239e7,
            drag_coefficient: 0.8,
            fluid_density: 1.2929,
            gravity: 9.8,
            tension: 19_600.0,
            element_length: 0.25,
            holder_stiffness: 5_000.0,
            holder_damping: 0.0,
            holder_slack: false,
            rayleigh_alpha: 0.0,
            rayleigh_beta: 0.0,
            irregularity: Irregularity::default(),
        }
    }
}

/// `Ok` if `ok` and `v` is finite, else an `InvalidParameter` error naming `wire.<name>`.
pub(crate) fn check(name: &str, v: f64, ok: bool, expected: &str) -> Result<()> {
    if ok && v.is_finite() {
        Ok(())
    } else {
        Err(AncfError::invalid(&format!("wire.{name}"), v, expected))
    }
}

impl TrolleyWireParams {
    /// The fields of the `[wire]` section of kind `trolley`: range, unit and meaning (the
    /// defaults are those of [`Default`]). Reasons for the narrower ranges: E and ρ are
    /// narrowed to the materials of contact wires (copper, bronze, aluminium, steel: E
    /// 7e10-2.1e11 Pa, ρ 2700-8960 kg/m³) with a wide margin (E = 1e300 Pa gave a non-finite
    /// state, ρ = 1e-300 an overflowing solve, ρ = 1e6 kg/m³ a static solve that did not
    /// converge); gravity up to twice the Earth's (1e3 m/s² did not converge statically);
    /// tension from 1 kN (real contact wires: 10-30 kN; at 1 N the wire cannot carry the
    /// pantograph's static force); spans of at least 1 m (real: 30-80 m; 1e-300 m gave a NaN
    /// residual).
    pub const SCHEMA: &'static [Field] = &[
        Field::float("span_length", "m", "span length S (Table 1)").min(1.0),
        Field::int("n_spans", "number of spans (Table 1)")
            .min(1.0)
            .max(1000.0),
        Field::int(
            "holders_per_span",
            "holders per span, at (i + 0.5) * S / n from each support",
        )
        .min(0.0)
        .max(1000.0),
        Field::float("diameter", "m", "wire diameter d (Table 1)")
            .positive()
            .below(1.0),
        Field::float("youngs_modulus", "Pa", "Young's modulus E (Table 1)")
            .min(1e9)
            .max(1e12),
        Field::float("density", "kg/m^3", "mass density rho (Table 1)")
            .min(500.0)
            .max(2e4),
        Field::float(
            "damping_parameter",
            "Pa s",
            "Kelvin-Voigt material viscosity D (Table 1)",
        )
        .non_negative(),
        Field::float("drag_coefficient", "", "air drag coefficient C_D (Table 1)").non_negative(),
        Field::float("fluid_density", "kg/m^3", "air density rho_f (Table 1)").non_negative(),
        Field::float("gravity", "m/s^2", "gravitational acceleration g (Table 1)")
            .min(0.0)
            .max(20.0),
        Field::float("tension", "N", "wire tension T (Table 1)").min(1e3),
        Field::float(
            "element_length",
            "m",
            "ANCF element length (at most span_length)",
        )
        .positive(),
        Field::float(
            "holder_stiffness",
            "N/m",
            "holder stiffness (not in the paper)",
        )
        .non_negative(),
        Field::float("holder_damping", "N s/m", "holder damping").non_negative(),
        Field::bool("holder_slack", "true: holders carry no compression"),
        Field::float(
            "rayleigh_alpha",
            "1/s",
            "Rayleigh damping of the wire: mass-proportional alpha",
        )
        .non_negative(),
        Field::float(
            "rayleigh_beta",
            "s",
            "Rayleigh damping of the wire: stiffness-proportional beta (static K)",
        )
        .non_negative(),
        Field::table(
            "irregularity",
            Irregularity::SCHEMA,
            "installation irregularities (default: none)",
        ),
    ];

    /// Checks every field (ranges from [`Self::SCHEMA`], then the rules between fields);
    /// the error names the field as `wire.<field>`.
    pub fn validate(&self) -> Result<()> {
        schema::check_typed("wire", self, Self::SCHEMA)?;
        self.irregularity.validate("wire")?;
        for (field, v) in [
            ("dropper_length_std", self.irregularity.dropper_length_std),
            (
                "dropper_stiffness_cv",
                self.irregularity.dropper_stiffness_cv,
            ),
            (
                "steady_arm_stiffness_cv",
                self.irregularity.steady_arm_stiffness_cv,
            ),
        ] {
            if v != 0.0 {
                return Err(AncfError::invalid(
                    &format!("wire.irregularity.{field}"),
                    v,
                    "0 on the trolley wire (it has holders only; see height_std and \
                     holder_stiffness_cv)",
                ));
            }
        }
        check(
            "element_length",
            self.element_length,
            self.element_length <= self.span_length,
            &format!("in (0, span_length = {}] m", self.span_length),
        )?;
        let ea = self.section().axial_stiffness;
        if self.tension >= 0.5 * ea {
            return Err(AncfError::invalid(
                "wire.tension",
                self.tension,
                &format!(
                    "below half the axial stiffness EA = E pi d^2 / 4 = {} N",
                    schema::num(ea)
                ),
            ));
        }
        Ok(())
    }

    /// The cross-section of Table 1.
    pub fn section(&self) -> CableSection {
        CableSection::circular(
            self.diameter,
            self.youngs_modulus,
            self.density,
            self.damping_parameter,
        )
    }

    /// Wave speed √(T/ρA), m/s.
    pub fn wave_speed(&self) -> f64 {
        (self.tension / self.section().mass_per_length).sqrt()
    }

    /// Length of the line, m.
    pub fn length(&self) -> f64 {
        self.span_length * self.n_spans as f64
    }

    /// x of the supports, m (both ends included).
    pub fn support_positions(&self) -> Vec<f64> {
        span_supports(self.span_length, self.n_spans)
    }

    /// x of the holders, m.
    pub fn holder_positions(&self) -> Vec<f64> {
        let n = self.holders_per_span;
        let mut x = Vec::with_capacity(n * self.n_spans);
        for s in 0..self.n_spans {
            for i in 0..n {
                x.push(
                    s as f64 * self.span_length + (i as f64 + 0.5) * self.span_length / n as f64,
                );
            }
        }
        x
    }

    /// Builds the wire model (wire index 0) with its holders (links 0..n) and solves its
    /// static state under its own weight, with the holder preloads that hold the wire at its
    /// design height at every holder (module documentation). The model's
    /// [`Model::initial_coordinates`] are that static state; the Rayleigh damping of the wire
    /// is set there.
    ///
    /// # Errors
    /// [`AncfError::InvalidParameter`] for an invalid field; [`AncfError::InvalidModel`] if
    /// slack holders would have to push the wire down; solver errors if a static solve fails.
    pub fn build(&self) -> Result<TrolleyWire> {
        self.validate()?;
        let section = self.section();
        let supports = self.support_positions();
        let holders = self.holder_positions();
        let inner = supports[1..supports.len() - 1].to_vec();
        let spec = WireSpec {
            name: "wire".into(),
            x_start: 0.0,
            x_end: self.length(),
            height: 0.0,
            section,
            tension: self.tension,
            element_length: self.element_length,
            drag_coefficient: 0.5 * self.fluid_density * self.drag_coefficient * self.diameter,
            gravity: self.gravity,
            supports: inner.clone(),
            nodes_at: holders.clone(),
            left: WireEnd::Pinned,
            right: WireEnd::Tensioned,
        };
        // The wire alone, held at its design height (the reference z = 0) at every holder.
        let mut held_spec = spec.clone();
        held_spec.supports.extend_from_slice(&holders);
        let held = Model::new(vec![held_spec])?;
        let mut q = held.initial_coordinates().to_vec();
        // Installation irregularities (none for the ideal line): the wire is held at its design
        // height plus the deviation at each holder, and each holder has its own stiffness.
        let height_deviation = self.irregularity.height_deviations(&holders);
        let stiffness_factor = self.irregularity.holder_stiffness_factors(holders.len());
        for (&x, &dz) in holders.iter().zip(&height_deviation) {
            if dz != 0.0 {
                let dof = held
                    .vertical_dof_near(0, x)
                    .ok_or_else(|| AncfError::InvalidModel("no wire".into()))?;
                q[dof] = dz;
            }
        }
        let (held, _) = solve(held, &mut q)?;
        let holder_force = reactions(&held, &q, 0, &holders)?;
        if self.holder_slack {
            if let Some((&x, &r)) = holders.iter().zip(&holder_force).find(|(_, &r)| r <= 0.0) {
                return Err(AncfError::InvalidModel(format!(
                    "the holder at x = {x} m would have to push the wire down with {:.3} N to \
                     hold it at its design height; slack holders cannot",
                    -r
                )));
            }
        }
        let mut model = Model::new(vec![spec])?;
        if model.node_positions(0) != held.node_positions(0) {
            return Err(AncfError::InvalidModel(
                "the held mesh differs from the wire mesh".into(),
            ));
        }
        let mut targets = Vec::with_capacity(holders.len());
        for ((&x, &r), &f) in holders.iter().zip(&holder_force).zip(&stiffness_factor) {
            let link = model.add_link(LinkSpec {
                bottom: WirePoint { wire: 0, x },
                top: LinkTop::Anchor,
                stiffness: f * self.holder_stiffness,
                damping: self.holder_damping,
                preload: r,
                slack: self.holder_slack,
            })?;
            targets.push((link, r));
        }
        set_preloads_to_forces(&mut model, &targets, &q)?;
        let (mut model, _) = solve(model, &mut q)?;
        model.set_initial_coordinates(&q)?;
        model.set_rayleigh_damping(0, self.rayleigh_alpha, self.rayleigh_beta, &q)?;
        Ok(TrolleyWire {
            model,
            support_x: supports,
            holder_x: holders,
            holder_height_deviation: height_deviation,
            static_state: q,
        })
    }
}

/// The built paper wire.
pub struct TrolleyWire {
    /// The model: wire 0 is the contact wire; links are the holders in order of x. Its
    /// [`Model::initial_coordinates`] are the static state.
    pub model: Model,
    /// Support positions, m.
    pub support_x: Vec<f64>,
    /// Holder positions, m.
    pub holder_x: Vec<f64>,
    /// Height deviation of the wire's target at each holder, m (0: ideal line).
    pub holder_height_deviation: Vec<f64>,
    /// Static equilibrium coordinates of the line under its own weight.
    pub static_state: Vec<f64>,
}

impl TrolleyWire {
    /// Force in each holder in state `q` at rest (no damper force), N (upwards on the wire).
    pub fn holder_forces(&self, q: &[f64]) -> Vec<f64> {
        let zero = vec![0.0; q.len()];
        (0..self.holder_x.len())
            .map(|l| self.model.link_state(l, q, &zero).map_or(0.0, |s| s.1))
            .collect()
    }

    /// Vertical reaction at each support in state `q` at rest, N (upwards on the wire; both
    /// ends included, in the order of [`TrolleyWire::support_x`]).
    pub fn support_reactions(&self, q: &[f64]) -> Result<Vec<f64>> {
        reactions(&self.model, q, 0, &self.support_x)
    }
}

/// Checks the span layout shared by every line preset (`wire.span_length`, `wire.n_spans`).
/// x of the supports of `n_spans` equal spans from x = 0, both ends included, m.
pub(crate) fn span_supports(span_length: f64, n_spans: usize) -> Vec<f64> {
    (0..=n_spans).map(|i| i as f64 * span_length).collect()
}
