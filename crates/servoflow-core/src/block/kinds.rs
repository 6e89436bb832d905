//! The signal kinds a port handle is typed with, and how a block reads and writes them.

use crate::signal::{FlowSet, Image, Signal, SignalKind};

/// The signal kinds a port handle can be typed with: [`Vector`], [`ImageKind`], [`FlowKind`].
pub trait PortKind: 'static {
    /// What a block reads from an input of this kind.
    type Ref<'a>;
    /// What a block writes into an output of this kind.
    type Mut<'a>;
    /// Reads a signal of this kind (the wiring check guarantees the kind).
    fn read(s: &Signal) -> Self::Ref<'_>;
    /// Writes a signal of this kind.
    fn write(s: &mut Signal) -> Self::Mut<'_>;
}

/// A vector of f64 (a scalar is length 1).
#[derive(Clone, Copy, Debug)]
pub struct Vector;
/// An 8-bit grey image ([`Image`]).
#[derive(Clone, Copy, Debug)]
pub struct ImageKind;
/// A set of tracked point pairs ([`FlowSet`]).
#[derive(Clone, Copy, Debug)]
pub struct FlowKind;

#[cold]
#[inline(never)]
fn kind_bug(want: &str, got: &Signal) -> ! {
    // Unreachable for a built model: the wiring check only connects ports of the same kind and the
    // engine allocates every signal from the port's declared shape.
    unreachable!(
        "port declared as {want} carries a {:?} signal",
        got_kind(got)
    )
}

fn got_kind(s: &Signal) -> SignalKind {
    match s {
        Signal::Vector(_) => SignalKind::Vector,
        Signal::Image(_) => SignalKind::Image,
        Signal::Flow(_) => SignalKind::Flow,
    }
}

impl PortKind for Vector {
    type Ref<'a> = &'a [f64];
    type Mut<'a> = &'a mut [f64];
    #[inline]
    fn read(s: &Signal) -> &[f64] {
        match s {
            Signal::Vector(v) => v,
            other => kind_bug("vector", other),
        }
    }
    #[inline]
    fn write(s: &mut Signal) -> &mut [f64] {
        match s {
            Signal::Vector(v) => v,
            other => kind_bug("vector", other),
        }
    }
}

impl PortKind for ImageKind {
    type Ref<'a> = &'a Image;
    type Mut<'a> = &'a mut Image;
    #[inline]
    fn read(s: &Signal) -> &Image {
        match s {
            Signal::Image(i) => i,
            other => kind_bug("image", other),
        }
    }
    #[inline]
    fn write(s: &mut Signal) -> &mut Image {
        match s {
            Signal::Image(i) => i,
            other => kind_bug("image", other),
        }
    }
}

impl PortKind for FlowKind {
    type Ref<'a> = &'a FlowSet;
    type Mut<'a> = &'a mut FlowSet;
    #[inline]
    fn read(s: &Signal) -> &FlowSet {
        match s {
            Signal::Flow(f) => f,
            other => kind_bug("flow", other),
        }
    }
    #[inline]
    fn write(s: &mut Signal) -> &mut FlowSet {
        match s {
            Signal::Flow(f) => f,
            other => kind_bug("flow", other),
        }
    }
}
