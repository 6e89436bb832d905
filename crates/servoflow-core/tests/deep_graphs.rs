//! Deep and large graphs (issue 10, item 2): every graph algorithm is iterative, so a long
//! chain does not overflow the stack, and planning stays near-linear in the graph size, so an
//! undeclared loop through thousands of blocks is reported at once. The pipelines are generated
//! here; each test runs in a test thread (2 MiB of stack, less than a main thread's 8 MiB).

use std::fmt::Write as _;
use std::time::{Duration, Instant};

use servoflow_core::diag::Source;
use servoflow_core::{load_model_from_source, LoadOptions, Registry, Simulation};

fn registry() -> Registry {
    let mut reg = Registry::new();
    servoflow_core::std_blocks::register(&mut reg);
    reg
}

/// `src → g0 → g1 → … → g{n-1}`, each gain `k`; the wires listed last-first when `reversed`
/// (so that vector lengths must travel against the file order).
fn chain(n: usize, k: f64, reversed: bool) -> String {
    let mut s = String::from(
        "[run]\ndt = 0.01\nduration = 0.03\n\n[blocks.src]\ntype = \"constant\"\nvalue = 2.0\n\n",
    );
    for i in 0..n {
        writeln!(s, "[blocks.g{i}]\ntype = \"gain\"\nk = {k:?}\n").unwrap();
    }
    let mut wires = vec![("src.out".to_string(), "g0.in".to_string())];
    wires.extend((1..n).map(|i| (format!("g{}.out", i - 1), format!("g{i}.in"))));
    if reversed {
        wires.reverse();
    }
    for (from, to) in wires {
        writeln!(s, "[[wire]]\nfrom = \"{from}\"\nto = \"{to}\"\n").unwrap();
    }
    s
}

/// `src → sum.a`, `sum.out → g0 → … → g{n-1} → sum.b`: an algebraic loop with no policy.
fn undeclared_loop(n: usize) -> String {
    let mut s = String::from(
        "[run]\ndt = 0.01\nduration = 0.03\n\n[blocks.src]\ntype = \"constant\"\nvalue = 1.0\n\n[blocks.sum]\ntype = \"sum\"\n\n",
    );
    for i in 0..n {
        writeln!(s, "[blocks.g{i}]\ntype = \"gain\"\nk = 0.5\n").unwrap();
    }
    s.push_str("[[wire]]\nfrom = \"src.out\"\nto = \"sum.a\"\n\n[[wire]]\nfrom = \"sum.out\"\nto = \"g0.in\"\n\n");
    for i in 1..n {
        writeln!(s, "[[wire]]\nfrom = \"g{}.out\"\nto = \"g{i}.in\"\n", i - 1).unwrap();
    }
    writeln!(s, "[[wire]]\nfrom = \"g{}.out\"\nto = \"sum.b\"", n - 1).unwrap();
    s
}

#[test]
fn a_chain_of_60000_gains_validates_and_runs() {
    let n = 60_000;
    let reg = registry();
    for reversed in [false, true] {
        let text = chain(n, 1.0, reversed);
        let model = load_model_from_source(
            &Source::new("chain.toml", &text),
            &LoadOptions::default(),
            &reg,
        )
        .unwrap_or_else(|d| panic!("{d}"));
        assert_eq!(model.instances.len(), n + 1);
        assert_eq!(model.plan.steps.len(), n + 1, "one step per block");
        let mut sim = Simulation::new(model).unwrap();
        sim.run(&mut |_, _| {}).unwrap();
        let cols = sim.columns().len();
        let last = sim.data().chunks(cols).last().expect("rows");
        // Column 0 is the time; every block's output after it, in file order: all 2.0.
        assert_eq!(cols, n + 2);
        assert!(last[1..].iter().all(|v| *v == 2.0), "reversed = {reversed}");
    }
}

