//! Signals carried by wires: f64 vectors (fixed length per port), 8-bit grey images and flow sets.
//! Every signal is allocated once when the pipeline is built; ticks only overwrite it.

use std::fmt;

/// The kind of a signal, independent of its size.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SignalKind {
    /// A vector of f64 (a scalar is length 1).
    Vector,
    /// An 8-bit grey image.
    Image,
    /// A set of tracked point pairs (previous and current position, with a validity mask).
    Flow,
}

impl fmt::Display for SignalKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            SignalKind::Vector => "vector",
            SignalKind::Image => "image",
            SignalKind::Flow => "flow",
        })
    }
}

/// The shape of a port's signal.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    /// A vector of this many f64; `None` means inferred from the wiring.
    Vector(Option<usize>),
    /// An image of `width` × `height` pixels.
    Image {
        /// Width in pixels.
        width: usize,
        /// Height in pixels.
        height: usize,
    },
    /// A flow set of at most `capacity` point pairs.
    Flow {
        /// Maximum number of point pairs.
        capacity: usize,
    },
}

impl Shape {
    /// The signal kind of this shape.
    pub fn kind(&self) -> SignalKind {
        match self {
            Shape::Vector(_) => SignalKind::Vector,
            Shape::Image { .. } => SignalKind::Image,
            Shape::Flow { .. } => SignalKind::Flow,
        }
    }
    /// Whether two resolved shapes may be wired together. A flow of capacity n fits an input of capacity ≥ n.
    pub fn fits(&self, input: &Shape) -> bool {
        match (self, input) {
            (Shape::Flow { capacity: a }, Shape::Flow { capacity: b }) => a <= b,
            _ => self == input,
        }
    }
    /// Allocates a zeroed signal of this shape (an unresolved vector becomes length 0).
    pub fn allocate(&self) -> Signal {
        match *self {
            Shape::Vector(n) => Signal::Vector(vec![0.0; n.unwrap_or(0)]),
            Shape::Image { width, height } => Signal::Image(Image::new(width, height)),
            Shape::Flow { capacity } => Signal::Flow(FlowSet::with_capacity(capacity)),
        }
    }
}

impl fmt::Display for Shape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Shape::Vector(Some(n)) => write!(f, "vector[{n}]"),
            Shape::Vector(None) => write!(f, "vector[n]"),
            Shape::Image { width, height } => write!(f, "image[{width}x{height}]"),
            Shape::Flow { capacity } => write!(f, "flow[{capacity}]"),
        }
    }
}

/// An 8-bit grey image, row-major, `width` × `height` bytes.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Pixel intensities, row-major (`data[v * width + u]`).
    pub data: Vec<u8>,
    /// Increments each time a new frame is written (a held frame keeps its number).
    pub frame: u64,
}

impl Image {
    /// A black image.
    pub fn new(width: usize, height: usize) -> Self {
        Image {
            width,
            height,
            data: vec![0; width * height],
            frame: 0,
        }
    }
}

/// Tracked point pairs from the previous to the current sample, in the plane coordinates (and
/// unit) the producing block documents.
#[derive(Clone, Debug, PartialEq)]
pub struct FlowSet {
    /// Positions at the previous sample.
    pub prev: Vec<[f64; 2]>,
    /// Positions at the current sample.
    pub cur: Vec<[f64; 2]>,
    /// Whether pair i is a valid track.
    pub valid: Vec<bool>,
    /// Identity of track i: a consumer that filters per track restarts its filter when the id changes
    /// (a re-seeded track).
    pub ids: Vec<u64>,
    /// Number of pairs in use (≤ capacity).
    pub len: usize,
    /// Time between the two frames (s); 0 when there is no previous frame yet.
    pub interval: f64,
}

impl FlowSet {
    /// An empty flow set with room for `capacity` pairs.
    pub fn with_capacity(capacity: usize) -> Self {
        FlowSet {
            prev: vec![[0.0; 2]; capacity],
            cur: vec![[0.0; 2]; capacity],
            valid: vec![false; capacity],
            ids: vec![0; capacity],
            len: 0,
            interval: 0.0,
        }
    }
    /// Maximum number of pairs.
    pub fn capacity(&self) -> usize {
        self.cur.len()
    }
    /// Number of valid pairs.
    pub fn valid_count(&self) -> usize {
        self.valid[..self.len].iter().filter(|v| **v).count()
    }
}

