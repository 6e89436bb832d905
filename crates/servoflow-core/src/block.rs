//! The block API: ports declared once ([`Ports`]) with typed handles, the object-safe [`Block`]
//! trait and its tick context.
//!
//! A block declares its ports in its constructor: [`Ports::input`] and [`Ports::output`] return the
//! handles ([`In`], [`Out`]) the block then reads and writes with, and each output names the inputs
//! it depends on within the same tick (direct feedthrough, Drake's "prerequisites"). The scheduler
//! derives the port lists, the feedthrough relation and the event names from that one declaration.
//! It calls [`Block::output`] (outputs from state and feedthrough inputs) for every block first,
//! then [`Block::update`] (advance the state) for every block: the output/update split of Drake and
//! Simulink, so stateful blocks break loops.

use std::fmt;
use std::marker::PhantomData;

use crate::signal::{FlowSet, Image, Shape, Signal, SignalKind};

/// One port of a block: its name, what kind of signal it carries and its shape.
#[derive(Clone, Debug, PartialEq)]
pub struct PortSpec {
    /// Port name as written in `[[wire]]` entries (`block.port`).
    pub name: String,
    /// Shape of the signal; [`Shape::Vector`]`(None)` is inferred from the wiring.
    pub shape: Shape,
    /// Ports in the same non-zero group share one inferred vector length (e.g. `sum.a`, `sum.b`, `sum.out`).
    pub group: u8,
    /// An optional input may be left unwired; the block then sees `is_connected` false.
    pub optional: bool,
    /// One line that says what the port carries, with its unit.
    pub doc: String,
}

impl PortSpec {
    /// The kind of signal this port carries.
    pub fn kind(&self) -> SignalKind {
        self.shape.kind()
    }
}

mod kinds;
pub use kinds::{FlowKind, ImageKind, PortKind, Vector};

/// A port declaration of kind `K`, before it is added to a [`Ports`] list.
pub struct Port<K> {
    spec: PortSpec,
    kind: PhantomData<K>,
}

impl<K> Port<K> {
    fn with(name: &str, shape: Shape, group: u8, doc: &str) -> Self {
        Port {
            spec: PortSpec {
                name: name.into(),
                shape,
                group,
                optional: false,
                doc: doc.into(),
            },
            kind: PhantomData,
        }
    }
    /// Marks an input as optional (it may be left unwired; the block then sees a zero signal).
    pub fn optional(mut self) -> Self {
        self.spec.optional = true;
        self
    }
}

impl Port<Vector> {
    /// A vector port of fixed length `len`; `doc` says what it carries, with its unit.
    pub fn vector(name: &str, len: usize, doc: &str) -> Self {
        Port::with(name, Shape::Vector(Some(len)), 0, doc)
    }
    /// A scalar port (a vector of length 1).
    pub fn scalar(name: &str, doc: &str) -> Self {
        Port::vector(name, 1, doc)
    }
    /// A vector port whose length is inferred from the wiring; ports sharing a non-zero `group`
    /// share one length.
    pub fn inferred(name: &str, group: u8, doc: &str) -> Self {
        Port::with(name, Shape::Vector(None), group, doc)
    }
}

impl Port<ImageKind> {
    /// An image port of `width` × `height` pixels.
    pub fn image(name: &str, width: usize, height: usize, doc: &str) -> Self {
        Port::with(name, Shape::Image { width, height }, 0, doc)
    }
}

impl Port<FlowKind> {
    /// A flow-set port of at most `capacity` point pairs.
    pub fn flow(name: &str, capacity: usize, doc: &str) -> Self {
        Port::with(name, Shape::Flow { capacity }, 0, doc)
    }
}

/// Handle of a declared input port of kind `K` (returned by [`Ports::input`]).
pub struct In<K = Vector>(usize, PhantomData<K>);
/// Handle of a declared output port of kind `K` (returned by [`Ports::output`]).
pub struct Out<K = Vector>(usize, PhantomData<K>);
/// Handle of a declared event (returned by [`Ports::event`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Event(usize);

macro_rules! handle_traits {
    ($h:ident) => {
        impl<K> Clone for $h<K> {
            fn clone(&self) -> Self {
                *self
            }
        }
        impl<K> Copy for $h<K> {}
        impl<K> fmt::Debug for $h<K> {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "{}({})", stringify!($h), self.0)
            }
        }
        impl<K> PartialEq for $h<K> {
            fn eq(&self, o: &Self) -> bool {
                self.0 == o.0
            }
        }
    };
}
handle_traits!(In);
handle_traits!(Out);

