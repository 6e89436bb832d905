//! The block API: ports, signals, the object-safe [`Block`] trait and its tick context.
//!
//! A block declares its input and output ports ([`PortSpec`]), and for every (input, output) pair
//! whether the output depends on that input within the same tick ([`Block::feedthrough`]). The
//! scheduler calls [`Block::output`] (outputs from state and feedthrough inputs) for every block
//! first, then [`Block::update`] (advance the state) for every block: the output/update split of
//! Drake and Simulink, so stateful blocks break loops.

use crate::signal::{Shape, Signal, SignalKind};

/// One port of a block: its name, what kind of signal it carries and its shape.
#[derive(Clone, Debug, PartialEq)]
pub struct PortSpec {
    /// Port name as written in `[[wire]]` entries (`block.port`).
    pub name: String,
    /// Shape of the signal; [`Shape::Vector`]`(None)` is inferred from the wiring.
    pub shape: Shape,
    /// Ports in the same non-zero group share one inferred vector length (e.g. `sum.a`, `sum.b`, `sum.out`).
    pub group: u8,
    /// An optional input may be left unwired; the block then sees [`Inputs::is_connected`] false.
    pub optional: bool,
    /// One line that says what the port carries, with its unit.
    pub doc: String,
}

impl PortSpec {
    /// A vector port of fixed length `len`.
    pub fn vector(name: &str, len: usize, doc: &str) -> Self {
        PortSpec {
            name: name.into(),
            shape: Shape::Vector(Some(len)),
            group: 0,
            optional: false,
            doc: doc.into(),
        }
    }
    /// A vector port whose length is inferred from the wiring; ports sharing `group` share it.
    pub fn inferred(name: &str, group: u8, doc: &str) -> Self {
        PortSpec {
            name: name.into(),
            shape: Shape::Vector(None),
            group,
            optional: false,
            doc: doc.into(),
        }
    }
    /// A port of any non-vector kind with a fixed shape (image, point set).
    pub fn typed(name: &str, shape: Shape, doc: &str) -> Self {
        PortSpec {
            name: name.into(),
            shape,
            group: 0,
            optional: false,
            doc: doc.into(),
        }
    }
    /// Marks an input as optional (it may be left unwired).
    pub fn optional(mut self) -> Self {
        self.optional = true;
        self
    }
    /// The kind of signal this port carries.
    pub fn kind(&self) -> SignalKind {
        self.shape.kind()
    }
}

/// Read access to a block's inputs during a tick. Index `i` is the position in the block's
/// declared input list.
pub trait Inputs {
    /// The signal on input `i` (a zero signal of the right shape if the input is optional and unwired).
    fn signal(&self, i: usize) -> &Signal;
    /// Whether input `i` is wired.
    fn is_connected(&self, i: usize) -> bool;
    /// The vector on input `i`. Panics only if the block declared a non-vector port there (a bug in the block).
    fn vector(&self, i: usize) -> &[f64] {
        self.signal(i).as_vector()
    }
    /// The first element of the vector on input `i` (for scalar ports).
    fn scalar(&self, i: usize) -> f64 {
        self.vector(i)[0]
    }
}

/// Write access to a block's outputs during [`Block::output`].
pub struct Outputs<'a> {
    pub(crate) signals: &'a mut [Signal],
}

impl<'a> Outputs<'a> {
    /// Wraps a slice of output signals (used by the scheduler and the block test kit).
    pub fn new(signals: &'a mut [Signal]) -> Self {
        Outputs { signals }
    }
    /// The signal of output `i`.
    pub fn signal(&mut self, i: usize) -> &mut Signal {
        &mut self.signals[i]
    }
    /// The vector of output `i` (length fixed at build).
    pub fn vector(&mut self, i: usize) -> &mut [f64] {
        self.signals[i].as_vector_mut()
    }
    /// Writes `values` into output `i` (lengths must match).
    pub fn set(&mut self, i: usize, values: &[f64]) {
        self.vector(i).copy_from_slice(values)
    }
    /// Writes a scalar into output `i` (a length-1 port).
    pub fn set_scalar(&mut self, i: usize, value: f64) {
        self.vector(i)[0] = value
    }
}

/// Per-tick flags for the events a block declared ([`Block::events`]). Raising an event several
/// times in one tick counts once: the summary reports in how many ticks each event happened.
pub struct Events<'a> {
    pub(crate) flags: &'a mut [bool],
}

