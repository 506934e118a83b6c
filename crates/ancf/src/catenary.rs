//! A simple catenary: a messenger wire above a contact wire, joined by droppers, over
//! `n_spans` equal spans, with steady arms (registration) at the contact-wire supports and
//! elastic messenger supports.
//!
//! # Model
//! - **Wires**: wire 0 is the contact wire, wire 1 the messenger, each an ANCF wire at its
//!   own balance-weight tension (see [`crate::model`]): pinned at `x = 0`, tensioned
//!   ([`WireEnd::Tensioned`], height fixed, constant horizontal force `T`) at `x = L`. The
//!   reference geometry is straight: the contact wire at `z = 0`, the messenger at
//!   `z = encumbrance`.
//! - **End masts** (`x = 0` and `x = L`): both wires are held at their reference heights
//!   (pinned / tensioned ends). There is no steady arm and no support spring there.
//! - **Intermediate supports**: the contact wire is not fixed; it is held only by its steady
//!   arm, a lumped mass ([`CatenaryParams::steady_arm_mass`]) plus a vertical spring to the
//!   mast ([`CatenaryParams::steady_arm_stiffness`]). The messenger rests on a vertical
//!   spring to the mast ([`CatenaryParams::messenger_support_stiffness`]).
//! - **Droppers**: vertical [`LinkSpec`] links from the contact wire (bottom) to the messenger
//!   (top) at the same reference x, stiffness [`CatenaryParams::dropper_stiffness`], slack in
//!   compression when [`CatenaryParams::dropper_slack`]; the dropper mass is lumped half at
//!   each clamp, with the clamp masses.
//!
//! # Static state and pre-sag
//! The design requires the contact wire at [`CatenaryParams::design_height`] at every dropper
//! (parabolic pre-sag, 0 at the supports) and at height 0 at every support, and the messenger
//! at `encumbrance` at every support. [`CatenaryParams::build`] finds the dropper natural
//! lengths (their link preloads) that achieve this, by substructuring instead of iterating:
//!
//! 1. the contact wire alone, with its height held at every dropper and support at the design
//!    values, is solved under its weight and the contact-side lumped masses; the reactions at
//!    the held points are the forces the droppers (and steady arms) must carry;
//! 2. the messenger alone, held at the supports and loaded by those dropper forces (and the
//!    messenger-side lumped masses), is solved; its support reactions are the spring forces;
//! 3. the coupled model gets every link preload chosen so that its force at the combined state
//!    of 1 and 2 equals the reaction it replaces (`preload = R − k·δ`, with `δ` the link's
//!    elongation from the straight reference). The combined state then satisfies the coupled
//!    equilibrium exactly, so the final static solve of the whole catenary converges in at
//!    most a Newton iteration or two, and the contact wire sits at the design heights to the
//!    static solver's tolerance (far below 0.1 mm).
//!
//! This is the exact solution of the dropper-length problem (the pre-sag targets fix the
//! contact wire's shape at the droppers, which makes the two wires statically decoupled), in
//! three static solves, two of them on one wire only. A design that would need a compressed
//! dropper is rejected when droppers are slack.
//!
//! Steps 1 and 3 are the shared substructuring of [`crate::presets`] (the trolley wire's
//! holders are preloaded the same way).
//!
//! The steady arm's preload is likewise the force that holds the contact wire at height 0 at
//! the support in the static state. With the parabolic pre-sag the wire has a kink there, so
//! this is an upward force of the order of `8·T·presag/S` (147 N for the defaults) plus part
//! of the weight between the first droppers: about 214 N per steady arm for the defaults. Only
//! a link's stiffness and damping enter the dynamics; its preload is a constant force (the
//! links of the steady arms and messenger supports never go slack).
//!
//! # Damping
//! Each wire can have Rayleigh damping ([`WireSectionParams::rayleigh_alpha`],
//! [`WireSectionParams::rayleigh_beta`]: `α·M + β·K₀` with `K₀` its tangent stiffness in the
//! static state found above, see [`Model::set_rayleigh_damping`]); droppers, steady arms and
//! messenger supports have viscous dampers ([`CatenaryParams::dropper_damping`],
//! [`CatenaryParams::steady_arm_damping`], [`CatenaryParams::messenger_support_damping`]).
//! All default to 0 (no source gives them for the reference case).
//!
//! # Defaults
//! [`CatenaryParams::default`] is the EN 50318:2002 reference catenary **as reproduced in the
//! issue text (issue 5) from secondary open-literature sources**: 60 m spans, 10 spans;
//! contact wire 1.35 kg/m, 20 kN, EI 195 N·m²; messenger 1.07 kg/m, 16 kN, EI 131.7 N·m²;
//! 9 droppers per span at 5.0, 10.5, 17.0, 23.5, 30.0, 36.5, 43.0, 49.5, 55.0 m; dropper
//! stiffness 1e5 N/m; messenger support stiffness 5e4 N/m; maximum pre-sag 0.055 m.
//! Every other value is **assumed** (documented at its field of [`CatenaryParams`] and in
//! [`WireSectionParams::en50318_contact_wire`] / [`WireSectionParams::en50318_messenger`]);
//! none is taken from the standard itself.

