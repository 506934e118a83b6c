//! The configuration of one simulated case, as a scenario file or the Python layer writes it
//! (JSON with the same sections as the TOML presets). Every field is validated with a
//! message that names it by its dotted path.

use crate::body_vibration::BodyVibrationSpec;
use crate::controller::ControlSpec;
use crate::error::PantoError;
use crate::pantograph::PantographParams;
use crate::resources::{
    ResourceEstimate, MAX_MAX_MEMORY, MAX_PANTOGRAPHS, MIN_MAX_MEMORY, MIN_PANTOGRAPH_SPACING,
};
use ancf::dynamics::fields;
use ancf::schema::{self, Field};
use ancf::{CatenaryParams, DynamicSettings, TrolleyWireParams};
use serde::{Deserialize, Serialize};

/// Range of `contact.stiffness`, N/m (reasons in [`CaseConfig::validate`]).
pub const CONTACT_STIFFNESS: (f64, f64) = (1e3, 1e10);
/// Largest `contact.damping`, N s/m.
pub const MAX_CONTACT_DAMPING: f64 = 1e4;
/// Range of the net static uplift `static_force + aero_coefficient·v²` of a pantograph on a
/// line, N. Real static forces are 40-300 N (EN 50367); 0.1 N and 1e4 N were run at 300 km/h
/// and 1000 km/h; with 0 N there is no static contact (a zero pivot) and 1e5 N diverged.
pub const NET_UPLIFT: (f64, f64) = (0.1, 1e4);

/// Largest number of time steps of one run.
pub const MAX_STEPS: f64 = 5.0e7;

/// The contact line the pantograph runs on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum WireConfig {
    /// The paper's single contact wire on holders (flexible ANCF model).
    Trolley(TrolleyWireParams),
    /// A simple catenary: messenger and contact wire joined by droppers (flexible ANCF
    /// model), the contact wire pre-sagged through the dropper lengths.
    Catenary(CatenaryParams),
    /// A rigid track of height `amplitude·sin(2π x / wavelength)`: pantograph-only studies
    /// and analytic checks.
    Rigid(RigidProfile),
    /// No contact line: the pantograph moves freely under its uplift, the body motion and
    /// the control force (the paper's G1/G2 setting; shaker tests).
    Free(FreeTrack),
}

/// A track without contact.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FreeTrack {
    /// Nominal length, m (only bounds x_start/x_end).
    #[serde(default = "default_rigid_length")]
    pub length: f64,
}

/// A rigid contact surface with a sinusoidal height profile.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigidProfile {
    /// Profile amplitude, m (0 = flat).
    #[serde(default)]
    pub amplitude: f64,
    /// Profile wavelength, m (> 0).
    #[serde(default = "default_wavelength")]
    pub wavelength: f64,
    /// Length of the track, m (> 0).
    #[serde(default = "default_rigid_length")]
    pub length: f64,
}

/// The kinds of `[wire]`, in the order of [`WireConfig`].
pub const WIRE_KINDS: &[&str] = &["trolley", "catenary", "rigid", "free"];

impl FreeTrack {
    /// The fields of `[wire]` of kind `free`.
    pub const SCHEMA: &'static [Field] = &[Field::float(
        "length",
        "m",
        "nominal length of the track (bounds x_start and x_end)",
    )
    .positive()];
}

impl RigidProfile {
    /// The fields of `[wire]` of kind `rigid`.
    pub const SCHEMA: &'static [Field] = &[
        Field::float(
            "amplitude",
            "m",
            "height amplitude of the rigid track (0: flat)",
        )
        .non_negative(),
        Field::float("wavelength", "m", "wavelength of the height profile").positive(),
        Field::float("length", "m", "length of the track").positive(),
    ];
}

impl WireConfig {
    /// The fields of `[wire]` of `kind` (besides `kind`); `None` for an unknown kind.
    pub fn schema(kind: &str) -> Option<&'static [Field]> {
        match kind {
            "trolley" => Some(TrolleyWireParams::SCHEMA),
            "catenary" => Some(CatenaryParams::SCHEMA),
            "rigid" => Some(RigidProfile::SCHEMA),
            "free" => Some(FreeTrack::SCHEMA),
            _ => None,
        }
    }

    /// The `kind` tag.
    pub fn kind(&self) -> &'static str {
        match self {
            WireConfig::Trolley(_) => "trolley",
            WireConfig::Catenary(_) => "catenary",
            WireConfig::Rigid(_) => "rigid",
            WireConfig::Free(_) => "free",
        }
    }
}

