//! `preload._native`: the compiled half of the Python package `preload` (the other half, in
//! `python/preload/`, holds the `Groom` and result classes and the docstrings users read).
//!
//! Grooms cross the boundary as plain attributes of a Python object (numpy arrays, a dict of
//! primvars, strings), each copied once into Rust on the way in; arrays on the way out are moved
//! into numpy without a copy (`PyArray::from_owned_array`). Every computation runs on a worker
//! thread with the GIL released; the calling thread watches for Ctrl-C and, on it, stops the
//! run at its next settle (every backend is wrapped by [`cancellable`]). A Python settle
//! callable is one more batch backend ([`PySettle`], driven in lock-step rounds like an
//! external server).

use numpy::ndarray::Array2;
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use preload_groom::{CurveGroup, GenerateParams, Groom, Style, UpAxis};
use preload_optimizer::{Method, Progress};
use preload_pipeline::{Backend, Config, PipelineError, PreloadOverrides, SimContext};
use preload_settle::{
    BatchEntry, BatchSettle, Checked, Pins, ProblemCheck, Settle, SettleError, SettleStatus,
    StrandProblem, StrandReport, StrandSettled, StrandState,
};
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString, PyTuple};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, PoisonError};
use std::time::Duration;

create_exception!(
    _native,
    PreloadError,
    PyException,
    "Base class of every error preload raises."
);
create_exception!(
    _native,
    InputError,
    PreloadError,
    "Bad input or usage: a groom, setting or argument preload cannot use (the CLI's exit 2)."
);
create_exception!(
    _native,
    NumericalError,
    PreloadError,
    "A run that could not finish: a settle backend or callable that failed during the job, or \
     (with strict=True) strands that did not converge (the CLI's exit 1)."
);

fn input_error(err: &(dyn std::error::Error + 'static)) -> PyErr {
    InputError::new_err(preload_pipeline::error_text(err))
}

fn pipeline_error(err: &PipelineError) -> PyErr {
    if err.is_backend_fault() {
        NumericalError::new_err(preload_pipeline::error_text(err))
    } else {
        input_error(err)
    }
}

// ---------------------------------------------------------------------------------------------
// Grooms across the boundary.

fn points_array<'py>(py: Python<'py>, points: Vec<[f64; 3]>) -> Bound<'py, PyArray2<f64>> {
    let n = points.len();
    let flat: Vec<f64> = points.into_iter().flatten().collect();
    // The shape matches the length by construction.
    let array = Array2::from_shape_vec((n, 3), flat).unwrap_or_else(|_| Array2::zeros((0, 3)));
    PyArray2::from_owned_array(py, array)
}

fn points_of(value: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<[f64; 3]>> {
    let array: PyReadonlyArray2<'_, f64> = value.extract().map_err(|_| {
        InputError::new_err(format!("{what} must be an N×3 numpy array of float64"))
    })?;
    let view = array.as_array();
    if view.ncols() != 3 {
        return Err(InputError::new_err(format!(
            "{what} must have 3 columns, it has {}",
            view.ncols()
        )));
    }
    Ok(view
        .rows()
        .into_iter()
        .map(|r| [r[0], r[1], r[2]])
        .collect())
}

fn floats_of(value: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    let array: PyReadonlyArray1<'_, f64> = value
        .extract()
        .map_err(|_| InputError::new_err(format!("{what} must be a 1-D numpy array of float64")))?;
    Ok(array.as_array().to_vec())
}

fn optional<'py>(object: &Bound<'py, PyAny>, name: &str) -> PyResult<Option<Bound<'py, PyAny>>> {
    let value = object.getattr(name)?;
    Ok((!value.is_none()).then_some(value))
}

