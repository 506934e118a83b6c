//! Installation irregularities of a contact line, for tolerance and Monte Carlo studies.
//!
//! A built line is ideal by default: every suspension point at its design height, every
//! dropper exactly as long as the design needs, every holder, dropper and steady arm at its
//! nominal stiffness. [`Irregularity`] (the `[wire.irregularity]` table of a scenario)
//! perturbs that line in a seeded, reproducible way:
//!
//! - **Contact-wire height deviations at the suspension points** (the holders of the trolley
//!   wire; the droppers and steady arms of a catenary). Three sources, added together:
//!   - `height_std`: independent normal deviations, one per point (a white installation
//!     error);
//!   - `height_psd`: a stationary random process along the line from a one-sided PSD over
//!     spatial frequency, sampled at the points (sum of cosines with random phases on a
//!     jittered frequency grid, the spectral-representation method of Shinozuka and Deodatis,
//!     Appl. Mech. Rev. 44(4), 1991, as used for track and contact-wire irregularities);
//!   - `height_table`: measured deviations `[x, dz]`, linearly interpolated (0 outside the
//!     table).
//!
//!   The static line is built so that the contact wire sits at *design height + deviation*
//!   at every suspension point (the installer's target was missed by the deviation).
//! - **Dropper-length errors** (`dropper_length_std`, catenary only): after the dropper
//!   lengths that give the (perturbed) design heights are found, each dropper is made longer
//!   by an independent normal error `e` (positive = longer, the contact wire hangs lower).
//!   A longer dropper carries `k·e` less tension at the same state; the static solve then
//!   finds where the line settles.
//! - **Stiffness scatter** (`holder_stiffness_cv`, `dropper_stiffness_cv`,
//!   `steady_arm_stiffness_cv`): each link's stiffness is the nominal one times an
//!   independent log-normal factor of mean 1 and the given coefficient of variation (always
//!   positive). The links are installed at their design state, so scatter changes the
//!   dynamics, not the static shape.
//!
//! Every kind draws from its own stream: the `xoshiro256**` generator seeded from `seed`
//! and advanced by `k` jumps of 2¹²⁸ steps for the k-th kind, so adding one kind of
//! irregularity does not change the samples of another, and a given seed gives the same
//! line on every platform.
//!
//! Defaults are all zero (the ideal line). No default value is claimed from a source; the
//! study examples state the values they use and where they come from.

use crate::schema::Field;
use crate::{AncfError, Result};
use rand_distr::{Distribution, LogNormal, Normal, Uniform};
use rand_xoshiro::rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256StarStar;
use serde::{Deserialize, Serialize};

/// Largest number of rows of `height_psd` and `height_table` (bounds memory and work).
pub const MAX_TABLE_ROWS: usize = 100_000;
/// Number of cosines that represent a height PSD.
pub const PSD_LINES: usize = 1024;
/// Largest coefficient of variation of a stiffness scatter.
pub const MAX_STIFFNESS_CV: f64 = 2.0;
/// Largest standard deviation of a height deviation or dropper-length error, m.
pub const MAX_LENGTH_STD: f64 = 0.5;

/// The random and measured irregularities of a line (all zero: the ideal line).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Irregularity {
    /// Seed of every random irregularity.
    pub seed: u64,
    /// Standard deviation of independent height deviations of the contact wire at each
    /// suspension point, m (0: none).
    pub height_std: f64,
    /// One-sided PSD of the contact-wire height deviation along the line: rows
    /// `[spatial frequency (1/m), PSD (m²/(1/m))]`, frequency strictly increasing, PSD ≥ 0,
    /// log-log interpolated between rows (linear where a PSD is 0). Empty: none.
    pub height_psd: Vec<[f64; 2]>,
    /// Measured height deviations of the contact wire: rows `[x (m), dz (m)]`, x strictly
    /// increasing, linearly interpolated, 0 outside. Empty: none.
    pub height_table: Vec<[f64; 2]>,
    /// Standard deviation of the dropper-length errors, m (0: none; catenary only).
    pub dropper_length_std: f64,
    /// Coefficient of variation of the holder stiffness (trolley wire), log-normal.
    pub holder_stiffness_cv: f64,
    /// Coefficient of variation of the dropper stiffness (catenary), log-normal.
    pub dropper_stiffness_cv: f64,
    /// Coefficient of variation of the steady-arm stiffness (catenary), log-normal.
    pub steady_arm_stiffness_cv: f64,
}