impl Default for WireConfig {
    /// The paper's contact wire on holders.
    fn default() -> Self {
        WireConfig::Trolley(TrolleyWireParams::default())
    }
}

fn default_wavelength() -> f64 {
    10.0
}
fn default_rigid_length() -> f64 {
    100.0
}

impl RigidProfile {
    /// Height and slope at x.
    pub fn height(&self, x: f64) -> (f64, f64) {
        if self.amplitude == 0.0 {
            return (0.0, 0.0);
        }
        let k = 2.0 * std::f64::consts::PI / self.wavelength;
        (
            self.amplitude * (k * x).sin(),
            self.amplitude * k * (k * x).cos(),
        )
    }
}

/// Penalty contact (paper eq. 1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactParams {
    /// Contact stiffness k_c, N/m (> 0).
    pub stiffness: f64,
    /// Contact damping c_c, N·s/m (≥ 0).
    pub damping: f64,
}

impl ContactParams {
    /// The fields of `[contact]`. Real strip-wire contact stiffnesses are 1e4-2e5 N/m and
    /// dampings 0-300 N s/m. Below 1e3 N/m the 54 N static force needs over 5 cm of
    /// penetration (1e-300 N/m: an overflowing penetration and a zero pivot); above 1e10
    /// N/m (1e300 tried) the contact row swamps the pantograph's own springs in the static
    /// iteration matrix. Above 1e4 N s/m (1e6 tried) the damping of the moving contact
    /// point alone is thousands of newtons and the static solve diverged.
    pub const SCHEMA: &'static [Field] = &[
        Field::float("stiffness", "N/m", "contact spring k_c (Table 2)")
            .min(CONTACT_STIFFNESS.0)
            .max(CONTACT_STIFFNESS.1),
        Field::float("damping", "N s/m", "contact damper c_c (Table 2)")
            .min(0.0)
            .max(MAX_CONTACT_DAMPING),
    ];
}

impl Default for ContactParams {
    fn default() -> Self {
        Self {
            stiffness: 39_000.0,
            damping: 120.0,
        }
    }
}

/// Time-integration settings (see [`ancf::DynamicSettings`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverConfig {
    /// Time step, s.
    pub dt: f64,
    /// Generalized-α spectral radius at infinity, [0, 1].
    pub rho_inf: f64,
    /// Newton tolerance on the scaled maximum residual.
    pub tolerance: f64,
    /// Newton iterations per step.
    pub max_iterations: usize,
    /// Keep factorizations while Newton converges.
    pub modified_newton: bool,
    /// Increment test of the Newton iteration, m (0 = residual test only).
    pub increment_tolerance: f64,
    /// Linearized mode: the wire linearized about its static equilibrium (droppers still
    /// able to go slack, pantographs and contact unchanged), one factorization for the run
    /// and one back-substitution per step (see [`crate::linearized`]).
    pub linearized: bool,
    /// Linearized mode: passes of the active-set loop (contact, dropper and saturation
    /// switches) per step, [1, 1000]; a step still switching after them is accepted with
    /// its last pass, counted in `unsettled_steps` and reported as a warning.
    pub max_active_set_passes: usize,
    /// Reduced (modal) model: the linearized model with the wire's coordinates replaced by
    /// its natural modes up to `modal_max_frequency` (see [`crate::linearized::modal`]).
    pub modal: bool,
    /// Modal model: highest natural frequency kept, Hz, in (0, 2000].
    pub modal_max_frequency: f64,
    /// Memory limit of the run, bytes: a case whose estimated peak memory (mesh, matrices,
    /// factorizations and output; [`crate::resources`]) exceeds it is refused before
    /// anything is allocated. Default 2 GB, in [1e7, 1e12].
    pub max_memory: f64,
}

