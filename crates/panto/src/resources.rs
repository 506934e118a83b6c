//! Resource bounds of a case, estimated from the configuration before anything is allocated.
//!
//! [`CaseConfig::validate`] refuses a case whose estimated peak memory exceeds
//! `solver.max_memory`, or which has more pantographs than [`MAX_PANTOGRAPHS`], with an
//! [`PantoError::InvalidParameter`] naming the fields that set the size and giving the
//! estimate. The estimate counts, from the resolved configuration alone (no mesh is built):
//!
//! * the **mesh**: the elements of every wire, exactly as the mesher will make them (each
//!   segment between supports, holders and droppers gets `ceil(length / element_length)`
//!   elements), hence the nodes, the unknowns (4 per node, one per pantograph mass) and the
//!   links;
//! * the **matrix storage**: the entries of the sparsity pattern (element blocks, dropper
//!   blocks, and the dense coupling of every pantograph mass to every contact-wire
//!   coordinate), the value arrays on it, and the factorizations: the bordered band LU
//!   (`n·(kl + ku + 1)` band entries, the border columns) of the static and the dynamic
//!   solver, and a pivoting sparse LU (fill of twice the band plus the dense border rows and
//!   columns) where the static solve may fall back to it;
//! * the **per-object storage** of the model (element matrices, layouts, state vectors),
//!   with the byte counts of the data structures;
//! * the **output**: `samples × channels` values on the output grid (`duration /
//!   output.interval` samples; time, 7 + n_masses channels per pantograph, one per support
//!   and per holder or dropper) plus two values per time step, and the strip and frame
//!   columns made when the result is handed to Python.
//!
//! The estimate is an upper bound of the measured peak heap use within a small factor
//! (checked by `tests/test_resources.rs` with a counting allocator on trolley and catenary
//! cases of several sizes).
//!
//! The checks use `f64` arithmetic throughout, so that no count overflows whatever the
//! input.

use crate::config::{CaseConfig, WireConfig};
use crate::error::PantoError;
use ancf::CableElement;

/// Largest number of pantographs of one case (the first and `trailing`). Trains raise at most
/// a few pantographs on one line (two to four for multiple units); every pantograph mass
/// couples to every contact-wire coordinate and joins the dense border of the iteration
/// matrix, whose band solver takes at most 32 border unknowns ([`ancf::banded::MAX_BORDER`]):
/// 8 pantographs of the paper's 3 masses (24 unknowns) stay on it, and 8 of the largest
/// accepted 6 masses (48) fall back to the general sparse LU, which is slower but bounded.
pub const MAX_PANTOGRAPHS: usize = 8;

/// Default of `solver.max_memory`, bytes (2 GB).
pub const DEFAULT_MAX_MEMORY: f64 = 2.0e9;
/// Smallest accepted `solver.max_memory`, bytes (10 MB: the smallest line cases need a few).
pub const MIN_MAX_MEMORY: f64 = 1.0e7;
/// Largest accepted `solver.max_memory`, bytes (1 TB).
pub const MAX_MAX_MEMORY: f64 = 1.0e12;

/// Smallest distance between two pantographs of a train, m. Pantographs of one train are
/// metres apart (EN 50367 considers spacings from about 8 m up); within a few centimetres
/// two contact strips would share an element and their contact Jacobians act on the same
/// coordinates, which the static solve of the pressing pantographs cannot separate (it
/// failed with a zero pivot for 50 pantographs 5 cm apart).
pub const MIN_PANTOGRAPH_SPACING: f64 = 1.0;