/// The Rust groom of a Python `Groom` (its attributes, checked by `Groom::validate`).
fn groom_of(object: &Bound<'_, PyAny>) -> PyResult<Groom> {
    let counts: PyReadonlyArray1<'_, i64> = object
        .getattr("curve_vertex_counts")?
        .extract()
        .map_err(|_| InputError::new_err("curve_vertex_counts must be a 1-D array of int64"))?;
    let curve_vertex_counts = counts
        .as_array()
        .iter()
        .map(|&c| {
            usize::try_from(c).map_err(|_| {
                InputError::new_err(format!("curve_vertex_counts holds the negative count {c}"))
            })
        })
        .collect::<PyResult<Vec<usize>>>()?;
    let points = points_of(&object.getattr("points")?, "points")?;
    let mut groom = Groom::from_curves(curve_vertex_counts, points);
    if let Some(w) = optional(object, "widths")? {
        groom.widths = Some(floats_of(&w, "widths")?);
    }
    if let Some(r) = optional(object, "rest_points")? {
        groom.rest_points = Some(points_of(&r, "rest_points")?);
    }
    if let Some(p) = optional(object, "pinned")? {
        let flags: PyReadonlyArray1<'_, bool> = p
            .extract()
            .map_err(|_| InputError::new_err("pinned must be a 1-D numpy array of bool"))?;
        groom.pinned = Some(flags.as_array().to_vec());
    }
    let primvars = object.getattr("primvars")?;
    let primvars = primvars
        .cast::<PyDict>()
        .map_err(|_| InputError::new_err("primvars must be a dict of name: 1-D float64 array"))?;
    let mut named = BTreeMap::new();
    for (name, values) in primvars.iter() {
        let name: String = name
            .extract()
            .map_err(|_| InputError::new_err("primvar names must be strings"))?;
        let values = floats_of(&values, &format!("primvar `{name}`"))?;
        named.insert(name, values);
    }
    groom.primvars = named;
    let up: String = object.getattr("up_axis")?.extract()?;
    groom.up_axis = match up.as_str() {
        "Y" | "y" => UpAxis::Y,
        "Z" | "z" => UpAxis::Z,
        other => {
            return Err(InputError::new_err(format!(
                "up_axis must be \"Y\" or \"Z\", got {other:?}"
            )));
        }
    };
    groom.units_per_meter = object.getattr("units_per_meter")?.extract()?;
    let groups: Vec<(String, usize)> = object
        .getattr("groups")?
        .extract()
        .map_err(|_| InputError::new_err("groups must be a list of (name, curve count) pairs"))?;
    groom.groups = groups
        .into_iter()
        .map(|(name, curves)| CurveGroup { name, curves })
        .collect();
    groom.validate().map_err(|e| input_error(&e))?;
    Ok(groom)
}

/// The attributes of a Python `Groom`, as a dict (`preload.Groom._from_native` builds one).
fn groom_dict<'py>(py: Python<'py>, groom: Groom) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let counts: Vec<i64> = groom
        .curve_vertex_counts
        .iter()
        .map(|&c| c as i64)
        .collect();
    d.set_item("curve_vertex_counts", PyArray1::from_vec(py, counts))?;
    d.set_item("points", points_array(py, groom.points))?;
    d.set_item("widths", groom.widths.map(|w| PyArray1::from_vec(py, w)))?;
    d.set_item(
        "rest_points",
        groom.rest_points.map(|r| points_array(py, r)),
    )?;
    d.set_item("pinned", groom.pinned.map(|p| PyArray1::from_vec(py, p)))?;
    let primvars = PyDict::new(py);
    for (name, values) in groom.primvars {
        primvars.set_item(name, PyArray1::from_vec(py, values))?;
    }
    d.set_item("primvars", primvars)?;
    d.set_item(
        "up_axis",
        match groom.up_axis {
            UpAxis::Y => "Y",
            UpAxis::Z => "Z",
        },
    )?;
    d.set_item("units_per_meter", groom.units_per_meter)?;
    let groups: Vec<(String, usize)> = groom
        .groups
        .into_iter()
        .map(|g| (g.name, g.curves))
        .collect();
    d.set_item("groups", groups)?;
    Ok(d)
}

/// Read a groom file (any format the CLI reads); `drop_degenerate` as `--drop-degenerate`.
#[pyfunction]
#[pyo3(signature = (path, drop_degenerate = false))]
fn read<'py>(
    py: Python<'py>,
    path: std::path::PathBuf,
    drop_degenerate: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let options = preload_groom::ReadOptions {
        drop_degenerate,
        ..Default::default()
    };
    let (groom, _) = py
        .detach(|| preload_groom::read_with(&path, &options))
        .map_err(|e| input_error(&e))?;
    groom_dict(py, groom)
}