impl Default for SolverConfig {
    fn default() -> Self {
        let d = DynamicSettings::default();
        Self {
            // 0.2 ms: halving it changes the paper case's contact-force statistics by < 0.1 %
            // at 100-400 km/h (see the convergence test and the README).
            dt: 2e-4,
            rho_inf: d.rho_inf,
            tolerance: d.tolerance,
            max_iterations: d.max_iterations,
            modified_newton: d.modified_newton,
            increment_tolerance: d.increment_tolerance,
            linearized: false,
            max_active_set_passes: 50,
            modal: false,
            modal_max_frequency: 200.0,
            max_memory: crate::resources::DEFAULT_MAX_MEMORY,
        }
    }
}

impl SolverConfig {
    /// The fields of `[solver]` (the integrator's from [`ancf::dynamics::fields`]).
    pub const SCHEMA: &'static [Field] = &[
        fields::DT,
        fields::RHO_INF,
        fields::TOLERANCE,
        fields::MAX_ITERATIONS,
        fields::MODIFIED_NEWTON,
        fields::INCREMENT_TOLERANCE,
        Field::bool(
            "linearized",
            "linearized mode: wire linearized about its static state, droppers exact \
             (docs/linearized.md)",
        ),
        Field::int(
            "max_active_set_passes",
            "linearized mode: active-set passes per step; a step still switching after \
             them is accepted, counted in stats['unsettled_steps'] and warned about",
        )
        .min(1.0)
        .max(1000.0),
        Field::bool(
            "modal",
            "reduced model: the linearized model in the wire's natural modes up to \
             modal_max_frequency, droppers and contact exact (docs/modal.md)",
        ),
        Field::float(
            "modal_max_frequency",
            "Hz",
            "modal model: highest natural frequency of the wire kept",
        )
        .above(0.0)
        .max(2000.0),
        Field::float(
            "max_memory",
            "bytes",
            "memory limit: a case whose estimated peak memory (mesh, matrices, output) \
             exceeds it is refused before the run",
        )
        .min(MIN_MAX_MEMORY)
        .max(MAX_MAX_MEMORY),
    ];

    /// As integrator settings.
    pub fn settings(&self) -> DynamicSettings {
        DynamicSettings {
            dt: self.dt,
            rho_inf: self.rho_inf,
            tolerance: self.tolerance,
            max_iterations: self.max_iterations,
            modified_newton: self.modified_newton,
            increment_tolerance: self.increment_tolerance,
            ..DynamicSettings::default()
        }
    }
}

/// What is recorded.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// Output interval, s (≥ dt; rounded to a whole number of steps).
    pub interval: f64,
}

impl OutputConfig {
    /// The fields of `[output]`.
    pub const SCHEMA: &'static [Field] =
        &[Field::float("interval", "s", "output sampling interval (>= solver.dt)").positive()];
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self { interval: 1e-3 }
    }
}

/// One case: a line, a pantograph at a speed, body vibration, a controller, solver settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseConfig {
    /// Train speed, km/h (≥ 0; 0 = a stationary pantograph, which needs `duration`).
    #[serde(default = "default_speed")]
    pub speed_kmh: f64,
    /// Initial contact-point position, m.
    #[serde(default)]
    pub x_start: f64,
    /// Final contact-point position, m (default: the end of the line).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x_end: Option<f64>,
    /// Simulated duration, s (default: from x_start to x_end at the speed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration: Option<f64>,
    /// The line.
    #[serde(default)]
    pub wire: WireConfig,
    /// The pantograph.
    #[serde(default)]
    pub pantograph: PantographParams,
    /// The contact law.
    #[serde(default)]
    pub contact: ContactParams,
    /// Car-body vertical vibration (default: the realistic PSD input of `paper2013`).
    #[serde(default = "BodyVibrationSpec::paper2013")]
    pub body_vibration: BodyVibrationSpec,
    /// Active control.
    #[serde(default)]
    pub control: ControlSpec,
    /// Integrator settings.
    #[serde(default)]
    pub solver: SolverConfig,
    /// Recording settings.
    #[serde(default)]
    pub output: OutputConfig,
    /// Further pantographs of the train, behind the first.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub trailing: Vec<TrailingPantograph>,
}

fn default_speed() -> f64 {
    300.0
}

