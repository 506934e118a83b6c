//! Vertical car-body vibration `y_B(t)` at the pantograph's roof mounting.
//!
//! The paper (Abdullah et al. 2013, §III) applies a "random frequency, constant
//! amplitude" body vibration below 16 Hz. Four forms are offered, all precomputed by
//! [`BodyExcitation::new`] so that [`BodyExcitation::eval`] is cheap:
//!
//! - **`psd`** (the default of the `paper2013` scenario): a stationary Gaussian-like random
//!   process with a given one-sided power spectral density, of the roof acceleration
//!   ((m/s²)²/Hz) or displacement (m²/Hz), band-limited to `[f_min, f_max]`. See
//!   [the PSD section](#the-psd-kind) below and `docs/body_vibration.md` for the default
//!   table (a published track spectrum through a car-body suspension model).
//! - **`random_sine`**: a **stress input**, not a realistic car-body motion: its constant
//!   3 mm amplitude up to 16 Hz is about 30 m/s² (3 g) at 16 Hz, where measured car bodies
//!   of high-speed trains see well under 1 m/s². `y_B = A·sin φ(t)` with `φ̇ = 2π f(t)`. The instantaneous
//!   frequency `f(t)` is piecewise linear between knots `t_j = j·hold_time`, with knot
//!   values drawn uniformly from `[f_min, f_max]`; the initial phase `φ(0)` is uniform in
//!   `[0, 2π)`. The phase is integrated exactly (it is piecewise quadratic), and the
//!   velocity `A φ̇ cos φ` and acceleration `A (φ̈ cos φ − φ̇² sin φ)` are exact. The
//!   envelope is exactly `A` and `f(t)` never leaves `[f_min, f_max]`. The random
//!   stream (see [`crate::rng`]) draws the initial phase first and then the knot
//!   frequencies in time order, so a longer run extends a shorter one with the same
//!   seed. The acceleration jumps at the knots (where `φ̈` changes); displacement and
//!   velocity are continuous. Outside `[0, duration]` the frequency is held at its end
//!   knot value, so the sine simply continues.
//! - **`displacement`**: a sampled displacement series, interpolated by a natural cubic
//!   spline (C², exact through the samples, zero second derivative at both ends).
//!   Velocity and acceleration are the spline's first and second derivatives.
//! - **`acceleration`**: an accelerometer record, integrated twice. The samples must be
//!   uniform in time (every interval within 0.1% of the mean). Velocity is the
//!   cumulative trapezoidal integral of the acceleration (from 0) with its
//!   least-squares straight line removed (this fixes the unknown initial velocity and
//!   removes a constant accelerometer bias); the displacement is the trapezoidal
//!   integral of that velocity, detrended the same way (unknown initial displacement).
//!   Remaining slow drift is then removed by a high-pass: a 2nd-order Butterworth at
//!   `highpass_hz`, discretised by the bilinear transform with the corner pre-warped,
//!   run forwards and backwards twice over the displacement (zero phase; magnitude
//!   `|H|⁴ = 1/(1+(f_c/f)⁴)²`, −6 dB at `highpass_hz`, within 0.003% at 5 Hz for the
//!   default 0.3 Hz). Because every step is linear and time-invariant, this equals (in
//!   the interior of the record) one zero-phase pass after each integration; applying
//!   both passes to the displacement avoids the large edge transient that a filtered
//!   velocity would integrate into. Each pass runs over the record extended at both
//!   ends by its mirror image (even reflection, `min(n−1, 3/(f_c·dt))` samples) and
//!   starts from the filter's steady state for its first sample. The result is
//!   interpolated like a `displacement` series, and its spline derivatives are returned
//!   as velocity and acceleration, so the three are mutually consistent (the returned
//!   acceleration is the high-passed, spline-smoothed record). Near the ends of the
//!   record the filter leaves transients: for a 5 Hz sine and the default corner, a
//!   few percent of the amplitude in the first and last second, below 0.5% after
//!   2 s. Supply a record that starts about `1/highpass_hz` seconds before the run
//!   (negative times are allowed) and ends as long after it.
//!
//! A measured series must cover the run: `times[0] <= 0` and `times[last] >= duration`
//! (within 1e-9 s). Outside the sampled range the displacement is held at its end value
//! and velocity and acceleration are zero.
//!
//! # The PSD kind
//!
//! The table `(frequencies[i], psd[i])` is interpolated linearly on log-log axes between
//! its points (a power law on each segment; linearly where an end value is 0) and taken
//! as zero outside it. The band `[f_min, f_max]` is cut into `n = ⌈(f_max − f_min)/df⌉`
//! equal bins. Bin `k` becomes one cosine (spectral representation, a sum of sinusoids with
//! random phases):
//!
//! ```text
//! q(t) = Σ_k c_k cos(ω_k t + φ_k),   c_k = √(2 P_k),   P_k = ∫_bin k S(f) df,
//! ```
//!
//! where `q` is the tabulated quantity, `P_k` is the exact integral of the interpolated
//! table over the bin, `φ_k` is uniform in `[0, 2π)` and the line frequency
//! `f_k = ω_k/2π` is drawn uniformly inside its bin, so that the signal has no period
//! `1/df`. The random stream draws, bin by bin from low to high frequency, first the
//! frequency and then the phase. The one-sided PSD of `q` is therefore the table's, bin
//! by bin exactly (`c_k²/2 = P_k`), and its mean square is `Σ P_k = ∫ S df` over the band
//! whatever the seed. The displacement is `q` divided by `−ω_k²` line by line when the
//! table is of acceleration, and the velocity and acceleration are the exact derivatives
//! of the sum; so the stated RMS of the derived quantities (`Σ c_k²/(2ω_k⁴)`, …) is that
//! of this realisation (it depends on the seed through `ω_k`: 2 % for the displacement of
//! the `paper2013` default over 20 seeds).
//! See [`BodyVibrationRms`].
//!
//! The sum is evaluated once, before the time loop, on a uniform grid of spacing
//! `h = 1/(16 f_max)` covering `[0, duration]` (displacement, velocity and acceleration
//! of every line, by a rotating phasor re-anchored every 256 samples), and evaluated at any
//! `t` by quintic Hermite interpolation of the three values at the two neighbouring grid
//! points. The result is C² in time; the returned velocity and acceleration are the first
//! and second derivatives of the returned displacement; its error against the exact sum
//! is below `(ω h)⁶/46080 ≈ 8e-8` of a line's amplitude at `f_max` (and `(ωh)⁴/…` for the
//! acceleration). Outside the grid the exact sum is evaluated directly. Memory and work
//! are bounded before anything is allocated: at most [`MAX_PSD_POINTS`] table points,
//! [`MAX_PSD_LINES`] lines, [`MAX_PSD_SAMPLES`] grid samples and [`MAX_PSD_WORK`]
//! line-samples.

