//! The Rust types a block parameter can have ([`ParamType`]): how each reads from TOML and prints
//! back, and the [`Params`] trait a parameter struct implements.

use super::{ParamKind, ParamSpec, ParamValues};

/// A Rust type usable as a block parameter: its schema kind, how it reads from and prints to TOML.
pub trait ParamType: Sized {
    /// The schema kind.
    fn kind() -> ParamKind;
    /// The value as TOML (`None` for an absent optional value).
    fn to_toml(&self) -> Option<toml::Value>;
    /// Reads a value already checked against [`ParamType::kind`] (numbers normalised).
    fn from_toml(v: &toml::Value) -> Result<Self, String>;
    /// The value when the key is absent and has no default (only optional types have one).
    fn absent() -> Option<Self> {
        None
    }
}

fn wrong(v: &toml::Value, want: &str) -> String {
    format!("expected {want}, found {}", v.type_str())
}

fn number(v: &toml::Value) -> Result<f64, String> {
    match v {
        toml::Value::Float(x) => Ok(*x),
        toml::Value::Integer(i) => Ok(*i as f64),
        other => Err(wrong(other, "a number")),
    }
}

fn numbers(v: &toml::Value) -> Result<Vec<f64>, String> {
    match v {
        toml::Value::Array(a) => a.iter().map(number).collect(),
        other => Err(wrong(other, "an array of numbers")),
    }
}

impl ParamType for f64 {
    fn kind() -> ParamKind {
        ParamKind::Float
    }
    fn to_toml(&self) -> Option<toml::Value> {
        Some(toml::Value::Float(*self))
    }
    fn from_toml(v: &toml::Value) -> Result<Self, String> {
        number(v)
    }
}

macro_rules! uint_param {
    ($($t:ty),*) => {$(
        impl ParamType for $t {
            fn kind() -> ParamKind {
                ParamKind::UInt
            }
            fn to_toml(&self) -> Option<toml::Value> {
                Some(toml::Value::Integer(i64::try_from(*self).unwrap_or(i64::MAX)))
            }
            fn from_toml(v: &toml::Value) -> Result<Self, String> {
                match v {
                    toml::Value::Integer(i) => <$t>::try_from(*i)
                        .map_err(|_| format!("{i} does not fit a {}", stringify!($t))),
                    other => Err(wrong(other, "a non-negative integer")),
                }
            }
        }
    )*};
}
uint_param!(u64, u32, usize);

impl ParamType for i64 {
    fn kind() -> ParamKind {
        ParamKind::Int
    }
    fn to_toml(&self) -> Option<toml::Value> {
        Some(toml::Value::Integer(*self))
    }
    fn from_toml(v: &toml::Value) -> Result<Self, String> {
        v.as_integer().ok_or_else(|| wrong(v, "an integer"))
    }
}

impl ParamType for bool {
    fn kind() -> ParamKind {
        ParamKind::Bool
    }
    fn to_toml(&self) -> Option<toml::Value> {
        Some(toml::Value::Boolean(*self))
    }
    fn from_toml(v: &toml::Value) -> Result<Self, String> {
        v.as_bool().ok_or_else(|| wrong(v, "true or false"))
    }
}

impl ParamType for String {
    fn kind() -> ParamKind {
        ParamKind::Str
    }
    fn to_toml(&self) -> Option<toml::Value> {
        Some(toml::Value::String(self.clone()))
    }
    fn from_toml(v: &toml::Value) -> Result<Self, String> {
        v.as_str()
            .map(str::to_string)
            .ok_or_else(|| wrong(v, "a string"))
    }
}

fn floats(v: &[f64]) -> toml::Value {
    toml::Value::Array(v.iter().map(|x| toml::Value::Float(*x)).collect())
}

impl ParamType for Vec<f64> {
    fn kind() -> ParamKind {
        ParamKind::FloatArray(None)
    }
    fn to_toml(&self) -> Option<toml::Value> {
        Some(floats(self))
    }
    fn from_toml(v: &toml::Value) -> Result<Self, String> {
        numbers(v)
    }
}

impl<const N: usize> ParamType for [f64; N] {
    fn kind() -> ParamKind {
        ParamKind::FloatArray(Some(N))
    }
    fn to_toml(&self) -> Option<toml::Value> {
        Some(floats(self))
    }
    fn from_toml(v: &toml::Value) -> Result<Self, String> {
        let n = numbers(v)?;
        <[f64; N]>::try_from(n.as_slice())
            .map_err(|_| format!("must have exactly {N} elements, got {}", n.len()))
    }
}

impl ParamType for Vec<Vec<f64>> {
    fn kind() -> ParamKind {
        ParamKind::FloatMatrix
    }
    fn to_toml(&self) -> Option<toml::Value> {
        Some(toml::Value::Array(self.iter().map(|r| floats(r)).collect()))
    }
    fn from_toml(v: &toml::Value) -> Result<Self, String> {
        match v {
            toml::Value::Array(rows) => rows.iter().map(numbers).collect(),
            other => Err(wrong(other, "an array of arrays of numbers")),
        }
    }
}

impl<T: ParamType> ParamType for Option<T> {
    fn kind() -> ParamKind {
        T::kind()
    }
    fn to_toml(&self) -> Option<toml::Value> {
        self.as_ref().and_then(|v| v.to_toml())
    }
    fn from_toml(v: &toml::Value) -> Result<Self, String> {
        T::from_toml(v).map(Some)
    }
    fn absent() -> Option<Self> {
        Some(None)
    }
}

/// A parameter that is a number or an array of numbers (a number is a length-1 array).
#[derive(Clone, Debug, PartialEq)]
pub struct FloatOrArray(pub Vec<f64>);

impl ParamType for FloatOrArray {
    fn kind() -> ParamKind {
        ParamKind::FloatOrArray
    }
    fn to_toml(&self) -> Option<toml::Value> {
        match self.0.as_slice() {
            [x] => Some(toml::Value::Float(*x)),
            v => Some(floats(v)),
        }
    }
    fn from_toml(v: &toml::Value) -> Result<Self, String> {
        match v {
            toml::Value::Array(_) => numbers(v).map(FloatOrArray),
            _ => number(v).map(|x| FloatOrArray(vec![x])),
        }
    }
}

/// A block's parameter struct: a schema, defaults and a reader from the validated values.
/// Implemented by [`params!`](crate::params!); write it by hand only for unusual cases.
pub trait Params: Default + Sized {
    /// The declared parameters, in order.
    fn schema() -> Vec<ParamSpec>;
    /// Reads the struct from validated, defaulted values.
    fn from_values(values: &ParamValues) -> Result<Self, String>;
}