/// The top-level fields of a case (the sections are described by their own types).
pub const TOP_SCHEMA: &[Field] = &[
    Field::float(
        "speed_kmh",
        "km/h",
        "train speed; 0 is a stationary run (needs duration)",
    )
    .min(0.0)
    .max(1000.0),
    Field::float(
        "x_start",
        "m",
        "start position of the contact point along the line",
    )
    .non_negative(),
    Field::float(
        "x_end",
        "m",
        "end position of the contact point; default: end of the line",
    )
    .positive()
    .optional(),
    Field::float(
        "duration",
        "s",
        "simulated time; required when speed_kmh = 0",
    )
    .positive()
    .max(3600.0)
    .optional(),
];

/// The presets shipped with pantors: name and TOML text. The files are the Python package's
/// (`python/pantors/presets`), embedded here so that the core's tests and its Python layer
/// load the same text.
pub const PRESETS: &[(&str, &str)] = &[
    (
        "paper2013",
        include_str!("../../../python/pantors/presets/paper2013.toml"),
    ),
    (
        "en50318",
        include_str!("../../../python/pantors/presets/en50318.toml"),
    ),
];

/// A further pantograph of the train, `distance` behind the first; each field left out takes
/// the first pantograph's value (its body vibration takes the first one's with another seed
/// only if given explicitly: by default the same car-body motion).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrailingPantograph {
    /// Distance behind the first pantograph, m (> 0; at most x_start, so that every
    /// pantograph is on the line from the start).
    pub distance: f64,
    /// Its pantograph model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pantograph: Option<PantographParams>,
    /// Its controller.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub control: Option<ControlSpec>,
    /// The car-body motion under it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub body_vibration: Option<BodyVibrationSpec>,
}

impl Default for CaseConfig {
    /// The schema defaults: every field at its default, which is the paper's case at
    /// 300 km/h (the `paper2013` preset; a test checks that the two agree).
    fn default() -> Self {
        Self {
            speed_kmh: default_speed(),
            body_vibration: BodyVibrationSpec::paper2013(),
            ..Self::paper2013_body_at_rest(default_speed())
        }
    }
}

impl CaseConfig {
    /// A preset by name ([`PRESETS`]), parsed from its TOML text.
    pub fn preset(name: &str) -> Result<Self, PantoError> {
        let names: Vec<&str> = PRESETS.iter().map(|p| p.0).collect();
        let text = PRESETS
            .iter()
            .find(|p| p.0 == name)
            .map(|p| p.1)
            .ok_or_else(|| {
                PantoError::invalid("scenario", name, &format!("one of {}", names.join(", ")))
            })?;
        Self::from_toml(text)
    }

    /// Parses TOML (the scenario format; unknown fields are errors).
    pub fn from_toml(text: &str) -> Result<Self, PantoError> {
        toml::from_str(text).map_err(|e| PantoError::invalid("config", e, "valid scenario TOML"))
    }

    /// The paper's case (Tables 1 and 2) at `speed_kmh`: the `paper2013` preset
    /// (`python/pantors/presets/paper2013.toml`, body vibration included: the realistic PSD
    /// input), which is also the schema default ([`Default`]; the fallback should the
    /// embedded preset not parse, which a test excludes).
    pub fn paper2013(speed_kmh: f64) -> Self {
        let base = Self::preset("paper2013").unwrap_or_default();
        Self { speed_kmh, ..base }
    }

    /// The paper's line and pantograph at `speed_kmh` with the car body at rest
    /// (`body_vibration.kind = "none"`): the base of the analytic and convergence checks.
    pub fn paper2013_body_at_rest(speed_kmh: f64) -> Self {
        Self {
            speed_kmh,
            x_start: 0.0,
            x_end: None,
            duration: None,
            wire: WireConfig::Trolley(TrolleyWireParams::default()),
            pantograph: PantographParams::paper2013(),
            contact: ContactParams::default(),
            body_vibration: BodyVibrationSpec::None,
            control: ControlSpec::None,
            solver: SolverConfig::default(),
            output: OutputConfig::default(),
            trailing: Vec::new(),
        }
    }

    /// Parses JSON (unknown fields are errors).
    pub fn from_json(text: &str) -> Result<Self, PantoError> {
        serde_json::from_str(text).map_err(|e| PantoError::invalid("config", e, "valid case JSON"))
    }