use crate::error::PantoError;
use crate::rng::Rng;
use ancf::schema::{self, Field};
use serde::Serialize;

/// Knot limit for `random_sine` (`duration / hold_time`), to bound memory.
pub const MAX_KNOTS: usize = 10_000_000;

fn default_f_min() -> f64 {
    0.5
}
fn default_f_max() -> f64 {
    16.0
}
fn default_hold_time() -> f64 {
    0.2
}
fn default_highpass_hz() -> f64 {
    0.3
}
fn default_psd_f_min() -> f64 {
    0.2
}
fn default_psd_df() -> f64 {
    0.02
}
fn default_seed() -> u64 {
    1
}
fn default_amplitude() -> f64 {
    0.003
}
fn default_psd_frequencies() -> Vec<f64> {
    PAPER2013_PSD_FREQUENCIES.to_vec()
}
fn default_psd_values() -> Vec<f64> {
    PAPER2013_PSD_VALUES.to_vec()
}

/// Largest number of points of a `psd` table.
pub const MAX_PSD_POINTS: usize = 10_000;
/// Largest number of frequency lines of a `psd` excitation (`(f_max − f_min)/df`).
pub const MAX_PSD_LINES: usize = 20_000;
/// Largest number of precomputed time samples of a `psd` excitation
/// (`16·f_max·duration`; 48 MB).
pub const MAX_PSD_SAMPLES: usize = 2_000_000;
/// Largest work (lines × samples) of precomputing a `psd` excitation (a few seconds).
pub const MAX_PSD_WORK: f64 = 2.0e9;
/// Highest `f_max` of a `psd` excitation, Hz.
pub const MAX_PSD_FREQUENCY: f64 = 1000.0;
/// Grid samples per period of `f_max`.
const PSD_SAMPLES_PER_PERIOD: f64 = 16.0;
/// Samples between exact re-evaluations of a line's phasor.
const PSD_BLOCK: usize = 256;

/// What a `psd` table gives the spectral density of.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PsdQuantity {
    /// Roof acceleration, PSD in (m/s²)²/Hz.
    #[default]
    Acceleration,
    /// Roof displacement, PSD in m²/Hz.
    Displacement,
}

/// How the car body moves vertically. Serialised with a `kind` tag in snake case, e.g.
/// `{"kind": "random_sine", "amplitude": 0.005, "seed": 7}`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize, Default)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum BodyVibrationSpec {
    /// The body is at rest.
    #[default]
    None,
    /// A random process with a given one-sided PSD (module docs, "The PSD kind").
    Psd {
        /// Table frequencies in Hz: 2 to [`MAX_PSD_POINTS`] values, finite, `> 0`,
        /// strictly increasing; default the `paper2013` table.
        #[serde(default = "default_psd_frequencies")]
        frequencies: Vec<f64>,
        /// One-sided PSD at each frequency, finite and `>= 0`: (m/s²)²/Hz for
        /// `quantity = "acceleration"`, m²/Hz for `"displacement"`; default the
        /// `paper2013` table.
        #[serde(default = "default_psd_values")]
        psd: Vec<f64>,
        /// The quantity of the table, default acceleration.
        #[serde(default)]
        quantity: PsdQuantity,
        /// Lower band limit in Hz, `> 0`, default 0.2.
        #[serde(default = "default_psd_f_min")]
        f_min: f64,
        /// Upper band limit in Hz, `> f_min`, at most [`MAX_PSD_FREQUENCY`], default 16
        /// (the paper: below 16 Hz).
        #[serde(default = "default_f_max")]
        f_max: f64,
        /// Width of a frequency bin (one line each) in Hz, `> 0`, default 0.02.
        #[serde(default = "default_psd_df")]
        df: f64,
        /// Seed of the random stream, default 1.
        #[serde(default = "default_seed")]
        seed: u64,
    },
    /// **Stress input**: constant-amplitude sine with a randomly wandering frequency
    /// (module docs). Not a realistic car-body motion.
    RandomSine {
        /// Amplitude in m, finite and `>= 0`, default 3 mm.
        #[serde(default = "default_amplitude")]
        amplitude: f64,
        /// Lowest instantaneous frequency in Hz, `> 0`, default 0.5.
        #[serde(default = "default_f_min")]
        f_min: f64,
        /// Highest instantaneous frequency in Hz, `>= f_min`, default 16.
        #[serde(default = "default_f_max")]
        f_max: f64,
        /// Seed of the random stream, default 1.
        #[serde(default = "default_seed")]
        seed: u64,
        /// Interval between frequency knots in s, `> 0`, default 0.2.
        #[serde(default = "default_hold_time")]
        hold_time: f64,
    },
    /// Sampled displacement, m, at strictly increasing times, s.
    Displacement {
        /// Sample times in s, strictly increasing, covering `[0, duration]`.
        times: Vec<f64>,
        /// Displacements in m, one per time.
        values: Vec<f64>,
    },
    /// Accelerometer record, m/s², at uniformly spaced times, s.
    Acceleration {
        /// Sample times in s, strictly increasing and uniform, covering `[0, duration]`.
        times: Vec<f64>,
        /// Accelerations in m/s², one per time.
        values: Vec<f64>,
        /// High-pass corner in Hz applied after each integration, `> 0` and below the
        /// Nyquist frequency; default 0.3.
        #[serde(default = "default_highpass_hz")]
        highpass_hz: f64,
    },
}

