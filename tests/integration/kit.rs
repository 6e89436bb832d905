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
    let params = |t: &str| {
        match t {
        "kinematic_plant" => {
            "trajectory = \"sinusoid\"\namplitude = [0.1, 0.1, 0.1]\nomega = [1.0, 1.0, 1.0]"
        }
        "velocity_fusion" => "max_tracks = 49",
        "integrator" => "method = \"trapezoidal\"\nlower = -5.0\nupper = 5.0",
        "transfer_function" => "num = [0.2, 0.3, -0.1]\nden = [2.0, -0.5, 0.1]",
        "state_space" => "a = [[0.9, 0.1], [0.0, 0.8]]\nb = [[0.0, 1.0], [1.0, 0.0]]\nc = [[1.0, 0.0]]\nd = [[0.5, 0.0]]",
        "transport_delay" => "delay = 0.03",
        "pid" => "kp = 2.0\nki = 1.0\nkd = 0.1\ntau = 0.05\nlower = -10.0\nupper = 10.0",
        "relay" => "on_threshold = 1.0\noff_threshold = 0.95",
        "derivative" => "tau = 0.05",
        "low_pass_filter" => "method = \"backward_euler\"",
        "white_noise" => "size = 3",
        "lookup_table" => "x = [0.0, 1.0, 2.0]\ny = [0.0, 2.0, -1.0]",
        "switch" => "threshold = 1.0",
        // The tutorial start, a moving target and a low speed limit so that scaling acts.
        "arm_plant" => {
            "target_amplitude = [0.1, 0.1, 0.1]\ntarget_omega = [1.0, 1.0, 1.0]\njoint_velocity_max = 0.3"
        }
        _ => "",
    }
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
    use servoflow::core::{
        Block, BlockType, Events, In, Inputs, Out, Outputs, Port, Ports, Registry, Tick,
    };

    /// Declares no feedthrough but copies its input to its output within the tick.
    pub struct LiesAboutFeedthrough(Ports, In, Out);
    impl LiesAboutFeedthrough {
        fn new() -> Self {
            let mut p = Ports::new();
            let x = p.input(Port::scalar("in", "x"));
            let y = p.output(Port::scalar("out", "y"), &[]);
            LiesAboutFeedthrough(p, x, y)
        }
    }
    impl Block for LiesAboutFeedthrough {
        fn ports(&self) -> &Ports {
            &self.0
        }
        fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
            let x = inp.scalar(self.1);
            out.set_scalar(self.2, x);
        }
    }

    /// Allocates a fresh vector every tick.
    pub struct Allocates(Ports, In, Out);
    impl Allocates {
        fn new() -> Self {
            let mut p = Ports::new();
            let x = p.input(Port::scalar("in", "x"));
            let y = p.output(Port::scalar("out", "y"), &[&x]);
            Allocates(p, x, y)
        }
    }
    impl Block for Allocates {
        fn ports(&self) -> &Ports {
            &self.0
        }
        fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
            let v: Vec<f64> = inp.vector(self.1).to_vec();
            out.set_scalar(self.2, v.iter().sum());
        }
    }

    pub fn registry() -> Registry {
        let mut r = Registry::new();
        r.register(BlockType::with_schema(
            "lies",
            "wrong feedthrough",
            Vec::new(),
            |_| Ok(Box::new(LiesAboutFeedthrough::new())),
        ));
        r.register(BlockType::with_schema(
            "allocates",
            "allocates per tick",
            Vec::new(),
            |_| Ok(Box::new(Allocates::new())),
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