    /// Serializes to JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }

    /// Speed in m/s.
    pub fn speed(&self) -> f64 {
        self.speed_kmh / 3.6
    }

    /// Length of the line, m.
    pub fn line_length(&self) -> f64 {
        match &self.wire {
            WireConfig::Trolley(w) => w.length(),
            WireConfig::Catenary(c) => c.length(),
            WireConfig::Rigid(r) => r.length,
            WireConfig::Free(f) => f.length,
        }
    }

    /// Final contact position, m.
    pub fn end_position(&self) -> f64 {
        self.x_end.unwrap_or_else(|| self.line_length())
    }

    /// Simulated duration, s.
    pub fn simulated_duration(&self) -> f64 {
        match self.duration {
            Some(d) => d,
            None if self.speed_kmh > 0.0 => (self.end_position() - self.x_start) / self.speed(),
            None => 0.0,
        }
    }

    /// Checks every field: the ranges of the schema, then the rules between fields.
    pub fn validate(&self) -> Result<(), PantoError> {
        schema::check_typed("", self, TOP_SCHEMA)?;
        let len = self.line_length();
        match &self.wire {
            WireConfig::Trolley(w) => w.validate()?,
            WireConfig::Catenary(c) => c.validate()?,
            WireConfig::Rigid(r) => schema::check_typed("wire", r, RigidProfile::SCHEMA)?,
            WireConfig::Free(f) => schema::check_typed("wire", f, FreeTrack::SCHEMA)?,
        }
        if self.x_start >= len {
            return Err(PantoError::invalid(
                "x_start",
                self.x_start,
                &format!("in [0, {len}) m (the line)"),
            ));
        }
        if let Some(xe) = self.x_end {
            if !(xe > self.x_start && xe <= len) {
                return Err(PantoError::invalid(
                    "x_end",
                    xe,
                    &format!("in ({}, {len}] m", self.x_start),
                ));
            }
        }
        match self.duration {
            None if self.speed_kmh == 0.0 => {
                return Err(PantoError::invalid(
                    "duration",
                    "missing",
                    "a duration in (0, 3600] s for a stationary run (speed_kmh = 0)",
                ));
            }
            _ => {}
        }
        if self.speed_kmh > 0.0 {
            if let Some(d) = self.duration {
                let x_reach = self.x_start + self.speed() * d;
                if x_reach > len + 1e-9 {
                    return Err(PantoError::invalid(
                        "duration",
                        d,
                        &format!(
                            "at most {:.6} s, so that the contact point stays on the {len} m line",
                            (len - self.x_start) / self.speed()
                        ),
                    ));
                }
            }
        }
        self.pantograph.validate()?;
        if self.trailing.len() + 1 > MAX_PANTOGRAPHS {
            return Err(PantoError::invalid(
                "trailing",
                format!("{} trailing pantographs", self.trailing.len()),
                &format!(
                    "at most {} trailing pantographs ({MAX_PANTOGRAPHS} in all: every \
                     pantograph couples to the whole contact wire)",
                    MAX_PANTOGRAPHS - 1
                ),
            ));
        }
        for (i, t) in self.trailing.iter().enumerate() {
            if !(t.distance.is_finite() && t.distance > 0.0 && t.distance <= self.x_start) {
                return Err(PantoError::invalid(
                    &format!("trailing[{i}].distance"),
                    t.distance,
                    &format!(
                        "in (0, x_start = {}] m, so that the pantograph is on the line from the start",
                        self.x_start
                    ),
                ));
            }
            if let Some(p) = &t.pantograph {
                p.validate().map_err(|e| match e {
                    PantoError::InvalidParameter {
                        name,
                        value,
                        expected,
                    } => PantoError::InvalidParameter {
                        name: format!("trailing[{i}].{name}"),
                        value,
                        expected,
                    },
                    other => other,
                })?;
            }
        }
        // Every pair of pantographs (the first at distance 0) at least the minimum spacing
        // apart.
        let mut distances: Vec<(f64, usize)> = self
            .trailing
            .iter()
            .enumerate()
            .map(|(i, t)| (t.distance, i))
            .collect();
        distances.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut prev = (0.0, None);
        for &(d, i) in &distances {
            if d - prev.0 < MIN_PANTOGRAPH_SPACING {
                let other = match prev.1 {
                    Some(j) => format!("trailing[{j}] at {} m", prev.0),
                    None => "the first pantograph".to_string(),
                };
                return Err(PantoError::invalid(
                    &format!("trailing[{i}].distance"),
                    d,
                    &format!(
                        "at least {MIN_PANTOGRAPH_SPACING} m from every other pantograph \
                         ({} m from {other})",
                        d - prev.0
                    ),
                ));
            }
            prev = (d, Some(i));
        }
        schema::check_typed("contact", &self.contact, ContactParams::SCHEMA)?;
        // The pantographs must press on the line: static force plus aerodynamic uplift at
        // the speed (a net downward force has no static state in contact: a zero pivot).
        if !matches!(self.wire, WireConfig::Free(_)) {
            let v = self.speed();
            let firsts = std::iter::once(("pantograph", &self.pantograph));
            let others = self
                .trailing
                .iter()
                .enumerate()
                .filter_map(|(i, t)| t.pantograph.as_ref().map(|p| (i, p)));
            let mut all: Vec<(String, &PantographParams)> =
                firsts.map(|(n, p)| (n.to_string(), p)).collect();
            all.extend(others.map(|(i, p)| (format!("trailing[{i}].pantograph"), p)));
            for (prefix, p) in all {
                let uplift = p.static_force + p.aero_coefficient * v * v;
                if !(NET_UPLIFT.0..=NET_UPLIFT.1).contains(&uplift) {
                    return Err(PantoError::invalid(
                        &format!("{prefix}.static_force"),
                        p.static_force,
                        &format!(
                            "a net static uplift static_force + aero_coefficient·v² in \
                             [{}, {:e}] N (here {uplift:.6e} N at {} km/h): the pantograph \
                             must press on the line",
                            NET_UPLIFT.0, NET_UPLIFT.1, self.speed_kmh
                        ),
                    ));
                }
            }
        }
        schema::check_typed("solver", &self.solver, SolverConfig::SCHEMA)?;
        schema::check_typed("output", &self.output, OutputConfig::SCHEMA)?;
        self.body_vibration.check_fields()?;
        self.control.check_fields()?;
        let mm = self.solver.max_memory;
        let dt = self.solver.dt;
        if self.output.interval < dt * (1.0 - 1e-9) {
            return Err(PantoError::invalid(
                "output.interval",
                self.output.interval,
                &format!("a finite number >= solver.dt = {dt}"),
            ));
        }
        let steps = self.simulated_duration() / dt;
        if steps > MAX_STEPS {
            return Err(PantoError::invalid(
                "solver.dt",
                dt,
                &format!("a step giving at most {MAX_STEPS:e} steps (this case needs {steps:.3e})"),
            ));
        }
        if self.solver.linearized && self.simulated_duration() < dt * (1.0 - 1e-9) {
            return Err(PantoError::invalid(
                "solver.dt",
                dt,
                &format!(
                    "at most the simulated duration {} s in the linearized mode (its \
                     factorization is for whole steps of dt)",
                    self.simulated_duration()
                ),
            ));
        }
        self.resource_estimate().check(self, mm)
    }

