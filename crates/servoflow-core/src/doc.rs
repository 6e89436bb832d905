//! A TOML document as a tree in which every key and value keeps its position in the file, so that
//! every validation error can say `FILE:LINE:COL`.

use std::ops::Range;

use crate::diag::{Diagnostic, Source};

/// A TOML value with its byte span in the source.
#[derive(Clone, Debug, PartialEq)]
pub struct Node {
    /// Byte range of the value in the source (for a `[table]`, its header).
    pub span: Range<usize>,
    /// The value.
    pub value: Value,
}

/// A key of a table with its byte span.
#[derive(Clone, Debug, PartialEq)]
pub struct Key {
    /// The key text.
    pub name: String,
    /// Byte range of the key in the source.
    pub span: Range<usize>,
}

/// A TOML value; tables keep the order of the file.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// A string.
    Str(String),
    /// An integer.
    Int(i64),
    /// A float (possibly NaN or ±inf as written; validation rejects those).
    Float(f64),
    /// A boolean.
    Bool(bool),
    /// A date-time, kept as text.
    Datetime(String),
    /// An array (inline or an array of tables).
    Array(Vec<Node>),
    /// A table (inline or standard).
    Table(Vec<(Key, Node)>),
}

impl Node {
    /// A node without a position (values made by the program, e.g. from `--set`).
    pub fn synthetic(value: Value) -> Self {
        Node { span: 0..0, value }
    }
    /// The table's entries, if this is a table.
    pub fn as_table(&self) -> Option<&Vec<(Key, Node)>> {
        match &self.value {
            Value::Table(t) => Some(t),
            _ => None,
        }
    }
    /// The mutable table entries, if this is a table.
    pub fn as_table_mut(&mut self) -> Option<&mut Vec<(Key, Node)>> {
        match &mut self.value {
            Value::Table(t) => Some(t),
            _ => None,
        }
    }
    /// The value of key `name`, if this is a table that has it.
    pub fn get(&self, name: &str) -> Option<&Node> {
        self.as_table()?
            .iter()
            .find(|(k, _)| k.name == name)
            .map(|(_, v)| v)
    }
    /// The key and value of `name`.
    pub fn get_entry(&self, name: &str) -> Option<(&Key, &Node)> {
        self.as_table()?
            .iter()
            .find(|(k, _)| k.name == name)
            .map(|(k, v)| (k, v))
    }
    /// The string, if this is one.
    pub fn as_str(&self) -> Option<&str> {
        match &self.value {
            Value::Str(s) => Some(s),
            _ => None,
        }
    }
    /// The number as f64 (an integer is accepted where a float is expected).
    pub fn as_f64(&self) -> Option<f64> {
        match self.value {
            Value::Float(x) => Some(x),
            Value::Int(i) => Some(i as f64),
            _ => None,
        }
    }
    /// The array elements, if this is an array.
    pub fn as_array(&self) -> Option<&Vec<Node>> {
        match &self.value {
            Value::Array(a) => Some(a),
            _ => None,
        }
    }
    /// The type name with its article ("a string", "an integer"), for error messages.
    pub fn a_type_name(&self) -> &'static str {
        self.value.a_type_name()
    }
    /// Converts into a plain `toml::Value` (positions dropped), e.g. to deserialize block params with serde.
    pub fn to_toml(&self) -> toml::Value {
        match &self.value {
            Value::Str(s) => toml::Value::String(s.clone()),
            Value::Int(i) => toml::Value::Integer(*i),
            Value::Float(x) => toml::Value::Float(*x),
            Value::Bool(b) => toml::Value::Boolean(*b),
            Value::Datetime(s) => toml::Value::String(s.clone()),
            Value::Array(a) => toml::Value::Array(a.iter().map(Node::to_toml).collect()),
            Value::Table(t) => {
                let mut m = toml::map::Map::new();
                for (k, v) in t {
                    m.insert(k.name.clone(), v.to_toml());
                }
                toml::Value::Table(m)
            }
        }
    }
    /// Builds a positionless node from a plain `toml::Value`.
    pub fn from_toml(v: &toml::Value) -> Node {
        let value = match v {
            toml::Value::String(s) => Value::Str(s.clone()),
            toml::Value::Integer(i) => Value::Int(*i),
            toml::Value::Float(x) => Value::Float(*x),
            toml::Value::Boolean(b) => Value::Bool(*b),
            toml::Value::Datetime(d) => Value::Datetime(d.to_string()),
            toml::Value::Array(a) => Value::Array(a.iter().map(Node::from_toml).collect()),
            toml::Value::Table(t) => Value::Table(
                t.iter()
                    .map(|(k, v)| {
                        (
                            Key {
                                name: k.clone(),
                                span: 0..0,
                            },
                            Node::from_toml(v),
                        )
                    })
                    .collect(),
            ),
        };
        Node::synthetic(value)
    }
    /// Visits every float in the tree (with its span), e.g. to reject NaN and ±inf.
    pub fn visit_floats(&self, f: &mut dyn FnMut(f64, &Range<usize>)) {
        match &self.value {
            Value::Float(x) => f(*x, &self.span),
            Value::Array(a) => a.iter().for_each(|n| n.visit_floats(f)),
            Value::Table(t) => t.iter().for_each(|(_, n)| n.visit_floats(f)),
            _ => {}
        }
    }
}

