//! `pantors._core`: the thin PyO3 layer over the `panto` and `ancf` crates.
//!
//! It converts the case configuration (JSON written by the Python package) and the recorded
//! channels (numpy arrays), releases the GIL for the whole run, and maps every core error to
//! an exception class of `pantors.errors`. A Rust panic is caught at the boundary and raised
//! as `pantors.errors.InternalError`; it never unwinds into the interpreter. No physics here.

use ancf::AncfError;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use panto::config::CaseConfig;
use panto::error::PantoError;
use panto::simulation::{run_case_interruptible, CaseOutput, Interrupt, PantographChannels};
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::Duration;

/// Wall-time interval at which a run polls for a pending signal (Ctrl-C): well inside the
/// 0.5 s that a user waits for, and negligible work (one GIL round trip per 5 ms).
const SIGNAL_CHECK_INTERVAL: Duration = Duration::from_millis(5);

/// Raises `pantors.errors.<class>(*args)`.
fn raise(py: Python<'_>, class: &str, args: impl IntoPyObjectTuple) -> PyErr {
    match py
        .import("pantors.errors")
        .and_then(|m| m.getattr(class))
        .and_then(|c| args.call(&c))
    {
        Ok(exc) => PyErr::from_value(exc),
        Err(e) => e,
    }
}

/// Helper so `raise` can take tuples of different shapes.
trait IntoPyObjectTuple {
    fn call<'py>(self, c: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>>;
}
impl IntoPyObjectTuple for (String,) {
    fn call<'py>(self, c: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        c.call1(self)
    }
}
impl IntoPyObjectTuple for (String, String, String, String) {
    fn call<'py>(self, c: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        c.call1(self)
    }
}
impl IntoPyObjectTuple for (String, f64, usize, f64) {
    fn call<'py>(self, c: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        c.call1(self)
    }
}

fn map_ancf(py: Python<'_>, e: &AncfError) -> PyErr {
    let msg = e.to_string();
    match e {
        AncfError::InvalidParameter {
            name,
            value,
            expected,
        } => raise(
            py,
            "ConfigError",
            (msg, name.clone(), value.clone(), expected.clone()),
        ),
        AncfError::InvalidModel(_) => raise(
            py,
            "ConfigError",
            (
                msg,
                "wire".to_string(),
                String::new(),
                "a consistent model".to_string(),
            ),
        ),
        AncfError::Divergence {
            time,
            step,
            residual,
            ..
        } => raise(py, "ConvergenceError", (msg, *time, *step, *residual)),
        AncfError::NonFinite {
            time,
            step,
            residual,
        } => raise(py, "ConvergenceError", (msg, *time, *step, *residual)),
        AncfError::SingularMatrix { time, step, .. } => {
            raise(py, "ConvergenceError", (msg, *time, *step, f64::NAN))
        }
        AncfError::Internal(_) => raise(py, "InternalError", (msg,)),
        AncfError::OutOfMemory { bytes, .. } => raise(
            py,
            "ConfigError",
            (
                format!(
                    "{msg}: the machine has less memory free than the case needs (lower \
                     solver.max_memory to what the machine can give, or make the case smaller)"
                ),
                "solver.max_memory".to_string(),
                bytes.to_string(),
                "a limit the machine can satisfy".to_string(),
            ),
        ),
    }
}

fn map_err(py: Python<'_>, e: &PantoError) -> PyErr {
    match e {
        PantoError::InvalidParameter {
            name,
            value,
            expected,
        } => raise(
            py,
            "ConfigError",
            (e.to_string(), name.clone(), value.clone(), expected.clone()),
        ),
        PantoError::Numerical { .. } => raise(
            py,
            "ConvergenceError",
            (e.to_string(), f64::NAN, 0, f64::NAN),
        ),
        PantoError::Internal(_) => raise(py, "InternalError", (e.to_string(),)),
        PantoError::Wire(a) => map_ancf(py, a),
        PantoError::Interrupted { .. } => PyKeyboardInterrupt::new_err(e.to_string()),
    }
}

fn panic_message(p: Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".to_string()
    }
}

enum Failure {
    Core(PantoError),
    Panic(String),
}

fn guarded<T>(f: impl FnOnce() -> Result<T, PantoError>) -> Result<T, Failure> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(Failure::Core(e)),
        Err(p) => Err(Failure::Panic(panic_message(p))),
    }
}