    /// The estimated memory of the case ([`crate::resources`]); meaningful for a
    /// configuration whose fields are valid.
    pub fn resource_estimate(&self) -> ResourceEstimate {
        ResourceEstimate::of(self)
    }
}

/// The default of each field of a tagged section's `kind`: the type deserialized from
/// `{"kind": kind}` (with empty lists for the required fields) and serialized again, so that
/// the defaults are the serde defaults and nothing else.
fn kind_defaults<T: serde::de::DeserializeOwned + Serialize>(
    kind: &str,
    fields: &[Field],
) -> Result<serde_json::Value, PantoError> {
    let mut m = serde_json::Map::new();
    m.insert("kind".into(), serde_json::json!(kind));
    for f in fields {
        if f.presence == schema::Presence::Required {
            m.insert(f.name.into(), serde_json::json!([]));
        }
    }
    let t: T = serde_json::from_value(serde_json::Value::Object(m))
        .map_err(|e| PantoError::internal(format!("schema defaults of kind {kind}: {e}")))?;
    serde_json::to_value(t).map_err(|e| PantoError::internal(format!("schema of {kind}: {e}")))
}

fn tagged<T: serde::de::DeserializeOwned + Serialize>(
    default_kind: &str,
    kinds: &[&str],
    schema_of: fn(&str) -> Option<&'static [Field]>,
) -> Result<serde_json::Value, PantoError> {
    let mut out = serde_json::Map::new();
    for &k in kinds {
        let fields = schema_of(k).unwrap_or(&[]);
        let d = kind_defaults::<T>(k, fields)?;
        out.insert(k.into(), schema::describe(fields, &d));
    }
    Ok(serde_json::json!({"tagged": true, "default_kind": default_kind, "kinds": out}))
}