use crate::element::CableSection;
use crate::irregularity::Irregularity;
use crate::model::{LinkSpec, LinkTop, Model, WireEnd, WirePoint, WireSpec};
use crate::presets::check;
use crate::schema::{self, Field};
use crate::substructure::{reactions, set_preloads_to_forces, solve};
use crate::{AncfError, Result};
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// Properties of one wire of the catenary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WireSectionParams {
    /// Mass per unit length, kg/m (per unit stress-free length; the tensioned wire is longer
    /// by the strain `T/EA`, about 0.1 %).
    pub mass_per_length: f64,
    /// Tension `T` (balance weight), N.
    pub tension: f64,
    /// Axial stiffness `EA`, N.
    pub axial_stiffness: f64,
    /// Bending stiffness `EI`, N·m².
    pub bending_stiffness: f64,
    /// Kelvin–Voigt retardation time `τ = D/E`, s: axial damping `EA·τ`, bending damping
    /// `EI·τ`. 0 = no material damping.
    #[serde(default)]
    pub damping_time: f64,
    /// Diameter for air drag, m (0 = no air drag).
    #[serde(default)]
    pub drag_diameter: f64,
    /// Rayleigh damping, mass-proportional coefficient α, 1/s (see
    /// [`Model::set_rayleigh_damping`]; [`crate::rayleigh_coefficients`] gives α and β from
    /// two damping ratios). 0 = none.
    #[serde(default)]
    pub rayleigh_alpha: f64,
    /// Rayleigh damping, stiffness-proportional coefficient β, s (with the wire's tangent
    /// stiffness at the static state). 0 = none.
    #[serde(default)]
    pub rayleigh_beta: f64,
}

impl WireSectionParams {
    /// The contact wire of the EN 50318 reference catenary as given in the issue text:
    /// 1.35 kg/m, 20 kN, EI = 195 N·m².
    ///
    /// **Assumed**: `EA = 1.8e7 N` from a 150 mm² copper contact wire (150 mm² × 8.9 t/m³ =
    /// 1.335 kg/m, consistent with 1.35 kg/m) and `E = 120 GPa`; no material damping
    /// (`damping_time = 0`) and no air drag (`drag_diameter = 0`), neither being given.
    pub fn en50318_contact_wire() -> Self {
        Self {
            mass_per_length: 1.35,
            tension: 20_000.0,
            axial_stiffness: 120e9 * 150e-6,
            bending_stiffness: 195.0,
            damping_time: 0.0,
            drag_diameter: 0.0,
            rayleigh_alpha: 0.0,
            rayleigh_beta: 0.0,
        }
    }

    /// The messenger of the EN 50318 reference catenary as given in the issue text:
    /// 1.07 kg/m, 16 kN, EI = 131.7 N·m².
    ///
    /// **Assumed**: `EA = 1.44e7 N` from a 120 mm² bronze messenger (120 mm² × 8.9 t/m³ =
    /// 1.07 kg/m) and `E = 120 GPa` (a stranded conductor is somewhat softer; the static
    /// state and the transverse dynamics barely depend on EA at these tensions); no material
    /// damping and no air drag.
    pub fn en50318_messenger() -> Self {
        Self {
            mass_per_length: 1.07,
            tension: 16_000.0,
            axial_stiffness: 120e9 * 120e-6,
            bending_stiffness: 131.7,
            damping_time: 0.0,
            drag_diameter: 0.0,
            rayleigh_alpha: 0.0,
            rayleigh_beta: 0.0,
        }
    }

    /// The fields of `[wire.contact_wire]` and `[wire.messenger]`: range, unit, meaning
    /// (defaults: those of [`CatenaryParams::default`]).
    pub const SCHEMA: &'static [Field] = &[
        Field::float("mass_per_length", "kg/m", "mass per unit length").positive(),
        Field::float("tension", "N", "tension (balance weight), below EA / 2").positive(),
        Field::float("axial_stiffness", "N", "axial stiffness EA").positive(),
        Field::float("bending_stiffness", "N m^2", "bending stiffness EI").non_negative(),
        Field::float(
            "damping_time",
            "s",
            "Kelvin-Voigt retardation time D/E (0: no material damping)",
        )
        .non_negative(),
        Field::float(
            "drag_diameter",
            "m",
            "diameter for the air drag (0: no air drag on it)",
        )
        .min(0.0)
        .below(1.0),
        Field::float(
            "rayleigh_alpha",
            "1/s",
            "Rayleigh damping alpha*M (0: none)",
        )
        .non_negative(),
        Field::float(
            "rayleigh_beta",
            "s",
            "Rayleigh damping beta*K with the static K (0: none)",
        )
        .non_negative(),
    ];

    /// The rule between fields (T < EA/2); the ranges are checked with the catenary's
    /// table, of which [`Self::SCHEMA`] is a nested table.
    fn validate(&self, wire: &str) -> Result<()> {
        let name = |field: &str| format!("wire.{wire}.{field}");
        if self.tension >= 0.5 * self.axial_stiffness {
            return Err(AncfError::invalid(
                &name("tension"),
                self.tension,
                &format!(
                    "well below the axial stiffness EA = {}",
                    self.axial_stiffness
                ),
            ));
        }
        Ok(())
    }

    /// The cross-section resultants of the element.
    pub fn section(&self) -> CableSection {
        CableSection {
            axial_stiffness: self.axial_stiffness,
            bending_stiffness: self.bending_stiffness,
            mass_per_length: self.mass_per_length,
            axial_damping: self.axial_stiffness * self.damping_time,
            bending_damping: self.bending_stiffness * self.damping_time,
        }
    }
}