/// The default roof-acceleration PSD of the `paper2013` scenario: frequencies in Hz.
/// Derivation, sources and RMS in `docs/body_vibration.md` (generated by
/// `benchmarks/body_vibration_psd.py`); the default of `body_vibration.frequencies` (the
/// Python layer reads it from the schema), written out in
/// `python/pantors/presets/paper2013.toml` (a test checks that the preset is the default).
pub const PAPER2013_PSD_FREQUENCIES: [f64; PAPER2013_PSD_LEN] = [
    0.2, 0.2238, 0.2504, 0.2802, 0.3135, 0.3508, 0.3925, 0.4391, 0.4914, 0.5498, 0.6152, 0.6883,
    0.7702, 0.8618, 0.9643, 1.079, 1.207, 1.351, 1.511, 1.691, 1.892, 2.117, 2.369, 2.651, 2.966,
    3.319, 3.713, 4.155, 4.649, 5.202, 5.82, 6.512, 7.287, 8.153, 9.123, 10.21, 11.42, 12.78, 14.3,
    16.0,
];
/// The default roof-acceleration PSD of the `paper2013` scenario, (m/s²)²/Hz, at
/// [`PAPER2013_PSD_FREQUENCIES`].
pub const PAPER2013_PSD_VALUES: [f64; PAPER2013_PSD_LEN] = [
    1.3504e-4, 2.0221e-4, 3.0222e-4, 4.5198e-4, 6.7886e-4, 1.0293e-3, 1.5863e-3, 2.5069e-3,
    4.1011e-3, 6.9778e-3, 1.2071e-2, 1.8945e-2, 2.1461e-2, 1.6751e-2, 1.1275e-2, 7.6444e-3,
    5.4466e-3, 4.0868e-3, 3.2073e-3, 2.6130e-3, 2.1955e-3, 1.8921e-3, 1.6646e-3, 1.4886e-3,
    1.3480e-3, 1.2317e-3, 1.1316e-3, 1.0418e-3, 9.5782e-4, 8.7628e-4, 7.9470e-4, 7.1136e-4,
    6.2528e-4, 5.3619e-4, 4.4443e-4, 3.5087e-4, 2.5672e-4, 1.6367e-4, 7.5469e-5, 8.1470e-6,
];
/// Points of the `paper2013` PSD table.
pub const PAPER2013_PSD_LEN: usize = 40;

/// The kinds of `[body_vibration]`, in the order of [`BodyVibrationSpec`].
pub const BODY_VIBRATION_KINDS: &[&str] =
    &["none", "psd", "random_sine", "displacement", "acceleration"];

const PSD_FIELDS: &[Field] = &[
    Field::floats(
        "frequencies",
        2,
        "Hz",
        "PSD table frequencies, strictly increasing, at most 10000 points",
    )
    .positive(),
    Field::floats(
        "psd",
        2,
        "(m/s^2)^2/Hz or m^2/Hz",
        "one-sided PSD at each frequency (log-log interpolated, zero outside the table)",
    )
    .non_negative(),
    Field::choice(
        "quantity",
        &["acceleration", "displacement"],
        "what the PSD table describes",
    ),
    Field::float("f_min", "Hz", "lower band limit").positive(),
    Field::float(
        "f_max",
        "Hz",
        "upper band limit (the paper: below 16 Hz), above f_min",
    )
    .positive()
    .max(MAX_PSD_FREQUENCY),
    Field::float(
        "df",
        "Hz",
        "frequency bin width, one random-phase line each (at most 20000 lines)",
    )
    .positive(),
    Field::int("seed", "random seed (reproducible)").min(0.0),
];

const RANDOM_SINE_FIELDS: &[Field] = &[
    Field::float(
        "amplitude",
        "m",
        "constant displacement amplitude (stress input: ~30 m/s^2 at 16 Hz)",
    )
    .non_negative(),
    Field::float("f_min", "Hz", "lowest random frequency").positive(),
    Field::float("f_max", "Hz", "highest random frequency (>= f_min)").positive(),
    Field::int("seed", "random seed (reproducible)").min(0.0),
    Field::float(
        "hold_time",
        "s",
        "time for which each random frequency is held",
    )
    .positive(),
];

const TIMES: Field = Field::floats("times", 2, "s", "sample times, strictly increasing").required();

const DISPLACEMENT_FIELDS: &[Field] = &[
    TIMES,
    Field::floats("values", 2, "m", "roof displacement").required(),
];

const ACCELERATION_FIELDS: &[Field] = &[
    TIMES,
    Field::floats("values", 2, "m/s^2", "roof acceleration").required(),
    Field::float(
        "highpass_hz",
        "Hz",
        "high-pass corner applied after each integration (below Nyquist)",
    )
    .positive(),
];

impl BodyVibrationSpec {
    /// The fields of the `[body_vibration]` section of `kind` (besides `kind`): range, unit
    /// and meaning (defaults: the serde defaults); `None` for an unknown kind.
    pub fn schema(kind: &str) -> Option<&'static [Field]> {
        match kind {
            "none" => Some(&[]),
            "psd" => Some(PSD_FIELDS),
            "random_sine" => Some(RANDOM_SINE_FIELDS),
            "displacement" => Some(DISPLACEMENT_FIELDS),
            "acceleration" => Some(ACCELERATION_FIELDS),
            _ => None,
        }
    }

    /// The `kind` tag.
    pub fn kind(&self) -> &'static str {
        match self {
            BodyVibrationSpec::None => "none",
            BodyVibrationSpec::Psd { .. } => "psd",
            BodyVibrationSpec::RandomSine { .. } => "random_sine",
            BodyVibrationSpec::Displacement { .. } => "displacement",
            BodyVibrationSpec::Acceleration { .. } => "acceleration",
        }
    }

    /// Checks the fields' ranges ([`Self::schema`]); errors name `body_vibration.<field>`.
    pub fn check_fields(&self) -> Result<(), PantoError> {
        let fields = Self::schema(self.kind()).unwrap_or(&[]);
        Ok(schema::check_typed("body_vibration", self, fields)?)
    }

    /// The body vibration of the `paper2013` scenario: the roof-acceleration PSD of a car
    /// body of a high-speed train at 300 km/h on track with the German high-speed
    /// low-interference irregularity spectrum ([`PAPER2013_PSD_VALUES`],
    /// `docs/body_vibration.md`), 0.2–16 Hz, lines every 0.02 Hz, seed 1.
    pub fn paper2013() -> Self {
        BodyVibrationSpec::Psd {
            frequencies: PAPER2013_PSD_FREQUENCIES.to_vec(),
            psd: PAPER2013_PSD_VALUES.to_vec(),
            quantity: PsdQuantity::Acceleration,
            f_min: default_psd_f_min(),
            f_max: default_f_max(),
            df: default_psd_df(),
            seed: default_seed(),
        }
    }

    /// The **stress input** (not a realistic car-body motion): the paper's "random
    /// frequency, constant amplitude" vibration as pantors realised it before issue 11, a
    /// 3 mm sine whose frequency wanders in 0.5–16 Hz (knots every 0.2 s, seed 1); about
    /// 30 m/s² at 16 Hz.
    pub fn stress_random_sine() -> Self {
        BodyVibrationSpec::RandomSine {
            amplitude: 0.003,
            f_min: 0.5,
            f_max: 16.0,
            seed: 1,
            hold_time: 0.2,
        }
    }

    /// The RMS values of a `psd` excitation, computed from its table and seed (no time
    /// series is generated); `None` for the other kinds. Errors name the field.
    pub fn stated_rms(&self) -> Result<Option<BodyVibrationRms>, PantoError> {
        match self {
            BodyVibrationSpec::Psd { .. } => Ok(Some(PsdLines::new(self)?.rms())),
            _ => Ok(None),
        }
    }
}