fn plain<T: Default + Serialize>(fields: &[Field]) -> Result<serde_json::Value, PantoError> {
    let d = serde_json::to_value(T::default())
        .map_err(|e| PantoError::internal(format!("schema defaults: {e}")))?;
    Ok(serde_json::json!({"tagged": false, "fields": schema::describe(fields, &d)}))
}

/// The whole configuration schema as JSON: the top-level fields, each section in the
/// order of a resolved configuration (plain: `fields`; tagged: `default_kind` and the
/// `fields` of each kind), every field with its kind, default, range, unit and doc
/// ([`ancf::schema::describe`]), and the limits of the rules between fields. The Python
/// layer builds its validation and documentation from this.
pub fn schema_json() -> Result<String, PantoError> {
    use crate::body_vibration as bv;
    let case = serde_json::to_value(CaseConfig::default())
        .map_err(|e| PantoError::internal(format!("schema defaults: {e}")))?;
    let kind_of =
        |section: &str| -> String { case[section]["kind"].as_str().unwrap_or("none").to_string() };
    let sections = serde_json::json!({
        "wire": tagged::<WireConfig>(&kind_of("wire"), WIRE_KINDS, WireConfig::schema)?,
        "pantograph": plain::<PantographParams>(PantographParams::SCHEMA)?,
        "contact": plain::<ContactParams>(ContactParams::SCHEMA)?,
        "body_vibration": tagged::<BodyVibrationSpec>(
            &kind_of("body_vibration"),
            bv::BODY_VIBRATION_KINDS,
            BodyVibrationSpec::schema,
        )?,
        "control": tagged::<ControlSpec>(
            &kind_of("control"),
            crate::controller::CONTROL_KINDS,
            ControlSpec::schema,
        )?,
        "solver": plain::<SolverConfig>(SolverConfig::SCHEMA)?,
        "output": plain::<OutputConfig>(OutputConfig::SCHEMA)?,
    });
    let doc = serde_json::json!({
        "top": schema::describe(TOP_SCHEMA, &case),
        "sections": sections,
        "order": ["wire", "pantograph", "contact", "body_vibration", "control", "solver", "output"],
        "controller_inputs": crate::controller::CONTROLLER_INPUTS,
        "presets": PRESETS.iter().map(|p| p.0).collect::<Vec<_>>(),
        "limits": {
            "MAX_PSD_POINTS": bv::MAX_PSD_POINTS,
            "MAX_PSD_LINES": bv::MAX_PSD_LINES,
            "MAX_PSD_SAMPLES": bv::MAX_PSD_SAMPLES,
            "MAX_PSD_WORK": bv::MAX_PSD_WORK,
            "MAX_PSD_FREQUENCY": bv::MAX_PSD_FREQUENCY,
            "MAX_KNOTS": bv::MAX_KNOTS,
            "MAX_CONTROLLER_ORDER": crate::controller::MAX_CONTROLLER_ORDER,
            "MAX_MASSES": crate::pantograph::MAX_MASSES,
            "MAX_STEPS": MAX_STEPS,
            "MAX_PANTOGRAPHS": MAX_PANTOGRAPHS,
            "MIN_PANTOGRAPH_SPACING": MIN_PANTOGRAPH_SPACING,
            "NET_UPLIFT": [NET_UPLIFT.0, NET_UPLIFT.1],
            "MAX_TABLE_ROWS": ancf::irregularity::MAX_TABLE_ROWS,
        },
    });
    Ok(doc.to_string())
}