/// Parameters of a simple catenary. Field names are those of the `[wire]` section of a
/// scenario; errors name them as `wire.<field>`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CatenaryParams {
    /// Span length S, m. Default 60 m (issue text).
    pub span_length: f64,
    /// Number of spans. Default 10 (issue text).
    pub n_spans: usize,
    /// System height at the supports (messenger above the contact wire), m. Default 1.2 m,
    /// **assumed** (a typical system height of high-speed simple catenaries; not in the issue
    /// text). It sets the dropper lengths, not the dynamics.
    pub encumbrance: f64,
    /// Contact-wire pre-sag at mid-span, m (design shape parabolic, 0 at the supports).
    /// Default 0.055 m (issue text: maximum pre-sag 55 mm).
    pub presag: f64,
    /// Dropper positions within a span, from its start, m, strictly increasing in
    /// `(0, span_length)`. Default 5.0, 10.5, 17.0, 23.5, 30.0, 36.5, 43.0, 49.5, 55.0 m
    /// (issue text).
    pub dropper_positions: Vec<f64>,
    /// Contact wire; default [`WireSectionParams::en50318_contact_wire`].
    pub contact_wire: WireSectionParams,
    /// Messenger; default [`WireSectionParams::en50318_messenger`].
    pub messenger: WireSectionParams,
    /// Dropper stiffness, N/m. Default 1e5 N/m (issue text).
    pub dropper_stiffness: f64,
    /// Dropper damping, N·s/m. Default 0, **assumed** (not given).
    pub dropper_damping: f64,
    /// Dropper mass, kg, lumped half at each clamp. Default 0.1 kg, **assumed** (about 1 m
    /// of 10 mm² bronze dropper wire with its eyes).
    pub dropper_mass: f64,
    /// Mass of a dropper clamp on the contact wire, kg. Default 0.2 kg, **assumed** (order of
    /// a real clamp; not given).
    pub clamp_mass_contact: f64,
    /// Mass of a dropper clamp on the messenger, kg. Default 0.2 kg, **assumed**.
    pub clamp_mass_messenger: f64,
    /// Whether droppers carry no compression. Default true.
    pub dropper_slack: bool,
    /// Vertical stiffness of each intermediate messenger support, N/m. Default 5e4 N/m
    /// (issue text).
    pub messenger_support_stiffness: f64,
    /// Damping of each intermediate messenger support, N·s/m. Default 0, **assumed** (not
    /// given).
    pub messenger_support_damping: f64,
    /// Lumped steady-arm mass on the contact wire at each intermediate support, kg.
    /// Default 1.0 kg, **assumed** (a light aluminium steady arm, about half of its mass
    /// acting at the wire).
    pub steady_arm_mass: f64,
    /// Vertical stiffness of each steady arm at the contact wire, N/m. Default 400 N/m,
    /// **assumed**: a steady arm is hinged at the registration tube, so its vertical
    /// stiffness is the pendulum stiffness `F/l` of the radial pull-off force (with a
    /// ±0.3 m stagger over 60 m spans, `F ≈ 20 kN × 0.02 = 400 N`) over the arm length
    /// (about 1 m).
    pub steady_arm_stiffness: f64,
    /// Vertical damping of each steady arm at the contact wire, N·s/m. Default 0,
    /// **assumed** (not given).
    pub steady_arm_damping: f64,
    /// Target element length, m. Default 0.25 m.
    pub element_length: f64,
    /// Gravity, m/s². Default 9.81.
    pub gravity: f64,
    /// Air-drag coefficient C_D of the wires (used with each wire's `drag_diameter`).
    /// Default 1.0, **assumed** (circular cylinder, subcritical Reynolds number).
    pub drag_coefficient: f64,
    /// Air density, kg/m³. Default 1.225 (ISA sea level), **assumed**.
    pub fluid_density: f64,
    /// Installation irregularities (height deviations at the droppers and steady arms,
    /// dropper-length errors, dropper and steady-arm stiffness scatter); default none. See
    /// [`crate::irregularity`].
    pub irregularity: Irregularity,
}