impl Value {
    /// The type name with its article ("a string", "an integer"), for error messages.
    pub fn a_type_name(&self) -> &'static str {
        match self {
            Value::Str(_) => "a string",
            Value::Int(_) => "an integer",
            Value::Float(_) => "a float",
            Value::Bool(_) => "a boolean",
            Value::Datetime(_) => "a datetime",
            Value::Array(_) => "an array",
            Value::Table(_) => "a table",
        }
    }
}

/// Parses TOML text into a positioned tree. A syntax error becomes one diagnostic at its position.
pub fn parse(src: &Source) -> Result<Node, Diagnostic> {
    let doc = toml_edit::Document::parse(src.text.clone()).map_err(|e| {
        let at = e.span().map(|s| s.start).unwrap_or(0);
        let msg = e.message().trim().to_string();
        src.diag(at, format!("malformed TOML: {msg}"))
    })?;
    Ok(convert_table(doc.as_table(), 0..0))
}

fn convert_item(item: &toml_edit::Item, fallback: &Range<usize>) -> Option<Node> {
    match item {
        toml_edit::Item::None => None,
        toml_edit::Item::Value(v) => Some(convert_value(v, fallback)),
        toml_edit::Item::Table(t) => Some(convert_table(
            t,
            t.span().unwrap_or_else(|| fallback.clone()),
        )),
        toml_edit::Item::ArrayOfTables(a) => {
            let items: Vec<Node> = a
                .iter()
                .map(|t| convert_table(t, t.span().unwrap_or_else(|| fallback.clone())))
                .collect();
            let span = items
                .first()
                .map(|n| n.span.clone())
                .unwrap_or_else(|| fallback.clone());
            Some(Node {
                span,
                value: Value::Array(items),
            })
        }
    }
}

fn convert_table(t: &toml_edit::Table, span: Range<usize>) -> Node {
    let mut entries = Vec::new();
    for (name, item) in t.iter() {
        let key_span = t
            .key(name)
            .and_then(|k| k.span())
            .unwrap_or_else(|| span.clone());
        if let Some(node) = convert_item(item, &key_span) {
            entries.push((
                Key {
                    name: name.to_string(),
                    span: key_span,
                },
                node,
            ));
        }
    }
    // An implicit table (`blocks` in `[blocks.x]`) has no span of its own: use its first entry's.
    let span = if span == (0..0) {
        entries.first().map(|(k, _)| k.span.clone()).unwrap_or(span)
    } else {
        span
    };
    Node {
        span,
        value: Value::Table(entries),
    }
}

fn convert_value(v: &toml_edit::Value, fallback: &Range<usize>) -> Node {
    let span = v.span().unwrap_or_else(|| fallback.clone());
    let value = match v {
        toml_edit::Value::String(s) => Value::Str(s.value().clone()),
        toml_edit::Value::Integer(i) => Value::Int(*i.value()),
        toml_edit::Value::Float(x) => Value::Float(*x.value()),
        toml_edit::Value::Boolean(b) => Value::Bool(*b.value()),
        toml_edit::Value::Datetime(d) => Value::Datetime(d.value().to_string()),
        toml_edit::Value::Array(a) => {
            Value::Array(a.iter().map(|x| convert_value(x, &span)).collect())
        }
        toml_edit::Value::InlineTable(t) => {
            let mut entries = Vec::new();
            for (name, x) in t.iter() {
                let key_span = t
                    .key(name)
                    .and_then(|k| k.span())
                    .unwrap_or_else(|| span.clone());
                entries.push((
                    Key {
                        name: name.to_string(),
                        span: key_span,
                    },
                    convert_value(x, &span),
                ));
            }
            Value::Table(entries)
        }
    };
    Node { span, value }
}

/// Parses one `--set` value: a TOML value if the text is one, else the text as a string.
pub fn parse_cli_value(text: &str) -> Value {
    let wrapped = format!("v = {text}");
    match toml_edit::Document::parse(wrapped) {
        Ok(doc) => match doc.as_table().get("v") {
            Some(item) => convert_item(item, &(0..0))
                .map(|n| strip_spans(n.value))
                .unwrap_or(Value::Str(text.into())),
            None => Value::Str(text.into()),
        },
        Err(_) => Value::Str(text.into()),
    }
}

fn strip_spans(v: Value) -> Value {
    match v {
        Value::Array(a) => Value::Array(
            a.into_iter()
                .map(|n| Node::synthetic(strip_spans(n.value)))
                .collect(),
        ),
        Value::Table(t) => Value::Table(
            t.into_iter()
                .map(|(k, n)| {
                    (
                        Key {
                            name: k.name,
                            span: 0..0,
                        },
                        Node::synthetic(strip_spans(n.value)),
                    )
                })
                .collect(),
        ),
        other => other,
    }
}
