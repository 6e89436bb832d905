//! Planning seen from outside: blocks run after what feeds them whatever the file order, a
//! fixed-point loop's converged value reaches the blocks after it in the same tick, and every
//! `[[loop]]` mistake is reported with the loops the pipeline really has.

use crate::common;

use common::{column, has, messages, pipeline, ran};

#[test]
fn blocks_declared_before_their_sources_still_read_this_ticks_values() {
    // h ← loop(s, g) ← one, declared h first: h sees the converged 2 at every tick, and a chain
    // k3 ← k2 ← k1 ← clock declared backwards sees this tick's time.
    let s = ran(&pipeline(
        1.0,
        3.0,
        "[blocks.h]\ntype = \"gain\"\nk = 10\n[blocks.k3]\ntype = \"gain\"\nk = 3\n\
         [blocks.k2]\ntype = \"gain\"\nk = 2\n[blocks.k1]\ntype = \"gain\"\n[blocks.t]\ntype = \"clock\"\n\
         [blocks.s]\ntype = \"sum\"\n[blocks.g]\ntype = \"gain\"\nk = 0.5\n[blocks.one]\ntype = \"constant\"\nvalue = 1.0\n\
         [[wire]]\nfrom = \"s.out\"\nto = \"h.in\"\n\
         [[wire]]\nfrom = \"k2.out\"\nto = \"k3.in\"\n\
         [[wire]]\nfrom = \"k1.out\"\nto = \"k2.in\"\n\
         [[wire]]\nfrom = \"t.out\"\nto = \"k1.in\"\n\
         [[wire]]\nfrom = \"g.out\"\nto = \"s.b\"\n\
         [[wire]]\nfrom = \"s.out\"\nto = \"g.in\"\n\
         [[wire]]\nfrom = \"one.out\"\nto = \"s.a\"\n\
         [[loop]]\nblocks = [\"s\", \"g\"]\npolicy = \"fixed_point\"\nname = \"x\"\n",
    ));
    for (k, h) in column(&s, "h.out").iter().enumerate() {
        assert!((h - 20.0).abs() < 1e-10, "tick {k}: {h}");
    }
    assert_eq!(column(&s, "k3.out"), [0.0, 6.0, 12.0]);
}

#[test]
fn two_fixed_point_loops_are_iterated_each_on_its_own() {
    // x = 1 + 0.5·x (→ 2) and y = x + 0.25·y (→ 8/3), the second fed by the first.
    let s = ran(&pipeline(
        1.0,
        2.0,
        "[blocks.s2]\ntype = \"sum\"\n[blocks.g2]\ntype = \"gain\"\nk = 0.25\n\
         [blocks.s]\ntype = \"sum\"\n[blocks.g]\ntype = \"gain\"\nk = 0.5\n[blocks.one]\ntype = \"constant\"\nvalue = 1.0\n\
         [[wire]]\nfrom = \"one.out\"\nto = \"s.a\"\n[[wire]]\nfrom = \"s.out\"\nto = \"g.in\"\n[[wire]]\nfrom = \"g.out\"\nto = \"s.b\"\n\
         [[wire]]\nfrom = \"s.out\"\nto = \"s2.a\"\n[[wire]]\nfrom = \"s2.out\"\nto = \"g2.in\"\n[[wire]]\nfrom = \"g2.out\"\nto = \"s2.b\"\n\
         [[loop]]\nblocks = [\"s2\", \"g2\"]\npolicy = \"fixed_point\"\nname = \"second\"\n\
         [[loop]]\nblocks = [\"s\", \"g\"]\npolicy = \"fixed_point\"\nname = \"first\"\n",
    ));
    let x = column(&s, "s.out");
    let y = column(&s, "s2.out");
    assert!(
        (x[0] - 2.0).abs() < 1e-11 && (y[0] - 8.0 / 3.0).abs() < 1e-10,
        "{x:?} {y:?}"
    );
    let names: Vec<&str> = s.loop_stats().iter().map(|l| l.name.as_str()).collect();
    assert!(
        names.contains(&"first") && names.contains(&"second"),
        "{names:?}"
    );
    for l in s.loop_stats() {
        assert!(l.max_iterations > 1 && l.nonconverged_ticks == 0, "{l:?}");
    }
    assert!(s.columns().iter().any(|c| c == "loop.first.iterations"));
    assert!(s.columns().iter().any(|c| c == "loop.second.iterations"));
}