impl Default for CatenaryParams {
    fn default() -> Self {
        Self {
            span_length: 60.0,
            n_spans: 10,
            encumbrance: 1.2,
            presag: 0.055,
            dropper_positions: vec![5.0, 10.5, 17.0, 23.5, 30.0, 36.5, 43.0, 49.5, 55.0],
            contact_wire: WireSectionParams::en50318_contact_wire(),
            messenger: WireSectionParams::en50318_messenger(),
            dropper_stiffness: 1e5,
            dropper_damping: 0.0,
            dropper_mass: 0.1,
            clamp_mass_contact: 0.2,
            clamp_mass_messenger: 0.2,
            dropper_slack: true,
            messenger_support_stiffness: 5e4,
            messenger_support_damping: 0.0,
            steady_arm_mass: 1.0,
            steady_arm_stiffness: 400.0,
            steady_arm_damping: 0.0,
            element_length: 0.25,
            gravity: 9.81,
            drag_coefficient: 1.0,
            fluid_density: 1.225,
            irregularity: Irregularity::default(),
        }
    }
}

/// What [`CatenaryParams::build`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CatenaryBuildReport {
    /// Static solves (contact wire alone, messenger alone, the coupled catenary).
    pub static_solves: usize,
    /// Newton iterations of each solve, in that order.
    pub newton_iterations: [usize; 3],
    /// Largest |z − design height| of the contact wire at the droppers in the static state, m.
    pub worst_presag_error: f64,
    /// Smallest dropper force in the static state, N.
    pub min_dropper_force: f64,
}