/// Runs `f` (which builds Python objects) inside the panic guard: a panic becomes
/// `pantors.errors.InternalError`.
fn guarded_py<T>(py: Python<'_>, f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(p) => Err(to_py(py, Failure::Panic(panic_message(p)))),
    }
}

fn to_py(py: Python<'_>, f: Failure) -> PyErr {
    match f {
        Failure::Core(e) => map_err(py, &e),
        Failure::Panic(m) => raise(
            py,
            "InternalError",
            (format!("internal error in the Rust core: {m}"),),
        ),
    }
}

/// Adds one pantograph's channels, with `suffix` appended to each name ("" for the first,
/// "_2", "_3", ... for the following ones).
fn add_pantograph<'py>(
    py: Python<'py>,
    d: &Bound<'py, PyDict>,
    ch: PantographChannels,
    rows: usize,
    suffix: &str,
) -> PyResult<()> {
    let nm = ch.n_masses.max(1);
    let strip: Vec<f64> = ch
        .pantograph_displacement
        .iter()
        .step_by(nm)
        .copied()
        .collect();
    let frame: Vec<f64> = ch
        .pantograph_displacement
        .iter()
        .skip(nm - 1)
        .step_by(nm)
        .copied()
        .collect();
    let one = |v: Vec<f64>| PyArray1::from_vec(py, v).into_any();
    let name = |n: &str| format!("{n}{suffix}");
    d.set_item(name("contact_position"), one(ch.contact_position))?;
    d.set_item(name("contact_force"), one(ch.contact_force))?;
    d.set_item(name("in_contact"), one(ch.in_contact))?;
    d.set_item(
        name("wire_height_at_contact"),
        one(ch.wire_height_at_contact),
    )?;
    d.set_item(
        name("pantograph_displacement"),
        reshape_rows(py, ch.pantograph_displacement, rows, nm)?,
    )?;
    d.set_item(name("strip_displacement"), one(strip))?;
    d.set_item(name("frame_displacement"), one(frame))?;
    d.set_item(name("body_displacement"), one(ch.body_displacement))?;
    d.set_item(name("body_velocity"), one(ch.body_velocity))?;
    d.set_item(name("control_force"), one(ch.control_force))?;
    Ok(())
}

fn channels<'py>(py: Python<'py>, out: CaseOutput) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let n = out.time.len();
    let ns = out.support_positions.len();
    let nh = out.holder_positions.len();
    let one = |v: Vec<f64>| PyArray1::from_vec(py, v).into_any();
    d.set_item("time", one(out.time))?;
    add_pantograph(py, &d, out.first, n, "")?;
    for (k, ch) in out.trailing.into_iter().enumerate() {
        add_pantograph(py, &d, ch, n, &format!("_{}", k + 2))?;
    }
    let support = if ns == 0 {
        vec![]
    } else {
        out.support_displacement
    };
    let holder = if nh == 0 {
        vec![]
    } else {
        out.holder_displacement
    };
    let holder_force = if nh == 0 { vec![] } else { out.holder_force };
    d.set_item("support_displacement", reshape_rows(py, support, n, ns)?)?;
    d.set_item("holder_displacement", reshape_rows(py, holder, n, nh)?)?;
    d.set_item("holder_force", reshape_rows(py, holder_force, n, nh)?)?;
    d.set_item("step_time", one(out.step_time))?;
    d.set_item("step_newton_iterations", one(out.step_newton_iterations))?;
    Ok(d)
}

fn reshape_rows(
    py: Python<'_>,
    data: Vec<f64>,
    rows: usize,
    cols: usize,
) -> PyResult<Bound<'_, PyAny>> {
    let arr = Array2::from_shape_vec((rows, cols), data)
        .map_err(|e| raise(py, "InternalError", (format!("channel shape: {e}"),)))?;
    Ok(arr.into_pyarray(py).into_any())
}

