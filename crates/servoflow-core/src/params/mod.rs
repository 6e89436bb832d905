//! Block parameter schemas: each parameter's name, type, default, unit and doc line. The schema is
//! the single source of truth: `servoflow blocks` prints it, validation checks against it, and its
//! defaults fill what a pipeline omits before the block's serde struct is deserialized.

use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::doc::{Node, Value};

mod macros;
mod types;

pub use types::{FloatOrArray, ParamType, Params};

/// The type of a block parameter.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ParamKind {
    /// A number (an integer is accepted).
    Float,
    /// An integer.
    Int,
    /// A non-negative integer.
    UInt,
    /// true or false.
    Bool,
    /// Free text.
    Str,
    /// One of a fixed set of strings.
    Choice(Vec<&'static str>),
    /// An array of numbers, of exactly this length when `Some`.
    FloatArray(Option<usize>),
    /// A number or an array of numbers.
    FloatOrArray,
    /// An array of arrays of numbers (e.g. waypoints).
    FloatMatrix,
}

impl ParamKind {
    /// Human-readable type name (as `servoflow blocks` prints it).
    pub fn describe(&self) -> String {
        match self {
            ParamKind::Float => "float".into(),
            ParamKind::Int => "integer".into(),
            ParamKind::UInt => "unsigned integer".into(),
            ParamKind::Bool => "bool".into(),
            ParamKind::Str => "string".into(),
            ParamKind::Choice(c) => format!(
                "one of {}",
                c.iter()
                    .map(|s| format!("\"{s}\""))
                    .collect::<Vec<_>>()
                    .join(" | ")
            ),
            ParamKind::FloatArray(Some(n)) => format!("array of {n} floats"),
            ParamKind::FloatArray(None) => "array of floats".into(),
            ParamKind::FloatOrArray => "float or array of floats".into(),
            ParamKind::FloatMatrix => "array of arrays of floats".into(),
        }
    }

    /// Checks a value against this type; returns what is wrong.
    pub fn check(&self, v: &Node) -> Result<(), String> {
        let is_num = |n: &Node| matches!(n.value, Value::Float(_) | Value::Int(_));
        let ok = match (self, &v.value) {
            (ParamKind::Float, _) => is_num(v),
            (ParamKind::Int, Value::Int(_)) => true,
            (ParamKind::UInt, Value::Int(i)) => {
                if *i < 0 {
                    return Err(format!("must be ≥ 0, got {i}"));
                }
                true
            }
            (ParamKind::Bool, Value::Bool(_)) => true,
            (ParamKind::Str, Value::Str(_)) => true,
            (ParamKind::Choice(c), Value::Str(s)) => {
                if !c.contains(&s.as_str()) {
                    return Err(format!(
                        "\"{s}\" is not allowed{}",
                        crate::diag::hint(s, c.iter().copied())
                    ));
                }
                true
            }
            (ParamKind::FloatArray(n), Value::Array(a)) => {
                if let Some(bad) = a.iter().find(|x| !is_num(x)) {
                    return Err(format!(
                        "array elements must be numbers, found {}",
                        bad.a_type_name()
                    ));
                }
                if let Some(n) = n {
                    if a.len() != *n {
                        return Err(format!("must have exactly {n} elements, got {}", a.len()));
                    }
                }
                true
            }
            (ParamKind::FloatOrArray, Value::Array(a)) => {
                if a.is_empty() {
                    return Err("must not be an empty array".into());
                }
                if let Some(bad) = a.iter().find(|x| !is_num(x)) {
                    return Err(format!(
                        "array elements must be numbers, found {}",
                        bad.a_type_name()
                    ));
                }
                true
            }
            (ParamKind::FloatOrArray, _) => is_num(v),
            (ParamKind::FloatMatrix, Value::Array(a)) => a.iter().all(|row| {
                row.as_array()
                    .map(|r| r.iter().all(is_num))
                    .unwrap_or(false)
            }),
            _ => false,
        };
        if ok {
            Ok(())
        } else {
            Err(format!(
                "expected {}, found {}",
                self.describe(),
                v.a_type_name()
            ))
        }
    }
}

