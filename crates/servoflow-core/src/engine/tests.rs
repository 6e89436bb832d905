//! Engine tests: stop requests, multi-rate blocks, wire delays.

use crate::diag::Source;
use crate::{load_model_from_source, LoadOptions, Registry, Simulation};

fn sim(text: &str) -> Simulation {
    let mut reg = Registry::new();
    crate::std_blocks::register(&mut reg);
    let model = load_model_from_source(&Source::new("t.toml", text), &LoadOptions::default(), &reg)
        .unwrap_or_else(|d| panic!("{d}"));
    Simulation::new(model).unwrap()
}

/// A source that asks the engine to stop at tick `at` (as a Python block that raised does).
struct Stopper {
    at: u64,
    ports: crate::block::Ports,
    out: crate::block::Out,
}
impl crate::Block for Stopper {
    fn ports(&self) -> &crate::block::Ports {
        &self.ports
    }
    fn output(
        &mut self,
        t: &crate::Tick,
        _: &crate::Inputs,
        out: &mut crate::Outputs,
        _: &mut crate::Events,
    ) {
        out.set_scalar(self.out, t.k as f64);
        if t.k == self.at {
            crate::engine::request_stop(format!("stopper gave up at {}", t.k));
            crate::engine::request_stop("a second request is dropped".into());
        }
    }
    fn has_update(&self) -> bool {
        false
    }
}

#[test]
fn a_stop_request_ends_the_run_before_the_tick_is_recorded() {
    let mut reg = Registry::new();
    reg.register(crate::BlockType::with_schema(
        "stopper",
        "test",
        vec![],
        |_| {
            let mut ports = crate::block::Ports::new();
            let out = ports.output(crate::block::Port::scalar("out", "k"), &[]);
            Ok(Box::new(Stopper { at: 3, ports, out }) as Box<dyn crate::Block>)
        },
    ));
    let text = "[run]\ndt = 0.1\nduration = 1.0\n[blocks.s]\ntype = \"stopper\"\n";
    let load = || {
        let src = Source::new("t.toml", text);
        Simulation::new(load_model_from_source(&src, &LoadOptions::default(), &reg).unwrap())
            .unwrap()
    };
    let mut s = load();
    let e = s.run(&mut |_, _| {}).unwrap_err();
    assert_eq!((e.tick, e.message.as_str()), (3, "stopper gave up at 3"));
    assert_eq!(
        s.data().len(),
        3 * s.columns().len(),
        "ticks 0..2 recorded, not 3"
    );
    // A pending request never leaks into the next simulation on this thread.
    crate::engine::request_stop("stale".into());
    let mut s = load();
    assert_eq!(s.run(&mut |_, _| {}).unwrap_err().tick, 3);
    assert_eq!(s.take_data().len(), 3 * s.columns().len());
    assert!(s.data().is_empty());
}

#[test]
fn a_slower_block_runs_every_m_ticks_and_holds_its_output() {
    // A 25 Hz sine in a 100 Hz loop: its output changes only on ticks 0, 4, 8, ... and is held
    // in between; the gain after it runs every tick on the held value.
    let mut s = sim(
        "[run]\ndt = 0.01\nduration = 0.2\n[blocks.s]\ntype = \"sine\"\nomega = 10.0\nsample_period = 0.04\n\
         [blocks.g]\ntype = \"gain\"\nk = 2.0\n[[wire]]\nfrom = \"s.out\"\nto = \"g.in\"\n",
    );
    s.run(&mut |_, _| {}).unwrap();
    let cols = s.columns().len();
    let rows: Vec<&[f64]> = s.data().chunks(cols).collect();
    for (k, r) in rows.iter().enumerate() {
        let held_k = (k / 4) * 4;
        let want = (10.0 * held_k as f64 * 0.01).sin();
        assert!((r[1] - want).abs() < 1e-12, "tick {k}: {} vs {want}", r[1]);
        assert!((r[2] - 2.0 * want).abs() < 1e-12);
    }
}

#[test]
fn a_stateful_block_at_a_slower_period_updates_on_its_own_ticks_only() {
    // A unit delay at 25 Hz in a 100 Hz loop samples a 100 Hz ramp: it is active on ticks
    // 0, 4, 8, … only. At its active tick m it outputs what it stored at its previous active
    // tick, ramp(m − 4) (0 at m = 0), and holds that output until tick m + 3. Checks values, not
    // determinism: a scheduler that never updated slower blocks would output zeros throughout.
    let mut s = sim("[run]\ndt = 0.01\nduration = 0.2\n\
         [blocks.c]\ntype = \"constant\"\nvalue = 1.0\n\
         [blocks.acc]\ntype = \"unit_delay\"\n\
         [blocks.sum]\ntype = \"sum\"\n\
         [blocks.slow]\ntype = \"unit_delay\"\nsample_period = 0.04\n\
         [[wire]]\nfrom = \"c.out\"\nto = \"sum.a\"\n\
         [[wire]]\nfrom = \"acc.out\"\nto = \"sum.b\"\n\
         [[wire]]\nfrom = \"sum.out\"\nto = \"acc.in\"\n\
         [[wire]]\nfrom = \"acc.out\"\nto = \"slow.in\"\n");
    s.run(&mut |_, _| {}).unwrap();
    let cols = s.columns();
    let col = |name: &str| cols.iter().position(|c| c == name).unwrap();
    let (ramp, slow) = (col("acc.out"), col("slow.out"));
    let rows: Vec<&[f64]> = s.data().chunks(cols.len()).collect();
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r[ramp], k as f64, "ramp at tick {k}");
        let m = (k / 4) * 4; // its last active tick
        let want = if m < 4 { 0.0 } else { (m - 4) as f64 };
        assert_eq!(r[slow], want, "slow delay at tick {k}");
    }
}

#[test]
fn a_sample_period_that_is_not_a_multiple_of_dt_is_an_error() {
    let mut reg = Registry::new();
    crate::std_blocks::register(&mut reg);
    let text =
        "[run]\ndt = 0.01\nduration = 0.2\n[blocks.s]\ntype = \"sine\"\nsample_period = 0.015\n";
    let err = load_model_from_source(&Source::new("t.toml", text), &LoadOptions::default(), &reg)
        .err()
        .expect("rejected");
    assert_eq!(err.0[0].line, 6, "{err}");
    assert!(
        err.0[0].message.contains("not an integer multiple"),
        "{err}"
    );
}

#[test]
fn a_wire_delay_shifts_the_signal_by_its_ticks() {
    let mut s = sim(
        "[run]\ndt = 1.0\nduration = 6.0\n[blocks.s]\ntype = \"sine\"\nomega = 0.3\n[blocks.g]\ntype = \"gain\"\n\
         [[wire]]\nfrom = \"s.out\"\nto = \"g.in\"\ndelay = 2\n",
    );
    s.run(&mut |_, _| {}).unwrap();
    let rows: Vec<&[f64]> = s.data().chunks(s.columns().len()).collect();
    assert_eq!(rows.len(), 6);
    for (k, row) in rows.iter().enumerate() {
        let want = if k < 2 {
            0.0
        } else {
            (0.3 * (k - 2) as f64).sin()
        };
        assert!((row[2] - want).abs() < 1e-15, "tick {k}");
    }
}