/// Write a groom (format by extension), atomically; returns what the format cannot store (the
/// CLI's `convert` warnings), for the caller to warn about.
#[pyfunction]
fn write(
    py: Python<'_>,
    groom: &Bound<'_, PyAny>,
    path: std::path::PathBuf,
) -> PyResult<Vec<String>> {
    let groom = groom_of(groom)?;
    preload_groom::check_output_path(&path).map_err(|e| input_error(&e))?;
    let format = preload_groom::Format::from_path(&path).map_err(|e| input_error(&e))?;
    let lost = preload_groom::unstorable_data(format, &groom);
    py.detach(|| preload_groom::write(&groom, &path))
        .map_err(|e| input_error(&e))?;
    Ok(lost
        .into_iter()
        .map(|l| format!("{} cannot store {l}", path.display()))
        .collect())
}

/// Generate a synthetic groom, as `preload generate`.
#[pyfunction]
#[pyo3(signature = (style = "wavy", strands = None, points = None, length = None, seed = 0, units_per_meter = 1.0))]
fn generate<'py>(
    py: Python<'py>,
    style: &str,
    strands: Option<usize>,
    points: Option<usize>,
    length: Option<f64>,
    seed: u64,
    units_per_meter: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let style: Style = match style {
        "straight" => Style::Straight,
        "wavy" => Style::Wavy,
        "curly" => Style::Curly,
        "draped" => Style::Draped,
        "cantilever" => Style::Cantilever,
        "column" => Style::Column,
        other => {
            return Err(InputError::new_err(format!(
                "style must be straight, wavy, curly, draped, cantilever or column, got {other:?}"
            )));
        }
    };
    let defaults = GenerateParams::for_style(style);
    let params = GenerateParams {
        strands: strands.unwrap_or(defaults.strands),
        points: points.unwrap_or(defaults.points),
        length: length.unwrap_or(defaults.length),
        seed,
        ..defaults
    };
    params.validate().map_err(|e| input_error(&e))?;
    let mut groom = preload_groom::generate(&params).map_err(|e| input_error(&e))?;
    if !(units_per_meter.is_finite() && units_per_meter > 0.0) {
        return Err(InputError::new_err(format!(
            "units_per_meter must be finite and positive, got {units_per_meter}"
        )));
    }
    if units_per_meter != 1.0 {
        let scale = |p: &mut [f64; 3]| p.iter_mut().for_each(|c| *c *= units_per_meter);
        groom.points.iter_mut().for_each(scale);
        if let Some(w) = &mut groom.widths {
            w.iter_mut().for_each(|v| *v *= units_per_meter);
        }
        groom.units_per_meter = units_per_meter;
    }
    groom_dict(py, groom)
}

// ---------------------------------------------------------------------------------------------
// Backends: cancellable, and a Python callable as the box.

/// A backend whose settles fail (an error, so the run stops) once `cancel` is set: how Ctrl-C
/// ends a run at its next settle.
fn cancellable<'c>(
    inner: &'c dyn Settle,
    cancel: &'c AtomicBool,
) -> Checked<&'c dyn Settle, impl ProblemCheck + 'c> {
    Checked {
        inner,
        check: move |_: &StrandProblem<'_>| {
            if cancel.load(Ordering::Relaxed) {
                Err(SettleError::Backend(INTERRUPTED.into()))
            } else {
                Ok(())
            }
        },
    }
}

const INTERRUPTED: &str = "interrupted";

/// A Python callable as the closed box: called with a list of problems (one dict per strand,
/// the fields of the settle protocol with numpy arrays), it returns one dict per strand
/// (`positions`, optional `state`, `status`, optional `report`).
struct PySettle {
    callable: Py<PyAny>,
    name: String,
    /// The first exception the callable raised (or its contract broken), re-raised at the end.
    error: Mutex<Option<PyErr>>,
}

