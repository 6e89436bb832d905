//! The engine's behaviour through the public API, tick by tick, on small pipelines of standard
//! blocks: multi-rate stateful blocks, wire delays, self-wires, the `delay` and `fixed_point`
//! loop policies (iteration counts, tolerance, non-convergence), exact multi-pass steps, events,
//! non-finite detection, recording columns and the run's bookkeeping. These tests do not look at
//! the plan's data structures, so they hold for any scheduler that computes the same values.

use crate::common;

use common::{column, event, pipeline, ran, sim};
use servoflow_core::block::{In, Out, Port, Ports};
use servoflow_core::{Block, BlockType, Events, Inputs, LoadOptions, Outputs, Simulation, Tick};

#[test]
fn a_slow_integrator_integrates_with_its_own_period() {
    // Base dt = 0.25, integrator at 0.5 s: active on even ticks, where it adds 0.5·1.
    // A clock at 0.5 s reads the base time of its active ticks.
    let s = ran(&pipeline(
        0.25,
        2.0,
        "[blocks.c]\ntype = \"constant\"\nvalue = 1.0\n\
         [blocks.i]\ntype = \"integrator\"\nsample_period = 0.5\n\
         [blocks.k]\ntype = \"clock\"\nsample_period = 0.5\n\
         [blocks.f]\ntype = \"low_pass_filter\"\ntime_constant = 0.5\nsample_period = 0.5\n\
         [[wire]]\nfrom = \"c.out\"\nto = \"i.in\"\n\
         [[wire]]\nfrom = \"c.out\"\nto = \"f.in\"\n",
    ));
    assert_eq!(
        column(&s, "i.out"),
        [0.0, 0.0, 0.5, 0.5, 1.0, 1.0, 1.5, 1.5]
    );
    assert_eq!(
        column(&s, "k.out"),
        [0.0, 0.0, 0.5, 0.5, 1.0, 1.0, 1.5, 1.5]
    );
    // The filter's zoh factor uses its own period: a = e^(−0.5/0.5).
    let a = (-1.0f64).exp();
    let f = column(&s, "f.out");
    for (k, y) in f.iter().enumerate() {
        let want = 1.0 - a.powi((k / 2) as i32);
        assert!((y - want).abs() < 1e-12, "tick {k}: {y} vs {want}");
    }
}

#[test]
fn wire_delays_hold_vectors_for_their_ticks() {
    let s = ran(&pipeline(
        1.0,
        5.0,
        "[blocks.r]\ntype = \"ramp\"\nslope = [1, -2]\ninitial = 1\n\
         [blocks.g]\ntype = \"gain\"\n[blocks.h]\ntype = \"gain\"\n\
         [[wire]]\nfrom = \"r.out\"\nto = \"g.in\"\ndelay = 3\n\
         [[wire]]\nfrom = \"r.out\"\nto = \"h.in\"\ndelay = 1\n",
    ));
    assert_eq!(column(&s, "g.out[0]"), [0.0, 0.0, 0.0, 1.0, 2.0]);
    assert_eq!(column(&s, "g.out[1]"), [0.0, 0.0, 0.0, 1.0, -1.0]);
    assert_eq!(column(&s, "h.out[0]"), [0.0, 1.0, 2.0, 3.0, 4.0]);
}

#[test]
fn a_self_wire_reads_the_blocks_own_output_of_this_tick() {
    // x_{k+1} = x_k + dt·x_k with dt = 0.5 from [1, 2]: ×1.5 a tick. The integrator first, then
    // after two blocks (its outputs elsewhere in the signal storage than at its start).
    let body = "[blocks.i]\ntype = \"integrator\"\ninitial = [1, 2]\n\
                [[wire]]\nfrom = \"i.out\"\nto = \"i.in\"\n";
    let before =
        "[blocks.c]\ntype = \"constant\"\nvalue = [7, 8, 9]\n[blocks.k]\ntype = \"clock\"\n";
    for body in [body.to_string(), format!("{before}{body}")] {
        let s = ran(&pipeline(0.5, 2.0, &body));
        assert_eq!(column(&s, "i.out[0]"), [1.0, 1.5, 2.25, 3.375], "{body}");
        assert_eq!(column(&s, "i.out[1]"), [2.0, 3.0, 4.5, 6.75], "{body}");
    }
}

/// x = 1 + 0.5·x: `sum` (a = 1, b = g) and `gain` 0.5, with the given `[[loop]]` lines.
fn loop_pipeline(duration: f64, policy: &str) -> String {
    pipeline(
        1.0,
        duration,
        &format!(
            "[blocks.one]\ntype = \"constant\"\nvalue = 1.0\n\
             [blocks.s]\ntype = \"sum\"\n[blocks.g]\ntype = \"gain\"\nk = 0.5\n\
             [[wire]]\nfrom = \"one.out\"\nto = \"s.a\"\n\
             [[wire]]\nfrom = \"s.out\"\nto = \"g.in\"\n\
             [[wire]]\nfrom = \"g.out\"\nto = \"s.b\"\n\
             [[loop]]\nblocks = [\"g\", \"s\"]\nname = \"x\"\n{policy}"
        ),
    )
}