/// The RMS values of a `psd` body excitation (module docs, "The PSD kind").
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BodyVibrationRms {
    /// RMS displacement, m.
    pub displacement: f64,
    /// RMS velocity, m/s.
    pub velocity: f64,
    /// RMS acceleration, m/s².
    pub acceleration: f64,
    /// `√∫ S df` of the table over the band, in the table's unit (m/s² or m): equal to
    /// the RMS of the tabulated quantity.
    pub psd_rms: f64,
    /// Band, Hz.
    pub f_min: f64,
    /// Band, Hz.
    pub f_max: f64,
    /// Number of frequency lines.
    pub lines: usize,
}

/// The lines of a `psd` excitation: `y(t) = Σ amp_k cos(ω_k t + φ_k)` (displacement).
#[derive(Clone, Debug)]
struct PsdLines {
    omega: Vec<f64>,
    amp: Vec<f64>,
    phase: Vec<f64>,
    /// `Σ P_k`: the mean square of the tabulated quantity.
    power: f64,
    f_min: f64,
    f_max: f64,
}

/// `∫_a^b S(f) df` of the table interpolated on log-log axes (linearly where an end value
/// is zero), zero outside the table; `a <= b`.
fn table_integral(freqs: &[f64], psd: &[f64], a: f64, b: f64, start: &mut usize) -> f64 {
    let n = freqs.len();
    // First segment that ends after a.
    while *start + 1 < n && freqs[*start + 1] <= a {
        *start += 1;
    }
    let mut total = 0.0;
    let mut j = *start;
    while j + 1 < n && freqs[j] < b {
        let (f0, f1) = (freqs[j], freqs[j + 1]);
        let (lo, hi) = (a.max(f0), b.min(f1));
        if hi > lo {
            total += segment_integral(f0, f1, psd[j], psd[j + 1], lo, hi);
        }
        j += 1;
    }
    total
}

/// Integral over `[lo, hi] ⊂ [f0, f1]` of the segment from `(f0, s0)` to `(f1, s1)`.
fn segment_integral(f0: f64, f1: f64, s0: f64, s1: f64, lo: f64, hi: f64) -> f64 {
    if s0 > 0.0 && s1 > 0.0 {
        // S = s0 (f/f0)^p; ∫ = s0 f0 [(hi/f0)^e − (lo/f0)^e] / e with e = p + 1.
        let p = (s1 / s0).ln() / (f1 / f0).ln();
        let e = p + 1.0;
        let (lh, ll) = ((hi / f0).ln(), (lo / f0).ln());
        if e.abs() < 1e-12 {
            s0 * f0 * (lh - ll)
        } else {
            s0 * f0 * ((e * lh).exp_m1() - (e * ll).exp_m1()) / e
        }
    } else {
        let at = |f: f64| s0 + (s1 - s0) * (f - f0) / (f1 - f0);
        0.5 * (hi - lo) * (at(lo) + at(hi))
    }
}

impl PsdLines {
    /// Validates the duration-independent fields of a `psd` spec and draws its lines.
    fn new(spec: &BodyVibrationSpec) -> Result<Self, PantoError> {
        let BodyVibrationSpec::Psd {
            frequencies,
            psd,
            quantity,
            f_min,
            f_max,
            df,
            seed,
        } = spec
        else {
            return Err(PantoError::invalid(
                "body_vibration.kind",
                "not psd",
                "kind = \"psd\"",
            ));
        };
        spec.check_fields()?;
        let (f_min, f_max, df) = (*f_min, *f_max, *df);
        let n_pts = frequencies.len();
        if n_pts > MAX_PSD_POINTS {
            return Err(PantoError::invalid(
                "body_vibration.frequencies",
                format!("{n_pts} points"),
                &format!("a table of 2 to {MAX_PSD_POINTS} points"),
            ));
        }
        if psd.len() != n_pts {
            return Err(PantoError::invalid(
                "body_vibration.psd",
                format!("{} values", psd.len()),
                &format!("{n_pts} values, one per entry of `body_vibration.frequencies`"),
            ));
        }
        for (i, &f) in frequencies.iter().enumerate() {
            if i > 0 && f <= frequencies[i - 1] {
                return Err(PantoError::invalid(
                    &format!("body_vibration.frequencies[{i}]"),
                    f,
                    &format!(
                        "strictly increasing frequencies (> previous {} Hz)",
                        frequencies[i - 1]
                    ),
                ));
            }
        }
        if f_max <= f_min {
            return Err(PantoError::invalid(
                "body_vibration.f_max",
                f_max,
                &format!("a finite frequency in (f_min = {f_min}, {MAX_PSD_FREQUENCY}] Hz"),
            ));
        }
        let (t0, t1) = (frequencies[0], frequencies[n_pts - 1]);
        if f_min >= t1 || f_max <= t0 {
            return Err(PantoError::invalid(
                "body_vibration.f_min",
                f_min,
                &format!(
                    "a band [f_min, f_max] = [{f_min}, {f_max}] Hz that overlaps the table \
                     [{t0}, {t1}] Hz"
                ),
            ));
        }
        let n_f = ((f_max - f_min) / df * (1.0 - 1e-12)).ceil().max(1.0);
        if !(df.is_finite() && df > 0.0 && n_f <= MAX_PSD_LINES as f64) {
            return Err(PantoError::invalid(
                "body_vibration.df",
                df,
                &format!(
                    "a finite bin width >= (f_max - f_min) / {MAX_PSD_LINES} = {} Hz",
                    (f_max - f_min) / MAX_PSD_LINES as f64
                ),
            ));
        }
        let n = n_f as usize;
        let width = (f_max - f_min) / n as f64;
        let mut rng = Rng::new(*seed);
        let mut omega = Vec::with_capacity(n);
        let mut amp = Vec::with_capacity(n);
        let mut phase = Vec::with_capacity(n);
        let mut power = 0.0;
        let mut start = 0;
        for k in 0..n {
            let a = f_min + k as f64 * width;
            let b = if k + 1 == n { f_max } else { a + width };
            let p = table_integral(frequencies, psd, a, b, &mut start);
            let f = rng.uniform(a, b);
            let phi = rng.uniform(0.0, TWO_PI);
            let w = TWO_PI * f;
            let c = (2.0 * p).sqrt();
            omega.push(w);
            amp.push(match quantity {
                PsdQuantity::Acceleration => c / (w * w),
                PsdQuantity::Displacement => c,
            });
            phase.push(phi);
            power += p;
        }
        Ok(PsdLines {
            omega,
            amp,
            phase,
            power,
            f_min,
            f_max,
        })
    }