impl PySettle {
    fn fail(&self, err: PyErr) -> SettleError {
        let text = Python::attach(|py| err.value(py).to_string());
        let mut slot = self.error.lock().unwrap_or_else(PoisonError::into_inner);
        if slot.is_none() {
            *slot = Some(err);
        }
        SettleError::Backend(format!("the settle callable failed: {text}"))
    }

    fn problem_dict<'py>(py: Python<'py>, entry: &BatchEntry<'_>) -> PyResult<Bound<'py, PyDict>> {
        let p = &entry.problem;
        let d = PyDict::new(py);
        d.set_item("id", p.strand)?;
        d.set_item("rest", points_array(py, p.rest.to_vec()))?;
        d.set_item("units_per_meter", p.units_per_meter)?;
        let clamp = PyDict::new(py);
        clamp.set_item("root", PyArray1::from_vec(py, p.clamp.root.to_vec()))?;
        clamp.set_item("tangent", PyArray1::from_vec(py, p.clamp.tangent.to_vec()))?;
        d.set_item("clamp", clamp)?;
        let pins = PyList::empty(py);
        for pin in p.pins {
            let item = PyDict::new(py);
            item.set_item("vertex", pin.vertex)?;
            item.set_item("position", PyArray1::from_vec(py, pin.position.to_vec()))?;
            pins.append(item)?;
        }
        d.set_item("pins", pins)?;
        let load = PyDict::new(py);
        load.set_item("gravity", PyArray1::from_vec(py, p.load.gravity.to_vec()))?;
        load.set_item("factor", p.load.factor)?;
        d.set_item("load", load)?;
        d.set_item("radii", p.radii.map(|r| PyArray1::from_vec(py, r.to_vec())))?;
        match entry.warm {
            Some(w) => {
                let warm = PyDict::new(py);
                warm.set_item("positions", points_array(py, w.positions.clone()))?;
                warm.set_item("state", PyArray1::from_vec(py, w.internal.clone()))?;
                d.set_item("warm", warm)?;
            }
            None => d.set_item("warm", py.None())?,
        }
        Ok(d)
    }