/// Any input handle, whatever its kind: what [`Ports::output`] takes as the list of inputs an
/// output depends on.
pub trait AnyInput {
    /// Position of the input in the declaration.
    fn position(&self) -> usize;
}

impl<K> AnyInput for In<K> {
    fn position(&self) -> usize {
        self.0
    }
}

/// Which inputs an output depends on within the tick.
#[derive(Clone, Debug, PartialEq)]
enum Deps {
    /// Every input (the conservative default of Drake).
    All,
    /// Exactly these inputs (positions).
    Only(Vec<usize>),
}

/// A block's ports, feedthrough and events, declared once. The handles it returns are what the
/// block uses to read inputs, write outputs and raise events.
///
/// ```
/// use servoflow_core::block::{Port, Ports};
/// let mut p = Ports::new();
/// let x = p.input(Port::inferred("in", 1, "input x"));
/// let y = p.output(Port::inferred("out", 1, "k·x"), &[&x]);
/// let clipped = p.event("clipped");
/// assert_eq!(p.inputs()[0].name, "in");
/// assert!(p.feedthrough(0, 0));
/// assert_eq!(p.events(), ["clipped"]);
/// # let _ = (y, clipped);
/// ```
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Ports {
    inputs: Vec<PortSpec>,
    outputs: Vec<PortSpec>,
    deps: Vec<Deps>,
    events: Vec<&'static str>,
}

impl Ports {
    /// An empty declaration.
    pub fn new() -> Self {
        Ports::default()
    }
    /// Declares an input port; returns its handle.
    pub fn input<K: PortKind>(&mut self, port: Port<K>) -> In<K> {
        self.inputs.push(port.spec);
        In(self.inputs.len() - 1, PhantomData)
    }
    /// Declares an output port that depends, within the tick, on exactly the inputs `depends_on`
    /// (empty: no direct feedthrough — the output comes from the state alone); returns its handle.
    pub fn output<K: PortKind>(&mut self, port: Port<K>, depends_on: &[&dyn AnyInput]) -> Out<K> {
        self.outputs.push(port.spec);
        let mut d: Vec<usize> = depends_on.iter().map(|i| i.position()).collect();
        d.sort_unstable();
        d.dedup();
        self.deps.push(Deps::Only(d));
        Out(self.outputs.len() - 1, PhantomData)
    }
    /// Declares an output port that depends on every input of the block (the conservative choice
    /// when the dependence is not known precisely); returns its handle.
    pub fn output_on_all<K: PortKind>(&mut self, port: Port<K>) -> Out<K> {
        self.outputs.push(port.spec);
        self.deps.push(Deps::All);
        Out(self.outputs.len() - 1, PhantomData)
    }
    /// Declares an event the block may raise (a measurement lost, a clamp hit, a guard tripped, ...).
    pub fn event(&mut self, name: &'static str) -> Event {
        self.events.push(name);
        Event(self.events.len() - 1)
    }
    /// Declared inputs, in order.
    pub fn inputs(&self) -> &[PortSpec] {
        &self.inputs
    }
    /// Declared outputs, in order.
    pub fn outputs(&self) -> &[PortSpec] {
        &self.outputs
    }
    /// Names of the declared events, in order.
    pub fn events(&self) -> &[&'static str] {
        &self.events
    }
    /// Whether output `output` depends on input `input` within the same tick (by position).
    pub fn feedthrough(&self, input: usize, output: usize) -> bool {
        match self.deps.get(output) {
            Some(Deps::All) => input < self.inputs.len(),
            Some(Deps::Only(d)) => d.binary_search(&input).is_ok(),
            None => false,
        }
    }
}

