//! The registry of block types by name. Each crate fills it with an explicit
//! `register(&mut Registry)`: nothing is registered behind the user's back, so a crate that is not
//! registered is visibly absent (`servoflow blocks` does not list it), never silently dropped.

use std::collections::BTreeMap;

use serde::de::DeserializeOwned;

use crate::block::Block;
use crate::params::{ParamSpec, ParamValues};

/// Builds a block instance from its validated, defaulted parameters.
pub type BuildFn = dyn Fn(&ParamValues) -> Result<Box<dyn Block>, String> + Send + Sync;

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
    /// A block type whose params deserialize into `P` (use `#[serde(deny_unknown_fields)]` on `P`)
    /// and whose constructor turns them into a block.
    ///
    /// ```
    /// use servoflow_core::registry::{BlockType, Registry};
    /// use servoflow_core::params::ParamSpec;
    /// use servoflow_core::std_blocks::Gain;
    /// #[derive(serde::Deserialize)]
    /// #[serde(deny_unknown_fields)]
    /// struct P { k: f64 }
    /// let mut reg = Registry::new();
    /// reg.register(BlockType::new::<P, _>(
    ///     "my_gain", "out = k·in",
    ///     vec![ParamSpec::float("k", 1.0, "-", "gain")],
    ///     |p| Ok(Gain::new(p.k)),
    /// ));
    /// assert!(reg.get("my_gain").is_some());
    /// ```
    pub fn new<P, B>(
        name: &'static str,
        doc: &'static str,
        params: Vec<ParamSpec>,
        build: impl Fn(P) -> Result<B, String> + Send + Sync + 'static,
    ) -> Self
    where
        P: DeserializeOwned,
        B: Block + 'static,
    {
        BlockType {
            name,
            doc,
            params,
            build: Box::new(move |values: &ParamValues| {
                let p: P = values.parse()?;
                Ok(Box::new(build(p)?) as Box<dyn Block>)
            }),
        }
    }

    /// Builds an instance with the schema's defaults (used to describe the type's ports).
    pub fn build_default(&self) -> Result<Box<dyn Block>, String> {
        (self.build)(&ParamValues::defaults(&self.params))
    }
}

/// Block types by name.
#[derive(Default)]
pub struct Registry {
    types: BTreeMap<&'static str, BlockType>,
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
}