    fn answer(
        py: Python<'_>,
        numpy: &Bound<'_, PyModule>,
        entry: &BatchEntry<'_>,
        answer: &Bound<'_, PyAny>,
    ) -> PyResult<StrandSettled> {
        let strand = entry.problem.strand;
        let bad =
            |what: String| InputError::new_err(format!("settle callable, strand {strand}: {what}"));
        let answer = answer
            .cast::<PyDict>()
            .map_err(|_| bad("an answer must be a dict".into()))?;
        let get = |key: &str| -> PyResult<Option<Bound<'_, PyAny>>> {
            Ok(answer.get_item(key)?.filter(|v| !v.is_none()))
        };
        let label: String = get("status")?
            .ok_or_else(|| bad("the answer has no `status`".into()))?
            .extract()
            .map_err(|_| bad("`status` must be a string".into()))?;
        let status = preload_external::protocol::status_of_label(&label).ok_or_else(|| {
            bad(format!(
                "unknown status `{label}` (known: converged, iteration_cap, line_search_stalled, \
                 factorization_failed, non_finite, unstable)"
            ))
        })?;
        // Real numbers only (a complex or text array is refused, not cut or parsed).
        fn as_f64<'py>(
            py: Python<'py>,
            numpy: &Bound<'py, PyModule>,
            v: Bound<'py, PyAny>,
            what: &str,
            strand: usize,
        ) -> PyResult<Bound<'py, PyAny>> {
            let bad =
                |m: String| InputError::new_err(format!("settle callable, strand {strand}: {m}"));
            let array = numpy.call_method1("asarray", (v,)).map_err(|e| {
                bad(format!(
                    "`{what}` is not an array of numbers: {}",
                    e.value(py)
                ))
            })?;
            let kind: String = array.getattr("dtype")?.getattr("kind")?.extract()?;
            if !matches!(kind.as_str(), "f" | "i" | "u") {
                return Err(bad(format!(
                    "`{what}` must hold real numbers, it has numpy dtype kind `{kind}`"
                )));
            }
            array.call_method1("astype", ("float64",))
        }
        let positions =
            get("positions")?.ok_or_else(|| bad("the answer has no `positions`".into()))?;
        let positions = points_of(
            &as_f64(py, numpy, positions, "positions", strand)?,
            "positions",
        )
        .map_err(|e| bad(e.value(py).to_string()))?;
        let vertices = entry.problem.rest.len();
        if positions.len() != vertices {
            return Err(bad(format!(
                "{} positions for a strand of {vertices} vertices",
                positions.len()
            )));
        }
        let internal = match get("state")? {
            Some(s) => floats_of(
                &as_f64(py, numpy, s, "state", strand)?.call_method0("ravel")?,
                "state",
            )
            .map_err(|e| bad(e.value(py).to_string()))?,
            None => Vec::new(),
        };
        if internal.len() > preload_external::STATE_PER_VERTEX * vertices {
            return Err(bad(format!(
                "a state of {} numbers, more than {} per vertex",
                internal.len(),
                preload_external::STATE_PER_VERTEX
            )));
        }
        if status != SettleStatus::NonFinite
            && !(positions.iter().flatten().chain(&internal)).all(|v| v.is_finite())
        {
            return Err(bad(
                "a non-finite number with a status other than `non_finite`".into(),
            ));
        }
        let mut report = StrandReport {
            status,
            residual: f64::NAN,
            ..Default::default()
        };
        if let Some(r) = get("report")? {
            let r = r
                .cast::<PyDict>()
                .map_err(|_| bad("`report` must be a dict".into()))?;
            let count = |key: &str| -> PyResult<u32> {
                match r.get_item(key)? {
                    Some(v) if !v.is_none() => v
                        .extract()
                        .map_err(|_| bad(format!("report `{key}` must be a count"))),
                    _ => Ok(0),
                }
            };
            report.solver_iterations = count("solver_iterations")?;
            report.factorizations = count("factorizations")?;
            report.line_search_steps = count("line_search_steps")?;
            report.regularizations = count("regularizations")?;
            report.saddle_escapes = count("saddle_escapes")?;
            if let Some(v) = r.get_item("residual")?.filter(|v| !v.is_none()) {
                report.residual = v
                    .extract()
                    .map_err(|_| bad("report `residual` must be a number".into()))?;
            }
        }
        Ok(StrandSettled {
            state: StrandState {
                positions,
                internal,
            },
            report,
        })
    }
}

impl BatchSettle for PySettle {
    fn name(&self) -> String {
        format!("python/{}", self.name)
    }

