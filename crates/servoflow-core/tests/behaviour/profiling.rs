//! Profiling (`Simulation::enable_profiling`): a profiled run computes the same values as an
//! unprofiled one (multi-rate blocks, a wire delay, a fixed-point loop), and each block's sample
//! holds the wall time of its `output` and of its `update` of that tick (at least the time they
//! sleep, and together no more than the run's).

use std::time::Duration;

use servoflow_core::block::{Out, Port, Ports};
use servoflow_core::diag::Source;
use servoflow_core::registry::BlockType;
use servoflow_core::{
    load_model_from_source, Block, Events, Inputs, LoadOptions, Outputs, Simulation, Tick,
};

use crate::common::{self, pipeline};

/// Integrator and unit delay at 2·dt, a clock at 3·dt, a delayed wire, and the x = 1 + x/2 loop.
fn multi_rate() -> String {
    pipeline(
        0.25,
        3.0,
        "[blocks.c]\ntype = \"constant\"\nvalue = 1.0\n\
         [blocks.i]\ntype = \"integrator\"\nsample_period = 0.5\n\
         [blocks.d]\ntype = \"unit_delay\"\nsample_period = 0.5\n\
         [blocks.k]\ntype = \"clock\"\nsample_period = 0.75\n\
         [blocks.s]\ntype = \"sum\"\n[blocks.g]\ntype = \"gain\"\nk = 0.5\n\
         [[wire]]\nfrom = \"c.out\"\nto = \"i.in\"\n\
         [[wire]]\nfrom = \"i.out\"\nto = \"d.in\"\ndelay = 1\n\
         [[wire]]\nfrom = \"k.out\"\nto = \"s.a\"\n\
         [[wire]]\nfrom = \"s.out\"\nto = \"g.in\"\n\
         [[wire]]\nfrom = \"g.out\"\nto = \"s.b\"\n\
         [[loop]]\nblocks = [\"s\", \"g\"]\npolicy = \"fixed_point\"\ntolerance = 1e-12\nname = \"x\"\n",
    )
}

#[test]
fn a_profiled_run_computes_what_an_unprofiled_one_does() {
    let plain = common::ran(&multi_rate());
    let mut profiled = common::sim(&multi_rate());
    profiled.enable_profiling();
    profiled.run(&mut |_, _| {}).unwrap();
    assert_eq!(profiled.columns(), plain.columns());
    assert_eq!(profiled.data(), plain.data());
    assert_eq!(profiled.loop_stats(), plain.loop_stats());
    // The values themselves (12 ticks of 0.25 s): the slow blocks hold between their ticks.
    assert_eq!(
        common::column(&plain, "i.out"),
        [0.0, 0.0, 0.5, 0.5, 1.0, 1.0, 1.5, 1.5, 2.0, 2.0, 2.5, 2.5]
    );
    assert_eq!(
        common::column(&plain, "k.out"),
        [0.0, 0.0, 0.0, 0.75, 0.75, 0.75, 1.5, 1.5, 1.5, 2.25, 2.25, 2.25]
    );
    let p = profiled.profile().unwrap();
    let counts: Vec<(&str, usize)> = p.iter().map(|(n, s)| (*n, s.len())).collect();
    assert_eq!(
        counts,
        [
            ("c", 12),
            ("i", 6),
            ("d", 6),
            ("k", 4),
            ("s", 12),
            ("g", 12)
        ]
    );
}

/// A block that sleeps `OUTPUT_SLEEP` in `output` (block `o`) or `UPDATE_SLEEP` in `update`
/// (block `u`), so that its profile samples have a known lower bound.
struct Sleeper {
    ports: Ports,
    out: Out,
    in_output: bool,
}

const OUTPUT_SLEEP: Duration = Duration::from_micros(300);
const UPDATE_SLEEP: Duration = Duration::from_micros(700);

impl Block for Sleeper {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn output(&mut self, t: &Tick, _: &Inputs, out: &mut Outputs, _: &mut Events) {
        if self.in_output {
            std::thread::sleep(OUTPUT_SLEEP);
        }
        out.set_scalar(self.out, t.k as f64);
    }
    fn update(&mut self, _: &Tick, _: &Inputs, _: &mut Events) {
        if !self.in_output {
            std::thread::sleep(UPDATE_SLEEP);
        }
    }
}

fn sleeper(name: &'static str, in_output: bool) -> BlockType {
    BlockType::with_schema(name, "test", vec![], move |_| {
        let mut ports = Ports::new();
        let out = ports.output(Port::scalar("out", "k"), &[]);
        Ok(Box::new(Sleeper {
            ports,
            out,
            in_output,
        }) as Box<dyn Block>)
    })
}

#[test]
fn each_sample_holds_the_time_of_the_blocks_output_and_update() {
    let mut reg = common::registry();
    reg.register(sleeper("sleep_in_output", true));
    reg.register(sleeper("sleep_in_update", false));
    let text = pipeline(
        0.1,
        0.5,
        "[blocks.o]\ntype = \"sleep_in_output\"\n[blocks.u]\ntype = \"sleep_in_update\"\n",
    );
    let m = load_model_from_source(&Source::new("t.toml", text), &LoadOptions::default(), &reg)
        .unwrap_or_else(|d| panic!("{d}"));
    let mut s = Simulation::new(m).unwrap();
    s.enable_profiling();
    let t0 = std::time::Instant::now();
    s.run(&mut |_, _| {}).unwrap();
    let wall = t0.elapsed();
    let p = s.profile().unwrap();
    // The timed calls are disjoint stretches of the run: together no longer than it.
    let timed: u128 = p
        .iter()
        .flat_map(|(_, s)| s.iter())
        .map(|ns| u128::from(*ns))
        .sum();
    assert!(
        timed <= wall.as_nanos(),
        "{timed} ns timed in a run of {wall:?}"
    );
    for (name, samples, floor) in [("o", p[0].1, OUTPUT_SLEEP), ("u", p[1].1, UPDATE_SLEEP)] {
        assert_eq!(samples.len(), 5, "{name}");
        // A sleep lasts at least its duration: every sample is at least that long.
        for (k, ns) in samples.iter().enumerate() {
            assert!(
                u128::from(*ns) >= floor.as_nanos(),
                "{name}, tick {k}: {ns} ns < {floor:?}"
            );
        }
    }
}
