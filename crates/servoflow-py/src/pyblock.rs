//! Blocks written in Python: a class registered with `@servoflow.block("name")` becomes a
//! [`BlockType`] of the registry that every Python-side call builds ([`registry`]).
//!
//! The class declares `inputs` and `outputs` (port name → vector length), `params` (name →
//! default; the TOML values are checked against the kind of the default by the usual parameter
//! validation, so a bad value is reported at its position in the file), an optional `feedthrough`
//! and `output(self, t, inputs)` / optional `update(self, t, inputs)`. The adapter [`PyBlock`]
//! takes the GIL for each call: parallel runs (`ablate` with several jobs) run their Rust blocks
//! in parallel but their Python calls one at a time.
//!
//! A Python exception cannot travel through [`Block::output`], which returns nothing: the adapter
//! formats it with its traceback, asks the engine to stop the run
//! ([`servoflow_core::engine::request_stop`]), keeps the exception for `RunError.__cause__`
//! ([`take_last_error`]) and makes no further Python call.

use std::cell::RefCell;
use std::sync::{Arc, Mutex};

use numpy::{PyArray1, PyArrayDyn, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};
use servoflow_core::block::{
    AnyInput, Block, Events, In, Inputs, Out, Outputs, Port, Ports, Setup, Tick,
};
use servoflow_core::params::{Bounds, ParamKind, ParamSpec, ParamValues};
use servoflow_core::{BlockType, Registry};

/// A registered Python block type: its declaration, checked once at registration.
struct Decl {
    /// Type name (leaked once per registration: the registry holds `&'static str`).
    name: &'static str,
    /// The class.
    class: Py<PyAny>,
    /// Inputs, then outputs: (name, length).
    inputs: Vec<(String, usize)>,
    outputs: Vec<(String, usize)>,
    /// `feedthrough[o][i]`: output o depends on input i within the tick.
    feedthrough: Vec<Vec<bool>>,
    /// Whether the class defines `update`.
    has_update: bool,
    /// Parameter schema (kinds from the defaults).
    params: Vec<ParamSpec>,
    /// First line of the class docstring.
    doc: &'static str,
}

static PY_BLOCKS: Mutex<Vec<Arc<Decl>>> = Mutex::new(Vec::new());

thread_local! {
    /// The exception that stopped the latest run on this thread (for `RunError.__cause__`).
    static LAST_ERROR: RefCell<Option<PyErr>> = const { RefCell::new(None) };
}

/// Takes the exception kept by the Python block that stopped the latest run on this thread.
pub fn take_last_error() -> Option<PyErr> {
    LAST_ERROR.with(|e| e.borrow_mut().take())
}

fn leak(s: &str) -> &'static str {
    Box::leak(s.to_string().into_boxed_str())
}

/// servoflow's registry plus every registered Python block type.
pub fn registry(py: Python<'_>) -> Registry {
    let mut reg = servoflow::registry();
    let decls: Vec<Arc<Decl>> = PY_BLOCKS.lock().map(|v| v.clone()).unwrap_or_default();
    let _ = py; // the GIL guards the registration list's Python objects
    for d in decls {
        let decl = Arc::clone(&d);
        reg.register(BlockType::with_schema(
            d.name,
            d.doc,
            d.params.clone(),
            move |values: &ParamValues| {
                Ok(Box::new(PyBlock::new(Arc::clone(&decl), values)) as Box<dyn Block>)
            },
        ));
    }
    reg
}

/// One declared parameter as `servoflow.block` passes it: name, default, unit, doc, and the
/// bounds `min` (≥), `gt` (>), `max` (≤), `lt` (<), `max_len` (array elements).
pub type ParamDecl<'py> = (
    String,
    Bound<'py, PyAny>,
    String,
    String,
    [Option<f64>; 4],
    Option<usize>,
);