    fn settle_batch(&self, batch: &[BatchEntry<'_>]) -> Vec<Result<StrandSettled, SettleError>> {
        if self
            .error
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .is_some()
        {
            return vec![
                Err(SettleError::Backend("the settle callable failed".into()));
                batch.len()
            ];
        }
        let outcome: PyResult<Vec<StrandSettled>> = Python::attach(|py| {
            let problems = PyList::empty(py);
            for entry in batch {
                problems.append(Self::problem_dict(py, entry)?)?;
            }
            let answers = self.callable.call1(py, (problems,))?;
            let answers = answers.bind(py);
            let numpy = py.import("numpy")?;
            if !(answers.is_instance_of::<PyList>() || answers.is_instance_of::<PyTuple>()) {
                return Err(InputError::new_err(
                    "the settle callable must return a list (one dict per strand)",
                ));
            }
            let n = answers.len()?;
            if n != batch.len() {
                return Err(InputError::new_err(format!(
                    "the settle callable returned {n} answers for {} strands",
                    batch.len()
                )));
            }
            batch
                .iter()
                .enumerate()
                .map(|(i, entry)| Self::answer(py, &numpy, entry, &answers.get_item(i)?))
                .collect()
        });
        match outcome {
            Ok(settled) => settled.into_iter().map(Ok).collect(),
            Err(err) => vec![Err(self.fail(err)); batch.len()],
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Running a job: GIL released, Ctrl-C watched.

/// Run `job` on a worker thread with the GIL released; every 20 ms the calling thread checks
/// for signals (Ctrl-C raises KeyboardInterrupt there) and calls `tick` (which delivers the
/// progress events on this thread). On a signal, or an error of `tick`, it sets `cancel`, ends
/// any settle server this process runs (a job waiting on one would wait out its timeout),
/// waits for the job to stop at its next settle, and returns that exception.
fn interruptible<T: Send>(
    py: Python<'_>,
    cancel: &AtomicBool,
    tick: &mut dyn FnMut(Python<'_>) -> PyResult<()>,
    job: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    std::thread::scope(|scope| {
        let handle = scope.spawn(job);
        let mut stopped: Option<PyErr> = None;
        let stop = |err: PyErr, stopped: &mut Option<PyErr>| {
            if stopped.is_none() {
                cancel.store(true, Ordering::Relaxed);
                preload_external::end_all_servers();
                *stopped = Some(err);
            }
        };
        while !handle.is_finished() {
            py.detach(|| std::thread::sleep(Duration::from_millis(20)));
            if let Err(signal) = py.check_signals() {
                stop(signal, &mut stopped);
            }
            if stopped.is_none()
                && let Err(e) = tick(py)
            {
                stop(e, &mut stopped);
            }
        }
        let result = py.detach(|| handle.join());
        if stopped.is_none()
            && let Err(e) = tick(py)
        {
            stopped = Some(e);
        }
        if let Some(err) = stopped {
            return Err(err);
        }
        result.map_err(|_| PreloadError::new_err("internal error: the run panicked"))
    })
}

/// No progress to deliver.
fn no_tick(_: Python<'_>) -> PyResult<()> {
    Ok(())
}

/// The job's setting: configuration, backend, context.
struct Job {
    ctx: SimContext,
    groom: Groom,
    python: Option<std::sync::Arc<PySettle>>,
}

fn job(
    py: Python<'_>,
    groom: &Bound<'_, PyAny>,
    overrides: Vec<String>,
    settle: Option<&Bound<'_, PyAny>>,
    colliders: Option<std::path::PathBuf>,
) -> PyResult<Job> {
    let mut groom = groom_of(groom)?;
    // The same precedence as the command line's: configuration, then the call's choices.
    let mut choices = preload_pipeline::Choices {
        overrides: &overrides,
        colliders: colliders.is_some(),
        ..Default::default()
    };
    // A name chooses a backend; a callable is the backend.
    let callable = match settle {
        Some(s) if s.is_instance_of::<PyString>() => {
            let name: String = s.extract()?;
            choices.backend = Some(match name.as_str() {
                "newton" => preload_pipeline::BackendKind::Newton,
                "qp" => preload_pipeline::BackendKind::Qp,
                other => {
                    return Err(InputError::new_err(format!(
                        "settle must be \"newton\", \"qp\" or a callable, got {other:?} (an \
                         external server: config={{\"settle.backend\": \"external\", \
                         \"settle.command\": ...}})"
                    )));
                }
            });
            None
        }
        Some(callable) => {
            if !callable.is_callable() {
                return Err(InputError::new_err(
                    "settle must be \"newton\", \"qp\" or a callable",
                ));
            }
            if colliders.is_some() {
                return Err(InputError::new_err(
                    "colliders are for the qp backend; a settle callable handles its own",
                ));
            }
            Some(callable)
        }
        None => None,
    };
    let config = choices.config().map_err(|e| input_error(&e))?;
    let mut python = None;
    let ctx = match callable {
        Some(callable) => {
            let name = callable
                .getattr("__name__")
                .and_then(|n| n.extract::<String>())
                .unwrap_or_else(|_| "callable".into());
            let backend = std::sync::Arc::new(PySettle {
                callable: callable.clone().unbind(),
                name,
                error: Mutex::new(None),
            });
            python = Some(std::sync::Arc::clone(&backend));
            let boxed: Backend = Box::new(backend);
            SimContext::with_backend(config, boxed, &mut groom)
        }
        None => start_context(py, config, colliders.as_deref(), &mut groom)?,
    };
    Ok(Job { ctx, groom, python })
}

/// [`SimContext::new`], interruptible (it may start an external server and wait for its
/// handshake).
fn start_context(
    py: Python<'_>,
    config: Config,
    colliders: Option<&std::path::Path>,
    groom: &mut Groom,
) -> PyResult<SimContext> {
    let cancel = AtomicBool::new(false);
    interruptible(py, &cancel, &mut no_tick, || {
        SimContext::new(config, colliders, groom)
    })?
    .map_err(|e| pipeline_error(&e))
}

impl Job {
    /// The callable's own exception, when it raised one, else `err` mapped.
    fn error(&self, err: &PipelineError) -> PyErr {
        if let Some(p) = &self.python
            && let Some(e) = p
                .error
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .take()
        {
            return e;
        }
        pipeline_error(err)
    }
}

fn progress_dict<'py>(py: Python<'py>, p: &Progress) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("method", p.method.label())?;
    d.set_item("step", p.step)?;
    d.set_item("steps", p.steps)?;
    d.set_item("strands_done", p.strands_done)?;
    d.set_item("strands", p.strands)?;
    d.set_item("settles", p.settles)?;
    d.set_item("finished", p.finished)?;
    Ok(d)
}

fn json_to_py<'py>(py: Python<'py>, value: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value)
        .map_err(|e| PreloadError::new_err(format!("cannot encode a report: {e}")))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// Preload a groom: the compiled half of `preload.run`.
#[pyfunction]
#[pyo3(signature = (groom, method = None, overrides = Vec::new(), map = None, settle = None, progress = None, colliders = None))]
#[allow(clippy::too_many_arguments)]
fn run<'py>(
    py: Python<'py>,
    groom: &Bound<'py, PyAny>,
    method: Option<&str>,
    overrides: Vec<String>,
    map: Option<String>,
    settle: Option<&Bound<'py, PyAny>>,
    progress: Option<&Bound<'py, PyAny>>,
    colliders: Option<std::path::PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let job = job(py, groom, overrides, settle, colliders)?;
    let method = method
        .map(|m| {
            m.parse::<Method>().map_err(|_| {
                InputError::new_err(format!("method must be \"fast\" or \"paper\", got {m:?}"))
            })
        })
        .transpose()?;
    let settings = job
        .ctx
        .config
        .preload_settings(&PreloadOverrides {
            method,
            ..Default::default()
        })
        .map_err(|e| pipeline_error(&e))?;
    // Progress events are queued by the worker threads and delivered here, on the calling
    // thread: a callback never runs on the compute pool (a callback that starts another run
    // would wait there for the threads it occupies), and its exception stops the run.
    let (events_tx, events) = std::sync::mpsc::channel::<Progress>();
    let events_tx = Mutex::new(events_tx);
    let wants_progress = progress.is_some();
    let tell = |p: &Progress| {
        if wants_progress {
            let _ = events_tx
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .send(*p);
        }
    };
    let mut deliver = |py: Python<'_>| -> PyResult<()> {
        if let Some(callback) = progress {
            while let Ok(event) = events.try_recv() {
                callback.call1((progress_dict(py, &event)?,))?;
            }
        }
        Ok(())
    };
    let cancel = AtomicBool::new(false);
    let backend = cancellable(job.ctx.backend.as_ref(), &cancel);
    let map_name = map.clone();
    let outcome = interruptible(py, &cancel, &mut deliver, || -> Result<_, PipelineError> {
        let map_values = match &map_name {
            Some(name) => Some(preload_pipeline::primvar(&job.groom, name)?),
            None => None,
        };
        let physical = job.ctx.physical_view(&job.groom);
        Ok(preload_optimizer::preload(
            &physical,
            &backend,
            job.ctx.load,
            &settings,
            map_values,
            &tell,
        )?)
    })?;
    let result = outcome.map_err(|e| job.error(&e))?;
    let d = PyDict::new(py);
    let out = result.to_groom(&job.groom);
    d.set_item("groom", groom_dict(py, out)?)?;
    d.set_item("rest_points", points_array(py, result.rest_points.clone()))?;
    d.set_item("pinned", PyArray1::from_vec(py, result.pinned.clone()))?;
    d.set_item(
        "compensation",
        PyArray1::from_vec(py, result.compensation.clone()),
    )?;
    let report = json_to_py(py, &result.report)?;
    let report = report.cast::<PyDict>()?;
    report.set_item("map", map)?;
    report.set_item("config", json_to_py(py, &job.ctx.config)?)?;
    d.set_item("report", report)?;
    d.set_item("failed", result.any_failed())?;
    Ok(d)
}

