//! Fixed limits on every size that a pipeline file controls, checked during validation so that an
//! oversized value is refused up front with its position (never an allocation failure at run
//! time). Each limit is documented in `docs/reliability.md`; raise one here if a real experiment
//! needs it.

/// Most elements a vector parameter or a vector port may have (a `constant`'s `value`, a `sine`'s
/// arrays, a `white_noise`'s `size`): 65 536 f64 = 512 KiB per signal.
pub const MAX_VECTOR_LEN: usize = 65_536;

/// Most samples a block may hold in a delay line or history buffer (a camera latency in frames, a
/// transport delay in ticks): 1 000 000.
pub const MAX_HISTORY: u64 = 1_000_000;

/// Most points a block may track or render per frame (LK flow points, a dot patch): 10 000.
pub const MAX_POINTS: usize = 10_000;

/// Largest image side in pixels a camera block may render: 8 192.
pub const MAX_IMAGE_SIDE: usize = 8_192;