/// What a case will need, estimated from its configuration.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ResourceEstimate {
    /// Wire elements of all wires.
    pub elements: f64,
    /// Unknowns of the coupled system.
    pub unknowns: f64,
    /// Holders, droppers, steady arms and messenger supports.
    pub links: f64,
    /// Entries of the sparsity pattern of the iteration matrix.
    pub matrix_entries: f64,
    /// Bytes of the model: element data, layouts, state vectors.
    pub model_bytes: f64,
    /// Bytes of the matrices: pattern, value arrays, factorizations.
    pub matrix_bytes: f64,
    /// Output samples (rows of the output grid).
    pub output_samples: f64,
    /// Output channels (columns: time, pantograph channels, supports, holders).
    pub output_channels: f64,
    /// Time steps.
    pub steps: f64,
    /// Bytes of the recorded output.
    pub output_bytes: f64,
    /// Estimated peak, bytes.
    pub total_bytes: f64,
}

/// Mesh counts of one wire layout.
#[derive(Clone, Copy, Debug, Default)]
struct Mesh {
    wires: f64,
    /// Elements of every wire together.
    elements: f64,
    /// Elements of the contact wire.
    contact_elements: f64,
    /// Links within one wire (anchored: an 8 × 8 block).
    anchor_links: f64,
    /// Links between two wires (a 16 × 16 block).
    wire_links: f64,
    point_masses: f64,
    supports: f64,
    holders: f64,
    /// Half-bandwidth of the ordered band.
    bandwidth: f64,
}

/// Elements the mesher gives a segment of length `len`.
fn segment(len: f64, element_length: f64) -> f64 {
    ((len / element_length) - 1e-9).ceil().max(1.0)
}

fn mesh(config: &CaseConfig) -> Mesh {
    match &config.wire {
        WireConfig::Trolley(w) => {
            let (s, el) = (w.span_length, w.element_length);
            let nh = w.holders_per_span as f64;
            let per_span = if w.holders_per_span == 0 {
                segment(s, el)
            } else {
                2.0 * segment(s / (2.0 * nh), el) + (nh - 1.0) * segment(s / nh, el)
            };
            let ns = w.n_spans as f64;
            let elements = ns * per_span;
            Mesh {
                wires: 1.0,
                elements,
                contact_elements: elements,
                anchor_links: ns * nh,
                wire_links: 0.0,
                point_masses: 0.0,
                supports: ns + 1.0,
                holders: ns * nh,
                bandwidth: 7.0,
            }
        }
        WireConfig::Catenary(c) => {
            let (s, el) = (c.span_length, c.element_length);
            let mut per_span = 0.0;
            let mut prev = 0.0;
            for &x in &c.dropper_positions {
                per_span += segment(x - prev, el);
                prev = x;
            }
            per_span += segment(s - prev, el);
            let ns = c.n_spans as f64;
            let k = c.dropper_positions.len() as f64;
            let wire_elements = ns * per_span;
            Mesh {
                wires: 2.0,
                elements: 2.0 * wire_elements,
                contact_elements: wire_elements,
                anchor_links: 2.0 * (ns - 1.0),
                wire_links: ns * k,
                point_masses: 2.0 * ns * k + (ns - 1.0),
                supports: ns + 1.0,
                holders: ns * k,
                // Reverse Cuthill-McKee interleaves the two wires: about 20 (module
                // documentation of `ancf::banded`), with a margin.
                bandwidth: 24.0,
            }
        }
        WireConfig::Rigid(_) | WireConfig::Free(_) => Mesh::default(),
    }
}

/// Bytes of one sparse LU of `n` unknowns, `nnz` pattern entries, half-bandwidth `bw` and
/// `nb` border unknowns, on the band path (`band`) or faer's pivoting path.
fn lu_bytes(n: f64, nnz: f64, bw: f64, nb: f64, band: bool) -> f64 {
    // The pattern copy of the LU (column pointers, row indices).
    let copy = 8.0 * (n + nnz);
    if band {
        let m = (n - nb).max(0.0);
        let store = m * (2.0 * bw + 1.0) + 2.0 * m * nb + nb * nb;
        copy + 8.0 * (store + 2.0 * m * bw + 5.0 * n) + 12.0 * nnz
    } else {
        // Pivoting can double the upper band; the border rows and columns fill densely.
        let fill = 2.0 * n * (3.0 * bw + 1.0) + 2.0 * n * nb;
        copy + 16.0 * fill + 8.0 * (3.0 * nnz + 12.0 * n)
    }
}

