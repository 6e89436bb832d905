//! The memory bound checked when a pipeline is loaded (`model/memory.rs`, issue 10): one delayed
//! wire's delay line against `MAX_BLOCK_BUFFER_BYTES` (2³⁰ bytes) and the total of every output,
//! delay line and block buffer against `MAX_SIGNAL_BYTES` (3·2²⁹ bytes), each met exactly and
//! exceeded by one, with the position and the byte counts of the message. The pipelines are only
//! loaded, never allocated.

use servoflow_core::block::{FlowKind, ImageKind, In, Out, Port, Ports};
use servoflow_core::diag::Diagnostics;
use servoflow_core::limits::{MAX_BLOCK_BUFFER_BYTES, MAX_SIGNAL_BYTES};
use servoflow_core::registry::BlockType;
use servoflow_core::{Block, Events, Inputs, LoadOptions, Outputs, Tick};

use crate::common;

servoflow_core::params! {
    /// The sizes of a `sized` test block.
    pub struct SizedParams {
        /// elements of its vector output (8 bytes each) and of its optional input
        len: usize = 1;
        /// bytes of buffers it declares (`Block::buffer_bytes`)
        bytes: usize = 0;
        /// also an image output of 5 × 7 px and a flow output of 11 pairs
        more: bool = false;
    }
}

/// A block that computes nothing and declares the sizes of its params.
struct Sized {
    ports: Ports,
    bytes: u64,
}

impl Block for Sized {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, _: &Inputs, _: &mut Outputs, _: &mut Events) {}
    fn buffer_bytes(&self) -> u64 {
        self.bytes
    }
}

fn sized(p: SizedParams) -> Result<Sized, servoflow_core::registry::BuildError> {
    let mut ports = Ports::new();
    let _: In = ports.input(Port::vector("in", p.len, "read by nothing").optional());
    let _: Out = ports.output(Port::vector("out", p.len, "zeros"), &[]);
    if p.more {
        let _: Out<ImageKind> = ports.output(Port::image("img", 5, 7, "black"), &[]);
        let _: Out<FlowKind> = ports.output(Port::flow("flow", 11, "empty"), &[]);
    }
    Ok(Sized {
        ports,
        bytes: p.bytes as u64,
    })
}

/// Loads `body` (after a `[run]` table) with the standard blocks and `sized`.
fn load(body: &str) -> Result<servoflow_core::Model, Diagnostics> {
    let text = common::pipeline(1.0, 1.0, body);
    common::load_with(
        &text,
        &LoadOptions::default(),
        [BlockType::of("sized", "test", sized)],
    )
}

/// The only error of a rejected `body`, as (line, message).
fn only_error(body: &str) -> (usize, String) {
    let errs = load(body).err().expect("the pipeline must be rejected").0;
    assert_eq!(errs.len(), 1, "{errs:#?}");
    (errs[0].line, errs[0].message.clone())
}

/// The 1-based line of the first `needle` in `body` once loaded (3 lines of `[run]` first).
fn line_of(body: &str, needle: &str) -> usize {
    let at = body.find(needle).expect("needle in body");
    3 + body[..at].matches('\n').count() + 1
}

/// `[blocks.NAME] type = "sized"` with `params`.
fn block(name: &str, params: &str) -> String {
    format!("[blocks.{name}]\ntype = \"sized\"\n{params}\n")
}

/// A `[[wire]]` from `from.out` to `to.in` with `delay` ticks.
fn wire(from: &str, to: &str, delay: u64) -> String {
    format!("[[wire]]\nfrom = \"{from}.out\"\nto = \"{to}.in\"\ndelay = {delay}\n")
}

/// Two blocks of 65 536-element vectors (2¹⁹ bytes each), `a.out → b.in` delayed `delay`
/// ticks, then a third block so that another table follows the wire.
fn delayed(delay: u64) -> String {
    let w = "len = 65536";
    format!(
        "{}{}{}{}",
        block("a", w),
        block("b", w),
        wire("a", "b", delay),
        block("c", "")
    )
}

#[test]
fn a_delay_line_of_exactly_the_limit_loads_and_one_tick_more_is_refused_at_its_delay_key() {
    // 2048 ticks × 2¹⁹ bytes = 2³⁰ bytes: the limit itself.
    assert_eq!(2048 * (8 * 65536), MAX_BLOCK_BUFFER_BYTES);
    load(&delayed(2048)).unwrap_or_else(|d| panic!("{d}"));
    let body = delayed(2049);
    let (line, msg) = only_error(&body);
    assert_eq!(line, line_of(&body, "delay = 2049"), "{msg}");
    assert_eq!(
        msg,
        "the delay line of [[wire]] a.out -> b.in would hold 2049 ticks × 524288 bytes = \
         1074266112 bytes, more than the 1073741824 one delay line may hold: lower the wire's \
         delay or the size of `a.out`"
    );
}