impl CatenaryParams {
    /// The fields of the `[wire]` section of kind `catenary`: range, unit and meaning
    /// (defaults: [`Default`]).
    pub const SCHEMA: &'static [Field] = &[
        Field::float("span_length", "m", "span length").min(1.0),
        Field::int("n_spans", "number of spans")
            .min(1.0)
            .max(1000.0),
        Field::float(
            "encumbrance",
            "m",
            "system height: messenger above contact wire at the supports",
        )
        .positive(),
        Field::float(
            "presag",
            "m",
            "contact-wire pre-sag at mid-span (parabolic, 0 at supports), below encumbrance",
        )
        .non_negative(),
        Field::floats(
            "dropper_positions",
            1,
            "m",
            "dropper positions from the start of each span, strictly increasing, inside it",
        )
        .positive(),
        Field::table(
            "contact_wire",
            WireSectionParams::SCHEMA,
            "the contact wire",
        ),
        Field::table("messenger", WireSectionParams::SCHEMA, "the messenger wire"),
        Field::float("dropper_stiffness", "N/m", "axial stiffness of a dropper").positive(),
        Field::float("dropper_damping", "N s/m", "axial damping of a dropper").non_negative(),
        Field::float(
            "dropper_mass",
            "kg",
            "mass of a dropper (half lumped at each clamp)",
        )
        .non_negative(),
        Field::float(
            "clamp_mass_contact",
            "kg",
            "mass of a dropper clamp on the contact wire",
        )
        .non_negative(),
        Field::float(
            "clamp_mass_messenger",
            "kg",
            "mass of a dropper clamp on the messenger",
        )
        .non_negative(),
        Field::bool(
            "dropper_slack",
            "true: droppers carry no compression (go slack)",
        ),
        Field::float(
            "messenger_support_stiffness",
            "N/m",
            "vertical stiffness of an intermediate messenger support",
        )
        .non_negative(),
        Field::float(
            "messenger_support_damping",
            "N s/m",
            "vertical damping of an intermediate messenger support",
        )
        .non_negative(),
        Field::float(
            "steady_arm_mass",
            "kg",
            "lumped steady-arm mass on the contact wire",
        )
        .non_negative(),
        Field::float(
            "steady_arm_stiffness",
            "N/m",
            "vertical stiffness of a steady arm at an intermediate support",
        )
        .non_negative(),
        Field::float(
            "steady_arm_damping",
            "N s/m",
            "vertical damping of a steady arm at an intermediate support",
        )
        .non_negative(),
        Field::float(
            "element_length",
            "m",
            "target ANCF element length of both wires (at most span_length)",
        )
        .positive(),
        Field::float("gravity", "m/s^2", "gravitational acceleration").non_negative(),
        Field::float(
            "drag_coefficient",
            "",
            "air drag coefficient C_D (with a drag_diameter)",
        )
        .non_negative(),
        Field::float("fluid_density", "kg/m^3", "air density").non_negative(),
        Field::table(
            "irregularity",
            Irregularity::SCHEMA,
            "installation irregularities (default: none)",
        ),
    ];

    /// Checks every field (ranges from [`Self::SCHEMA`], then the rules between fields);
    /// the error names the field as `wire.<field>` (`wire.contact_wire.tension`, ...).
    pub fn validate(&self) -> Result<()> {
        schema::check_typed("wire", self, Self::SCHEMA)?;
        self.irregularity.validate("wire")?;
        if self.irregularity.holder_stiffness_cv != 0.0 {
            return Err(AncfError::invalid(
                "wire.irregularity.holder_stiffness_cv",
                self.irregularity.holder_stiffness_cv,
                "0 on a catenary (it has no holders; see dropper_stiffness_cv and \
                 steady_arm_stiffness_cv)",
            ));
        }
        check(
            "presag",
            self.presag,
            self.presag < self.encumbrance,
            &format!("in [0, encumbrance = {}) m", self.encumbrance),
        )?;
        let mut prev = 0.0;
        for &x in &self.dropper_positions {
            if !(x.is_finite() && x > prev && x < self.span_length) {
                return Err(AncfError::invalid(
                    "wire.dropper_positions",
                    x,
                    &format!(
                        "strictly increasing positions inside (0, span_length = {})",
                        self.span_length
                    ),
                ));
            }
            prev = x;
        }
        self.contact_wire.validate("contact_wire")?;
        self.messenger.validate("messenger")?;
        check(
            "element_length",
            self.element_length,
            self.element_length <= self.span_length,
            &format!("in (0, span_length = {}] m", self.span_length),
        )?;
        Ok(())
    }

    /// Length of the line, m.
    pub fn length(&self) -> f64 {
        self.span_length * self.n_spans as f64
    }

    /// x of the supports, m (both end masts included).
    pub fn support_positions(&self) -> Vec<f64> {
        crate::presets::span_supports(self.span_length, self.n_spans)
    }

    /// Global x of the droppers, m, in order of x.
    pub fn dropper_x(&self) -> Vec<f64> {
        let mut x = Vec::with_capacity(self.n_spans * self.dropper_positions.len());
        for s in 0..self.n_spans {
            for &p in &self.dropper_positions {
                x.push(s as f64 * self.span_length + p);
            }
        }
        x
    }

    /// Position of `x` within its span as `ξ ∈ [0, 1)`; `None` outside `(0, L)`.
    fn span_fraction(&self, x: f64) -> Option<f64> {
        if !(x > 0.0 && x < self.length()) {
            return None;
        }
        let k = (x / self.span_length).floor();
        Some(((x - k * self.span_length) / self.span_length).clamp(0.0, 1.0))
    }

    /// Design height of the contact wire, m: 0 at the supports (and outside the line),
    /// `−presag·4ξ(1 − ξ)` inside a span, with `ξ` the position within the span.
    pub fn design_height(&self, x: f64) -> f64 {
        match self.span_fraction(x) {
            Some(xi) => -self.presag * 4.0 * xi * (1.0 - xi),
            None => 0.0,
        }
    }

    /// Slope dz/dx of the design height (right derivative at the supports).
    fn design_slope(&self, x: f64) -> f64 {
        match self.span_fraction(x) {
            Some(xi) => -self.presag * 4.0 * (1.0 - 2.0 * xi) / self.span_length,
            None => 0.0,
        }
    }

    fn wire_spec(
        &self,
        name: &str,
        wire: &WireSectionParams,
        height: f64,
        nodes_at: &[f64],
    ) -> WireSpec {
        WireSpec {
            name: name.into(),
            x_start: 0.0,
            x_end: self.length(),
            height,
            section: wire.section(),
            tension: wire.tension,
            element_length: self.element_length,
            drag_coefficient: 0.5 * self.fluid_density * self.drag_coefficient * wire.drag_diameter,
            gravity: self.gravity,
            supports: Vec::new(),
            nodes_at: nodes_at.to_vec(),
            left: WireEnd::Pinned,
            right: WireEnd::Tensioned,
        }
    }

    /// A starting guess for the messenger held at the supports: the taut-string deflection
    /// `T·u″ = −w − Σ P_i δ(x − x_i)` of each span under its weight and the dropper loads
    /// (exact for a string; the ANCF solve then only adds bending and stretch).
    fn messenger_guess(&self, model: &Model, dropper_force: &[f64], q: &mut [f64]) -> Result<()> {
        let s = self.span_length;
        let t = self.messenger.tension;
        let w = self.gravity * self.messenger.mass_per_length;
        let p_lumped = self.gravity * self.messenger_dropper_mass();
        let stretch = 1.0 + t / self.messenger.axial_stiffness;
        let nodes = model
            .node_positions(0)
            .ok_or_else(|| AncfError::InvalidModel("messenger has no nodes".into()))?;
        let per_span = self.dropper_positions.len();
        for (i, &x) in nodes.iter().enumerate() {
            let k = ((x / s).floor() as usize).min(self.n_spans - 1);
            let a = x - k as f64 * s;
            // Downward deflection u and its slope du/dx.
            let mut u = w * a * (s - a) / (2.0 * t);
            let mut du = w * (s - 2.0 * a) / (2.0 * t);
            for (j, &b) in self.dropper_positions.iter().enumerate() {
                let p = dropper_force.get(k * per_span + j).copied().unwrap_or(0.0) + p_lumped;
                if a <= b {
                    u += p * a * (s - b) / (s * t);
                    du += p * (s - b) / (s * t);
                } else {
                    u += p * b * (s - a) / (s * t);
                    du -= p * b / (s * t);
                }
            }
            q[4 * i + 1] = self.encumbrance - u;
            q[4 * i + 3] = -stretch * du;
        }
        Ok(())
    }

    /// Lumped mass on the contact wire at each dropper, kg.
    fn contact_dropper_mass(&self) -> f64 {
        self.clamp_mass_contact + 0.5 * self.dropper_mass
    }

    /// Lumped mass on the messenger at each dropper, kg.
    fn messenger_dropper_mass(&self) -> f64 {
        self.clamp_mass_messenger + 0.5 * self.dropper_mass
    }

    /// Total weight of wires, droppers, clamps and steady arms, N (the wires by their
    /// stress-free length `L/(1 + T/EA)`, as in the model).
    pub fn total_weight(&self) -> f64 {
        let l = self.length();
        let wire =
            |w: &WireSectionParams| w.mass_per_length * l / (1.0 + w.tension / w.axial_stiffness);
        let n_droppers = (self.n_spans * self.dropper_positions.len()) as f64;
        let lumped = n_droppers
            * (self.dropper_mass + self.clamp_mass_contact + self.clamp_mass_messenger)
            + self.n_spans.saturating_sub(1) as f64 * self.steady_arm_mass;
        self.gravity * (wire(&self.contact_wire) + wire(&self.messenger) + lumped)
    }

    /// Builds the catenary and solves its static state with the contact wire at the design
    /// heights (see the [module documentation](self)).
    ///
    /// Wire 0 is the contact wire, wire 1 the messenger. Links: the droppers in order of x
    /// (indices in [`Catenary::dropper_links`]), then the messenger supports and the steady
    /// arms of the intermediate supports.
    ///
    /// # Errors
    /// [`AncfError::InvalidParameter`] for an invalid field; [`AncfError::InvalidModel`] when
    /// the design is infeasible (a slack dropper would have to push, or the messenger would
    /// come below the contact wire); solver errors if a static solve fails.
    pub fn build(&self) -> Result<Catenary> {
        self.validate()?;
        let support_x = self.support_positions();
        let inner: Vec<f64> = support_x[1..support_x.len() - 1].to_vec();
        let dropper_x = self.dropper_x();
        let mut held: Vec<f64> = inner.iter().chain(&dropper_x).copied().collect();
        held.sort_by(f64::total_cmp);
        // Installation irregularities (all zero for the ideal line): the contact wire's target
        // height at each dropper and steady arm is the design height plus its deviation.
        let irr = &self.irregularity;
        let points: Vec<f64> = dropper_x.iter().chain(&inner).copied().collect();
        let deviation = irr.height_deviations(&points);
        let (dropper_dz, inner_dz) = deviation.split_at(dropper_x.len());
        let length_error = irr.dropper_length_errors(dropper_x.len());
        let dropper_k = irr.dropper_stiffness_factors(dropper_x.len());
        let steady_arm_k = irr.steady_arm_stiffness_factors(inner.len());
        let contact_spec = self.wire_spec("contact_wire", &self.contact_wire, 0.0, &held);
        let messenger_spec = self.wire_spec("messenger", &self.messenger, self.encumbrance, &held);
        let m_contact = self.contact_dropper_mass();
        let m_messenger = self.messenger_dropper_mass();
        let mut report = CatenaryBuildReport::default();

        // 1. The contact wire alone, held at the design heights at the droppers and supports.
        let mut spec = contact_spec.clone();
        spec.supports = held.clone();
        let mut contact = Model::new(vec![spec])?;
        add_lumped(&mut contact, 0, &dropper_x, m_contact)?;
        add_lumped(&mut contact, 0, &inner, self.steady_arm_mass)?;
        let mut qc = contact.initial_coordinates().to_vec();
        let stretch = 1.0 + self.contact_wire.tension / self.contact_wire.axial_stiffness;
        let nodes = contact
            .node_positions(0)
            .ok_or_else(|| AncfError::InvalidModel("contact wire has no nodes".into()))?
            .to_vec();
        for (i, &x) in nodes.iter().enumerate() {
            qc[4 * i + 1] = self.design_height(x);
            qc[4 * i + 3] = stretch * self.design_slope(x);
        }
        for (&x, &dz) in points.iter().zip(&deviation) {
            if dz != 0.0 {
                let dof = contact
                    .vertical_dof_near(0, x)
                    .ok_or_else(|| AncfError::InvalidModel("no contact wire".into()))?;
                qc[dof] = self.design_height(x) + dz;
            }
        }
        let (contact, its) = solve(contact, &mut qc)?;
        report.newton_iterations[0] = its;
        let mut dropper_force = Vec::with_capacity(dropper_x.len());
        for (&x, r) in dropper_x
            .iter()
            .zip(reactions(&contact, &qc, 0, &dropper_x)?)
        {
            if self.dropper_slack && r <= 0.0 {
                return Err(AncfError::InvalidModel(format!(
                    "the dropper at x = {x} m would have to push the contact wire down with \
                     {:.3} N to hold the design height; slack droppers cannot (reduce \
                     wire.presag or move the droppers)",
                    -r
                )));
            }
            dropper_force.push(r);
        }
        let steady_arm_force = reactions(&contact, &qc, 0, &inner)?;

        // 2. The messenger alone, held at the supports, loaded by the dropper forces.
        let mut spec = messenger_spec.clone();
        spec.supports = inner.clone();
        let mut messenger = Model::new(vec![spec])?;
        add_lumped(&mut messenger, 0, &dropper_x, m_messenger)?;
        for (&x, &r) in dropper_x.iter().zip(&dropper_force) {
            messenger.add_point_load(WirePoint { wire: 0, x }, Vector2::new(0.0, -r))?;
        }
        let mut qm = messenger.initial_coordinates().to_vec();
        self.messenger_guess(&messenger, &dropper_force, &mut qm)?;
        let (messenger, its) = solve(messenger, &mut qm)?;
        report.newton_iterations[1] = its;
        let support_force = reactions(&messenger, &qm, 0, &inner)?;

        // 3. The coupled catenary, with the link preloads that reproduce those reactions.
        let mut model = Model::new(vec![contact_spec, messenger_spec])?;
        if model.node_positions(0) != contact.node_positions(0)
            || model.node_positions(1) != messenger.node_positions(0)
        {
            return Err(AncfError::InvalidModel(
                "the design meshes differ from the catenary mesh".into(),
            ));
        }
        add_lumped(&mut model, 0, &dropper_x, m_contact)?;
        add_lumped(&mut model, 0, &inner, self.steady_arm_mass)?;
        add_lumped(&mut model, 1, &dropper_x, m_messenger)?;
        let mut q: Vec<f64> = qc.iter().chain(&qm).copied().collect();
        if q.len() != model.n_dofs() {
            return Err(AncfError::InvalidModel(
                "the design states do not match the catenary coordinates".into(),
            ));
        }
        let mut targets = Vec::new();
        let mut dropper_links = Vec::with_capacity(dropper_x.len());
        for ((&x, &r), &f) in dropper_x.iter().zip(&dropper_force).zip(&dropper_k) {
            let link = model.add_link(LinkSpec {
                bottom: WirePoint { wire: 0, x },
                top: LinkTop::Wire(WirePoint { wire: 1, x }),
                stiffness: f * self.dropper_stiffness,
                damping: self.dropper_damping,
                preload: r,
                slack: self.dropper_slack,
            })?;
            dropper_links.push(link);
            targets.push((link, r));
        }
        let mut messenger_support_links = Vec::with_capacity(inner.len());
        for (&x, &r) in inner.iter().zip(&support_force) {
            let link = model.add_link(LinkSpec {
                bottom: WirePoint { wire: 1, x },
                top: LinkTop::Anchor,
                stiffness: self.messenger_support_stiffness,
                damping: self.messenger_support_damping,
                preload: r,
                slack: false,
            })?;
            messenger_support_links.push(link);
            targets.push((link, r));
        }
        let mut steady_arm_links = Vec::with_capacity(inner.len());
        for ((&x, &r), &f) in inner.iter().zip(&steady_arm_force).zip(&steady_arm_k) {
            let link = model.add_link(LinkSpec {
                bottom: WirePoint { wire: 0, x },
                top: LinkTop::Anchor,
                stiffness: f * self.steady_arm_stiffness,
                damping: self.steady_arm_damping,
                preload: r,
                slack: false,
            })?;
            steady_arm_links.push(link);
            targets.push((link, r));
        }
        // preload = R − k·δ, so that the link force at the combined state is R.
        set_preloads_to_forces(&mut model, &targets, &q)?;
        // A dropper longer by e carries k·e less tension at the same state; the static solve
        // below finds where the line settles with it.
        for (&link, &e) in dropper_links.iter().zip(&length_error) {
            if e != 0.0 {
                let spec = model
                    .link_spec(link)
                    .ok_or_else(|| AncfError::InvalidModel(format!("no link {link}")))?;
                let preload = spec.preload - spec.stiffness * e;
                model.set_link_preload(link, preload)?;
            }
        }
        let (mut model, its) = solve(model, &mut q)?;
        report.newton_iterations[2] = its;
        report.static_solves = 3;
        model.set_initial_coordinates(&q)?;
        // Structural damping of each wire, with its stiffness at the static state.
        for (wire, sec) in [(0, &self.contact_wire), (1, &self.messenger)] {
            model.set_rayleigh_damping(wire, sec.rayleigh_alpha, sec.rayleigh_beta, &q)?;
        }

        let catenary = Catenary {
            model,
            contact_wire: 0,
            messenger: 1,
            support_x,
            dropper_x,
            dropper_height_deviation: dropper_dz.to_vec(),
            steady_arm_height_deviation: inner_dz.to_vec(),
            dropper_length_error: length_error.clone(),
            dropper_links,
            messenger_support_links,
            steady_arm_links,
            static_state: q,
            report,
        };
        let mut worst: f64 = 0.0;
        let mut min_force = f64::INFINITY;
        let forces = catenary.dropper_forces(&catenary.static_state);
        for (i, (&x, &force)) in catenary.dropper_x.iter().zip(&forces).enumerate() {
            let z = catenary.contact_wire_height(&catenary.static_state, x)?;
            worst = worst.max((z - self.design_height(x) - dropper_dz[i]).abs());
            let zm = catenary.messenger_height(&catenary.static_state, x)?;
            if zm <= z {
                return Err(AncfError::InvalidModel(format!(
                    "the messenger ({zm:.4} m) is not above the contact wire ({z:.4} m) at the \
                     dropper at x = {x} m (increase wire.encumbrance)"
                )));
            }
            min_force = min_force.min(force);
        }
        // With dropper-length errors the line is meant to miss its design heights.
        let length_errors = length_error.iter().any(|&e| e != 0.0);
        if worst > 1e-3 && !length_errors {
            return Err(AncfError::InvalidModel(format!(
                "the static contact wire misses the design height by {:.3} mm",
                1e3 * worst
            )));
        }
        let mut catenary = catenary;
        catenary.report.worst_presag_error = worst;
        catenary.report.min_dropper_force = if min_force.is_finite() {
            min_force
        } else {
            0.0
        };
        Ok(catenary)
    }
}

