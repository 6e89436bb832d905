//! The pipeline file's own sections: `[run]`, blocks, wires and `[[loop]]` entries, each error
//! at its value with what to write instead, and each accepted value at its edge.

use crate::common;

use common::{has, messages, model, pipeline};
use servoflow_core::pipeline::LoopPolicy;

const C: &str = "[blocks.c]\ntype = \"constant\"\n";

#[test]
fn run_needs_a_positive_dt_and_duration_of_at_least_one_tick() {
    has(
        &messages(&format!("[run]\ndt = 0.1\n{C}")),
        "[run] needs `duration` (seconds, > 0)",
    );
    has(
        &messages(&format!("[run]\nduration = 1.0\n{C}")),
        "[run] needs `dt` (seconds, > 0)",
    );
    has(
        &messages(&format!("[run]\ndt = 0\nduration = 1.0\n{C}")),
        "2: [run] dt must be > 0 s, got 0",
    );
    has(
        &messages(&format!("[run]\ndt = -0.1\nduration = 1.0\n{C}")),
        "[run] dt must be > 0 s, got -0.1",
    );
    has(
        &messages(&format!("[run]\ndt = inf\nduration = 1.0\n{C}")),
        "[run] dt must be > 0 s, got inf",
    );
    has(
        &messages(&format!("[run]\ndt = \"x\"\nduration = 1.0\n{C}")),
        "[run] dt must be a number of seconds, found a string",
    );
    has(
        &messages(&format!("[run]\ndt = 0.1\nduration = 0.04\n{C}")),
        "[run] duration 0.04 s is shorter than one tick of dt 0.1 s",
    );
    has(
        &messages(&format!("[run]\ndt = 1e-9\nduration = 2.0\n{C}")),
        "more than the 1e9 a run may have",
    );
    has(
        &messages(&format!("[run]\ndt = 0.1\nduration = 1.0\nseed = -1\n{C}")),
        "[run] seed must be a non-negative integer",
    );
    // Edges: half a tick rounds up to one; exactly 1e9 ticks is allowed; seeds are kept.
    let m = model(&format!("[run]\ndt = 0.1\nduration = 0.05\nseed = 7\n{C}"));
    assert_eq!((m.def.run.ticks, m.def.run.seed), (1, 7));
    assert_eq!(
        model(&format!("[run]\ndt = 1e-9\nduration = 1.0\n{C}"))
            .def
            .run
            .ticks,
        1_000_000_000
    );
    assert_eq!(model(&pipeline(0.25, 1.0, C)).def.run.seed, 0);
}

#[test]
fn blocks_need_a_table_a_name_a_type_and_a_period_that_fits_dt() {
    has(
        &messages(&pipeline(
            0.1,
            1.0,
            "[blocks.\"a.b\"]\ntype = \"constant\"\n",
        )),
        "block name `a.b` must be non-empty and contain no `.`",
    );
    has(
        &messages(&pipeline(0.1, 1.0, "[blocks]\nc = 3\n")),
        "block `c` must be a table with type = \"...\"",
    );
    has(
        &messages(&pipeline(0.1, 1.0, "[blocks.c]\nvalue = 1\n")),
        "block `c` has no `type`: add type = \"<block type>\"",
    );
    has(
        &messages(&pipeline(0.1, 1.0, "[blocks.c]\ntype = 3\n")),
        "`type` must be a string, found an integer",
    );
    for bad in ["0", "-0.1", "\"x\""] {
        let e = messages(&pipeline(0.1, 1.0, &format!("{C}sample_period = {bad}\n")));
        has(
            &e,
            "sample_period must be a positive number of seconds (a multiple of [run] dt)",
        );
    }
    let e = messages(&pipeline(0.1, 1.0, &format!("{C}sample_period = 0.25\n")));
    has(
        &e,
        "sample_period = 0.25 s is not an integer multiple of dt = 0.1 s",
    );
    let e = messages(&pipeline(0.1, 1.0, &format!("{C}sample_period = 0.04\n")));
    has(
        &e,
        "sample_period = 0.04 s is not an integer multiple of dt = 0.1 s",
    );
    // 0.3 s is 3 ticks of 0.1 s although 0.3/0.1 ≠ 3 in f64.
    assert_eq!(
        model(&pipeline(0.1, 1.0, &format!("{C}sample_period = 0.3\n")))
            .def
            .blocks[0]
            .period,
        3
    );
    assert_eq!(
        model(&pipeline(0.1, 1.0, &format!("{C}sample_period = 0.1\n")))
            .def
            .blocks[0]
            .period,
        1
    );
}