#[test]
fn the_delay_policy_delays_its_wire_by_one_tick() {
    let s = ran(&loop_pipeline(
        4.0,
        "policy = \"delay\"\nwire = \"g.out -> s.b\"\n",
    ));
    // s_k = 1 + 0.5·s_{k−1}, s_{−1} = 0.
    assert_eq!(column(&s, "s.out"), [1.0, 1.5, 1.75, 1.875]);
    assert_eq!(column(&s, "g.out"), [0.5, 0.75, 0.875, 0.9375]);
    assert!(s.loop_stats().is_empty());
    let s = ran(&loop_pipeline(
        3.0,
        "policy = \"delay\"\nwire = \"s.out -> g.in\"\n",
    ));
    // Now g reads s one tick late: s_k = 1 + 0.5·s_{k−1} again, g_k = 0.5·s_{k−1}.
    assert_eq!(column(&s, "s.out"), [1.0, 1.5, 1.75]);
    assert_eq!(column(&s, "g.out"), [0.0, 0.5, 0.75]);
}

#[test]
fn fixed_point_iterates_to_its_tolerance_and_counts_iterations() {
    // From 0, iteration n gives s = 2 − 2^(1−n), a change of 2^(1−n): ≤ 1e-12 at n = 41; the next
    // ticks start from there and move by less than the tolerance at once.
    let s = ran(&loop_pipeline(4.0, "policy = \"fixed_point\"\n"));
    assert_eq!(column(&s, "loop.x.iterations"), [41.0, 1.0, 1.0, 1.0]);
    let st = &s.loop_stats()[0];
    assert_eq!(st.name, "x");
    assert_eq!(
        (
            st.total_iterations,
            st.max_iterations,
            st.last_iterations,
            st.nonconverged_ticks
        ),
        (44, 41, 1, 0)
    );
    assert!(column(&s, "s.out").iter().all(|v| (v - 2.0).abs() < 1e-11));
    // A change equal to the tolerance has converged: 1, 0.5, 0.25 → 3 iterations, s = 1.75.
    let s = ran(&loop_pipeline(
        1.0,
        "policy = \"fixed_point\"\ntolerance = 0.25\n",
    ));
    assert_eq!(column(&s, "loop.x.iterations"), [3.0]);
    assert_eq!(column(&s, "s.out"), [1.75]);
}

#[test]
fn a_loop_that_does_not_converge_is_recorded_or_stops_the_run() {
    let p = "policy = \"fixed_point\"\nmax_iterations = 10\non_nonconvergence = \"record\"\n";
    let s = ran(&loop_pipeline(6.0, p));
    // 10 iterations a tick, continuing where the last tick stopped: 41 in all by tick 4.
    assert_eq!(
        column(&s, "loop.x.iterations"),
        [10.0, 10.0, 10.0, 10.0, 1.0, 1.0]
    );
    let st = &s.loop_stats()[0];
    assert_eq!(
        (
            st.nonconverged_ticks,
            st.max_iterations,
            st.total_iterations
        ),
        (4, 10, 42)
    );
    let mut s = sim(&loop_pipeline(
        6.0,
        "policy = \"fixed_point\"\nmax_iterations = 10\n",
    ));
    let e = s.run(&mut |_, _| {}).unwrap_err();
    assert_eq!((e.tick, e.t), (0, 0.0));
    assert!(
        e.message.starts_with("loop `x` did not converge")
            && e.message.contains("tolerance 1e-12 after 10 iterations"),
        "{}",
        e.message
    );
    assert_eq!(s.data().len(), 0, "the failed tick is not recorded");
    assert_eq!(s.loop_stats()[0].nonconverged_ticks, 1);
}

#[test]
fn an_undeclared_loop_and_a_wrong_loop_entry_are_reported() {
    let text = loop_pipeline(1.0, "policy = \"fixed_point\"\n").replace(
        "[[loop]]\nblocks = [\"g\", \"s\"]\nname = \"x\"\npolicy = \"fixed_point\"\n",
        "",
    );
    let d = common::load_err(&text);
    assert!(
        d.0[0]
            .message
            .starts_with("algebraic loop between blocks `s`, `g`"),
        "{d}"
    );
    assert!(d.0[0].message.contains("s.out -> g.in (line"), "{d}");
    let d = common::load_err(&loop_pipeline(
        1.0,
        "policy = \"delay\"\nwire = \"one.out -> s.a\"\n",
    ));
    // A delay wire that is not on the loop says so and lists the loop's wires (issue 10, class 8).
    let m = &d.0[0].message;
    assert!(
        m.contains("the wire `one.out -> s.a` (line 12) is not on the loop of [g, s]")
            && m.contains("set wire to one of the loop's wires: \"s.out -> g.in\""),
        "{d}"
    );
}