    fn rms(&self) -> BodyVibrationRms {
        let (mut y, mut v, mut a) = (0.0, 0.0, 0.0);
        for (&w, &c) in self.omega.iter().zip(self.amp.iter()) {
            let c2 = 0.5 * c * c;
            y += c2;
            v += c2 * w * w;
            a += c2 * w * w * w * w;
        }
        BodyVibrationRms {
            displacement: y.sqrt(),
            velocity: v.sqrt(),
            acceleration: a.sqrt(),
            psd_rms: self.power.sqrt(),
            f_min: self.f_min,
            f_max: self.f_max,
            lines: self.omega.len(),
        }
    }

    /// The exact sum at `t`.
    fn eval(&self, t: f64) -> BodyState {
        let mut s = BodyState::default();
        for ((&w, &c), &p) in self
            .omega
            .iter()
            .zip(self.amp.iter())
            .zip(self.phase.iter())
        {
            let (sn, cs) = (w * t + p).sin_cos();
            s.displacement += c * cs;
            s.velocity -= c * w * sn;
            s.acceleration -= c * w * w * cs;
        }
        s
    }
}

/// A `psd` excitation: its lines and their sum on a uniform grid from t = 0.
#[derive(Clone, Debug)]
struct PsdSignal {
    lines: PsdLines,
    h: f64,
    y: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
}

impl PsdSignal {
    fn new(spec: &BodyVibrationSpec, duration: f64) -> Result<Self, PantoError> {
        let lines = PsdLines::new(spec)?;
        let f_max = lines.f_max;
        let h = 1.0 / (PSD_SAMPLES_PER_PERIOD * f_max);
        let n_int = (duration / h).ceil().max(1.0);
        if n_int + 1.0 > MAX_PSD_SAMPLES as f64 {
            return Err(PantoError::invalid(
                "body_vibration.f_max",
                f_max,
                &format!(
                    "at most {} Hz for a {duration} s run ({MAX_PSD_SAMPLES} samples of \
                     1/(16 f_max))",
                    MAX_PSD_SAMPLES as f64 / (PSD_SAMPLES_PER_PERIOD * duration.max(1e-300))
                ),
            ));
        }
        let n_s = n_int as usize + 1;
        let work = n_s as f64 * lines.omega.len() as f64;
        if work > MAX_PSD_WORK {
            return Err(PantoError::invalid(
                "body_vibration.df",
                match spec {
                    BodyVibrationSpec::Psd { df, .. } => *df,
                    _ => f64::NAN,
                },
                &format!(
                    "a coarser bin width: {} lines x {n_s} samples exceeds the limit of \
                     {MAX_PSD_WORK:e} (use fewer lines or a shorter run)",
                    lines.omega.len()
                ),
            ));
        }
        let mut y = vec![0.0; n_s];
        let mut v = vec![0.0; n_s];
        let mut a = vec![0.0; n_s];
        for ((&w, &c), &p) in lines
            .omega
            .iter()
            .zip(lines.amp.iter())
            .zip(lines.phase.iter())
        {
            let (rs, rc) = (w * h).sin_cos();
            let (cv, ca) = (c * w, c * w * w);
            let mut j0 = 0;
            while j0 < n_s {
                let (mut zs, mut zc) = (w * (j0 as f64 * h) + p).sin_cos();
                let j1 = (j0 + PSD_BLOCK).min(n_s);
                for j in j0..j1 {
                    y[j] += c * zc;
                    v[j] -= cv * zs;
                    a[j] -= ca * zc;
                    let (nc, ns) = (zc * rc - zs * rs, zs * rc + zc * rs);
                    zc = nc;
                    zs = ns;
                }
                j0 = j1;
            }
        }
        Ok(PsdSignal { lines, h, y, v, a })
    }

    fn eval(&self, t: f64) -> BodyState {
        if t.is_nan() {
            return BodyState::default();
        }
        let n_s = self.y.len();
        let t_last = (n_s - 1) as f64 * self.h;
        if !(0.0..=t_last).contains(&t) || n_s < 2 {
            return self.lines.eval(t);
        }
        let j = ((t / self.h).floor() as usize).min(n_s - 2);
        let h = self.h;
        let s = (t - j as f64 * h) / h;
        // Quintic Hermite on [0, 1] through value, slope and curvature at both ends.
        let (p0, m0, a0) = (self.y[j], self.v[j] * h, self.a[j] * h * h);
        let (p1, m1, a1) = (self.y[j + 1], self.v[j + 1] * h, self.a[j + 1] * h * h);
        let r0 = p1 - p0 - m0 - 0.5 * a0;
        let r1 = m1 - m0 - a0;
        let r2 = a1 - a0;
        let c3 = 10.0 * r0 - 4.0 * r1 + 0.5 * r2;
        let c4 = -15.0 * r0 + 7.0 * r1 - r2;
        let c5 = 6.0 * r0 - 3.0 * r1 + 0.5 * r2;
        let c2 = 0.5 * a0;
        let y = p0 + s * (m0 + s * (c2 + s * (c3 + s * (c4 + s * c5))));
        let dy = m0 + s * (2.0 * c2 + s * (3.0 * c3 + s * (4.0 * c4 + s * 5.0 * c5)));
        let ddy = 2.0 * c2 + s * (6.0 * c3 + s * (12.0 * c4 + s * 20.0 * c5));
        BodyState {
            displacement: y,
            velocity: dy / h,
            acceleration: ddy / (h * h),
        }
    }
}