#[test]
fn wire_delays_are_whole_ticks_up_to_the_limit() {
    let w = |d: &str| {
        pipeline(0.1, 1.0, &format!("{C}[blocks.g]\ntype = \"gain\"\n[[wire]]\nfrom = \"c.out\"\nto = \"g.in\"\ndelay = {d}\n"))
    };
    assert_eq!(model(&w("1000000")).def.wires[0].delay, 1_000_000);
    assert_eq!(model(&w("0")).def.wires[0].delay, 0);
    has(
        &messages(&w("1000001")),
        "delay = 1000001 ticks is more than the 1000000 a wire may have",
    );
    has(
        &messages(&w("-1")),
        "delay must be a non-negative integer number of ticks",
    );
    has(
        &messages(&w("1.5")),
        "delay must be a non-negative integer number of ticks",
    );
}

/// The x = 1 + 0.5·x loop with the `[[loop]]` lines `entry`.
fn looped(entry: &str) -> String {
    pipeline(
        1.0,
        1.0,
        &format!(
            "[blocks.one]\ntype = \"constant\"\nvalue = 1.0\n[blocks.s]\ntype = \"sum\"\n[blocks.g]\ntype = \"gain\"\nk = 0.5\n\
             [[wire]]\nfrom = \"one.out\"\nto = \"s.a\"\n[[wire]]\nfrom = \"s.out\"\nto = \"g.in\"\n[[wire]]\nfrom = \"g.out\"\nto = \"s.b\"\n\
             [[loop]]\n{entry}"
        ),
    )
}

#[test]
fn loop_entries_are_parsed_with_their_defaults_and_edges() {
    let m = model(&looped(
        "blocks = [\"s\", \"g\", \"s\"]\npolicy = \"fixed_point\"\n",
    ));
    let l = &m.def.loops[0];
    assert_eq!(
        (l.name.as_str(), l.blocks.clone()),
        ("g+s", vec!["g".to_string(), "s".to_string()])
    );
    assert_eq!(
        l.policy,
        LoopPolicy::FixedPoint {
            tolerance: 1e-12,
            max_iterations: 50,
            record: false
        }
    );
    let m = model(&looped("blocks = [\"s\", \"g\"]\npolicy = \"fixed_point\"\ntolerance = 1e-3\nmax_iterations = 1000000\non_nonconvergence = \"error\"\nname = \"x\"\n"));
    assert_eq!(
        m.def.loops[0].policy,
        LoopPolicy::FixedPoint {
            tolerance: 1e-3,
            max_iterations: 1_000_000,
            record: false
        }
    );
    let m = model(&looped("blocks = [\"s\", \"g\"]\npolicy = \"fixed_point\"\nmax_iterations = 1\non_nonconvergence = \"record\"\n"));
    assert_eq!(
        m.def.loops[0].policy,
        LoopPolicy::FixedPoint {
            tolerance: 1e-12,
            max_iterations: 1,
            record: true
        }
    );
    let m = model(&looped(
        "blocks = [\"s\", \"g\"]\npolicy = \"delay\"\nwire = \" g.out->s.b \"\n",
    ));
    assert!(
        matches!(&m.def.loops[0].policy, LoopPolicy::Delay { wire } if wire.0.to_string() == "g.out" && wire.1.to_string() == "s.b")
    );
}