fn add_lumped(model: &mut Model, wire: usize, xs: &[f64], mass: f64) -> Result<()> {
    if mass > 0.0 {
        for &x in xs {
            model.add_point_mass(WirePoint { wire, x }, mass)?;
        }
    }
    Ok(())
}

/// The built catenary with its static state.
pub struct Catenary {
    /// The model: wire [`Catenary::contact_wire`] (0) and [`Catenary::messenger`] (1). Its
    /// [`Model::initial_coordinates`] are the static state.
    pub model: Model,
    /// Wire index of the contact wire (0).
    pub contact_wire: usize,
    /// Wire index of the messenger (1).
    pub messenger: usize,
    /// Support positions, m (both end masts included).
    pub support_x: Vec<f64>,
    /// Dropper positions, m.
    pub dropper_x: Vec<f64>,
    /// Height deviation of the contact wire's target at each dropper, m (0: ideal line).
    pub dropper_height_deviation: Vec<f64>,
    /// Height deviation of the contact wire's target at each steady arm (intermediate
    /// support), m.
    pub steady_arm_height_deviation: Vec<f64>,
    /// Length error of each dropper (positive = longer), m.
    pub dropper_length_error: Vec<f64>,
    /// Link index of each dropper (same order as `dropper_x`).
    pub dropper_links: Vec<usize>,
    /// Link index of the messenger support spring at each intermediate support
    /// (`messenger_support_links[j]` is at `support_x[j + 1]`).
    pub messenger_support_links: Vec<usize>,
    /// Link index of the steady arm at each intermediate support
    /// (`steady_arm_links[j]` is at `support_x[j + 1]`).
    pub steady_arm_links: Vec<usize>,
    /// Static equilibrium coordinates under gravity.
    pub static_state: Vec<f64>,
    /// What the build did (solves, iterations, pre-sag error).
    pub report: CatenaryBuildReport,
}