/// Read access to a block's inputs during a tick: the signals its inputs are wired to, borrowed
/// from the scheduler's storage (or a test harness's), and whether each input is wired. Blocks read
/// with the handles their [`Ports`] returned: [`get`](Inputs::get), [`vector`](Inputs::vector),
/// [`scalar`](Inputs::scalar), [`image`](Inputs::image), [`flow`](Inputs::flow),
/// [`is_connected`](Inputs::is_connected).
///
/// A concrete type (not a trait object), so that a read inlines into the block: the storage is one
/// list of signals with the reading block's own outputs cut out of it (they are being written),
/// i.e. the part before them and the part after them, and each input is one index into it.
#[derive(Clone, Copy)]
pub struct Inputs<'a> {
    /// `signals[..start]`: the storage before the block's own outputs.
    lo: &'a [Signal],
    /// `signals[end..]`: the storage after them.
    hi: &'a [Signal],
    /// Index of `hi[0]` in the storage.
    end: usize,
    /// Per input, its index into the storage; an input past the end of `srcs` reads its own
    /// position (the plain list of [`Inputs::new`]).
    srcs: &'a [usize],
    /// Per input, whether it is wired.
    connected: &'a [bool],
}

impl<'a> Inputs<'a> {
    /// Inputs read from a plain list: `signals[i]` is input i (in declaration order) and
    /// `connected[i]` whether it counts as wired. For test harnesses and other drivers of a block.
    pub fn new(signals: &'a [Signal], connected: &'a [bool]) -> Self {
        Inputs {
            lo: signals,
            hi: &[],
            end: signals.len(),
            srcs: &[],
            connected,
        }
    }

    /// Inputs read from one signal storage around the reading block's own outputs
    /// `signals[start..end]`: `before` is `signals[..start]`, `after` is `signals[end..]`, input i
    /// reads `signals[srcs[i]]` (never an index in `start..end`: those signals are being written)
    /// and `connected[i]` says whether it is wired. This is the scheduler's view.
    pub fn around(
        before: &'a [Signal],
        after: &'a [Signal],
        end: usize,
        srcs: &'a [usize],
        connected: &'a [bool],
    ) -> Self {
        Inputs {
            lo: before,
            hi: after,
            end,
            srcs,
            connected,
        }
    }

    /// The signal on the input at `position` (a zero signal of the right shape if it is optional
    /// and unwired).
    #[inline(always)]
    fn signal_at(&self, position: usize) -> &'a Signal {
        let g = match self.srcs.get(position) {
            Some(&g) => g,
            None => position,
        };
        match self.lo.get(g) {
            Some(s) => s,
            None => &self.hi[g - self.end],
        }
    }

    /// The value on input `h`.
    #[inline]
    pub fn get<K: PortKind>(&self, h: In<K>) -> K::Ref<'a> {
        K::read(self.signal_at(h.0))
    }
    /// The vector on input `h`.
    #[inline]
    pub fn vector(&self, h: In<Vector>) -> &'a [f64] {
        Vector::read(self.signal_at(h.0))
    }
    /// The first element of the vector on input `h` (for scalar ports).
    #[inline]
    pub fn scalar(&self, h: In<Vector>) -> f64 {
        self.vector(h)[0]
    }
    /// The image on input `h`.
    #[inline]
    pub fn image(&self, h: In<ImageKind>) -> &'a Image {
        ImageKind::read(self.signal_at(h.0))
    }
    /// The flow set on input `h`.
    #[inline]
    pub fn flow(&self, h: In<FlowKind>) -> &'a FlowSet {
        FlowKind::read(self.signal_at(h.0))
    }
    /// Whether input `h` is wired (always true for an input that is not optional).
    #[inline]
    pub fn is_connected<K>(&self, h: In<K>) -> bool {
        self.connected[h.0]
    }
}

/// Write access to a block's outputs during [`Block::output`].
pub struct Outputs<'a> {
    pub(crate) signals: &'a mut [Signal],
}

impl<'a> Outputs<'a> {
    /// Wraps a slice of output signals, in declaration order (used by the scheduler and the test kit).
    #[inline]
    pub fn new(signals: &'a mut [Signal]) -> Self {
        Outputs { signals }
    }
    /// The value of output `h`, for writing.
    #[inline]
    pub fn get<K: PortKind>(&mut self, h: Out<K>) -> K::Mut<'_> {
        K::write(&mut self.signals[h.0])
    }
    /// The vector of output `h` (length fixed at build).
    #[inline]
    pub fn vector(&mut self, h: Out<Vector>) -> &mut [f64] {
        Vector::write(&mut self.signals[h.0])
    }
    /// Writes `values` into output `h` (lengths must match).
    #[inline]
    pub fn set(&mut self, h: Out<Vector>, values: &[f64]) {
        self.vector(h).copy_from_slice(values)
    }
    /// Writes a scalar into output `h` (a length-1 port).
    #[inline]
    pub fn set_scalar(&mut self, h: Out<Vector>, value: f64) {
        self.vector(h)[0] = value
    }
    /// The image of output `h`, for writing.
    #[inline]
    pub fn image(&mut self, h: Out<ImageKind>) -> &mut Image {
        ImageKind::write(&mut self.signals[h.0])
    }
    /// The flow set of output `h`, for writing.
    #[inline]
    pub fn flow(&mut self, h: Out<FlowKind>) -> &mut FlowSet {
        FlowKind::write(&mut self.signals[h.0])
    }
}