/// The parameter kind of a default value (bool, int, float, str, list of numbers, list of lists).
fn param_spec(decl: &ParamDecl<'_>) -> PyResult<ParamSpec> {
    let (name, default, unit, doc, [min, gt, max, lt], max_len) = decl;
    let bad = |what: &str| {
        PyValueError::new_err(format!(
            "param `{name}`: the default must be a bool, an int, a float, a str, a list of numbers or a list of lists of numbers; {what}"
        ))
    };
    let (kind, value) = if let Ok(b) = default.cast::<pyo3::types::PyBool>() {
        (ParamKind::Bool, toml::Value::Boolean(b.is_true()))
    } else if let Ok(i) = default.cast::<pyo3::types::PyInt>() {
        (ParamKind::Int, toml::Value::Integer(i.extract()?))
    } else if let Ok(x) = default.extract::<f64>() {
        if !x.is_finite() {
            return Err(bad("got a non-finite float"));
        }
        (ParamKind::Float, toml::Value::Float(x))
    } else if let Ok(s) = default.cast::<PyString>() {
        (ParamKind::Str, toml::Value::String(s.to_str()?.to_string()))
    } else if let Ok(v) = default.extract::<Vec<f64>>() {
        let a = v.into_iter().map(toml::Value::Float).collect();
        (ParamKind::FloatArray(None), toml::Value::Array(a))
    } else if let Ok(m) = default.extract::<Vec<Vec<f64>>>() {
        let rows = m
            .into_iter()
            .map(|r| toml::Value::Array(r.into_iter().map(toml::Value::Float).collect()))
            .collect();
        (ParamKind::FloatMatrix, toml::Value::Array(rows))
    } else {
        let t = default.get_type().name()?.to_string();
        return Err(bad(&format!("got {t}")));
    };
    Ok(ParamSpec {
        name: leak(name),
        kind,
        default: Some(value),
        unit: leak(unit),
        doc: leak(doc),
        bounds: Bounds {
            min: *min,
            gt: *gt,
            max: *max,
            lt: *lt,
            max_len: *max_len,
        },
    })
}

/// Registers (or replaces) a Python block type. Called by `servoflow.block`, which has already
/// checked the class's declarations for their Python types.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
pub fn register_block(
    name: String,
    class: Bound<'_, PyAny>,
    inputs: Vec<(String, usize)>,
    outputs: Vec<(String, usize)>,
    params: Vec<ParamDecl<'_>>,
    feedthrough: Vec<(String, String)>,
    has_update: bool,
    doc: String,
) -> PyResult<()> {
    if servoflow::registry().get(&name).is_some() {
        return Err(PyValueError::new_err(format!(
            "block type `{name}` is a built-in servoflow block: choose another name"
        )));
    }
    let index = |ports: &[(String, usize)], p: &str, what: &str| {
        ports.iter().position(|(n, _)| n == p).ok_or_else(|| {
            PyValueError::new_err(format!(
                "block `{name}`: feedthrough names {what} `{p}`, which it does not declare"
            ))
        })
    };
    let mut ft = vec![vec![false; inputs.len()]; outputs.len()];
    for (o, i) in &feedthrough {
        ft[index(&outputs, o, "output")?][index(&inputs, i, "input")?] = true;
    }
    let specs = params
        .iter()
        .map(param_spec)
        .collect::<PyResult<Vec<_>>>()?;
    let decl = Decl {
        name: leak(&name),
        class: class.unbind(),
        inputs,
        outputs,
        feedthrough: ft,
        has_update,
        params: specs,
        doc: leak(&doc),
    };
    let mut all = PY_BLOCKS
        .lock()
        .map_err(|_| PyValueError::new_err("the block registry is poisoned"))?;
    all.retain(|d| d.name != name);
    all.push(Arc::new(decl));
    Ok(())
}

/// The Python objects of one allocated instance.
struct Live {
    output: Py<PyAny>,
    update: Option<Py<PyAny>>,
    in_names: Vec<Py<PyString>>,
    out_names: Vec<Py<PyString>>,
}