impl Catenary {
    fn height_of(&self, q: &[f64], wire: usize, x: f64) -> Result<f64> {
        if q.len() < self.model.n_dofs() {
            return Err(AncfError::InvalidModel(format!(
                "state has {} entries, the catenary {}",
                q.len(),
                self.model.n_dofs()
            )));
        }
        let at = self.model.locate(WirePoint { wire, x })?;
        Ok(self.model.height(q, &at))
    }

    /// Height of the contact wire's material point of reference x in state `q`, m.
    pub fn contact_wire_height(&self, q: &[f64], x: f64) -> Result<f64> {
        self.height_of(q, self.contact_wire, x)
    }

    /// Height of the messenger's material point of reference x in state `q`, m.
    pub fn messenger_height(&self, q: &[f64], x: f64) -> Result<f64> {
        self.height_of(q, self.messenger, x)
    }

    /// Force in each dropper in state `q` at rest (no damper force), N (0 when slack).
    pub fn dropper_forces(&self, q: &[f64]) -> Vec<f64> {
        let zero = vec![0.0; q.len()];
        self.dropper_links
            .iter()
            .map(|&l| self.model.link_state(l, q, &zero).map_or(0.0, |s| s.1))
            .collect()
    }

    /// Static dropper lengths (messenger height minus contact-wire height), m, and natural
    /// (unstressed) lengths `l − N/k`, m, as `(length, natural_length)` per dropper.
    pub fn dropper_lengths(&self) -> Result<Vec<(f64, f64)>> {
        let q = &self.static_state;
        let forces = self.dropper_forces(q);
        let mut out = Vec::with_capacity(self.dropper_x.len());
        for ((&x, &link), &n) in self.dropper_x.iter().zip(&self.dropper_links).zip(&forces) {
            let l = self.messenger_height(q, x)? - self.contact_wire_height(q, x)?;
            let k = self.model.link_spec(link).map_or(0.0, |s| s.stiffness);
            let natural = if k > 0.0 { l - n / k } else { l };
            out.push((l, natural));
        }
        Ok(out)
    }
}