/// Verify a preloaded groom: the compiled half of `preload.verify`.
#[pyfunction]
#[pyo3(signature = (groom, overrides = Vec::new(), settle = None, tolerance = 1e-5, from_rest = false, hold_map = false, colliders = None))]
#[allow(clippy::too_many_arguments)]
fn verify<'py>(
    py: Python<'py>,
    groom: &Bound<'py, PyAny>,
    overrides: Vec<String>,
    settle: Option<&Bound<'py, PyAny>>,
    tolerance: f64,
    from_rest: bool,
    hold_map: bool,
    colliders: Option<std::path::PathBuf>,
) -> PyResult<Bound<'py, PyAny>> {
    if !(tolerance > 0.0 && tolerance < 1.0) {
        return Err(InputError::new_err(format!(
            "tolerance must be in (0, 1), got {tolerance}"
        )));
    }
    let job = job(py, groom, overrides, settle, colliders)?;
    let settings = preload_optimizer::VerifySettings {
        tolerance,
        start: if from_rest {
            preload_optimizer::VerifyStart::Rest
        } else {
            preload_optimizer::VerifyStart::Groom
        },
        hold_map,
    };
    let cancel = AtomicBool::new(false);
    let backend = cancellable(job.ctx.backend.as_ref(), &cancel);
    let outcome = interruptible(py, &cancel, &mut no_tick, || -> Result<_, PipelineError> {
        let physical = job.ctx.physical_view(&job.groom);
        Ok(preload_optimizer::verify_with(
            &physical,
            &backend,
            job.ctx.load,
            &settings,
        )?)
    })?;
    let report = outcome.map_err(|e| job.error(&e))?;
    json_to_py(py, &report)
}