/// Numeric bounds and a length limit of a parameter, checked during validation so that a value
/// out of range is reported at its own position. Array values are checked element by element.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Bounds {
    /// Smallest allowed value (inclusive).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    /// Values must be strictly greater than this.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gt: Option<f64>,
    /// Largest allowed value (inclusive).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
    /// Values must be strictly less than this.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lt: Option<f64>,
    /// Most elements an array (or rows a matrix) may hold: bounds the memory a value can ask for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_len: Option<usize>,
}

impl Bounds {
    /// Whether no bound is set.
    pub fn is_empty(&self) -> bool {
        *self == Bounds::default()
    }
    /// The bounds as text, e.g. `> 0, ≤ 10000` ("" when there are none).
    pub fn describe(&self) -> String {
        let mut parts = Vec::new();
        if let Some(v) = self.gt {
            parts.push(format!("> {v}"));
        }
        if let Some(v) = self.min {
            parts.push(format!("≥ {v}"));
        }
        if let Some(v) = self.lt {
            parts.push(format!("< {v}"));
        }
        if let Some(v) = self.max {
            parts.push(format!("≤ {v}"));
        }
        if let Some(n) = self.max_len {
            parts.push(format!("at most {n} elements"));
        }
        parts.join(", ")
    }
    /// Checks one number; returns what is wrong.
    pub fn check_number(&self, x: f64) -> Result<(), String> {
        let bad = |rule: String| Err(format!("must be {rule}, got {x}"));
        if let Some(v) = self.gt {
            if !(x > v) {
                return bad(format!("> {v}"));
            }
        }
        if let Some(v) = self.min {
            if !(x >= v) {
                return bad(format!("≥ {v}"));
            }
        }
        if let Some(v) = self.lt {
            if !(x < v) {
                return bad(format!("< {v}"));
            }
        }
        if let Some(v) = self.max {
            if !(x <= v) {
                return bad(format!("≤ {v}"));
            }
        }
        Ok(())
    }
    fn check_node(&self, v: &Node) -> Result<(), String> {
        match &v.value {
            Value::Float(x) => self.check_number(*x),
            Value::Int(i) => self.check_number(*i as f64),
            Value::Array(a) => {
                if let Some(n) = self.max_len {
                    if a.len() > n {
                        return Err(format!(
                            "has {} elements; at most {n} are allowed (a fixed limit that bounds memory)",
                            a.len()
                        ));
                    }
                }
                for (i, x) in a.iter().enumerate() {
                    let inner = Bounds {
                        max_len: None,
                        ..self.clone()
                    };
                    inner
                        .check_node(x)
                        .map_err(|e| format!("element {i} {e}"))?;
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }
}

/// One declared block parameter.
#[derive(Clone, Debug, Serialize)]
pub struct ParamSpec {
    /// Key in the block's TOML table.
    pub name: &'static str,
    /// Type.
    pub kind: ParamKind,
    /// Default used when the pipeline omits the key; `None`: the parameter is optional and absent
    /// by default (an optional limit, say).
    #[serde(serialize_with = "ser_default")]
    pub default: Option<toml::Value>,
    /// Physical unit ("" for dimensionless, "-" for none).
    pub unit: &'static str,
    /// What the parameter is for.
    pub doc: &'static str,
    /// Allowed range, checked at validation.
    #[serde(skip_serializing_if = "Bounds::is_empty")]
    pub bounds: Bounds,
}

fn ser_default<S: serde::Serializer>(v: &Option<toml::Value>, s: S) -> Result<S::Ok, S::Error> {
    v.serialize(s)
}

impl ParamSpec {
    /// Declares a parameter of Rust type `T` with its default, unit and doc (what [`params!`]
    /// expands to; bounds are added with the builder methods).
    pub fn declare<T: ParamType>(
        name: &'static str,
        default: &T,
        unit: &'static str,
        doc: &'static str,
    ) -> Self {
        ParamSpec {
            name,
            kind: T::kind(),
            default: default.to_toml(),
            unit,
            doc,
            bounds: Bounds::default(),
        }
    }
    /// Smallest allowed value (inclusive).
    pub fn min(mut self, v: f64) -> Self {
        self.bounds.min = Some(v);
        self
    }
    /// Values must be strictly greater than `v`.
    pub fn gt(mut self, v: f64) -> Self {
        self.bounds.gt = Some(v);
        self
    }
    /// Largest allowed value (inclusive).
    pub fn max(mut self, v: f64) -> Self {
        self.bounds.max = Some(v);
        self
    }
    /// Values must be strictly less than `v`.
    pub fn lt(mut self, v: f64) -> Self {
        self.bounds.lt = Some(v);
        self
    }
    /// Most elements an array value may hold.
    pub fn max_len(mut self, n: usize) -> Self {
        self.bounds.max_len = Some(n);
        self
    }
    /// Checks a value against the type and the bounds; returns what is wrong.
    pub fn check(&self, v: &Node) -> Result<(), String> {
        self.kind.check(v)?;
        self.bounds.check_node(v)
    }
    /// Declares a float parameter (for schemas built at run time, e.g. Python blocks).
    pub fn float(name: &'static str, default: f64, unit: &'static str, doc: &'static str) -> Self {
        Self::declare(name, &default, unit, doc)
    }
}

/// A block's parameter values after validation and defaulting, ready for serde.
#[derive(Clone, Debug)]
pub struct ParamValues {
    table: toml::map::Map<String, toml::Value>,
}

impl ParamValues {
    /// Fills the schema's defaults and normalises numbers (integers become floats where floats are
    /// expected). `given` must already have been checked with [`ParamSpec::check`]. An optional
    /// parameter without a default that is not given stays absent.
    pub fn from_checked(schema: &[ParamSpec], given: &[(String, toml::Value)]) -> Self {
        let mut table = toml::map::Map::new();
        for spec in schema {
            let v = given
                .iter()
                .find(|(k, _)| k == spec.name)
                .map(|(_, v)| v.clone())
                .or_else(|| spec.default.clone());
            if let Some(v) = v {
                table.insert(spec.name.to_string(), normalise(&spec.kind, v));
            }
        }
        ParamValues { table }
    }
    /// The defaults of a schema (what a block gets with an empty table).
    pub fn defaults(schema: &[ParamSpec]) -> Self {
        Self::from_checked(schema, &[])
    }
    /// Reads one parameter as `T` (an absent optional parameter reads as `None`).
    pub fn field<T: ParamType>(&self, name: &str) -> Result<T, String> {
        match self.table.get(name) {
            Some(v) => T::from_toml(v).map_err(|e| format!("parameter `{name}`: {e}")),
            None => T::absent().ok_or_else(|| format!("parameter `{name}` is missing")),
        }
    }
    /// Deserializes into a serde struct (for blocks that keep a serde params struct).
    pub fn parse<P: DeserializeOwned>(&self) -> Result<P, String> {
        toml::Value::Table(self.table.clone())
            .try_into::<P>()
            .map_err(|e| e.to_string())
    }
    /// The raw value of one parameter.
    pub fn get(&self, name: &str) -> Option<&toml::Value> {
        self.table.get(name)
    }
    /// The resolved table (for writing the resolved pipeline).
    pub fn table(&self) -> &toml::map::Map<String, toml::Value> {
        &self.table
    }
}

fn to_float(v: toml::Value) -> toml::Value {
    match v {
        toml::Value::Integer(i) => toml::Value::Float(i as f64),
        toml::Value::Array(a) => toml::Value::Array(a.into_iter().map(to_float).collect()),
        other => other,
    }
}

fn normalise(kind: &ParamKind, v: toml::Value) -> toml::Value {
    match kind {
        ParamKind::Float
        | ParamKind::FloatArray(_)
        | ParamKind::FloatOrArray
        | ParamKind::FloatMatrix => to_float(v),
        _ => v,
    }
}

/// Reads a float-or-array parameter as a vector (a scalar becomes length 1).
pub fn float_or_array(v: &toml::Value) -> Vec<f64> {
    match v {
        toml::Value::Float(x) => vec![*x],
        toml::Value::Integer(i) => vec![*i as f64],
        toml::Value::Array(a) => a.iter().flat_map(float_or_array).collect(),
        _ => vec![],
    }
}