/// A Python block inside a simulation.
struct PyBlock {
    decl: Arc<Decl>,
    params: Vec<(String, toml::Value)>,
    /// The declaration of `inputs`, `outputs` and `feedthrough`, and its handles.
    ports: Ports,
    ins: Vec<In>,
    outs: Vec<Out>,
    /// Instance name (from `allocate`).
    name: String,
    live: Option<Live>,
    /// Set after the first exception: no further Python call.
    failed: bool,
}

impl PyBlock {
    fn new(decl: Arc<Decl>, values: &ParamValues) -> Self {
        let params = decl
            .params
            .iter()
            .filter_map(|p| {
                let v = values.get(p.name).cloned().or_else(|| p.default.clone())?;
                Some((p.name.to_string(), v))
            })
            .collect();
        let mut ports = Ports::new();
        let ins: Vec<In> = decl
            .inputs
            .iter()
            .map(|(n, len)| ports.input(Port::vector(n, *len, "")))
            .collect();
        let outs = decl
            .outputs
            .iter()
            .zip(&decl.feedthrough)
            .map(|((n, len), ft)| {
                let deps: Vec<&dyn AnyInput> = ins
                    .iter()
                    .zip(ft)
                    .filter(|(_, on)| **on)
                    .map(|(h, _)| h as &dyn AnyInput)
                    .collect();
                ports.output(Port::vector(n, *len, ""), &deps)
            })
            .collect();
        PyBlock {
            ports,
            ins,
            outs,
            decl,
            params,
            name: String::new(),
            live: None,
            failed: false,
        }
    }

    /// Creates the instance: params, `dt`, `seed` and `name` set as attributes, then `__init__()`.
    fn instantiate(&self, py: Python<'_>, setup: &Setup) -> PyResult<Live> {
        let class = self.decl.class.bind(py);
        let obj = class.call_method1("__new__", (class,))?;
        let np = py.import("numpy")?;
        for ((name, value), spec) in self.params.iter().zip(&self.decl.params) {
            let mut v = toml_to_py(py, value)?;
            if matches!(spec.kind, ParamKind::FloatArray(_) | ParamKind::FloatMatrix) {
                v = np.call_method1("asarray", (v, np.getattr("float64")?))?;
            }
            obj.setattr(name.as_str(), v)?;
        }
        obj.setattr("dt", setup.dt)?;
        obj.setattr("seed", setup.seed)?;
        obj.setattr("name", setup.name.as_str())?;
        obj.call_method0("__init__")?;
        let update = if self.decl.has_update {
            Some(obj.getattr("update")?.unbind())
        } else {
            None
        };
        let names = |ports: &[(String, usize)]| {
            ports
                .iter()
                .map(|(n, _)| PyString::intern(py, n).unbind())
                .collect()
        };
        Ok(Live {
            output: obj.getattr("output")?.unbind(),
            update,
            in_names: names(&self.decl.inputs),
            out_names: names(&self.decl.outputs),
        })
    }

    /// The `inputs` dict: one fresh NumPy array per port (a copy: Python may keep it).
    fn inputs_dict<'py>(
        &self,
        py: Python<'py>,
        live: &Live,
        inputs: &Inputs,
    ) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (i, n) in live.in_names.iter().enumerate() {
            d.set_item(
                n.bind(py),
                PyArray1::from_slice(py, inputs.vector(self.ins[i])),
            )?;
        }
        Ok(d)
    }

    /// Formats an exception with its traceback, stops the run and keeps the exception.
    fn fail(&mut self, py: Python<'_>, method: &str, t: f64, err: PyErr) {
        self.failed = true;
        let tb = py
            .import("traceback")
            .and_then(|m| {
                let args = (err.get_type(py), err.value(py), err.traceback(py));
                m.call_method1("format_exception", args)
            })
            .and_then(|l| l.extract::<Vec<String>>())
            .map(|l| l.concat())
            .unwrap_or_else(|_| err.to_string());
        servoflow_core::engine::request_stop(format!(
            "Python block `{}` (type `{}`) raised in {method}() at t = {t} s:\n{}",
            self.name,
            self.decl.name,
            tb.trim_end()
        ));
        LAST_ERROR.with(|e| *e.borrow_mut() = Some(err));
    }
}