#[test]
fn a_delay_line_a_loop_policy_adds_is_refused_at_its_wire() {
    // x = a + g·x over vectors of 2²⁷ + 1 elements (2³⁰ + 8 bytes): the `delay` policy puts a
    // one-tick delay line on g.out -> s.b, whose table has no `delay` key to point at.
    let body = format!(
        "{}[blocks.s]\ntype = \"sum\"\n[blocks.g]\ntype = \"gain\"\n\
         [[wire]]\nfrom = \"a.out\"\nto = \"s.a\"\n[[wire]]\nfrom = \"s.out\"\nto = \"g.in\"\n\
         [[wire]]\nfrom = \"g.out\"\nto = \"s.b\"\n\
         [[loop]]\nblocks = [\"g\", \"s\"]\nname = \"x\"\npolicy = \"delay\"\nwire = \"g.out -> s.b\"\n",
        block("a", "len = 134217729")
    );
    let (line, msg) = only_error(&body);
    let wire_line = line_of(&body, "from = \"g.out\"") - 1;
    assert_eq!(line, wire_line, "at the wire's table: {msg}");
    assert!(
        msg.starts_with(
            "the delay line of [[wire]] g.out -> s.b would hold 1 tick × 1073741832 bytes"
        ),
        "{msg}"
    );
}

#[test]
fn a_total_of_exactly_the_limit_loads_and_one_byte_more_is_refused_at_the_largest_part() {
    // a: 8 bytes of output + its buffer; b: 8 + 2²⁹. Total = MAX_SIGNAL_BYTES exactly.
    let b = 1u64 << 29;
    let a = MAX_SIGNAL_BYTES - 16 - b;
    let body = |extra: u64| {
        format!(
            "{}{}",
            block("b", &format!("bytes = {b}")),
            block("a", &format!("bytes = {}", a + extra))
        )
    };
    load(&body(0)).unwrap_or_else(|d| panic!("{d}"));
    let text = body(1);
    let (line, msg) = only_error(&text);
    assert_eq!(line, line_of(&text, "[blocks.a]"), "at the largest: {msg}");
    assert_eq!(
        msg,
        format!(
            "the pipeline's signals and buffers would take 1610612737 bytes (every output port, \
             delay line and block buffer), more than the 1610612736 a pipeline may hold: use fewer \
             or smaller blocks (vector sizes, image sides, latencies) or shorter wire delays; this \
             one holds the most ({} bytes)",
            a + 1 + 8
        )
    );
}

#[test]
fn the_total_counts_vectors_images_flows_buffers_and_delay_lines() {
    // `m`: 3 elements (24 bytes), a 5 × 7 image (35 bytes), 11 flow pairs (41 × 11 = 451
    // bytes) and its buffer; `s` (4 elements, 32 bytes) → `t` (32 bytes) delayed 3 ticks: 96.
    let counted = 24 + 35 + 451 + 32 + 32 + 96;
    let buffer = MAX_SIGNAL_BYTES - counted;
    let body = |buffer: u64| {
        format!(
            "{}{}{}{}",
            block("m", &format!("len = 3\nmore = true\nbytes = {buffer}")),
            block("s", "len = 4"),
            block("t", "len = 4"),
            wire("s", "t", 3)
        )
    };
    load(&body(buffer)).unwrap_or_else(|d| panic!("{d}"));
    let (_, msg) = only_error(&body(buffer + 1));
    assert!(
        msg.contains("would take 1610612737 bytes")
            && msg.ends_with(&format!("({} bytes)", buffer + 1 + 24 + 35 + 451)),
        "{msg}"
    );
}

#[test]
fn the_largest_part_is_the_first_of_equal_ones_whether_block_or_delay_line() {
    // Two blocks of 2³⁰ − 8 bytes of buffer + 8 of output each: over the total, reported at
    // the first.
    let big = MAX_BLOCK_BUFFER_BYTES - 8;
    let text = format!(
        "{}{}",
        block("p", &format!("bytes = {big}")),
        block("q", &format!("bytes = {big}"))
    );
    let (line, msg) = only_error(&text);
    assert_eq!(line, line_of(&text, "[blocks.p]"), "{msg}");
    assert!(msg.ends_with("(1073741824 bytes)"), "{msg}");
    // A block of 2³⁰ bytes and a delay line of 2³⁰ bytes (2048 ticks of 2¹⁹): the block, first.
    let text = format!("{}{}", block("p", &format!("bytes = {big}")), delayed(2048));
    let (line, msg) = only_error(&text);
    assert_eq!(line, line_of(&text, "[blocks.p]"), "{msg}");
    // A smaller block: the delay line is the largest, reported at its [[wire]] table.
    let text = format!("{}{}", block("p", "bytes = 1073000000"), delayed(2048));
    let (line, msg) = only_error(&text);
    assert_eq!(line, line_of(&text, "[[wire]]"), "{msg}");
    assert!(msg.ends_with("(1073741824 bytes)"), "{msg}");
}

#[test]
fn a_block_that_declares_no_buffer_adds_only_its_outputs() {
    // A `constant` (8 bytes of output, no `buffer_bytes` of its own) and a sized block that
    // fills the rest of the total exactly: loads.
    let body = format!(
        "{}[blocks.c]\ntype = \"constant\"\n",
        block("a", &format!("bytes = {}", MAX_SIGNAL_BYTES - 16))
    );
    load(&body).unwrap_or_else(|d| panic!("{d}"));
}