/// The x = 1 + 0.5·x loop with `extra` appended (blocks, wires or [[loop]] entries).
fn looped(extra: &str) -> String {
    pipeline(
        1.0,
        1.0,
        &format!(
            "[blocks.one]\ntype = \"constant\"\nvalue = 1.0\n[blocks.s]\ntype = \"sum\"\n[blocks.g]\ntype = \"gain\"\nk = 0.5\n\
             [[wire]]\nfrom = \"one.out\"\nto = \"s.a\"\n[[wire]]\nfrom = \"s.out\"\nto = \"g.in\"\n[[wire]]\nfrom = \"g.out\"\nto = \"s.b\"\n{extra}"
        ),
    )
}

#[test]
fn loop_entries_that_match_no_loop_say_which_loops_there_are() {
    let e = messages(&looped(
        "[[loop]]\nblocks = [\"s\", \"g\", \"zz\"]\npolicy = \"fixed_point\"\nname = \"x\"\n",
    ));
    has(&e, "loop `x` names blocks [g, s, zz], which do not form an algebraic loop (no block called `zz`); the loops of this pipeline are: [\"s\", \"g\"]");
    let e = messages(&looped("[[loop]]\nblocks = [\"s\", \"g\"]\npolicy = \"delay\"\nwire = \"g.out -> s.a\"\nname = \"x\"\n"));
    has(&e, "loop `x`: there is no wire `g.out -> s.a` to delay");
    let e = messages(&looped("[[loop]]\nblocks = [\"s\", \"one\"]\npolicy = \"delay\"\nwire = \"one.out -> s.a\"\nname = \"x\"\n"));
    has(
        &e,
        "loop `x` names blocks [one, s], which do not form an algebraic loop",
    );
    let e = messages(&pipeline(
        1.0,
        1.0,
        "[blocks.c]\ntype = \"constant\"\n[[loop]]\nblocks = [\"c\"]\npolicy = \"fixed_point\"\nname = \"y\"\n",
    ));
    has(&e, "6: loop `y` names blocks [c], which do not form an algebraic loop; this pipeline has no algebraic loop: remove the [[loop]] entry");
}

#[test]
fn an_undeclared_loop_lists_its_cycle_and_the_three_ways_out() {
    let e = messages(&looped(""));
    has(&e, "15: algebraic loop between blocks `s`, `g`: s.out -> g.in (line 15) ; g.out -> s.b (line 18)");
    has(&e, "Resolve it with one of: [[loop]] blocks = [\"s\", \"g\"] policy = \"fixed_point\"; [[loop]] blocks = [\"s\", \"g\"] policy = \"delay\" wire = \"g.out -> s.b\"; or delay = 1 on one of these wires");
    // A delay on one wire of the loop resolves it. Two cycles through the same two blocks: the
    // delay policy on one wire leaves the other, and says so.
    let _ = common::model(&looped("").replace("to = \"s.b\"\n", "to = \"s.b\"\ndelay = 1\n"));
    let text = pipeline(
        1.0,
        1.0,
        "[blocks.c]\ntype = \"constant\"\n[blocks.w]\ntype = \"switch\"\n[blocks.g]\ntype = \"sum\"\n\
         [[wire]]\nfrom = \"c.out\"\nto = \"w.control\"\n[[wire]]\nfrom = \"c.out\"\nto = \"g.a\"\n\
         [[wire]]\nfrom = \"w.out\"\nto = \"g.b\"\n[[wire]]\nfrom = \"g.out\"\nto = \"w.a\"\n\
         [[wire]]\nfrom = \"g.out\"\nto = \"w.b\"\n\
         [[loop]]\nblocks = [\"w\", \"g\"]\npolicy = \"delay\"\nwire = \"g.out -> w.a\"\nname = \"z\"\n",
    );
    let e = messages(&text);
    has(
        &e,
        "algebraic loop remains after the delay policy between blocks `w`, `g`",
    );
    // The same with the delay on both wires (a wire delay on the second) runs.
    let s = ran(&text.replace("to = \"w.b\"\n", "to = \"w.b\"\ndelay = 1\n"));
    assert_eq!(s.columns().len(), 4);
}

