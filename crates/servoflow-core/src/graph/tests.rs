//! The planner on topologies built by hand (no pipeline file involved).

use super::messages::line_numbers;
use super::*;
use crate::diag::Source;

/// A hand-built topology: blocks, wires (one source line each, in order) and loop specs (one
/// line each, after the wires).
struct Fixture {
    blocks: Vec<BlockTopology>,
    wires: Vec<Wire>,
    labels: Vec<String>,
    loops: Vec<(String, Vec<&'static str>, LoopPolicy)>,
}

/// The block `name` with `inputs` inputs, `outputs` outputs and the feedthrough pairs `ft`.
fn block(name: &str, inputs: usize, outputs: usize, ft: &[(usize, usize)]) -> BlockTopology {
    BlockTopology {
        name: name.to_string(),
        inputs,
        outputs,
        feedthrough: ft.to_vec(),
    }
}

/// The usual fixed-point settings.
fn fixed_point() -> LoopPolicy {
    LoopPolicy::FixedPoint {
        tolerance: 1e-9,
        max_iterations: 20,
        record: true,
    }
}

/// A delay on wire `wire` (labelled `label`).
fn delay(wire: Option<usize>, label: &str) -> LoopPolicy {
    LoopPolicy::Delay {
        wire: DelayWire {
            index: wire,
            label: label.to_string(),
        },
    }
}

impl Fixture {
    fn new(blocks: Vec<BlockTopology>) -> Self {
        Fixture {
            blocks,
            wires: Vec::new(),
            labels: Vec::new(),
            loops: Vec::new(),
        }
    }

    /// Adds the wire `from.fp -> to.tp` (ports named `o<fp>` and `i<tp>`).
    fn wire(mut self, from: usize, fp: usize, to: usize, tp: usize) -> Self {
        let label = format!(
            "{}.o{fp} -> {}.i{tp}",
            self.blocks[from].name, self.blocks[to].name
        );
        self.wires.push(Wire {
            from_block: from,
            from_port: fp,
            to_block: to,
            to_port: tp,
            delay: 0,
            def: self.wires.len(),
        });
        self.labels.push(label);
        self
    }