/// Per-tick flags for the events a block declared. Raising an event several times in one tick
/// counts once: the summary reports in how many ticks each event happened.
pub struct Events<'a> {
    pub(crate) flags: &'a mut [bool],
}

impl<'a> Events<'a> {
    /// Wraps a slice of event flags, in declaration order (used by the scheduler and the test kit).
    #[inline]
    pub fn new(flags: &'a mut [bool]) -> Self {
        Events { flags }
    }
    /// Marks event `e` as having happened in this tick.
    #[inline]
    pub fn raise(&mut self, e: Event) {
        if let Some(f) = self.flags.get_mut(e.0) {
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
    /// Which inputs are wired, in declaration order.
    pub connected: Vec<bool>,
    /// The block's instance name in the pipeline (for the block's own messages).
    pub name: String,
}

impl Setup {
    /// The resolved length of vector input `h` (inferred ports get theirs from the wiring).
    pub fn input_len(&self, h: In<Vector>) -> usize {
        match self.input_shapes.get(h.0) {
            Some(Shape::Vector(Some(n))) => *n,
            _ => 0,
        }
    }
    /// The resolved length of vector output `h`.
    pub fn output_len(&self, h: Out<Vector>) -> usize {
        match self.output_shapes.get(h.0) {
            Some(Shape::Vector(Some(n))) => *n,
            _ => 0,
        }
    }
    /// Whether input `h` is wired.
    pub fn is_connected<K>(&self, h: In<K>) -> bool {
        self.connected.get(h.0).copied().unwrap_or(false)
    }
}

/// A box of a block diagram. Object safe: pipelines hold `Box<dyn Block>`.
///
/// Contract:
/// - [`ports`](Block::ports) is the one declaration of the block's inputs, outputs, feedthrough
///   and events (build it in the constructor; it must not change afterwards).
/// - [`output`](Block::output) computes the outputs from the state and the inputs it declared as
///   feedthrough; it must not change the state (the scheduler may call it several times per tick
///   when it iterates a `fixed_point` loop).
/// - [`update`](Block::update) advances the state from the state and the inputs of this tick; it
///   runs once per active tick, after every block's `output`.
/// - Nothing allocates in `output` or `update`: size buffers in [`allocate`](Block::allocate).
///
/// ```
/// use servoflow_core::block::{Block, Events, In, Inputs, Out, Outputs, Port, Ports, Tick};
/// /// Doubles its input (a block with direct feedthrough and no state).
/// struct Double { ports: Ports, x: In, y: Out }
/// impl Double {
///     fn new() -> Self {
///         let mut ports = Ports::new();
///         let x = ports.input(Port::inferred("in", 1, "x"));
///         let y = ports.output(Port::inferred("out", 1, "2x"), &[&x]);
///         Double { ports, x, y }
///     }
/// }
/// impl Block for Double {
///     fn ports(&self) -> &Ports { &self.ports }
///     fn has_update(&self) -> bool { false }
///     fn output(&mut self, _t: &Tick, inp: &Inputs, out: &mut Outputs, _ev: &mut Events) {
///         for (o, xi) in out.vector(self.y).iter_mut().zip(inp.vector(self.x)) { *o = 2.0 * xi; }
///     }
/// }
/// let b: Box<dyn Block> = Box::new(Double::new());
/// assert!(b.feedthrough(0, 0));
/// ```
pub trait Block: Send {
    /// The block's ports, feedthrough and events, declared once.
    fn ports(&self) -> &Ports;
    /// Called once after wiring, before the first tick: size buffers, seed generators, reset state.
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        let _ = setup;
        Ok(())
    }
    /// Computes the outputs of this tick (see the trait's contract).
    fn output(&mut self, tick: &Tick, inputs: &Inputs, outputs: &mut Outputs, events: &mut Events);
    /// Whether [`update`](Block::update) does anything. Stateless blocks return `false` so the
    /// scheduler skips the call (it is most of their per-tick cost).
    fn has_update(&self) -> bool {
        true
    }
    /// Advances the state over this tick (see the trait's contract). Stateless blocks keep the default.
    fn update(&mut self, tick: &Tick, inputs: &Inputs, events: &mut Events) {
        let _ = (tick, inputs, events);
    }
    /// Checks the parameters against the block's sample period `dt` (s), when the pipeline is
    /// loaded (so `validate` reports it at the parameter's position): a transport delay in seconds
    /// that is not a whole number of ticks, say. The default accepts every period.
    fn check_period(&self, dt: f64) -> Result<(), PeriodMismatch> {
        let _ = dt;
        Ok(())
    }
    /// Bytes of the buffers [`allocate`](Block::allocate) will size from the params (frames,
    /// scratch images; not the output signals), counted into the pipeline's memory limit
    /// ([`MAX_SIGNAL_BYTES`](crate::limits::MAX_SIGNAL_BYTES)) before anything is allocated.
    fn buffer_bytes(&self) -> u64 {
        0
    }
}

/// A parameter that does not fit the block's sample period (returned by [`Block::check_period`]).
#[derive(Clone, Debug, PartialEq)]
pub struct PeriodMismatch {
    /// The parameter at fault (its value's position is reported).
    pub param: &'static str,
    /// What is wrong and what to change.
    pub message: String,
}

impl dyn Block + '_ {
    /// Declared inputs, in order (from [`Block::ports`]).
    pub fn inputs(&self) -> &[PortSpec] {
        self.ports().inputs()
    }
    /// Declared outputs, in order.
    pub fn outputs(&self) -> &[PortSpec] {
        self.ports().outputs()
    }
    /// Whether output `output` depends on input `input` within the same tick (by position).
    pub fn feedthrough(&self, input: usize, output: usize) -> bool {
        self.ports().feedthrough(input, output)
    }
    /// Names of the events this block may raise, in order.
    pub fn events(&self) -> &[&'static str] {
        self.ports().events()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_depends_on_exactly_the_declared_inputs() {
        let mut p = Ports::new();
        let a = p.input(Port::scalar("a", "a"));
        let b = p.input(Port::scalar("b", "b"));
        let _c = p.input(Port::image("c", 2, 2, "c"));
        p.output(Port::scalar("x", "x"), &[&b]);
        p.output(Port::scalar("y", "y"), &[&b, &a, &b]);
        p.output(Port::scalar("z", "z"), &[]);
        p.output_on_all(Port::scalar("w", "w"));
        assert!(!p.feedthrough(0, 0) && p.feedthrough(1, 0) && !p.feedthrough(2, 0));
        assert!(p.feedthrough(0, 1) && p.feedthrough(1, 1) && !p.feedthrough(2, 1));
        assert!((0..3).all(|i| !p.feedthrough(i, 2)));
        assert!((0..3).all(|i| p.feedthrough(i, 3)));
        assert!(!p.feedthrough(3, 3) && !p.feedthrough(0, 4));
    }

    #[test]
    fn handles_index_their_declaration() {
        let mut p = Ports::new();
        let a = p.input(Port::vector("a", 2, "a"));
        let b = p.input(Port::vector("b", 1, "b").optional());
        let y = p.output(Port::vector("y", 2, "y"), &[&a]);
        let e0 = p.event("e0");
        let e1 = p.event("e1");
        let signals = [Signal::Vector(vec![1.0, 2.0]), Signal::Vector(vec![0.0])];
        let inp = Inputs::new(&signals, &[true, false]);
        assert_eq!(inp.vector(a), [1.0, 2.0]);
        assert!(inp.is_connected(a) && !inp.is_connected(b));
        let mut sig = vec![Signal::Vector(vec![0.0, 0.0])];
        Outputs::new(&mut sig).set(y, &[3.0, 4.0]);
        assert_eq!(sig[0].as_vector(), [3.0, 4.0]);
        let mut flags = [false, false];
        Events::new(&mut flags).raise(e1);
        assert_eq!(flags, [false, true]);
        assert_ne!(e0, e1);
        assert!(p.inputs()[1].optional);
    }
}