impl Default for Irregularity {
    fn default() -> Self {
        Self {
            seed: 0,
            height_std: 0.0,
            height_psd: Vec::new(),
            height_table: Vec::new(),
            dropper_length_std: 0.0,
            holder_stiffness_cv: 0.0,
            dropper_stiffness_cv: 0.0,
            steady_arm_stiffness_cv: 0.0,
        }
    }
}

/// The independent random streams, one per kind of irregularity.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Stream {
    Height = 0,
    HeightPsd = 1,
    DropperLength = 2,
    HolderStiffness = 3,
    DropperStiffness = 4,
    SteadyArmStiffness = 5,
}

impl Irregularity {
    /// The fields of a `[wire.irregularity]` table: range, unit and meaning (defaults:
    /// [`Default`], the ideal line). The tables' rows are checked by [`Self::validate`].
    pub const SCHEMA: &'static [Field] = &[
        Field::int("seed", "seed of every random irregularity").min(0.0),
        Field::float(
            "height_std",
            "m",
            "std of independent contact-wire height deviations at each suspension point",
        )
        .min(0.0)
        .max(MAX_LENGTH_STD),
        Field::matrix(
            "height_psd",
            "1/m, m^2 m",
            "one-sided PSD of the height deviation: rows [spatial frequency, PSD], log-log \
             interpolated; empty: none",
        ),
        Field::matrix(
            "height_table",
            "m, m",
            "measured height deviations: rows [x, dz]; empty: none",
        ),
        Field::float(
            "dropper_length_std",
            "m",
            "std of the dropper-length errors (catenary; + = longer)",
        )
        .min(0.0)
        .max(MAX_LENGTH_STD),
        Field::float(
            "holder_stiffness_cv",
            "",
            "coefficient of variation of the holder stiffness (trolley wire), log-normal",
        )
        .min(0.0)
        .max(MAX_STIFFNESS_CV),
        Field::float(
            "dropper_stiffness_cv",
            "",
            "coefficient of variation of the dropper stiffness (catenary), log-normal",
        )
        .min(0.0)
        .max(MAX_STIFFNESS_CV),
        Field::float(
            "steady_arm_stiffness_cv",
            "",
            "coefficient of variation of the steady-arm stiffness (catenary), log-normal",
        )
        .min(0.0)
        .max(MAX_STIFFNESS_CV),
    ];

    /// True when nothing is perturbed.
    pub fn is_ideal(&self) -> bool {
        self.height_std == 0.0
            && self.height_psd.is_empty()
            && self.height_table.is_empty()
            && self.dropper_length_std == 0.0
            && self.holder_stiffness_cv == 0.0
            && self.dropper_stiffness_cv == 0.0
            && self.steady_arm_stiffness_cv == 0.0
    }

    /// Checks the tables' rows and the PSD's RMS; errors name the field as
    /// `<prefix>.irregularity.<field>`. The scalar ranges are checked with the wire's table
    /// ([`Self::SCHEMA`] is nested in `TrolleyWireParams::SCHEMA` and
    /// `CatenaryParams::SCHEMA`, whose `validate` calls this).
    pub fn validate(&self, prefix: &str) -> Result<()> {
        let name = |f: &str| format!("{prefix}.irregularity.{f}");
        check_table(&self.height_psd, 2, |row| row[0] > 0.0 && row[1] >= 0.0).map_err(
            |(row, what)| {
                AncfError::invalid(
                    &name("height_psd"),
                    format!("row {row}"),
                    &format!(
                        "at least 2 and at most {MAX_TABLE_ROWS} rows [spatial frequency > 0 \
                     (1/m), PSD >= 0 (m^2 m)], frequency strictly increasing ({what})"
                    ),
                )
            },
        )?;
        if let Some(&[_, psd]) = self.height_psd.iter().find(|r| r[1] > 0.0) {
            // A height process with an RMS above MAX_LENGTH_STD is refused like a height_std.
            let rms = self.psd_rms();
            if rms.is_nan() || rms > MAX_LENGTH_STD {
                return Err(AncfError::invalid(
                    &name("height_psd"),
                    format!("RMS {rms:.4e} m (first nonzero PSD {psd:e})"),
                    &format!("a PSD whose RMS height is at most {MAX_LENGTH_STD} m"),
                ));
            }
        }
        check_table(&self.height_table, 1, |row| row[1].abs() <= MAX_LENGTH_STD).map_err(
            |(row, what)| {
                AncfError::invalid(
                    &name("height_table"),
                    format!("row {row}"),
                    &format!(
                        "at most {MAX_TABLE_ROWS} rows [x (m), dz (m), |dz| <= {MAX_LENGTH_STD}], \
                     x strictly increasing ({what})"
                    ),
                )
            },
        )?;
        Ok(())
    }

    /// RMS of the height process of `height_psd`, m: √∫S dn over the table's range, by the
    /// same interpolation the sampling uses (trapezoids in log-log space integrated exactly).
    pub fn psd_rms(&self) -> f64 {
        let mut var = 0.0;
        for w in self.height_psd.windows(2) {
            var += segment_integral(w[0], w[1]);
        }
        var.max(0.0).sqrt()
    }

    /// Height deviation of the contact wire at each of `points` (x, m), m.
    pub fn height_deviations(&self, points: &[f64]) -> Vec<f64> {
        let mut dz = vec![0.0; points.len()];
        if self.height_std > 0.0 {
            if let Ok(normal) = Normal::new(0.0, self.height_std) {
                let mut rng = self.stream(Stream::Height);
                for v in dz.iter_mut() {
                    *v += normal.sample(&mut rng);
                }
            }
        }
        if self.height_psd.len() >= 2 {
            self.add_psd_process(points, &mut dz);
        }
        if !self.height_table.is_empty() {
            for (v, &x) in dz.iter_mut().zip(points) {
                *v += interpolate(&self.height_table, x);
            }
        }
        dz
    }

    /// Length errors of `n` droppers (positive = longer), m.
    pub fn dropper_length_errors(&self, n: usize) -> Vec<f64> {
        let mut e = vec![0.0; n];
        if self.dropper_length_std > 0.0 {
            if let Ok(normal) = Normal::new(0.0, self.dropper_length_std) {
                let mut rng = self.stream(Stream::DropperLength);
                for v in e.iter_mut() {
                    *v = normal.sample(&mut rng);
                }
            }
        }
        e
    }

    /// Stiffness factors of `n` holders.
    pub fn holder_stiffness_factors(&self, n: usize) -> Vec<f64> {
        self.factors(Stream::HolderStiffness, self.holder_stiffness_cv, n)
    }

    /// Stiffness factors of `n` droppers.
    pub fn dropper_stiffness_factors(&self, n: usize) -> Vec<f64> {
        self.factors(Stream::DropperStiffness, self.dropper_stiffness_cv, n)
    }

    /// Stiffness factors of `n` steady arms.
    pub fn steady_arm_stiffness_factors(&self, n: usize) -> Vec<f64> {
        self.factors(Stream::SteadyArmStiffness, self.steady_arm_stiffness_cv, n)
    }

    fn factors(&self, stream: Stream, cv: f64, n: usize) -> Vec<f64> {
        let mut f = vec![1.0; n];
        if cv > 0.0 {
            if let Ok(dist) = LogNormal::from_mean_cv(1.0, cv) {
                let mut rng = self.stream(stream);
                for v in f.iter_mut() {
                    *v = dist.sample(&mut rng);
                }
            }
        }
        f
    }

    fn stream(&self, stream: Stream) -> Xoshiro256StarStar {
        let mut rng = Xoshiro256StarStar::seed_from_u64(self.seed);
        for _ in 0..stream as usize {
            rng.jump();
        }
        rng
    }

    /// Adds the PSD process at `points`: `Σ_j √(2·S(n_j)·Δn)·cos(2π·n_j·x + φ_j)` with
    /// `PSD_LINES` frequencies, one uniformly placed in each of the equal bins of the table's
    /// range, and uniform phases. Its variance is the integral of the PSD (to the bin
    /// quadrature), and the jitter keeps it from repeating with the period `1/Δn`.
    fn add_psd_process(&self, points: &[f64], dz: &mut [f64]) {
        let (Some(first), Some(last)) = (self.height_psd.first(), self.height_psd.last()) else {
            return;
        };
        let (n_lo, n_hi) = (first[0], last[0]);
        let dn = (n_hi - n_lo) / PSD_LINES as f64;
        let (Ok(unit), Ok(phase)) = (
            Uniform::new(0.0, 1.0),
            Uniform::new(0.0, std::f64::consts::TAU),
        ) else {
            return;
        };
        let mut rng = self.stream(Stream::HeightPsd);
        for j in 0..PSD_LINES {
            let n = n_lo + (j as f64 + unit.sample(&mut rng)) * dn;
            let phi = phase.sample(&mut rng);
            let a = (2.0 * psd_at(&self.height_psd, n) * dn).sqrt();
            if a == 0.0 {
                continue;
            }
            let k = std::f64::consts::TAU * n;
            for (v, &x) in dz.iter_mut().zip(points) {
                *v += a * (k * x + phi).cos();
            }
        }
    }
}