    /// Adds a loop spec.
    fn spec(mut self, name: &str, blocks: &[&'static str], policy: LoopPolicy) -> Self {
        self.loops.push((name.to_string(), blocks.to_vec(), policy));
        self
    }

    /// Plans it: wire `k` is written on line `k + 1`, loop spec `k` on line `wires + k + 1`.
    fn plan(&mut self) -> Result<Plan, Diagnostics> {
        let mut text = String::new();
        let mut sites = Vec::new();
        for l in &self.labels {
            sites.push(WireSite {
                label: l.clone(),
                pos: text.len(),
            });
            text.push_str(&format!("wire {l}\n"));
        }
        let mut specs = Vec::new();
        for (name, blocks, policy) in &self.loops {
            specs.push(LoopSpec {
                name: name.clone(),
                blocks: blocks.iter().map(|b| b.to_string()).collect(),
                policy: policy.clone(),
                pos: text.len(),
            });
            text.push_str(&format!("loop {name}\n"));
        }
        let source = Source::new("hand.toml", text);
        let top = Topology {
            source: &source,
            blocks: &self.blocks,
            sites: &sites,
            loops: &specs,
        };
        plan(&top, &mut self.wires)
    }
}

/// `src -> sum.i0`, `sum -> gain`, `gain -> sum.i1`: a loop of `sum` and `gain` through
/// feedthrough (wires 1 and 2 are on it, wire 0 is not).
fn sum_gain_loop() -> Fixture {
    Fixture::new(vec![
        block("src", 0, 1, &[]),
        block("sum", 2, 1, &[(0, 0), (1, 0)]),
        block("gain", 1, 1, &[(0, 0)]),
    ])
    .wire(0, 0, 1, 0)
    .wire(1, 0, 2, 0)
    .wire(2, 0, 1, 1)
}

/// The only diagnostic of a failed plan.
fn only_error(r: Result<Plan, Diagnostics>) -> Diagnostic {
    let errs = r.expect_err("the plan must fail").0;
    assert_eq!(errs.len(), 1, "exactly one error: {errs:?}");
    errs.into_iter().next().unwrap()
}

#[test]
fn a_chain_runs_in_dependency_order_with_file_order_ties() {
    // Declared c, b, a; wired a -> b -> c; `d` is independent.
    let mut f = Fixture::new(vec![
        block("c", 1, 1, &[(0, 0)]),
        block("b", 1, 1, &[(0, 0)]),
        block("a", 0, 1, &[]),
        block("d", 0, 1, &[]),
    ])
    .wire(2, 0, 1, 0)
    .wire(1, 0, 0, 0);
    let p = f.plan().expect("a chain plans");
    assert_eq!(
        p.steps,
        vec![
            Step::Block(2),
            Step::Block(1),
            Step::Block(0),
            Step::Block(3)
        ]
    );
    assert!(p.loops.is_empty() && p.delay_loops.is_empty());
    assert!(f.wires.iter().all(|w| w.delay == 0));
}

#[test]
fn a_feedthrough_loop_without_policy_names_its_cycle_and_the_fixes() {
    let d = only_error(sum_gain_loop().plan());
    assert_eq!((d.file.as_str(), d.line), ("hand.toml", 2), "{d:?}");
    assert!(
        d.message
            .starts_with("algebraic loop between blocks `sum`, `gain`: "),
        "{}",
        d.message
    );
    assert!(
        d.message
            .contains("sum.o0 -> gain.i0 (line 2) ; gain.o0 -> sum.i1 (line 3)"),
        "{}",
        d.message
    );
    assert!(
        d.message.contains(
            "[[loop]] blocks = [\"sum\", \"gain\"] policy = \"delay\" wire = \"gain.o0 -> sum.i1\""
        ),
        "{}",
        d.message
    );
}

#[test]
fn a_delay_policy_delays_its_wire_and_orders_the_loop() {
    let mut f = sum_gain_loop().spec("sg", &["sum", "gain"], delay(Some(2), "gain.o0 -> sum.i1"));
    let p = f.plan().expect("the delay resolves the loop");
    let delays: Vec<u64> = f.wires.iter().map(|w| w.delay).collect();
    assert_eq!(delays, [0, 0, 1]);
    assert_eq!(p.delay_loops, vec![("sg".to_string(), 2)]);
    assert_eq!(
        p.steps,
        vec![Step::Block(0), Step::Block(1), Step::Block(2)]
    );
}

#[test]
fn a_fixed_point_policy_collapses_the_loop_into_one_step() {
    let mut f = sum_gain_loop().spec("sg", &["gain", "sum"], fixed_point());
    let p = f.plan().expect("the fixed point resolves the loop");
    assert_eq!(p.steps, vec![Step::Block(0), Step::FixedPoint(0)]);
    assert_eq!(
        p.loops,
        vec![FixedPointLoop {
            name: "sg".to_string(),
            blocks: vec![1, 2],
            tolerance: 1e-9,
            max_iterations: 20,
            record: true,
        }]
    );
    assert!(f.wires.iter().all(|w| w.delay == 0));
}

#[test]
fn a_block_level_cycle_that_is_no_port_level_loop_runs_in_exact_passes() {
    // a.i0 feeds a.o0 -> b.i0 feeds b.o0; b.o1 (fed by nothing) -> a.i0: a -> b -> a between
    // blocks, but no cycle between ports.
    let mut f = Fixture::new(vec![
        block("a", 1, 2, &[(0, 0)]),
        block("b", 1, 2, &[(0, 0)]),
    ])
    .wire(0, 0, 1, 0)
    .wire(1, 1, 0, 0);
    let p = f.plan().expect("no algebraic loop");
    assert_eq!(
        p.steps,
        vec![Step::Passes {
            blocks: vec![0, 1],
            passes: 5
        }]
    );
}

#[test]
fn two_specs_for_one_loop_are_reported_at_the_second() {
    let mut f = sum_gain_loop()
        .spec("first", &["sum", "gain"], fixed_point())
        .spec(
            "second",
            &["gain", "sum"],
            delay(Some(2), "gain.o0 -> sum.i1"),
        );
    let d = only_error(f.plan());
    assert_eq!(d.line, 5, "at the second spec: {d:?}");
    assert_eq!(
        d.message,
        "a second [[loop]] for the blocks [gain, sum] (the first is at line 4): keep one policy per loop"
    );
}

#[test]
fn a_delayed_wire_not_on_the_loop_says_so_and_lists_the_loop_wires() {
    let mut f = sum_gain_loop().spec("sg", &["sum", "gain"], delay(Some(0), "src.o0 -> sum.i0"));
    let d = only_error(f.plan());
    assert_eq!(d.line, 4, "at the spec: {d:?}");
    assert_eq!(
        d.message,
        "loop `sg`: the wire `src.o0 -> sum.i0` (line 1) is not on the loop of [gain, sum], so \
         delaying it cannot break the loop; set wire to one of the loop's wires: \
         \"sum.o0 -> gain.i0\" (line 2), \"gain.o0 -> sum.i1\" (line 3)"
    );
}

#[test]
fn a_delay_of_a_missing_wire_lists_the_loop_wires() {
    let mut f = sum_gain_loop().spec("sg", &["sum", "gain"], delay(None, "gain.o9 -> sum.i1"));
    let d = only_error(f.plan());
    assert_eq!(d.line, 4);
    assert_eq!(
        d.message,
        "loop `sg`: there is no wire `gain.o9 -> sum.i1` to delay; set wire to one of the \
         loop's wires: \"sum.o0 -> gain.i0\" (line 2), \"gain.o0 -> sum.i1\" (line 3)"
    );
}

#[test]
fn a_spec_for_blocks_that_form_no_loop_names_the_loops_there_are() {
    let mut f = sum_gain_loop()
        .spec("sg", &["sum", "gain"], fixed_point())
        .spec("bad", &["src", "sum"], fixed_point())
        .spec("ghost", &["nope"], fixed_point());
    let errs = f.plan().expect_err("two bad specs").0;
    let msgs: Vec<(usize, &str)> = errs.iter().map(|d| (d.line, d.message.as_str())).collect();
    assert_eq!(
        msgs,
        [
            (
                5,
                "loop `bad` names blocks [src, sum], which do not form an algebraic loop; \
                 the loops of this pipeline are: [\"sum\", \"gain\"]"
            ),
            (
                6,
                "loop `ghost` names blocks [nope], which do not form an algebraic loop \
                 (no block called `nope`); the loops of this pipeline are: [\"sum\", \"gain\"]"
            )
        ]
    );
}

#[test]
fn a_delay_that_leaves_a_loop_says_the_loop_remains() {
    // Two wires from sum to gain's two feedthrough inputs: delaying one leaves the other.
    let mut f = Fixture::new(vec![
        block("sum", 1, 1, &[(0, 0)]),
        block("gain", 2, 1, &[(0, 0), (1, 0)]),
    ])
    .wire(0, 0, 1, 0)
    .wire(0, 0, 1, 1)
    .wire(1, 0, 0, 0)
    .spec("sg", &["sum", "gain"], delay(Some(0), "sum.o0 -> gain.i0"));
    let d = only_error(f.plan());
    assert!(
        d.message.starts_with(
            "algebraic loop remains after the delay policy between blocks `sum`, `gain`"
        ),
        "{}",
        d.message
    );
}

#[test]
fn line_numbers_agree_with_line_col_in_any_order() {
    let text = "a = 1\n\nbb = 2\nccc = 3\n";
    let src = Source::new("f.toml", text);
    let offsets = [15, 0, 7, 6, 22, 5, 100];
    let want: Vec<usize> = offsets.iter().map(|o| src.line_col(*o).0).collect();
    assert_eq!(line_numbers(text, &offsets), want);
}

#[test]
fn a_wire_into_an_input_without_feedthrough_does_not_order_its_blocks() {
    // `d` reads `s` only at the next tick (no feedthrough, as a unit delay): file order holds,
    // d before s; `k` passes its input through, so it runs after `s` although declared first.
    let mut f = Fixture::new(vec![
        block("k", 1, 1, &[(0, 0)]),
        block("d", 1, 1, &[]),
        block("s", 0, 1, &[]),
    ])
    .wire(2, 0, 1, 0)
    .wire(2, 0, 0, 0);
    let p = f.plan().expect("no loop");
    assert_eq!(
        p.steps,
        vec![Step::Block(1), Step::Block(2), Step::Block(0)]
    );
}

#[test]
fn a_fixed_point_spec_for_other_blocks_does_not_take_the_loop() {
    // `bad` comes first and names blocks that form no loop: the loop is `sg`'s, and `bad` alone
    // is reported.
    let mut f = sum_gain_loop()
        .spec("bad", &["src", "sum"], fixed_point())
        .spec("sg", &["gain", "sum"], fixed_point());
    let d = only_error(f.plan());
    assert_eq!(d.line, 4, "{d:?}");
    assert_eq!(
        d.message,
        "loop `bad` names blocks [src, sum], which do not form an algebraic loop; \
         the loops of this pipeline are: [\"sum\", \"gain\"]"
    );
    // Without it, `sg` resolves the loop.
    let mut f = sum_gain_loop().spec("sg", &["gain", "sum"], fixed_point());
    assert_eq!(f.plan().expect("resolved").loops[0].name, "sg");
}

/// `a` and `b` in one loop (a.i0 → a.o0 → b.i0 → b.o0 → a.i0), `b` and `c` in another through
/// b's second feedthrough pair (b.i1 → b.o1 → c.i0 → c.o0 → b.i1): two loops of ports that
/// share the block `b`.
fn two_loops_sharing_a_block() -> Fixture {
    Fixture::new(vec![
        block("a", 1, 1, &[(0, 0)]),
        block("b", 2, 2, &[(0, 0), (1, 1)]),
        block("c", 1, 1, &[(0, 0)]),
    ])
    .wire(0, 0, 1, 0)
    .wire(1, 0, 0, 0)
    .wire(1, 1, 2, 0)
    .wire(2, 0, 1, 1)
}

#[test]
fn a_delay_on_another_loop_through_a_shared_block_is_not_said_to_leave_this_one() {
    // The delayed wire b.o0 -> a.i0 ends outside [b, c]: the loop of b and c is simply
    // undeclared, not "remaining after the delay policy".
    let mut f = two_loops_sharing_a_block().spec("ab", &["a", "b"], delay(Some(1), "b.o0 -> a.i0"));
    let d = only_error(f.plan());
    assert_eq!(d.line, 3, "at the first wire of the cycle: {d:?}");
    assert!(
        d.message.starts_with(
            "algebraic loop between blocks `b`, `c`: b.o1 -> c.i0 (line 3) ; c.o0 -> b.i1 (line 4)"
        ),
        "{}",
        d.message
    );
    // Both loops declared: it plans, a and b in order within the tick (the delay broke theirs).
    let mut f = two_loops_sharing_a_block()
        .spec("ab", &["a", "b"], delay(Some(1), "b.o0 -> a.i0"))
        .spec("bc", &["b", "c"], fixed_point());
    let p = f.plan().expect("both resolved");
    assert_eq!(p.delay_loops, vec![("ab".to_string(), 1)]);
    assert_eq!(p.loops.len(), 1);
    assert_eq!(p.loops[0].blocks, vec![1, 2]);
}

/// A loop that is no simple cycle, built to spend the shortest-cycle search's edge budget: a
/// fan-out `f` (1 input, n outputs), a block `x` whose n inputs all feed its n outputs (n² edges),
/// a fan-in `y` (n inputs), then a sum `s` and a chain of `k` gains back to `f`: long cycles of
/// k + 4 wires. A gain `r` wired `s.o0 -> r.i0`, `r.o0 -> s.i1` adds a cycle of 2 wires, whose
/// ports the search tries after the chain's (they finish after them in the depth-first
/// component search).
fn budget_loop(n: usize, k: usize) -> Fixture {
    let mut blocks = vec![
        block("f", 1, n, &(0..n).map(|j| (0, j)).collect::<Vec<_>>()),
        block(
            "x",
            n,
            n,
            &(0..n)
                .flat_map(|i| (0..n).map(move |o| (i, o)))
                .collect::<Vec<_>>(),
        ),
        block("y", n, 1, &(0..n).map(|j| (j, 0)).collect::<Vec<_>>()),
        block("s", 2, 1, &[(0, 0), (1, 0)]),
        block("r", 1, 1, &[(0, 0)]),
    ];
    for i in 0..k {
        blocks.push(block(&format!("g{i}"), 1, 1, &[(0, 0)]));
    }
    let mut f = Fixture::new(blocks);
    for j in 0..n {
        f = f.wire(0, j, 1, j).wire(1, j, 2, j);
    }
    // y → s.i0; s → r → s.i1 (added before the chain's wire, so the chain is walked first).
    f = f.wire(2, 0, 3, 0).wire(3, 0, 4, 0).wire(4, 0, 3, 1);
    f = f.wire(3, 0, 5, 0);
    for i in 1..k {
        f = f.wire(4 + i, 0, 5 + i, 0);
    }
    f.wire(4 + k, 0, 0, 0)
}

/// The number of wires in the cycle an undeclared-loop error reports.
fn reported_cycle_wires(d: &Diagnostic) -> usize {
    let cycle = d.message.split(": ").nth(1).expect("a cycle");
    cycle.split(". ").next().unwrap().matches(" (line ").count()
}

#[test]
fn the_shortest_cycle_search_stops_trying_start_ports_once_its_budget_is_spent() {
    // n = 100: each start on the long cycles walks x's 10 000 feedthrough edges. With 10 gains
    // the search reaches the ports of s and r within the budget and reports the 2-wire cycle
    // s → r → s; with 400 gains (800 chain ports tried first, 2 000 000 edge visits after
    // about 200 of them) it stops with a long cycle: k + 4 wires.
    let d = only_error(budget_loop(100, 10).plan());
    assert_eq!(reported_cycle_wires(&d), 2, "{:.300}", d.message);
    assert!(
        d.message
            .contains("s.o0 -> r.i0 (line 202) ; r.o0 -> s.i1 (line 203)"),
        "{:.400}",
        d.message
    );
    let d = only_error(budget_loop(100, 400).plan());
    assert_eq!(reported_cycle_wires(&d), 404, "{:.300}", d.message);
}

#[test]
fn the_shortest_cycle_search_does_not_walk_past_the_best_cycles_depth() {
    // `budget_loop` with the last two gains of the chain on a cycle of their own through a sum
    // `m` (m.i1 ← g{k−1}, m.o0 → g{k−2}): the first start, m.i1, finds that cycle of 3 wires,
    // after which each search stops at its depth, too shallow to reach x from the chain's other
    // ports. So the 800 of them cost little, and the search reaches s and r within the budget
    // and reports their 2-wire cycle. A search that walked on would spend the budget in x.
    let (n, k) = (100, 400);
    let mut f = budget_loop(n, k);
    f.blocks.push(block("m", 2, 1, &[(0, 0), (1, 0)]));
    let m = f.blocks.len() - 1;
    // Re-route the chain g{k−3} → g{k−2} through m.i0 and close g{k−1} → m.i1.
    let (a, b) = (4 + k - 2, 4 + k - 1);
    let w = f
        .wires
        .iter()
        .position(|w| w.from_block == a && w.to_block == b)
        .expect("the chain wire");
    f.wires[w].to_block = m;
    f.labels[w] = format!("g{}.o0 -> m.i0", k - 3);
    let mut f = f.wire(m, 0, b, 0).wire(4 + k, 0, m, 1);
    let d = only_error(f.plan());
    assert_eq!(reported_cycle_wires(&d), 2, "{:.400}", d.message);
    assert!(
        d.message
            .contains("s.o0 -> r.i0 (line 202) ; r.o0 -> s.i1 (line 203)"),
        "{:.400}",
        d.message
    );
}

#[test]
fn a_wire_leaving_the_loop_is_not_one_of_its_wires() {
    // `h` reads the loop (sum.o0 -> h.i0): one end on the loop, the other outside. Delaying it
    // cannot break the loop, and the loop's wires listed are the two with both ends on it.
    let mut f = sum_gain_loop();
    f.blocks.push(block("h", 1, 1, &[(0, 0)]));
    let mut f = f
        .wire(1, 0, 3, 0)
        .spec("sg", &["sum", "gain"], delay(Some(3), "sum.o0 -> h.i0"));
    let d = only_error(f.plan());
    assert_eq!(d.line, 5, "at the spec: {d:?}");
    assert_eq!(
        d.message,
        "loop `sg`: the wire `sum.o0 -> h.i0` (line 4) is not on the loop of [gain, sum], so \
         delaying it cannot break the loop; set wire to one of the loop's wires: \
         \"sum.o0 -> gain.i0\" (line 2), \"gain.o0 -> sum.i1\" (line 3)"
    );
}