fn meta_json(cfg: &CaseConfig, out: &CaseOutput, interrupted: bool) -> String {
    serde_json::json!({
        "interrupted": interrupted,
        "resolved": cfg,
        "stats": out.stats,
        "warnings": out.warnings,
        "solver_warnings": out.solver_warnings,
        "wall_time": out.wall_time,
        "wave_speed": out.wave_speed,
        "support_positions": out.support_positions,
        "holder_positions": out.holder_positions,
        "n_dofs": out.stats.n_dofs,
        "body_vibration_rms": cfg.body_vibration.stated_rms().ok().flatten(),
        "n_pantographs": 1 + out.trailing.len(),
        "trailing_distances": out.trailing.iter().map(|t| t.distance).collect::<Vec<f64>>(),
        "version": env!("CARGO_PKG_VERSION"),
    })
    .to_string()
}

/// Whether the calling thread is Python's main thread (the only one that receives
/// signals).
fn is_main_thread(py: Python<'_>) -> bool {
    let check = || -> PyResult<bool> {
        let threading = py.import("threading")?;
        let main = threading.call_method0("main_thread")?.getattr("ident")?;
        main.eq(threading.call_method0("get_ident")?)
    };
    check().unwrap_or(false)
}

/// Runs one case from its resolved JSON configuration; returns (channels, metadata JSON).
///
/// In Python's main thread the run polls for a pending signal every
/// [`SIGNAL_CHECK_INTERVAL`] of wall time (re-attaching to the interpreter for
/// `PyErr_CheckSignals`); a signal handler's exception (`KeyboardInterrupt` for Ctrl-C)
/// stops the run and is raised with the steps done as `exc._pantors_partial = (channels,
/// metadata JSON)` (none if the run stopped before its first step). Other threads do not
/// receive signals; their runs are not interrupted.
#[pyfunction]
fn run_case_json<'py>(
    py: Python<'py>,
    config_json: &str,
) -> PyResult<(Bound<'py, PyDict>, String)> {
    let text = config_json.to_string();
    let main = is_main_thread(py);
    let (result, pending) = py.detach(move || {
        let mut pending: Option<PyErr> = None;
        let result = guarded(|| {
            let cfg = CaseConfig::from_json(&text)?;
            let mut check = || -> bool {
                if !main {
                    return false;
                }
                Python::attach(|py| match py.check_signals() {
                    Ok(()) => false,
                    Err(e) => {
                        pending = Some(e);
                        true
                    }
                })
            };
            let mut interrupt = Interrupt::new(&mut check, SIGNAL_CHECK_INTERVAL);
            match run_case_interruptible(&cfg, &mut interrupt) {
                Ok((out, interrupted)) => Ok((cfg, Some(out), interrupted)),
                Err(PantoError::Interrupted { .. }) => Ok((cfg, None, true)),
                Err(e) => Err(e),
            }
        });
        (result, pending)
    });
    guarded_py(py, || match result {
        Ok((cfg, Some(out), false)) => {
            let meta = meta_json(&cfg, &out, false);
            Ok((channels(py, out)?, meta))
        }
        Ok((cfg, out, _)) => {
            let err =
                pending.unwrap_or_else(|| PyKeyboardInterrupt::new_err("the run was interrupted"));
            if let Some(out) = out {
                let meta = meta_json(&cfg, &out, true);
                let partial = (channels(py, out)?, meta);
                err.value(py).setattr("_pantors_partial", partial)?;
            }
            Err(err)
        }
        Err(f) => Err(to_py(py, f)),
    })
}

/// Validates a configuration; returns it resolved (with defaults) as JSON.
#[pyfunction]
fn validate_config_json(py: Python<'_>, config_json: &str) -> PyResult<String> {
    guarded(|| {
        let cfg = CaseConfig::from_json(config_json)?;
        cfg.validate()?;
        Ok(cfg.to_json())
    })
    .map_err(|f| to_py(py, f))
}

/// The configuration schema as JSON (`panto::config::schema_json`): every field's kind,
/// default, range, unit and doc, and the limits of the rules between fields.
#[pyfunction]
fn schema_json(py: Python<'_>) -> PyResult<String> {
    guarded(panto::config::schema_json).map_err(|f| to_py(py, f))
}

/// A preset as the core parses it from its embedded TOML, as JSON.
#[pyfunction]
fn preset_json(py: Python<'_>, name: &str) -> PyResult<String> {
    guarded(|| Ok(CaseConfig::preset(name)?.to_json())).map_err(|f| to_py(py, f))
}

