//! Every shipped block type passes the block test kit: declared feedthrough matches behaviour,
//! deterministic, survives NaN/±inf inputs, allocates nothing per tick, rejects unknown params.
//! The kit itself catches a wrong feedthrough declaration and a block that allocates per tick.

use servoflow::core::testkit::check_type;

fn count() -> u64 {
    servoflow::core::alloc_count::thread_allocations()
}

#[test]
fn every_shipped_block_passes_the_kit() {
    let reg = servoflow::registry();
    // Params that make each block representative (defaults otherwise).
    let params = |t: &str| match t {
        "kinematic_plant" => {
            "trajectory = \"sinusoid\"\namplitude = [0.1, 0.1, 0.1]\nomega = [1.0, 1.0, 1.0]"
        }
        "velocity_fusion" => "max_tracks = 49",
        _ => "",
    };
    let mut failures = vec![];
    for name in reg.names() {
        let r = check_type(&reg, name, params(name), Some(&count))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        eprintln!(
            "{name}: allocs/tick {:?}, conservative {:?}",
            r.allocations_per_tick, r.conservative_feedthrough
        );
        if !r.problems.is_empty() {
            failures.push(format!("{name}: {:?}", r.problems));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

mod deliberately_wrong {
    use servoflow::core::params::ParamSpec;
    use servoflow::core::{Block, BlockType, Events, Inputs, Outputs, PortSpec, Registry, Tick};

    /// Declares no feedthrough but copies its input to its output within the tick.
    pub struct LiesAboutFeedthrough(pub [Vec<PortSpec>; 2]);
    impl Block for LiesAboutFeedthrough {
        fn inputs(&self) -> &[PortSpec] {
            &self.0[0]
        }
        fn outputs(&self) -> &[PortSpec] {
            &self.0[1]
        }
        fn feedthrough(&self, _: usize, _: usize) -> bool {
            false
        }
        fn output(&mut self, _: &Tick, inp: &dyn Inputs, out: &mut Outputs, _: &mut Events) {
            let x = inp.scalar(0);
            out.set_scalar(0, x);
        }
    }

    /// Allocates a fresh vector every tick.
    pub struct Allocates(pub [Vec<PortSpec>; 2]);
    impl Block for Allocates {
        fn inputs(&self) -> &[PortSpec] {
            &self.0[0]
        }
        fn outputs(&self) -> &[PortSpec] {
            &self.0[1]
        }
        fn feedthrough(&self, _: usize, _: usize) -> bool {
            true
        }
        fn output(&mut self, _: &Tick, inp: &dyn Inputs, out: &mut Outputs, _: &mut Events) {
            let v: Vec<f64> = inp.vector(0).to_vec();
            out.set_scalar(0, v.iter().sum());
        }
    }

    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct NoParams {}

    fn ports() -> [Vec<PortSpec>; 2] {
        [
            vec![PortSpec::vector("in", 1, "x")],
            vec![PortSpec::vector("out", 1, "y")],
        ]
    }

    pub fn registry() -> Registry {
        let mut r = Registry::new();
        r.register(BlockType::new::<NoParams, _>(
            "lies",
            "wrong feedthrough",
            Vec::<ParamSpec>::new(),
            |_| Ok(LiesAboutFeedthrough(ports())),
        ));
        r.register(BlockType::new::<NoParams, _>(
            "allocates",
            "allocates per tick",
            Vec::<ParamSpec>::new(),
            |_| Ok(Allocates(ports())),
        ));
        r
    }
}

#[test]
fn the_kit_catches_a_wrong_feedthrough_declaration() {
    let reg = deliberately_wrong::registry();
    let r = check_type(&reg, "lies", "", Some(&count)).unwrap();
    assert!(
        r.problems
            .iter()
            .any(|p| p.contains("feedthrough(in, out) is declared false")),
        "{:?}",
        r.problems
    );
}

#[test]
fn the_kit_catches_a_block_that_allocates_per_tick() {
    let reg = deliberately_wrong::registry();
    let r = check_type(&reg, "allocates", "", Some(&count)).unwrap();
    assert_eq!(r.allocations_per_tick, Some(1.0));
    assert!(
        r.problems.iter().any(|p| p.contains("allocates")),
        "{:?}",
        r.problems
    );
}