/// Checks a two-column table: finite, at least `min_rows` and at most `MAX_TABLE_ROWS` rows,
/// first column strictly increasing, `row_ok` on each row. Errors give the row and why.
fn check_table(
    rows: &[[f64; 2]],
    min_rows: usize,
    row_ok: impl Fn(&[f64; 2]) -> bool,
) -> std::result::Result<(), (usize, &'static str)> {
    if rows.is_empty() {
        return Ok(());
    }
    if rows.len() < min_rows {
        return Err((rows.len(), "too few rows"));
    }
    if rows.len() > MAX_TABLE_ROWS {
        return Err((rows.len(), "too many rows"));
    }
    for (i, row) in rows.iter().enumerate() {
        if !(row[0].is_finite() && row[1].is_finite()) {
            return Err((i, "not finite"));
        }
        if !row_ok(row) {
            return Err((i, "out of range"));
        }
        if i > 0 && row[0] <= rows[i - 1][0] {
            return Err((i, "not strictly increasing"));
        }
    }
    Ok(())
}

/// Where `x` falls in a table with strictly increasing first column: the two rows around
/// it, or the value of the last row when `x` is exactly its abscissa, or outside.
enum Bracket {
    Between([f64; 2], [f64; 2]),
    Last(f64),
    Outside,
}

