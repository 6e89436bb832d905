//! Block parameter schemas: each parameter's name, type, default, unit and doc line. The schema is
//! the single source of truth: `servoflow blocks` prints it, validation checks against it, and its
//! defaults fill what a pipeline omits before the block's serde struct is deserialized.

use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::doc::{Node, Value};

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

/// One declared block parameter.
#[derive(Clone, Debug, Serialize)]
pub struct ParamSpec {
    /// Key in the block's TOML table.
    pub name: &'static str,
    /// Type.
    pub kind: ParamKind,
    /// Default used when the pipeline omits the key.
    #[serde(serialize_with = "ser_default")]
    pub default: toml::Value,
    /// Physical unit ("" for dimensionless, "-" for none).
    pub unit: &'static str,
    /// One line saying what the parameter is for.
    pub doc: &'static str,
}

fn ser_default<S: serde::Serializer>(v: &toml::Value, s: S) -> Result<S::Ok, S::Error> {
    v.serialize(s)
}

impl ParamSpec {
    /// Declares a float parameter.
    pub fn float(name: &'static str, default: f64, unit: &'static str, doc: &'static str) -> Self {
        ParamSpec {
            name,
            kind: ParamKind::Float,
            default: toml::Value::Float(default),
            unit,
            doc,
        }
    }
    /// Declares a non-negative integer parameter.
    pub fn uint(name: &'static str, default: u64, unit: &'static str, doc: &'static str) -> Self {
        ParamSpec {
            name,
            kind: ParamKind::UInt,
            default: toml::Value::Integer(default as i64),
            unit,
            doc,
        }
    }
    /// Declares a boolean parameter.
    pub fn bool(name: &'static str, default: bool, doc: &'static str) -> Self {
        ParamSpec {
            name,
            kind: ParamKind::Bool,
            default: toml::Value::Boolean(default),
            unit: "-",
            doc,
        }
    }
    /// Declares a string parameter.
    pub fn string(name: &'static str, default: &str, doc: &'static str) -> Self {
        ParamSpec {
            name,
            kind: ParamKind::Str,
            default: toml::Value::String(default.into()),
            unit: "-",
            doc,
        }
    }
    /// Declares a choice among fixed strings; the default is the first choice.
    pub fn choice(name: &'static str, choices: &[&'static str], doc: &'static str) -> Self {
        ParamSpec {
            name,
            kind: ParamKind::Choice(choices.to_vec()),
            default: toml::Value::String(choices[0].into()),
            unit: "-",
            doc,
        }
    }
    /// Declares a float array parameter (of exactly `len` elements when `Some`).
    pub fn array(
        name: &'static str,
        len: Option<usize>,
        default: &[f64],
        unit: &'static str,
        doc: &'static str,
    ) -> Self {
        ParamSpec {
            name,
            kind: ParamKind::FloatArray(len),
            default: toml::Value::Array(default.iter().map(|x| toml::Value::Float(*x)).collect()),
            unit,
            doc,
        }
    }
    /// Declares a parameter that is a number or an array of numbers.
    pub fn float_or_array(
        name: &'static str,
        default: f64,
        unit: &'static str,
        doc: &'static str,
    ) -> Self {
        ParamSpec {
            name,
            kind: ParamKind::FloatOrArray,
            default: toml::Value::Float(default),
            unit,
            doc,
        }
    }
    /// Declares an array-of-arrays parameter (default empty).
    pub fn matrix(name: &'static str, unit: &'static str, doc: &'static str) -> Self {
        ParamSpec {
            name,
            kind: ParamKind::FloatMatrix,
            default: toml::Value::Array(vec![]),
            unit,
            doc,
        }
    }
}

/// A block's parameter values after validation and defaulting, ready for serde.
#[derive(Clone, Debug)]
pub struct ParamValues {
    table: toml::map::Map<String, toml::Value>,
}

impl ParamValues {
    /// Fills the schema's defaults and normalises numbers (integers become floats where floats are
    /// expected). `given` must already have been checked with [`ParamKind::check`].
    pub fn from_checked(schema: &[ParamSpec], given: &[(String, toml::Value)]) -> Self {
        let mut table = toml::map::Map::new();
        for spec in schema {
            let v = given
                .iter()
                .find(|(k, _)| k == spec.name)
                .map(|(_, v)| v.clone())
                .unwrap_or_else(|| spec.default.clone());
            table.insert(spec.name.to_string(), normalise(&spec.kind, v));
        }
        ParamValues { table }
    }
    /// The defaults of a schema (what a block gets with an empty table).
    pub fn defaults(schema: &[ParamSpec]) -> Self {
        Self::from_checked(schema, &[])
    }
    /// Deserializes into a block's params struct (use `#[serde(deny_unknown_fields)]` on it).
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