impl ResourceEstimate {
    /// Estimates the resources of `config` (whose fields must be valid; called by
    /// [`CaseConfig::validate`] after the field checks).
    pub fn of(config: &CaseConfig) -> Self {
        let mesh = mesh(config);
        let mut masses = config.pantograph.n() as f64;
        for t in &config.trailing {
            masses += t
                .pantograph
                .as_ref()
                .map_or(config.pantograph.n(), |p| p.n()) as f64;
        }
        let units = 1.0 + config.trailing.len() as f64;
        let nodes = mesh.elements + mesh.wires;
        let n = 4.0 * nodes + masses;
        let contact_len = if mesh.wires > 0.0 {
            4.0 * (mesh.contact_elements + 1.0)
        } else {
            0.0
        };
        let arrow = 2.0 * masses * contact_len + masses * masses;
        let nnz = 48.0 * mesh.elements + 16.0 * mesh.wires + 128.0 * mesh.wire_links + arrow + n;
        let links = mesh.anchor_links + mesh.wire_links;

        // The model: per element its data (Gauss points), mass matrix, gravity vector,
        // length, layout; per node its coordinates (reference and start); per link and
        // point mass their data and layout; the contact wire's element layout again.
        let element = std::mem::size_of::<CableElement>() as f64 + 512.0 + 64.0 + 8.0 + 512.0;
        let model = element * mesh.elements
            + 512.0 * mesh.contact_elements
            + 72.0 * nodes
            + (400.0 + 512.0) * mesh.anchor_links
            + (400.0 + 2048.0) * mesh.wire_links
            + (700.0 + 512.0) * mesh.point_masses;
        // State vectors of the system, the static solver and the integrator (about 40 of
        // length n), the pattern, four value arrays on it, the compressed mass matrix, the
        // pantograph rows and columns of the arrow.
        let state = 320.0 * n;
        let pattern = 8.0 * (nnz + n) + 32.0 * nnz + 16.0 * (48.0 * mesh.elements) + 16.0 * arrow;
        // Two factorizations on the band path (static and dynamic solvers); the static
        // solve of the pressing pantograph may fall back to the pivoting LU.
        let band_ok = masses <= ancf::banded::MAX_BORDER as f64;
        let lu_band = lu_bytes(n, nnz, mesh.bandwidth, masses, true);
        let lu_faer = lu_bytes(n, nnz, mesh.bandwidth, masses, false);
        let mut matrices = pattern
            + if band_ok {
                2.0 * lu_band + lu_faer
            } else {
                2.0 * lu_faer
            };
        if config.solver.linearized {
            // The linearized stepper: CSR copies of the matrices, the band LDLᵀ, the
            // matrices by diagonals and the pantograph columns.
            matrices += 48.0 * nnz + 8.0 * n * (6.0 * mesh.bandwidth + 3.0 + masses) + lu_band;
        }
        if config.solver.modal {
            // The modal stepper: CSR copies and the band LDLᵀ of K − σM as above, the
            // Lanczos basis at its step limit (min(n, MAX_LANCZOS_STEPS) vectors), the modes
            // by rows (at most as many), and the residual-flexibility columns of the links
            // and the probes (one n-vector each).
            let basis = n * n.min(crate::linearized::modal::MAX_LANCZOS_STEPS as f64);
            let columns = n * (2.0 * mesh.wire_links + mesh.supports + mesh.holders);
            matrices += 48.0 * nnz + lu_band + 8.0 * (2.0 * basis + columns);
        }
        // The pattern is built from a list of (row, col) entries (16 bytes each) with a
        // row-index array of the same length: a transient peak while the model exists.
        let build = model + 24.0 * (64.0 * mesh.elements + 256.0 * mesh.wire_links + arrow);
        // A catenary's build solves each wire alone first, keeping both meshes alive.
        let build = if mesh.wires > 1.0 {
            build.max(2.0 * model + 2.0 * lu_faer)
        } else {
            build
        };

        // Output.
        let dt = config.solver.dt;
        let steps = ((config.simulated_duration() / dt) - 1e-9).ceil().max(1.0);
        let stride = (config.output.interval / dt).round().max(1.0);
        let samples = (steps / stride).floor() + 2.0;
        let mut channels = 1.0 + mesh.supports + mesh.holders;
        channels += 7.0 * units + masses;
        // Strip and frame columns are extracted for Python (two per pantograph).
        let output = 8.0 * (samples * (channels + 2.0 * units) + 2.0 * steps);

        let steady = model + state + matrices;
        let total = build.max(steady) + output;
        Self {
            elements: mesh.elements,
            unknowns: n,
            links,
            matrix_entries: nnz,
            model_bytes: model + state,
            matrix_bytes: matrices,
            output_samples: samples,
            output_channels: channels,
            steps,
            output_bytes: output,
            total_bytes: total,
        }
    }