#[test]
fn an_undeclared_loop_through_thousands_of_blocks_is_reported_at_once() {
    let reg = registry();
    for n in [8_000, 20_000] {
        let text = undeclared_loop(n);
        let t = Instant::now();
        let err = load_model_from_source(
            &Source::new("loop.toml", &text),
            &LoadOptions::default(),
            &reg,
        )
        .err()
        .expect("an undeclared loop is an error");
        let took = t.elapsed();
        assert_eq!(err.0.len(), 1, "{err}");
        let msg = &err.0[0].message;
        assert!(
            msg.starts_with("algebraic loop between blocks `sum`, `g0`"),
            "{msg}"
        );
        // The cycle crosses all n + 1 wires of the loop, starting at the wire leaving `sum`,
        // reported at its `[[wire]]` header (the line before its `from`).
        assert_eq!(msg.matches(" (line ").count(), n + 1);
        let from_line = 1 + text
            .lines()
            .position(|l| l == "from = \"sum.out\"")
            .expect("the wire is in the text");
        assert_eq!(err.0[0].line, from_line - 1, "{msg:.200}");
        assert!(
            msg.contains(&format!("sum.out -> g0.in (line {})", from_line - 1)),
            "{msg:.200}"
        );
        // A regression guard against quadratic planning, not a speed target (speed is measured
        // by benchmarks): quadratic planning took 29 s for 8 000 blocks and minutes for 20 000;
        // near-linear planning takes well under a second on a quiet machine, 6 s at load 20.
        assert!(
            took < Duration::from_secs(60),
            "{n} blocks took {took:?} (was 29 s for 8 000 before planning was near-linear)"
        );
    }
}

/// Two loops through one `sum` that share the first half of a chain: `sum → g0 → s2 → g1 …
/// g{n-1} → sum.a` and `g{n/2} → h0 … h{m-1} → sum.b`. The component is not a simple cycle, so the shortest-cycle
/// search runs from several start nodes; its edge budget keeps it near-linear.
#[test]
fn a_large_loop_that_is_not_a_simple_cycle_is_reported_at_once() {
    let (n, m) = (8_000, 2_000);
    let mut s =
        String::from("[run]\ndt = 0.01\nduration = 0.03\n\n[blocks.sum]\ntype = \"sum\"\n\n");
    for i in 0..n {
        writeln!(s, "[blocks.g{i}]\ntype = \"gain\"\n").unwrap();
    }
    for i in 0..m {
        writeln!(s, "[blocks.h{i}]\ntype = \"gain\"\n").unwrap();
    }
    // A constant joins the chain after g0 (through `s2`), which gives the vectors their length.
    s.push_str("[blocks.src]\ntype = \"constant\"\nvalue = 1.0\n\n[blocks.s2]\ntype = \"sum\"\n\n");
    let mut wire = |from: String, to: String| {
        writeln!(s, "[[wire]]\nfrom = \"{from}\"\nto = \"{to}\"\n").unwrap()
    };
    wire("sum.out".into(), "g0.in".into());
    wire("g0.out".into(), "s2.a".into());
    wire("src.out".into(), "s2.b".into());
    wire("s2.out".into(), "g1.in".into());
    for i in 2..n {
        wire(format!("g{}.out", i - 1), format!("g{i}.in"));
    }
    wire(format!("g{}.out", n - 1), "sum.a".into());
    wire(format!("g{}.out", n / 2), "h0.in".into());
    for i in 1..m {
        wire(format!("h{}.out", i - 1), format!("h{i}.in"));
    }
    wire(format!("h{}.out", m - 1), "sum.b".into());
    let t = Instant::now();
    let err = load_model_from_source(
        &Source::new("two.toml", &s),
        &LoadOptions::default(),
        &registry(),
    )
    .err()
    .expect("an undeclared loop is an error");
    let took = t.elapsed();
    assert_eq!(err.0.len(), 1, "{err}");
    let msg = &err.0[0].message;
    assert!(
        msg.starts_with("algebraic loop between blocks `sum`, `g0`"),
        "{msg:.200}"
    );
    // The cycle reported is one of the two: through the whole chain (n + 2 wires) or through
    // the branch (n/2 + 2 to reach g{n/2}, then m + 1).
    let wires = msg.matches(" (line ").count();
    assert!(wires == n + 2 || wires == n / 2 + m + 3, "{wires} wires");
    // A regression guard against a search that is not near-linear, not a speed target.
    assert!(took < Duration::from_secs(60), "took {took:?}");
}