/// Body displacement (m), velocity (m/s) and acceleration (m/s²) at one instant,
/// positive up.
#[derive(Clone, Copy, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct BodyState {
    /// `y_B`, m.
    pub displacement: f64,
    /// `ẏ_B`, m/s.
    pub velocity: f64,
    /// `ÿ_B`, m/s².
    pub acceleration: f64,
}

/// A precomputed body excitation, evaluated with [`BodyExcitation::eval`].
#[derive(Clone, Debug)]
pub struct BodyExcitation {
    kind: Kind,
}

#[derive(Clone, Debug)]
enum Kind {
    None,
    Sine(RandomSine),
    Spline(CubicSpline),
    Psd(Box<PsdSignal>),
}

#[derive(Clone, Debug)]
struct RandomSine {
    amplitude: f64,
    hold: f64,
    /// Knot frequencies, Hz.
    freqs: Vec<f64>,
    /// Phase at each knot, rad.
    phases: Vec<f64>,
}

const TWO_PI: f64 = 2.0 * std::f64::consts::PI;

impl RandomSine {
    /// Phase, its rate and its second derivative at time `t`.
    fn phase(&self, t: f64) -> (f64, f64, f64) {
        let n_seg = self.freqs.len().saturating_sub(1);
        let (Some(&f0), Some(&p0)) = (self.freqs.first(), self.phases.first()) else {
            return (0.0, 0.0, 0.0);
        };
        if t.is_nan() || t <= 0.0 {
            // t <= 0 (or NaN): constant frequency f_0 backwards.
            return (p0 + TWO_PI * f0 * t, TWO_PI * f0, 0.0);
        }
        let j = (t / self.hold).floor();
        if j >= n_seg as f64 {
            let end = n_seg as f64 * self.hold;
            let f = self.freqs[n_seg];
            return (self.phases[n_seg] + TWO_PI * f * (t - end), TWO_PI * f, 0.0);
        }
        let j = j as usize;
        let tau = t - j as f64 * self.hold;
        let (fa, fb) = (self.freqs[j], self.freqs[j + 1]);
        let slope = (fb - fa) / self.hold;
        let phi = self.phases[j] + TWO_PI * (fa * tau + 0.5 * slope * tau * tau);
        (phi, TWO_PI * (fa + slope * tau), TWO_PI * slope)
    }
}

/// Natural cubic spline through `(x_i, y_i)`.
#[derive(Clone, Debug)]
struct CubicSpline {
    x: Vec<f64>,
    y: Vec<f64>,
    /// Second derivatives at the knots.
    m: Vec<f64>,
}

impl CubicSpline {
    fn new(x: Vec<f64>, y: Vec<f64>) -> Self {
        let n = x.len();
        let mut m = vec![0.0; n];
        if n >= 3 {
            // Tridiagonal system for M_1..M_{n-2}, M_0 = M_{n-1} = 0 (Thomas algorithm;
            // the matrix is strictly diagonally dominant, so no pivoting is needed).
            let k = n - 2;
            let mut diag = vec![0.0; k];
            let mut rhs = vec![0.0; k];
            let mut upper = vec![0.0; k];
            for r in 0..k {
                let i = r + 1;
                let h0 = x[i] - x[i - 1];
                let h1 = x[i + 1] - x[i];
                diag[r] = 2.0 * (h0 + h1);
                upper[r] = h1;
                rhs[r] = 6.0 * ((y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0);
            }
            for r in 1..k {
                let lower = x[r + 1] - x[r]; // h_{i-1} for row i = r + 1
                let w = lower / diag[r - 1];
                diag[r] -= w * upper[r - 1];
                rhs[r] -= w * rhs[r - 1];
            }
            for r in (0..k).rev() {
                let next = if r + 1 < k { m[r + 2] } else { 0.0 };
                m[r + 1] = (rhs[r] - upper[r] * next) / diag[r];
            }
        }
        CubicSpline { x, y, m }
    }

    fn eval(&self, t: f64) -> BodyState {
        let n = self.x.len();
        let (Some(&x0), Some(&xn)) = (self.x.first(), self.x.last()) else {
            return BodyState::default();
        };
        if n == 1 || t.is_nan() {
            return BodyState {
                displacement: self.y[0],
                ..BodyState::default()
            };
        }
        if t < x0 {
            return BodyState {
                displacement: self.y[0],
                ..BodyState::default()
            };
        }
        if t > xn {
            return BodyState {
                displacement: self.y[n - 1],
                ..BodyState::default()
            };
        }
        // Interval i with x[i] <= t <= x[i+1].
        let i = self.x.partition_point(|&xi| xi <= t).clamp(1, n - 1) - 1;
        let h = self.x[i + 1] - self.x[i];
        let a = (self.x[i + 1] - t) / h;
        let b = (t - self.x[i]) / h;
        let (mi, mj) = (self.m[i], self.m[i + 1]);
        let (yi, yj) = (self.y[i], self.y[i + 1]);
        BodyState {
            displacement: a * yi
                + b * yj
                + ((a * a * a - a) * mi + (b * b * b - b) * mj) * h * h / 6.0,
            velocity: (yj - yi) / h - (3.0 * a * a - 1.0) / 6.0 * h * mi
                + (3.0 * b * b - 1.0) / 6.0 * h * mj,
            acceleration: a * mi + b * mj,
        }
    }
}

/// Second-order section `b0 + b1 z⁻¹ + b2 z⁻²` over `1 + a1 z⁻¹ + a2 z⁻²`.
#[derive(Clone, Copy, Debug)]
struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
}

impl Biquad {
    /// 2nd-order Butterworth high-pass at `fc` Hz for sampling interval `dt`, by the
    /// bilinear transform with the corner pre-warped (exact −3 dB at `fc`).
    fn butterworth_highpass(fc: f64, dt: f64) -> Self {
        let k = (std::f64::consts::PI * fc * dt).tan();
        let sq2 = std::f64::consts::SQRT_2;
        let norm = 1.0 / (1.0 + sq2 * k + k * k);
        Biquad {
            b: [norm, -2.0 * norm, norm],
            a: [2.0 * (k * k - 1.0) * norm, (1.0 - sq2 * k + k * k) * norm],
        }
    }