    /// `Ok` if the estimate is within `limit` bytes; otherwise an error naming the fields
    /// that set the dominant part and giving the estimate.
    pub fn check(&self, config: &CaseConfig, limit: f64) -> Result<(), PantoError> {
        if self.total_bytes <= limit {
            return Ok(());
        }
        let mesh_part = self.model_bytes + self.matrix_bytes;
        let wire_fields = match &config.wire {
            WireConfig::Trolley(_) => {
                "wire.element_length, wire.span_length, wire.n_spans, wire.holders_per_span"
            }
            WireConfig::Catenary(_) => {
                "wire.element_length, wire.span_length, wire.n_spans, wire.dropper_positions"
            }
            WireConfig::Rigid(_) | WireConfig::Free(_) => "trailing",
        };
        let (name, value, fields) = if self.output_bytes >= mesh_part {
            (
                "output.interval".to_string(),
                format!("{}", config.output.interval),
                "output.interval, duration (or x_start, x_end and speed_kmh), solver.dt",
            )
        } else {
            match &config.wire {
                WireConfig::Trolley(w) => (
                    "wire.element_length".to_string(),
                    format!("{}", w.element_length),
                    wire_fields,
                ),
                WireConfig::Catenary(c) => (
                    "wire.element_length".to_string(),
                    format!("{}", c.element_length),
                    wire_fields,
                ),
                WireConfig::Rigid(_) | WireConfig::Free(_) => (
                    "trailing".to_string(),
                    format!("{} pantographs", 1 + config.trailing.len()),
                    wire_fields,
                ),
            }
        };
        Err(PantoError::InvalidParameter {
            name,
            value,
            expected: format!(
                "a case within solver.max_memory = {} (set by {fields}): this one needs an \
                 estimated {}: {:.4e} wire elements, {:.4e} unknowns and {:.4e} matrix \
                 entries take {} for the model and the matrices; {:.4e} output samples × \
                 {:.0} channels and {:.4e} steps take {} for the output. Coarsen \
                 wire.element_length, shorten the line or the run, record less often \
                 (output.interval), or raise solver.max_memory if the machine has the memory",
                bytes_text(limit),
                bytes_text(self.total_bytes),
                self.elements,
                self.unknowns,
                self.matrix_entries,
                bytes_text(mesh_part),
                self.output_samples,
                self.output_channels,
                self.steps,
                bytes_text(self.output_bytes),
            ),
        })
    }
}

/// `1.23 GB`, `45.6 MB`, ... (decimal units).
pub fn bytes_text(bytes: f64) -> String {
    if !bytes.is_finite() {
        return format!("{bytes} B");
    }
    let units = [
        (1e15, "PB"),
        (1e12, "TB"),
        (1e9, "GB"),
        (1e6, "MB"),
        (1e3, "kB"),
    ];
    for (scale, unit) in units {
        if bytes >= scale {
            return format!("{:.3} {unit}", bytes / scale);
        }
    }
    format!("{bytes:.0} B")
}