/// Two independent channels: out0 = 2·in0, out1 = in1 + 1 (feedthrough in0 → out0, in1 → out1
/// only), so wiring out0 back to in1 through another block is a cycle of blocks but not of ports.
struct TwoChannels {
    ports: Ports,
    i: [In; 2],
    o: [Out; 2],
}

fn two_channels() -> BlockType {
    BlockType::with_schema("two_channels", "test", vec![], |_| {
        let mut ports = Ports::new();
        let i0 = ports.input(Port::scalar("in0", "x0"));
        let i1 = ports.input(Port::scalar("in1", "x1"));
        let o0 = ports.output(Port::scalar("out0", "2·x0"), &[&i0]);
        let o1 = ports.output(Port::scalar("out1", "x1 + 1"), &[&i1]);
        Ok(Box::new(TwoChannels {
            ports,
            i: [i0, i1],
            o: [o0, o1],
        }) as Box<dyn Block>)
    })
}

impl Block for TwoChannels {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        out.set_scalar(self.o[0], 2.0 * inp.scalar(self.i[0]));
        out.set_scalar(self.o[1], inp.scalar(self.i[1]) + 1.0);
    }
}

#[test]
fn a_cycle_of_blocks_that_is_no_loop_of_ports_is_computed_exactly() {
    // t → in0; out0 → g (×3) → in1: out1 = 6·t + 1 within the tick. Declared in the worst file
    // order (g first), so one pass in file order would read a stale value.
    let text = pipeline(
        0.5,
        1.5,
        "[blocks.g]\ntype = \"gain\"\nk = 3\n[blocks.tc]\ntype = \"two_channels\"\n\
         [blocks.k]\ntype = \"clock\"\n[blocks.h]\ntype = \"gain\"\nk = -1\n\
         [[wire]]\nfrom = \"tc.out1\"\nto = \"h.in\"\n\
         [[wire]]\nfrom = \"k.out\"\nto = \"tc.in0\"\n\
         [[wire]]\nfrom = \"tc.out0\"\nto = \"g.in\"\n\
         [[wire]]\nfrom = \"g.out\"\nto = \"tc.in1\"\n",
    );
    let m = common::load_with(&text, &LoadOptions::default(), [two_channels()])
        .unwrap_or_else(|d| panic!("{d}"));
    let mut s = Simulation::new(m).unwrap();
    s.run(&mut |_, _| {}).unwrap();
    assert_eq!(column(&s, "tc.out1"), [1.0, 4.0, 7.0]);
    assert_eq!(column(&s, "g.out"), [0.0, 3.0, 6.0]);
    assert_eq!(column(&s, "h.out"), [-1.0, -4.0, -7.0]);
    assert!(s.loop_stats().is_empty());
    // Each output by name, after the run: tc's second port (tc is the second block), its first,
    // and g's.
    let value = |b: &str, p: &str| s.output(b, p).map(|v| v.as_vector().to_vec());
    assert_eq!(value("tc", "out1"), Some(vec![7.0]));
    assert_eq!(value("tc", "out0"), Some(vec![2.0]));
    assert_eq!(value("g", "out"), Some(vec![6.0]));
    assert_eq!(value("h", "out"), Some(vec![-7.0]));
}

#[test]
fn events_count_ticks_and_non_finite_outputs_are_flagged_per_block() {
    // 1/x for x = ramp from −1 by 0.5: −1, −0.5, 0 (inf), 0.5, 1: one non-finite tick.
    let s = ran(&pipeline(
        0.5,
        2.5,
        "[blocks.one]\ntype = \"constant\"\nvalue = 1.0\n\
         [blocks.x]\ntype = \"ramp\"\ninitial = -1\n\
         [blocks.q]\ntype = \"divide\"\n[blocks.s]\ntype = \"saturation\"\n\
         [[wire]]\nfrom = \"one.out\"\nto = \"q.a\"\n\
         [[wire]]\nfrom = \"x.out\"\nto = \"q.b\"\n\
         [[wire]]\nfrom = \"q.out\"\nto = \"s.in\"\n",
    ));
    assert_eq!(column(&s, "q.out")[2], f64::INFINITY);
    assert_eq!(event(&s, "q.nonfinite_output"), 1);
    assert_eq!(
        event(&s, "s.nonfinite_output"),
        0,
        "the saturation clamps inf to 1"
    );
    // |1/x| > 1 on ticks 1 (−2), 2 (inf) and 3 (2): saturated 3 times, not 5.
    assert_eq!(event(&s, "s.saturated"), 3);
    assert_eq!(event(&s, "x.nonfinite_output"), 0);
    let names: Vec<&str> = s.events().map(|(n, _)| n).collect();
    assert_eq!(
        names,
        [
            "one.nonfinite_output",
            "x.nonfinite_output",
            "q.nonfinite_output",
            "s.saturated",
            "s.nonfinite_output"
        ]
    );
}