fn bracket(rows: &[[f64; 2]], x: f64) -> Bracket {
    let i = rows.partition_point(|r| r[0] <= x);
    match (i, rows.last()) {
        (0, _) | (_, None) => Bracket::Outside,
        (i, Some(last)) if i == rows.len() => {
            if x == last[0] {
                Bracket::Last(last[1])
            } else {
                Bracket::Outside
            }
        }
        (i, _) => Bracket::Between(rows[i - 1], rows[i]),
    }
}

/// Linear interpolation in a table with strictly increasing first column; 0 outside.
fn interpolate(rows: &[[f64; 2]], x: f64) -> f64 {
    match bracket(rows, x) {
        Bracket::Between(a, b) => a[1] + (b[1] - a[1]) * (x - a[0]) / (b[0] - a[0]),
        Bracket::Last(v) => v,
        Bracket::Outside => 0.0,
    }
}

/// The PSD at spatial frequency `n`: log-log interpolation between positive rows, linear
/// where either row is 0; 0 outside the table.
fn psd_at(rows: &[[f64; 2]], n: f64) -> f64 {
    match bracket(rows, n) {
        Bracket::Between(a, b) if a[1] > 0.0 && b[1] > 0.0 => {
            let slope = (b[1] / a[1]).ln() / (b[0] / a[0]).ln();
            a[1] * (n / a[0]).powf(slope)
        }
        Bracket::Between(a, b) => a[1] + (b[1] - a[1]) * (n - a[0]) / (b[0] - a[0]),
        Bracket::Last(v) => v,
        Bracket::Outside => 0.0,
    }
}

/// ∫ S dn over one table segment with the interpolation of [`psd_at`], exactly.
fn segment_integral(a: [f64; 2], b: [f64; 2]) -> f64 {
    if a[1] > 0.0 && b[1] > 0.0 {
        let slope = (b[1] / a[1]).ln() / (b[0] / a[0]).ln();
        if (slope + 1.0).abs() < 1e-12 {
            a[1] * a[0] * (b[0] / a[0]).ln()
        } else {
            a[1] * a[0] / (slope + 1.0) * ((b[0] / a[0]).powf(slope + 1.0) - 1.0)
        }
    } else {
        0.5 * (a[1] + b[1]) * (b[0] - a[0])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_and_integral_agree() {
        // A power law S = c·n^-2 between 0.01 and 1 1/m: ∫ = c·(1/0.01 − 1/1) = 99·c.
        let c = 1e-8;
        let irr = Irregularity {
            height_psd: vec![[0.01, c / 1e-4], [1.0, c]],
            ..Default::default()
        };
        let exact = (99.0 * c).sqrt();
        assert!((irr.psd_rms() - exact).abs() < 1e-12 * exact);
        assert!((psd_at(&irr.height_psd, 0.1) - c / 0.01).abs() < 1e-9 * c / 0.01);
        assert_eq!(interpolate(&[[0.0, 1.0], [2.0, 3.0]], 1.0), 2.0);
        assert_eq!(interpolate(&[[0.0, 1.0], [2.0, 3.0]], 2.0), 3.0);
        assert_eq!(interpolate(&[[0.0, 1.0], [2.0, 3.0]], 2.5), 0.0);
    }
}