    /// Filters `x` in place (transposed direct form II), starting from the steady
    /// state for a constant input equal to `x[0]`.
    fn filter_in_place(&self, x: &mut [f64]) {
        let Some(&x0) = x.first() else { return };
        let [b0, b1, b2] = self.b;
        let [a1, a2] = self.a;
        let gain = (b0 + b1 + b2) / (1.0 + a1 + a2);
        let y0 = gain * x0;
        let mut z2 = b2 * x0 - a2 * y0;
        let mut z1 = b1 * x0 - a1 * y0 + z2;
        for v in x.iter_mut() {
            let xin = *v;
            let y = b0 * xin + z1;
            z1 = b1 * xin - a1 * y + z2;
            z2 = b2 * xin - a2 * y;
            *v = y;
        }
    }

    /// Forward-backward (zero-phase) filtering, `passes` times, over `x` extended at
    /// both ends by `pad` mirrored samples (even reflection, capped at `len − 1`).
    fn filtfilt_padded(&self, x: &mut [f64], pad: usize, passes: usize) {
        let n = x.len();
        if n < 2 {
            return;
        }
        let p = pad.min(n - 1);
        let mut ext = Vec::with_capacity(n + 2 * p);
        ext.extend((1..=p).rev().map(|i| x[i]));
        ext.extend_from_slice(x);
        ext.extend((1..=p).map(|i| x[n - 1 - i]));
        for _ in 0..passes {
            self.filter_in_place(&mut ext);
            ext.reverse();
            self.filter_in_place(&mut ext);
            ext.reverse();
        }
        x.copy_from_slice(&ext[p..p + n]);
    }
}

/// Removes the least-squares straight line from `y(t)`.
fn detrend(t: &[f64], y: &mut [f64]) {
    let n = t.len() as f64;
    if t.len() < 2 {
        return;
    }
    let tm = t.iter().sum::<f64>() / n;
    let ym = y.iter().sum::<f64>() / n;
    let mut stt = 0.0;
    let mut sty = 0.0;
    for (&ti, &yi) in t.iter().zip(y.iter()) {
        stt += (ti - tm) * (ti - tm);
        sty += (ti - tm) * (yi - ym);
    }
    let slope = if stt > 0.0 { sty / stt } else { 0.0 };
    for (ti, yi) in t.iter().zip(y.iter_mut()) {
        *yi -= ym + slope * (ti - tm);
    }
}

/// Cumulative trapezoidal integral starting from 0.
fn cumtrapz(t: &[f64], y: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(y.len());
    let mut acc = 0.0;
    out.push(0.0);
    for i in 1..y.len() {
        acc += 0.5 * (t[i] - t[i - 1]) * (y[i] + y[i - 1]);
        out.push(acc);
    }
    out.truncate(y.len());
    out
}

fn check_finite_nonneg(name: &str, v: f64, what: &str) -> Result<(), PantoError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(PantoError::invalid(name, v, what))
    }
}

/// Validates a sampled series: at least two samples, equal lengths, finite values,
/// strictly increasing times that cover `[0, duration]`.
fn validate_series(times: &[f64], values: &[f64], duration: f64) -> Result<(), PantoError> {
    if times.len() < 2 {
        return Err(PantoError::invalid(
            "body_vibration.times",
            format!("{} samples", times.len()),
            "at least 2 samples",
        ));
    }
    if values.len() != times.len() {
        return Err(PantoError::invalid(
            "body_vibration.values",
            format!("{} samples", values.len()),
            &format!(
                "{} samples, one per entry of `body_vibration.times`",
                times.len()
            ),
        ));
    }
    for (i, &t) in times.iter().enumerate() {
        if !t.is_finite() {
            return Err(PantoError::invalid(
                &format!("body_vibration.times[{i}]"),
                t,
                "a finite time in s",
            ));
        }
        if i > 0 && t <= times[i - 1] {
            return Err(PantoError::invalid(
                &format!("body_vibration.times[{i}]"),
                t,
                &format!("strictly increasing times (> previous {})", times[i - 1]),
            ));
        }
    }
    for (i, &v) in values.iter().enumerate() {
        if !v.is_finite() {
            return Err(PantoError::invalid(
                &format!("body_vibration.values[{i}]"),
                v,
                "a finite value",
            ));
        }
    }
    let tol = 1e-9 * duration.max(1.0);
    let (t0, tn) = (times[0], times[times.len() - 1]);
    if t0 > tol || tn < duration - tol {
        return Err(PantoError::invalid(
            "body_vibration.times",
            format!("[{t0}, {tn}] s"),
            &format!("a series covering the run [0, {duration}] s"),
        ));
    }
    Ok(())
}