/// A loop `one → s.a`, `s.out → g1 → … → g{n} → s.b` of n + 1 wires, with `extra` appended.
fn long_loop(n: usize, extra: &str) -> String {
    let mut body = String::from(
        "[blocks.one]\ntype = \"constant\"\nvalue = 1.0\n[blocks.s]\ntype = \"sum\"\n",
    );
    for i in 1..=n {
        body.push_str(&format!("[blocks.g{i}]\ntype = \"gain\"\nk = 0.5\n"));
    }
    body.push_str(
        "[[wire]]\nfrom = \"one.out\"\nto = \"s.a\"\n[[wire]]\nfrom = \"s.out\"\nto = \"g1.in\"\n",
    );
    for i in 2..=n {
        body.push_str(&format!(
            "[[wire]]\nfrom = \"g{}.out\"\nto = \"g{i}.in\"\n",
            i - 1
        ));
    }
    body.push_str(&format!(
        "[[wire]]\nfrom = \"g{n}.out\"\nto = \"s.b\"\n{extra}"
    ));
    pipeline(1.0, 1.0, &body)
}

#[test]
fn a_delay_naming_no_wire_lists_the_first_twelve_of_the_loop_wires() {
    for (n, listed, more) in [(11, 12, None), (14, 12, Some(3))] {
        let names: Vec<String> = std::iter::once("\"s\"".to_string())
            .chain((1..=n).map(|i| format!("\"g{i}\"")))
            .collect();
        let spec = format!(
            "[[loop]]\nblocks = [{}]\npolicy = \"delay\"\nwire = \"g1.out -> s.b\"\nname = \"x\"\n",
            names.join(", ")
        );
        let e = messages(&long_loop(n, &spec));
        has(&e, "loop `x`: there is no wire `g1.out -> s.b` to delay; set wire to one of the loop's wires: ");
        let m = e.iter().find(|m| m.contains("loop `x`")).unwrap();
        let list = m.split("loop's wires: ").nth(1).unwrap();
        assert_eq!(list.matches(" (line ").count(), listed, "{n} wires: {list}");
        match more {
            Some(k) => assert!(list.ends_with(&format!(", and {k} more")), "{list}"),
            None => assert!(!list.contains("more"), "{list}"),
        }
    }
}

#[test]
fn an_undeclared_loop_that_is_no_simple_cycle_reports_its_shortest_cycle() {
    // Two cycles through s, g and t: s → g → t → s (3 wires) and s → g → h1 … h8 → t → s
    // (11 wires). The search starts from every port of the loop: the first one tried (the first
    // the depth-first component search finishes, with t first in the file) is t.b, which is on
    // the long cycle only; the shortest is reported all the same.
    let mut body = String::from(
        "[blocks.t]\ntype = \"sum\"\n[blocks.s]\ntype = \"sum\"\n[blocks.g]\ntype = \"gain\"\nk = 0.5\n",
    );
    for i in 1..=8 {
        body.push_str(&format!("[blocks.h{i}]\ntype = \"gain\"\nk = 0.5\n"));
    }
    body.push_str("[blocks.one]\ntype = \"constant\"\nvalue = 1.0\n");
    let mut wire = |from: &str, to: &str| {
        body.push_str(&format!("[[wire]]\nfrom = \"{from}\"\nto = \"{to}\"\n"));
    };
    wire("h8.out", "t.b");
    for i in (2..=8).rev() {
        wire(&format!("h{}.out", i - 1), &format!("h{i}.in"));
    }
    wire("g.out", "h1.in");
    wire("one.out", "s.a");
    wire("s.out", "g.in");
    wire("g.out", "t.a");
    wire("t.out", "s.b");
    let e = messages(&pipeline(1.0, 1.0, &body));
    assert_eq!(e.len(), 1, "{e:#?}");
    let cycle = e[0]
        .split(": ")
        .nth(2)
        .unwrap_or_else(|| panic!("{}", e[0]));
    let cycle = cycle.split(". ").next().unwrap();
    let wires: Vec<&str> = cycle.split(" ; ").collect();
    assert_eq!(wires.len(), 3, "{cycle}");
    for w in ["s.out -> g.in", "g.out -> t.a", "t.out -> s.b"] {
        assert!(cycle.contains(w), "no {w} in {cycle}");
    }
}
