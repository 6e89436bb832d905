//! Fixed limits on every size that a pipeline file controls, checked during validation so that an
//! oversized value is refused up front with its position (never an allocation failure at run
//! time). Each limit is documented in `docs/reliability.md`; raise one here if a real experiment
//! needs it.

/// Most elements a vector parameter or a vector port may have (a `constant`'s `value`, a `sine`'s
/// arrays, a `white_noise`'s `size`): 65 536 f64 = 512 KiB per signal.
pub const MAX_VECTOR_LEN: usize = 65_536;

/// Most samples a block may hold in a delay line or history buffer (a latency in frames, a
/// transport delay in ticks): 1 000 000.
pub const MAX_HISTORY: u64 = 1_000_000;

/// Most point pairs a block may hold per tick (the capacity of a flow-set port, a block's point
/// list): 10 000.
pub const MAX_POINTS: usize = 10_000;

/// Largest side, in elements, of an image signal a block may produce: 8 192.
pub const MAX_IMAGE_SIDE: usize = 8_192;

/// Most values (ticks × recorded columns) a run may record: 50 000 000 f64 = 400 MB, so that
/// the recording and its `signals.csv` fit a 4 GB address space. Checked before the run starts;
/// record fewer signals (`[record] signals = [...]`), use a larger `dt` or a shorter run.
pub const MAX_RECORDED_VALUES: u64 = 50_000_000;

/// Most seeds `ablate --seeds N` may run.
pub const MAX_SEEDS: u64 = 100_000;

/// Most points a `--sweep` may have (a list or `start:stop:count`).
pub const MAX_SWEEP_POINTS: usize = 10_000;

/// Most runs one ablation grid may have (variants × sweep points × seeds).
pub const MAX_GRID_RUNS: u64 = 1_000_000;

/// Most bytes of buffers one block may size from its params (frames kept for a latency, a
/// scratch image), and most bytes of one delayed wire's delay line (`delay` × the bytes of its
/// signal): 1 GiB, so that a pipeline holding such a buffer still fits a 4 GB address space.
/// Checked when the pipeline is built; the message names the key to lower.
pub const MAX_BLOCK_BUFFER_BYTES: u64 = 1 << 30;

/// Most bytes all the signals and buffers of a pipeline may hold together (every output port's
/// value, every delay line and every block's
/// [`buffer_bytes`](crate::block::Block::buffer_bytes)): 1.5 GiB (room for the largest single
/// buffer, [`MAX_BLOCK_BUFFER_BYTES`], and the rest of the pipeline), so that with the recording
/// ([`MAX_RECORDED_VALUES`]) and its CSV text a run fits a 4 GB address space. Checked when the
/// pipeline is built.
pub const MAX_SIGNAL_BYTES: u64 = 3 << 29;