fn toml_to_py<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        toml::Value::Float(x) => x.into_pyobject(py)?.into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Boolean(b) => b.into_pyobject(py)?.to_owned().into_any(),
        toml::Value::String(s) => s.into_pyobject(py)?.into_any(),
        toml::Value::Array(a) => {
            let items = a
                .iter()
                .map(|x| toml_to_py(py, x))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        other => other.to_string().into_pyobject(py)?.into_any(),
    })
}

/// Copies one returned value (NumPy array, number or sequence) into an output of length `n`.
fn write_output(value: &Bound<'_, PyAny>, dst: &mut [f64]) -> Result<(), String> {
    let n = dst.len();
    if let Ok(a) = value.cast::<PyArrayDyn<f64>>() {
        let r = a.readonly();
        if let Ok(s) = r.as_slice() {
            if s.len() == n {
                dst.copy_from_slice(s);
                return Ok(());
            }
            return Err(format!("has {} elements, the port has {n}", s.len()));
        }
    }
    if let Ok(x) = value.extract::<f64>() {
        if n == 1 {
            dst[0] = x;
            return Ok(());
        }
        return Err(format!("is a number, the port has {n} elements"));
    }
    match value.extract::<Vec<f64>>() {
        Ok(v) if v.len() == n => {
            dst.copy_from_slice(&v);
            Ok(())
        }
        Ok(v) => Err(format!("has {} elements, the port has {n}", v.len())),
        Err(_) => Err(format!(
            "must be a number, a sequence of numbers or a NumPy array, got {}",
            value
                .get_type()
                .name()
                .map(|s| s.to_string())
                .unwrap_or_default()
        )),
    }
}

impl Block for PyBlock {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        self.name = setup.name.clone();
        self.failed = false;
        let live = Python::attach(|py| {
            self.instantiate(py, setup).map_err(|e| {
                let tb = e
                    .traceback(py)
                    .and_then(|t| t.format().ok())
                    .unwrap_or_default();
                format!("Python block `{}` raised in __init__(): {tb}{e}", self.name)
            })
        })?;
        self.live = Some(live);
        Ok(())
    }
    fn output(&mut self, tick: &Tick, inputs: &Inputs, outputs: &mut Outputs, _: &mut Events) {
        if self.failed {
            return;
        }
        Python::attach(|py| {
            let Some(live) = self.live.as_ref() else {
                return;
            };
            let result = self.inputs_dict(py, live, inputs).and_then(|d| {
                let r = live.output.bind(py).call1((tick.t, d))?;
                for (o, n) in live.out_names.iter().enumerate() {
                    let v = r.get_item(n.bind(py)).map_err(|_| {
                        PyValueError::new_err(format!(
                            "output() returned no `{}` (it must return a dict with every declared output)",
                            n.bind(py)
                        ))
                    })?;
                    write_output(&v, outputs.vector(self.outs[o])).map_err(|m| {
                        PyValueError::new_err(format!("output() returned `{}` that {m}", n.bind(py)))
                    })?;
                }
                Ok(())
            });
            if let Err(e) = result {
                self.fail(py, "output", tick.t, e);
            }
        });
    }
    fn has_update(&self) -> bool {
        self.decl.has_update
    }
    fn update(&mut self, tick: &Tick, inputs: &Inputs, _: &mut Events) {
        if self.failed {
            return;
        }
        Python::attach(|py| {
            let Some(update) = self.live.as_ref().and_then(|l| l.update.as_ref()) else {
                return;
            };
            let live = self.live.as_ref().expect("checked above");
            let r = self
                .inputs_dict(py, live, inputs)
                .and_then(|d| update.bind(py).call1((tick.t, d)).map(|_| ()));
            if let Err(e) = r {
                self.fail(py, "update", tick.t, e);
            }
        });
    }
}

impl Drop for PyBlock {
    fn drop(&mut self) {
        // Release the instance under the GIL (the run may end on a worker thread).
        if let Some(live) = self.live.take() {
            Python::attach(|_py| drop(live));
        }
    }
}