#[test]
fn loop_entry_errors_say_what_to_write() {
    for (entry, want) in [
        (
            "policy = \"fixed_point\"\n",
            "[[loop]] needs blocks = [\"a\", \"b\", ...]",
        ),
        (
            "blocks = [\"s\", \"g\"]\n",
            "[[loop]] needs policy = \"fixed_point\" or \"delay\"",
        ),
        (
            "blocks = [\"s\", \"g\"]\npolicy = \"fixed_pint\"\n",
            "unknown loop policy `fixed_pint` (did you mean `fixed_point`?)",
        ),
        (
            "blocks = [\"s\", \"g\"]\npolicy = \"zzz\"\n",
            "unknown loop policy `zzz` (expected one of: fixed_point, delay)",
        ),
        (
            "blocks = [\"s\", \"g\"]\npolicy = 3\n",
            "unknown loop policy ``",
        ),
        (
            "blocks = [\"s\", \"g\"]\npolicy = \"fixed_point\"\ntolerance = 0\n",
            "tolerance must be a positive number",
        ),
        (
            "blocks = [\"s\", \"g\"]\npolicy = \"fixed_point\"\ntolerance = \"x\"\n",
            "tolerance must be a positive number",
        ),
        (
            "blocks = [\"s\", \"g\"]\npolicy = \"fixed_point\"\nmax_iterations = 0\n",
            "max_iterations must be an integer ≥ 1",
        ),
        (
            "blocks = [\"s\", \"g\"]\npolicy = \"fixed_point\"\nmax_iterations = 1000001\n",
            "max_iterations must be an integer ≥ 1",
        ),
        (
            "blocks = [\"s\", \"g\"]\npolicy = \"fixed_point\"\non_nonconvergence = \"warn\"\n",
            "on_nonconvergence must be \"error\" or \"record\"",
        ),
        (
            "blocks = [\"s\", \"g\"]\npolicy = \"delay\"\n",
            "policy = \"delay\" needs wire = \"a.out -> b.in\"",
        ),
        (
            "blocks = [\"s\", \"g\"]\npolicy = \"delay\"\nwire = \"g.out s.b\"\n",
            "wire must read \"a.out -> b.in\"",
        ),
        (
            "blocks = [\"s\", \"g\"]\npolicy = \"delay\"\nwire = \"g -> s.b\"\n",
            "wire must read \"a.out -> b.in\"",
        ),
        (
            "blocks = [\"s\", \"g\"]\npolicy = \"fixed_point\"\nname = 3\n",
            "a loop's `name` must be a string",
        ),
    ] {
        has(&messages(&looped(entry)), want);
    }
    let two = looped("blocks = [\"s\", \"g\"]\npolicy = \"fixed_point\"\n[[loop]]\nblocks = [\"g\", \"s\"]\npolicy = \"fixed_point\"\n");
    has(&messages(&two), "a second [[loop]] for the blocks [g, s] (the first is at line 21): keep one policy per loop");
}

#[test]
fn a_misspelt_key_is_reported_in_every_section_at_its_line() {
    // One misspelling per section the loader reads for every run, each on its own line.
    let text = "runn = 1\n[run]\ndt = 0.5\nduration = 1.0\ndurration = 2\n\
        [blocks.c]\ntype = \"constant\"\n[blocks.g]\ntype = \"gain\"\n\
        [[wire]]\nfrom = \"c.out\"\nto = \"g.in\"\ndely = 1\n\
        [record]\nsignal = []\n\
        [[loop]]\nblocks = [\"g\"]\npolcy = \"delay\"\n";
    let e = messages(text);
    for want in [
        "1: unknown section `runn`",
        "5: unknown key `durration` in [run]",
        "13: unknown key `dely` in [[wire]]",
        "15: unknown key `signal` in [record]",
        "18: unknown key `polcy` in [[loop]]",
    ] {
        has(&e, want);
    }
}