/// Settle a groom from its rest shape: the compiled half of `preload.settle`.
#[pyfunction]
#[pyo3(signature = (groom, overrides = Vec::new(), settle = None, colliders = None))]
fn settle<'py>(
    py: Python<'py>,
    groom: &Bound<'py, PyAny>,
    overrides: Vec<String>,
    settle: Option<&Bound<'py, PyAny>>,
    colliders: Option<std::path::PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let job = job(py, groom, overrides, settle, colliders)?;
    let cancel = AtomicBool::new(false);
    let backend = cancellable(job.ctx.backend.as_ref(), &cancel);
    let pins = Pins::from_groom_flags(&job.groom);
    let outcome = interruptible(py, &cancel, &mut no_tick, || {
        backend.settle(
            &job.ctx.physical_view(&job.groom),
            &job.ctx.load,
            &pins,
            None,
        )
    })?;
    let settled = outcome.map_err(|e| job.error(&PipelineError::Settle(e)))?;
    let d = PyDict::new(py);
    let mut out = job.groom.clone();
    out.rest_points = Some(job.groom.rest_or_points().to_vec());
    out.points = settled.positions();
    d.set_item("points", points_array(py, out.points.clone()))?;
    d.set_item("groom", groom_dict(py, out)?)?;
    let strands = PyList::empty(py);
    for s in &settled.strands {
        strands.append(json_to_py(py, &s.report)?)?;
    }
    let report = PyDict::new(py);
    report.set_item("backend", backend.name())?;
    report.set_item("totals", json_to_py(py, &settled.totals())?)?;
    report.set_item("strands", strands)?;
    d.set_item("report", report)?;
    Ok(d)
}

/// The module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("PreloadError", py.get_type::<PreloadError>())?;
    m.add("InputError", py.get_type::<InputError>())?;
    m.add("NumericalError", py.get_type::<NumericalError>())?;
    m.add_function(wrap_pyfunction!(read, m)?)?;
    m.add_function(wrap_pyfunction!(write, m)?)?;
    m.add_function(wrap_pyfunction!(generate, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(verify, m)?)?;
    m.add_function(wrap_pyfunction!(settle, m)?)?;
    Ok(())
}