#[test]
fn recording_columns_follow_the_record_list() {
    let body = "[blocks.c]\ntype = \"constant\"\nvalue = [1, 2]\n[blocks.k]\ntype = \"clock\"\n";
    let s = ran(&pipeline(0.5, 1.0, body));
    assert_eq!(s.columns(), ["t", "c.out[0]", "c.out[1]", "k.out"]);
    assert_eq!(s.data(), [0.0, 1.0, 2.0, 0.0, 0.5, 1.0, 2.0, 0.5]);
    let s = ran(&pipeline(
        0.5,
        1.0,
        &format!("{body}[record]\nsignals = [\"k.out\"]\n"),
    ));
    assert_eq!(s.columns(), ["t", "k.out"]);
    assert_eq!(s.data(), [0.0, 0.0, 0.5, 0.5]);
    let mut s = ran(&pipeline(
        0.5,
        1.5,
        &format!("{body}[record]\nsignals = []\n"),
    ));
    assert_eq!(s.columns(), ["t"]);
    assert_eq!(s.take_data(), [0.0, 0.5, 1.0]);
    assert!(s.data().is_empty());
}

#[test]
fn the_run_reports_progress_and_exposes_its_state() {
    let mut s = sim(&pipeline(
        0.01,
        2.0,
        "[blocks.c]\ntype = \"constant\"\nvalue = [1, 2, 3]\n[blocks.k]\ntype = \"clock\"\nsample_period = 0.05\n",
    ));
    assert_eq!((s.ticks(), s.k()), (200, 0));
    assert_eq!(s.block_names(), ["c", "k"]);
    assert_eq!(
        s.output_shape("c", "out"),
        Some(servoflow_core::Shape::Vector(Some(3)))
    );
    assert_eq!(s.output("c", "nope"), None);
    assert_eq!(s.output("nope", "out"), None);
    s.enable_profiling();
    let mut calls = vec![];
    s.run(&mut |k, n| calls.push((k, n))).unwrap();
    // About every 1 %: every 2 ticks of 200.
    assert_eq!(calls.len(), 100);
    assert_eq!((calls[0], calls[99]), ((2, 200), (200, 200)));
    assert_eq!(s.k(), 200);
    assert_eq!(s.output("c", "out").unwrap().as_vector(), [1.0, 2.0, 3.0]);
    let p = s.profile().unwrap();
    assert_eq!((p[0].0, p[0].1.len()), ("c", 200));
    assert_eq!(
        (p[1].0, p[1].1.len()),
        ("k", 40),
        "one sample per active tick"
    );
    let mut short = sim(&pipeline(0.5, 1.0, "[blocks.c]\ntype = \"constant\"\n"));
    let mut calls = 0;
    short.run(&mut |_, _| calls += 1).unwrap();
    assert_eq!(calls, 2, "a run shorter than 100 ticks reports every tick");
    assert!(short.profile().is_none());
}

#[test]
fn a_recording_of_exactly_the_limit_is_allocated() {
    // 10⁷ ticks × 5 columns = 5·10⁷ values, the limit itself: allocated up front (not run, so
    // its pages are never touched); one tick more is refused.
    let text = |duration: f64| {
        pipeline(
            1e-3,
            duration,
            "[blocks.c]\ntype = \"constant\"\nvalue = [1, 2, 3, 4]\n",
        )
    };
    let s = Simulation::new(common::model(&text(1e4))).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((s.ticks(), s.columns().len()), (10_000_000, 5));
    drop(s);
    let e = Simulation::new(common::model(&text(10_000.001)))
        .err()
        .unwrap();
    assert!(
        e.contains("the recording of 10000001 ticks × 5 columns is more than the 50000000 values"),
        "{e}"
    );
}

#[test]
fn a_recording_over_the_limit_is_refused_before_the_run() {
    // 10⁷ ticks × 6 columns > 5·10⁷ values.
    let m = common::model(&pipeline(
        1e-3,
        1e4,
        "[blocks.c]\ntype = \"constant\"\nvalue = [1, 2, 3, 4, 5]\n",
    ));
    let e = Simulation::new(m).err().unwrap();
    assert!(
        e.contains("the recording of 10000000 ticks × 6 columns is more than the 50000000 values"),
        "{e}"
    );
}
