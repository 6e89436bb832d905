//! The registry of block types by name. Each crate fills it with an explicit
//! `register(&mut Registry)`: nothing is registered behind the user's back, so a crate that is not
//! registered is visibly absent (`servoflow blocks` does not list it), never silently dropped.

use std::collections::BTreeMap;
use std::fmt;

use crate::block::Block;
use crate::metrics::{MetricPreset, PresetKey};
use crate::params::{ParamSpec, ParamValues, Params};

/// Why a block could not be built from its parameters. When the fault lies with one parameter
/// (`lower > upper`, `den[0] = 0`), `param` names it so the loader reports the value's position.
#[derive(Clone, Debug, PartialEq)]
pub struct BuildError {
    /// The parameter at fault, if one is.
    pub param: Option<String>,
    /// What is wrong and what to change.
    pub message: String,
}

impl BuildError {
    /// An error about parameter `name` (reported at its value's position).
    pub fn param(name: &str, message: impl Into<String>) -> Self {
        BuildError {
            param: Some(name.into()),
            message: message.into(),
        }
    }
}

impl From<String> for BuildError {
    fn from(message: String) -> Self {
        BuildError {
            param: None,
            message,
        }
    }
}

impl From<&str> for BuildError {
    fn from(message: &str) -> Self {
        BuildError::from(message.to_string())
    }
}

impl fmt::Display for BuildError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.param {
            Some(p) => write!(f, "parameter `{p}`: {}", self.message),
            None => f.write_str(&self.message),
        }
    }
}

/// Builds a block instance from its validated, defaulted parameters.
pub type BuildFn = dyn Fn(&ParamValues) -> Result<Box<dyn Block>, BuildError> + Send + Sync;

/// A registered block type.
pub struct BlockType {
    /// Type name as written in `type = "..."`.
    pub name: &'static str,
    /// What the block is for, with its equation reference (printed by `servoflow blocks`).
    pub doc: &'static str,
    /// Its parameter schema.
    pub params: Vec<ParamSpec>,
    /// Constructor.
    pub build: Box<BuildFn>,
}

impl BlockType {
    /// A block type whose parameters are the [`Params`] struct `P` (declared with
    /// [`params!`](crate::params!)) and whose constructor turns them into a block.
    ///
    /// ```
    /// use servoflow_core::registry::{BlockType, Registry};
    /// use servoflow_core::std_blocks::Gain;
    /// servoflow_core::params! {
    ///     /// Parameters of `my_gain`.
    ///     pub struct P {
    ///         /// the gain
    ///         k: f64 = 1.0;
    ///     }
    /// }
    /// let mut reg = Registry::new();
    /// reg.register(BlockType::of("my_gain", "out = k·in", |p: P| Ok(Gain::new(p.k))));
    /// assert_eq!(reg.get("my_gain").unwrap().params[0].name, "k");
    /// ```
    pub fn of<P, B>(
        name: &'static str,
        doc: &'static str,
        build: impl Fn(P) -> Result<B, BuildError> + Send + Sync + 'static,
    ) -> Self
    where
        P: Params,
        B: Block + 'static,
    {
        BlockType::with_schema(name, doc, P::schema(), move |values: &ParamValues| {
            let p = P::from_values(values)?;
            Ok(Box::new(build(p)?) as Box<dyn Block>)
        })
    }

    /// A block type with a schema built at run time (e.g. a block declared in Python) and a
    /// constructor from the raw validated values.
    pub fn with_schema(
        name: &'static str,
        doc: &'static str,
        params: Vec<ParamSpec>,
        build: impl Fn(&ParamValues) -> Result<Box<dyn Block>, BuildError> + Send + Sync + 'static,
    ) -> Self {
        BlockType {
            name,
            doc,
            params,
            build: Box::new(build),
        }
    }

    /// Builds an instance with the schema's defaults (used to describe the type's ports).
    pub fn build_default(&self) -> Result<Box<dyn Block>, BuildError> {
        (self.build)(&ParamValues::defaults(&self.params))
    }
}

/// Block types by name.
#[derive(Default)]
pub struct Registry {
    types: BTreeMap<&'static str, BlockType>,
    presets: Vec<MetricPreset>,
}

impl Registry {
    /// An empty registry (see [`crate::std_blocks::register`] for the standard library).
    pub fn new() -> Self {
        Registry::default()
    }

    /// Adds a block type. Registering the same name twice is a programming error and panics at
    /// start-up with the name, so two crates can never silently shadow each other.
    pub fn register(&mut self, t: BlockType) -> &mut Self {
        let name = t.name;
        assert!(
            self.types.insert(name, t).is_none(),
            "block type `{name}` is registered twice"
        );
        self
    }

    /// The type called `name`.
    pub fn get(&self, name: &str) -> Option<&BlockType> {
        self.types.get(name)
    }

    /// All type names, sorted.
    pub fn names(&self) -> impl Iterator<Item = &'static str> + Clone + '_ {
        self.types.keys().copied()
    }

    /// All types, sorted by name.
    pub fn types(&self) -> impl Iterator<Item = &BlockType> {
        self.types.values()
    }

    /// Adds a metric preset: its `[metrics] key = "block.port"` keys become valid in pipeline
    /// files and expand into its metrics. A key registered twice (by any preset) is a
    /// programming error and panics at start-up, naming it.
    pub fn register_metric_preset(&mut self, p: MetricPreset) -> &mut Self {
        for k in &p.keys {
            assert!(
                self.metric_key(k.name).is_none(),
                "metric key `{}` is registered twice",
                k.name
            );
        }
        self.presets.push(p);
        self
    }

    /// The registered metric presets, in registration order.
    pub fn metric_presets(&self) -> &[MetricPreset] {
        &self.presets
    }

    /// The preset (by index) and key called `name`.
    pub fn metric_key(&self, name: &str) -> Option<(usize, &PresetKey)> {
        self.presets
            .iter()
            .enumerate()
            .find_map(|(i, p)| p.keys.iter().find(|k| k.name == name).map(|k| (i, k)))
    }
}