/// A signal value held by an output port.
#[derive(Clone, Debug, PartialEq)]
pub enum Signal {
    /// f64 vector.
    Vector(Vec<f64>),
    /// Grey image.
    Image(Image),
    /// Flow set.
    Flow(FlowSet),
}

impl Default for Signal {
    fn default() -> Self {
        Signal::Vector(Vec::new())
    }
}

impl Signal {
    /// The vector, or an empty slice for non-vector signals.
    pub fn as_vector(&self) -> &[f64] {
        match self {
            Signal::Vector(v) => v,
            _ => &[],
        }
    }
    /// The mutable vector, or an empty slice for non-vector signals.
    pub fn as_vector_mut(&mut self) -> &mut [f64] {
        match self {
            Signal::Vector(v) => v,
            _ => &mut [],
        }
    }
    /// The image, if this is one.
    pub fn as_image(&self) -> Option<&Image> {
        match self {
            Signal::Image(i) => Some(i),
            _ => None,
        }
    }
    /// The mutable image, if this is one.
    pub fn as_image_mut(&mut self) -> Option<&mut Image> {
        match self {
            Signal::Image(i) => Some(i),
            _ => None,
        }
    }
    /// The flow set, if this is one.
    pub fn as_flow(&self) -> Option<&FlowSet> {
        match self {
            Signal::Flow(f) => Some(f),
            _ => None,
        }
    }
    /// The mutable flow set, if this is one.
    pub fn as_flow_mut(&mut self) -> Option<&mut FlowSet> {
        match self {
            Signal::Flow(f) => Some(f),
            _ => None,
        }
    }
    /// Copies `other` into `self` without allocating (shapes are equal by construction).
    pub fn copy_from(&mut self, other: &Signal) {
        match (self, other) {
            (Signal::Vector(a), Signal::Vector(b)) if a.len() == b.len() => a.copy_from_slice(b),
            (Signal::Image(a), Signal::Image(b)) if a.data.len() == b.data.len() => {
                a.data.copy_from_slice(&b.data);
                a.frame = b.frame;
            }
            (Signal::Flow(a), Signal::Flow(b)) if a.capacity() >= b.len => {
                a.prev[..b.len].copy_from_slice(&b.prev[..b.len]);
                a.cur[..b.len].copy_from_slice(&b.cur[..b.len]);
                a.valid[..b.len].copy_from_slice(&b.valid[..b.len]);
                a.ids[..b.len].copy_from_slice(&b.ids[..b.len]);
                a.len = b.len;
                a.interval = b.interval;
            }
            (a, b) => a.clone_from(b),
        }
    }
    /// Sets every element to zero.
    pub fn zero(&mut self) {
        match self {
            Signal::Vector(v) => v.iter_mut().for_each(|x| *x = 0.0),
            Signal::Image(i) => i.data.iter_mut().for_each(|x| *x = 0),
            Signal::Flow(f) => f.len = 0,
        }
    }
    /// Largest absolute element-wise difference between two vector signals (∞ if the lengths differ,
    /// NaN-aware: a NaN anywhere gives ∞). Non-vector signals compare as 0.
    pub fn max_abs_diff(&self, other: &Signal) -> f64 {
        match (self, other) {
            (Signal::Vector(a), Signal::Vector(b)) => {
                if a.len() != b.len() {
                    return f64::INFINITY;
                }
                let mut m = 0.0f64;
                for (x, y) in a.iter().zip(b) {
                    let d = (x - y).abs();
                    if d.is_nan() {
                        return f64::INFINITY;
                    }
                    m = m.max(d);
                }
                m
            }
            _ => 0.0,
        }
    }
}

/// Appends `v` to `data`. The short vectors of most ports (1, 2, 3 or 6 elements) are copied
/// inline: for them a `memcpy` call costs more than the copy itself. The arms differ in speed only
/// (the same values either way).
#[inline(always)]
pub(crate) fn extend_short(data: &mut Vec<f64>, v: &[f64]) {
    match v {
        &[a] => data.push(a),
        &[a, b] => data.extend_from_slice(&[a, b]),
        &[a, b, c] => data.extend_from_slice(&[a, b, c]),
        &[a, b, c, d, e, f] => data.extend_from_slice(&[a, b, c, d, e, f]),
        longer => data.extend_from_slice(longer),
    }
}