/// G1, G2, K and the unreduced K of a pantograph, as JSON of descending coefficients.
#[pyfunction]
fn transfer_functions(py: Python<'_>, pantograph_json: &str) -> PyResult<String> {
    guarded(|| {
        let p: panto::pantograph::PantographParams = serde_json::from_str(pantograph_json)
            .map_err(|e| PantoError::invalid("pantograph", e, "a valid [pantograph] table"))?;
        p.validate()?;
        let mut out = serde_json::Map::new();
        for (name, t) in panto::transfer::checked_transfer_functions(&p)? {
            out.insert(
                name.to_string(),
                serde_json::json!({"num": t.num, "den": t.den}),
            );
        }
        Ok(serde_json::Value::Object(out).to_string())
    })
    .map_err(|f| to_py(py, f))
}

/// Rayleigh coefficients `(alpha, beta)` giving the damping ratios `zeta1` at `f1` Hz and
/// `zeta2` at `f2` Hz (`ancf::rayleigh_coefficients`).
#[pyfunction]
fn rayleigh_coefficients(
    py: Python<'_>,
    zeta1: f64,
    f1: f64,
    zeta2: f64,
    f2: f64,
) -> PyResult<(f64, f64)> {
    guarded(|| Ok(ancf::rayleigh_coefficients(zeta1, f1, zeta2, f2)?)).map_err(|f| to_py(py, f))
}

/// The RMS values of a `[body_vibration]` table of kind `psd` as JSON (`null` for the
/// other kinds): displacement, velocity, acceleration, psd_rms, f_min, f_max, lines.
#[pyfunction]
fn body_vibration_rms_json(py: Python<'_>, body_vibration_json: &str) -> PyResult<String> {
    guarded(|| {
        let spec: panto::body_vibration::BodyVibrationSpec =
            serde_json::from_str(body_vibration_json).map_err(|e| {
                PantoError::invalid("body_vibration", e, "a valid [body_vibration] table")
            })?;
        Ok(serde_json::json!(spec.stated_rms()?).to_string())
    })
    .map_err(|f| to_py(py, f))
}

/// Raises a Rust panic inside the guarded boundary (for testing the InternalError path).
#[pyfunction]
fn _panic_for_tests(py: Python<'_>) -> PyResult<()> {
    guarded(|| -> Result<(), PantoError> {
        let v: Vec<u8> = Vec::new();
        let i = v.len() + 1;
        if i > 0 {
            std::panic::panic_any("deliberate test panic".to_string());
        }
        Ok(())
    })
    .map_err(|f| to_py(py, f))
}

/// Returns a core error of the given kind through the boundary's error mapping (for testing
/// the mapping from Python): `"internal"` (the core's typed internal error, as the contact
/// search raises it), `"wire_internal"` (the same from the wire crate), `"invalid_model"`.
#[pyfunction]
fn _core_error_for_tests(py: Python<'_>, kind: &str) -> PyResult<()> {
    let e = match kind {
        "internal" => PantoError::internal("contact element 7 of 4 missing (test)"),
        "wire_internal" => PantoError::Wire(AncfError::internal("test")),
        "invalid_model" => PantoError::Wire(AncfError::InvalidModel("test".into())),
        other => PantoError::invalid("kind", other, "internal, wire_internal or invalid_model"),
    };
    guarded(|| -> Result<(), PantoError> { Err(e) }).map_err(|f| to_py(py, f))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // Load NumPy's C API now, at import, so that converting a result never has to import it
    // (an import with a pending KeyboardInterrupt fails, and the numpy crate would panic).
    let _ = numpy::PyArray1::<f64>::zeros(m.py(), 0, false);
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(run_case_json, m)?)?;
    m.add_function(wrap_pyfunction!(validate_config_json, m)?)?;
    m.add_function(wrap_pyfunction!(schema_json, m)?)?;
    m.add_function(wrap_pyfunction!(preset_json, m)?)?;
    m.add_function(wrap_pyfunction!(transfer_functions, m)?)?;
    m.add_function(wrap_pyfunction!(rayleigh_coefficients, m)?)?;
    m.add_function(wrap_pyfunction!(body_vibration_rms_json, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_for_tests, m)?)?;
    m.add_function(wrap_pyfunction!(_core_error_for_tests, m)?)?;
    Ok(())
}