impl<'a> Events<'a> {
    /// Wraps a slice of event flags (used by the scheduler and the block test kit).
    pub fn new(flags: &'a mut [bool]) -> Self {
        Events { flags }
    }
    /// Marks event `i` (index into [`Block::events`]) as having happened in this tick.
    pub fn raise(&mut self, i: usize) {
        if let Some(f) = self.flags.get_mut(i) {
            *f = true;
        }
    }
}

/// What a block may know about the current tick.
#[derive(Clone, Copy, Debug)]
pub struct Tick {
    /// Tick index k (0-based) of the base rate.
    pub k: u64,
    /// Time t_k = k·dt in seconds.
    pub t: f64,
    /// The block's own sample period in seconds (base dt times its period multiple).
    pub dt: f64,
}

/// Set-up information given to [`Block::allocate`].
#[derive(Clone, Debug)]
pub struct Setup {
    /// The block's sample period in seconds.
    pub dt: f64,
    /// Run seed mixed with the block's instance name: a block drawing random numbers seeds its
    /// generator from this, so runs are reproducible and independent of block order.
    pub seed: u64,
    /// Resolved shapes of the inputs, in declaration order.
    pub input_shapes: Vec<Shape>,
    /// Resolved shapes of the outputs, in declaration order.
    pub output_shapes: Vec<Shape>,
    /// Which inputs are wired.
    pub connected: Vec<bool>,
    /// The block's instance name in the pipeline (for the block's own messages).
    pub name: String,
}

/// A box of a block diagram. Object safe: pipelines hold `Box<dyn Block>`.
///
/// Contract:
/// - [`output`](Block::output) computes the outputs from the state and the inputs it declared as
///   feedthrough; it must not change the state (the scheduler may call it several times per tick
///   when it iterates a `fixed_point` loop).
/// - [`update`](Block::update) advances the state from the state and the inputs of this tick; it
///   runs once per active tick, after every block's `output`.
/// - Nothing allocates in `output` or `update`: size buffers in [`allocate`](Block::allocate).
///
/// ```
/// use servoflow_core::block::{Block, Inputs, Outputs, PortSpec, Events, Tick};
/// /// Doubles its input (a block with direct feedthrough and no state).
/// struct Double { ports_in: Vec<PortSpec>, ports_out: Vec<PortSpec> }
/// impl Block for Double {
///     fn inputs(&self) -> &[PortSpec] { &self.ports_in }
///     fn outputs(&self) -> &[PortSpec] { &self.ports_out }
///     fn feedthrough(&self, _input: usize, _output: usize) -> bool { true }
///     fn output(&mut self, _t: &Tick, inp: &dyn Inputs, out: &mut Outputs, _ev: &mut Events) {
///         let x = inp.vector(0);
///         for (o, xi) in out.vector(0).iter_mut().zip(x) { *o = 2.0 * xi; }
///     }
/// }
/// let b = Double { ports_in: vec![PortSpec::inferred("in", 1, "x")],
///                  ports_out: vec![PortSpec::inferred("out", 1, "2x")] };
/// assert!(b.feedthrough(0, 0));
/// ```
pub trait Block: Send {
    /// Declared inputs, in order.
    fn inputs(&self) -> &[PortSpec];
    /// Declared outputs, in order.
    fn outputs(&self) -> &[PortSpec];
    /// Whether output `output` depends on input `input` within the same tick (direct feedthrough).
    fn feedthrough(&self, input: usize, output: usize) -> bool;
    /// Names of the events this block may raise (feature lost, clamp hit, guard tripped, ...).
    fn events(&self) -> &[&'static str] {
        &[]
    }
    /// Called once after wiring, before the first tick: size buffers, seed generators, reset state.
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        let _ = setup;
        Ok(())
    }
    /// Computes the outputs of this tick (see the trait's contract).
    fn output(
        &mut self,
        tick: &Tick,
        inputs: &dyn Inputs,
        outputs: &mut Outputs,
        events: &mut Events,
    );
    /// Whether [`update`](Block::update) does anything. Stateless blocks return `false` so the
    /// scheduler skips the call (it is most of their per-tick cost).
    fn has_update(&self) -> bool {
        true
    }
    /// Advances the state over this tick (see the trait's contract). Stateless blocks keep the default.
    fn update(&mut self, tick: &Tick, inputs: &dyn Inputs, events: &mut Events) {
        let _ = (tick, inputs, events);
    }
}