impl BodyExcitation {
    /// Validates `spec` for a run of `duration` seconds and precomputes the signal.
    /// Errors name the offending field as `body_vibration.<field>`.
    pub fn new(spec: &BodyVibrationSpec, duration: f64) -> Result<Self, PantoError> {
        check_finite_nonneg("duration", duration, "a finite duration >= 0 s")?;
        spec.check_fields()?;
        let kind = match spec {
            BodyVibrationSpec::None => Kind::None,
            BodyVibrationSpec::Psd { .. } => Kind::Psd(Box::new(PsdSignal::new(spec, duration)?)),
            BodyVibrationSpec::RandomSine {
                amplitude,
                f_min,
                f_max,
                seed,
                hold_time,
            } => {
                let (amplitude, f_min, f_max, hold) = (*amplitude, *f_min, *f_max, *hold_time);
                if f_max < f_min {
                    return Err(PantoError::invalid(
                        "body_vibration.f_max",
                        f_max,
                        &format!("a finite frequency >= f_min = {f_min} Hz"),
                    ));
                }
                let n_seg_f = (duration / hold).ceil().max(1.0);
                if n_seg_f > MAX_KNOTS as f64 {
                    return Err(PantoError::invalid(
                        "body_vibration.hold_time",
                        hold,
                        &format!(
                            "an interval >= duration / {MAX_KNOTS} = {} s",
                            duration / MAX_KNOTS as f64
                        ),
                    ));
                }
                let n_seg = n_seg_f as usize;
                let mut rng = Rng::new(*seed);
                let phase0 = rng.uniform(0.0, TWO_PI);
                let freqs: Vec<f64> = (0..=n_seg).map(|_| rng.uniform(f_min, f_max)).collect();
                let mut phases = Vec::with_capacity(n_seg + 1);
                let mut phi = phase0;
                phases.push(phi);
                for w in freqs.windows(2) {
                    phi += TWO_PI * 0.5 * (w[0] + w[1]) * hold;
                    phases.push(phi);
                }
                Kind::Sine(RandomSine {
                    amplitude,
                    hold,
                    freqs,
                    phases,
                })
            }
            BodyVibrationSpec::Displacement { times, values } => {
                validate_series(times, values, duration)?;
                Kind::Spline(CubicSpline::new(times.clone(), values.clone()))
            }
            BodyVibrationSpec::Acceleration {
                times,
                values,
                highpass_hz,
            } => {
                validate_series(times, values, duration)?;
                let n = times.len();
                let dt = (times[n - 1] - times[0]) / (n - 1) as f64;
                for i in 1..n {
                    let h = times[i] - times[i - 1];
                    if (h - dt).abs() > 1e-3 * dt {
                        return Err(PantoError::invalid(
                            &format!("body_vibration.times[{i}]"),
                            times[i],
                            &format!(
                                "uniform sampling: every interval within 0.1% of the mean {dt} s \
                                 (this one is {h} s)"
                            ),
                        ));
                    }
                }
                let fc = *highpass_hz;
                let nyquist = 0.5 / dt;
                if !(fc.is_finite() && fc > 0.0 && fc < nyquist) {
                    return Err(PantoError::invalid(
                        "body_vibration.highpass_hz",
                        fc,
                        &format!("a corner frequency in (0, {nyquist}) Hz (below Nyquist)"),
                    ));
                }
                let hp = Biquad::butterworth_highpass(fc, dt);
                let mut vel = cumtrapz(times, values);
                detrend(times, &mut vel);
                let mut disp = cumtrapz(times, &vel);
                detrend(times, &mut disp);
                let pad = (3.0 / (fc * dt)).ceil().min(n as f64) as usize;
                hp.filtfilt_padded(&mut disp, pad, 2);
                Kind::Spline(CubicSpline::new(times.clone(), disp))
            }
        };
        Ok(BodyExcitation { kind })
    }

    /// Body state at time `t` (s). See the module docs for the behaviour outside the
    /// run or the sampled range.
    pub fn eval(&self, t: f64) -> BodyState {
        match &self.kind {
            Kind::None => BodyState::default(),
            Kind::Sine(s) => {
                let (phi, dphi, ddphi) = s.phase(t);
                let (sn, cs) = phi.sin_cos();
                BodyState {
                    displacement: s.amplitude * sn,
                    velocity: s.amplitude * dphi * cs,
                    acceleration: s.amplitude * (ddphi * cs - dphi * dphi * sn),
                }
            }
            Kind::Spline(sp) => sp.eval(t),
            Kind::Psd(p) => p.eval(t),
        }
    }

    /// The exact sum of a `psd` excitation's lines at `t` (slow: one `sin_cos` per line;
    /// [`BodyExcitation::eval`] interpolates a precomputed grid); `None` for the other
    /// kinds. For tests and checks.
    pub fn eval_exact(&self, t: f64) -> Option<BodyState> {
        match &self.kind {
            Kind::Psd(p) => Some(p.lines.eval(t)),
            _ => None,
        }
    }

    /// The RMS values of a `psd` excitation (module docs); `None` for the other kinds.
    pub fn rms(&self) -> Option<BodyVibrationRms> {
        match &self.kind {
            Kind::Psd(p) => Some(p.lines.rms()),
            _ => None,
        }
    }

    /// The lines of a `psd` excitation: frequency (Hz) and amplitude of the displacement
    /// (m) of each, in increasing order of bin; `None` for the other kinds.
    pub fn psd_lines(&self) -> Option<Vec<(f64, f64)>> {
        match &self.kind {
            Kind::Psd(p) => Some(
                p.lines
                    .omega
                    .iter()
                    .zip(p.lines.amp.iter())
                    .map(|(&w, &c)| (w / TWO_PI, c))
                    .collect(),
            ),
            _ => None,
        }
    }

    /// Instantaneous frequency `φ̇/2π` in Hz of a `random_sine` excitation at `t`;
    /// `None` for the other kinds.
    pub fn instantaneous_frequency(&self, t: f64) -> Option<f64> {
        match &self.kind {
            Kind::Sine(s) => Some(s.phase(t).1 / TWO_PI),
            _ => None,
        }
    }

    /// `true` if the body never moves (`kind = none`).
    pub fn is_none(&self) -> bool {
        matches!(self.kind, Kind::None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spline_reproduces_cubic_interior_and_knots() {
        // A natural spline interpolates its knots exactly (to round-off, 1e-12) and its
        // derivative on a straight line is exact.
        let x: Vec<f64> = (0..11).map(|i| i as f64 * 0.1).collect();
        let y: Vec<f64> = x.iter().map(|t| 2.0 * t - 1.0).collect();
        let s = CubicSpline::new(x.clone(), y.clone());
        for (t, v) in x.iter().zip(y.iter()) {
            assert!((s.eval(*t).displacement - v).abs() < 1e-12);
        }
        let st = s.eval(0.437);
        assert!((st.velocity - 2.0).abs() < 1e-12);
        assert!(st.acceleration.abs() < 1e-10);
    }

    #[test]
    fn highpass_is_minus_3db_at_corner() {
        // Bilinear with pre-warping: |H(e^{iωdt})| = 1/√2 at fc exactly. Tolerance 1e-9:
        // at fc·dt = 3e-4 numerator and denominator are both ~(ω dt)² ≈ 4e-6, so
        // round-off is amplified to ~1e-11.
        let (fc, dt) = (0.3, 1e-3);
        let f = Biquad::butterworth_highpass(fc, dt);
        let z = nalgebra::Complex::from_polar(1.0, TWO_PI * fc * dt);
        let zi = z.inv();
        let num = f.b[0] + f.b[1] * zi + f.b[2] * zi * zi;
        let den = 1.0 + f.a[0] * zi + f.a[1] * zi * zi;
        let g = (num / den).norm();
        assert!((g - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-9, "{g}");
    }
}
