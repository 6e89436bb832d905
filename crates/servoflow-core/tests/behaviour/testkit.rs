//! The block authors' test kit (`testkit.rs`): every check finds the fault it is for in a block
//! built wrong on purpose, and passes the standard blocks.

use std::cell::Cell;

use servoflow_core::block::{In, Out, Port, Ports};
use servoflow_core::testkit::{check_type, Harness};
use servoflow_core::{Block, BlockType, Events, Inputs, Outputs, Registry, Signal, Tick};

/// What is wrong with a [`Faulty`] block.
#[derive(Clone, Copy, PartialEq)]
enum Fault {
    /// out = in but no feedthrough declared.
    HiddenFeedthrough,
    /// out = a counter shared by every instance (two instances differ).
    Shared,
    /// has_update() is false but update() changes the output.
    SkippedUpdate,
    /// panics on a non-finite input.
    Panics,
    /// out = 2·in, declared in → out: no fault.
    None,
}

static SHARED: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

struct Faulty {
    fault: Fault,
    ports: Ports,
    x: In,
    y: Out,
    state: f64,
}

fn faulty(name: &'static str, fault: Fault) -> BlockType {
    BlockType::with_schema(name, "test", vec![], move |_| {
        let mut ports = Ports::new();
        let x = ports.input(Port::scalar("in", "x"));
        let deps: Vec<&dyn servoflow_core::block::AnyInput> = if fault == Fault::HiddenFeedthrough {
            vec![]
        } else {
            vec![&x]
        };
        let y = ports.output(Port::scalar("out", "y"), &deps);
        Ok(Box::new(Faulty {
            fault,
            ports,
            x,
            y,
            state: 0.0,
        }) as Box<dyn Block>)
    })
}

impl Block for Faulty {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        self.fault != Fault::SkippedUpdate
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        let x = inp.scalar(self.x);
        let y = match self.fault {
            Fault::Shared => SHARED.fetch_add(1, std::sync::atomic::Ordering::Relaxed) as f64,
            Fault::SkippedUpdate => self.state,
            Fault::Panics if !x.is_finite() => panic!("non-finite"),
            _ => 2.0 * x,
        };
        out.set_scalar(self.y, y);
    }
    fn update(&mut self, _: &Tick, inp: &Inputs, _: &mut Events) {
        self.state += inp.scalar(self.x);
    }
}

fn registry() -> Registry {
    let mut reg = Registry::new();
    servoflow_core::std_blocks::register(&mut reg);
    for (n, f) in [
        ("hidden", Fault::HiddenFeedthrough),
        ("shared", Fault::Shared),
        ("skipped", Fault::SkippedUpdate),
        ("panics", Fault::Panics),
        ("fine", Fault::None),
    ] {
        reg.register(faulty(n, f));
    }
    reg
}

fn problems(ty: &str) -> Vec<String> {
    check_type(&registry(), ty, "", None).unwrap().problems
}

#[test]
fn each_check_finds_its_fault() {
    assert_eq!(problems("fine"), Vec::<String>::new());
    let p = problems("hidden");
    assert!(p.iter().any(|m| m.contains("output `out` changes with input `in` within the tick, but feedthrough(in, out) is declared false")), "{p:?}");
    let p = problems("shared");
    assert!(
        p.iter().any(|m| m.starts_with(
            "not deterministic: two instances with the same params and inputs differ at tick 0"
        )),
        "{p:?}"
    );
    let p = problems("skipped");
    assert!(
        p.iter().any(|m| m.starts_with(
            "has_update() is false but skipping update changes the outputs at tick 1"
        )),
        "{p:?}"
    );
    let p = problems("panics");
    assert_eq!(
        p,
        [
            "panics when its inputs are NaN",
            "panics when its inputs are inf",
            "panics when its inputs are -inf"
        ]
    );
    // Conservative feedthrough (declared, never seen) is listed apart, not a problem.
    let r = check_type(&registry(), "skipped", "", None).unwrap();
    assert_eq!(
        r.conservative_feedthrough,
        [("in".to_string(), "out".to_string())]
    );
    let r = check_type(&registry(), "fine", "", None).unwrap();
    assert!(r.conservative_feedthrough.is_empty() && r.allocations_per_tick.is_none());
}

#[test]
fn allocations_are_counted_per_tick_and_params_are_checked() {
    let n = Cell::new(0u64);
    let count = || {
        n.set(n.get() + 3);
        n.get()
    };
    // A counter that moves by 3 between its two reads: 3 allocations over 200 ticks.
    let r = check_type(&registry(), "gain", "k = 2", Some(&count)).unwrap();
    assert_eq!(r.allocations_per_tick, Some(3.0 / 200.0));
    assert!(
        r.problems
            .iter()
            .any(|m| m.starts_with("allocates 0.015 times per tick")),
        "{:?}",
        r.problems
    );
    let still = || 5u64;
    let r = check_type(&registry(), "gain", "k = 2", Some(&still)).unwrap();
    assert_eq!((r.allocations_per_tick, r.problems.len()), (Some(0.0), 0));
    assert_eq!(
        check_type(&registry(), "nope", "", None).unwrap_err(),
        "unknown block type `nope`"
    );
    assert_eq!(
        check_type(&registry(), "gain", "kk = 1", None).unwrap_err(),
        "`gain` has no parameter `kk`"
    );
    assert!(check_type(&registry(), "gain", "k = \"x\"", None)
        .unwrap_err()
        .starts_with("k: expected float"));
    assert!(check_type(&registry(), "gain", "k = ", None)
        .unwrap_err()
        .starts_with("params: "));
    // A parameter value that does not build the block is an error, not a panic.
    assert!(
        check_type(&registry(), "saturation", "lower = 2\nupper = 1", None)
            .unwrap_err()
            .contains("lower = 2 > upper = 1")
    );
}

#[test]
fn every_standard_block_passes_the_kit() {
    let reg = registry();
    for ty in reg
        .names()
        .filter(|n| !["hidden", "shared", "skipped", "panics", "fine"].contains(n))
    {
        let r = check_type(&reg, ty, "", None).unwrap();
        assert!(r.problems.is_empty(), "{ty}: {:?}", r.problems);
    }
    assert_eq!(reg.names().count(), 33 + 5);
    assert_eq!(reg.types().count(), 33 + 5);
    let names: Vec<&str> = reg.names().collect();
    assert!(names.windows(2).all(|w| w[0] < w[1]), "sorted: {names:?}");
    assert_eq!(
        reg.get("gain").unwrap().build_default().unwrap().inputs()[0].name,
        "in"
    );
}

#[test]
fn the_harness_steps_time_and_fills_inputs_near_their_base() {
    let b = registry().get("clock").unwrap().build_default().unwrap();
    let mut h = Harness::new(b, 0.25, 1).unwrap();
    let mut ts = vec![];
    for _ in 0..3 {
        h.step();
        ts.push(h.outputs[0].as_vector()[0]);
    }
    assert_eq!(ts, [0.0, 0.25, 0.5]);
    let b = registry().get("sum").unwrap().build_default().unwrap();
    let mut h = Harness::with_len(b, 0.1, 1, 4).unwrap();
    assert!(h.connected.iter().all(|c| *c));
    h.fill_inputs(3, 5.0);
    let (a, b) = (
        h.inputs[0].as_vector().to_vec(),
        h.inputs[1].as_vector().to_vec(),
    );
    assert_eq!(a.len(), 4);
    assert!(
        a.iter().chain(&b).all(|x| (x - 5.0).abs() <= 0.1),
        "{a:?} {b:?}"
    );
    assert_ne!(a, b, "each input its own pattern");
    let mut distinct = a.clone();
    distinct.dedup();
    assert_eq!(distinct.len(), 4, "each element its own value");
    h.fill_inputs(4, 5.0);
    assert_ne!(
        h.inputs[0].as_vector(),
        a.as_slice(),
        "each tick its own pattern"
    );
    assert!(matches!(h.outputs[0], Signal::Vector(ref v) if v.len() == 4));
}

/// The harness counts in how many ticks each event was raised (flags cleared after each tick).
#[test]
fn the_harness_counts_events_per_tick() {
    let b = registry()
        .get("rate_limiter")
        .unwrap()
        .build_default()
        .unwrap();
    let mut h = Harness::with_len(b, 0.25, 1, 1).unwrap();
    let mut counts = vec![];
    for x in [0.0, 10.0, 0.25, 0.25] {
        h.inputs[0].as_vector_mut()[0] = x;
        h.step();
        counts.push(h.event_count("limited"));
    }
    // y: 0 (y_0 = x_0), 0.25 (limited), 0.25, 0.25.
    assert_eq!(counts, [Some(0), Some(1), Some(1), Some(1)]);
    assert_eq!(h.event_count("no_such_event"), None);
}

/// A block that reads a vector, an image and a flow set, and computes nothing.
struct Reader {
    ports: Ports,
}

impl Block for Reader {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, _: &Inputs, _: &mut Outputs, _: &mut Events) {}
}

/// The pattern `fill_inputs` documents, written out from its doc: SplitMix64's finaliser of
/// k·0x9e3779b97f4a7c15 ⊕ i·0xbf58476d1ce4e5b9 ⊕ j·0x94d049bb133111eb (wrapping), its top 53 bits
/// scaled to [−1, 1).
fn documented_pattern(k: u64, i: u64, j: u64) -> f64 {
    let seed = k.wrapping_mul(0x9e37_79b9_7f4a_7c15)
        ^ i.wrapping_mul(0xbf58_476d_1ce4_e5b9)
        ^ j.wrapping_mul(0x94d0_49bb_1331_11eb);
    let z = (seed ^ (seed >> 31)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    let z = z ^ (z >> 29);
    2.0 * ((z >> 11) as f64 / 9_007_199_254_740_992.0) - 1.0
}

#[test]
fn the_harness_fills_vectors_images_and_flows_with_the_documented_pattern() {
    let mut ports = Ports::new();
    let _: In = ports.input(Port::vector("v", 3, "read"));
    let _: In<servoflow_core::block::ImageKind> = ports.input(Port::image("img", 4, 3, "read"));
    let _: In<servoflow_core::block::FlowKind> = ports.input(Port::flow("fl", 9, "read"));
    let mut h = Harness::new(Box::new(Reader { ports }), 0.1, 1).unwrap();
    let (k, base) = (5, 2.0);
    h.fill_inputs(k, base);
    let v = h.inputs[0].as_vector();
    for (j, x) in v.iter().enumerate() {
        assert_eq!(
            *x,
            base + 0.1 * documented_pattern(k, 0, j as u64),
            "v[{j}]"
        );
    }
    let img = h.inputs[1].as_image().unwrap();
    assert_eq!(img.frame, k);
    for (j, p) in img.data.iter().enumerate() {
        let want = ((documented_pattern(k, 1, j as u64) + 1.0) * 127.0) as u8;
        assert_eq!(*p, want, "pixel {j}");
    }
    let f = h.inputs[2].as_flow().unwrap();
    assert_eq!((f.len, f.interval), (9, 0.01));
    for j in 0..9 {
        // An 8-px grid of 7 columns from (−24 + base, −24), each point moved by ±0.5 px.
        let g = [
            8.0 * (j % 7) as f64 - 24.0 + base,
            8.0 * (j / 7) as f64 - 24.0,
        ];
        assert_eq!(f.prev[j], g, "prev[{j}]");
        let jj = 2 * j as u64;
        let moved = [
            g[0] + 0.5 * documented_pattern(k, 2, jj),
            g[1] + 0.5 * documented_pattern(k, 2, jj + 1),
        ];
        assert_eq!(f.cur[j], moved, "cur[{j}]");
        assert!(f.valid[j]);
        assert_eq!(f.ids[j], j as u64);
    }
    // The pattern spreads over its range: 3000 draws fill each tenth of [−1, 1).
    let mut bins = [0u32; 10];
    for n in 0..3000u64 {
        let u = documented_pattern(n, n % 3, n % 7);
        assert!((-1.0..1.0).contains(&u));
        bins[((u + 1.0) * 5.0) as usize] += 1;
    }
    assert!(bins.iter().all(|&b| (240..=360).contains(&b)), "{bins:?}");
}

/// Calls of [`Pictures::output`] so far (a stand-in for an allocation counter).
static OUTPUT_CALLS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// A flow output that follows the input x within the tick without declaring it (pair 0 at
/// (x, 0)), and an image output that depends on nothing (all black); counts its `output` calls.
struct Pictures {
    ports: Ports,
    x: In,
    flow: Out<servoflow_core::block::FlowKind>,
}

fn pictures() -> BlockType {
    BlockType::with_schema("pictures", "test", vec![], |_| {
        let mut ports = Ports::new();
        let x = ports.input(Port::scalar("in", "x"));
        let flow = ports.output(Port::flow("flow", 2, "pair 0 at (x, 0)"), &[]);
        let _: Out<servoflow_core::block::ImageKind> =
            ports.output(Port::image("img", 2, 2, "black"), &[]);
        Ok(Box::new(Pictures { ports, x, flow }) as Box<dyn Block>)
    })
}

impl Block for Pictures {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        OUTPUT_CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let f = out.flow(self.flow);
        f.len = 1;
        f.cur[0] = [inp.scalar(self.x), 0.0];
    }
}

#[test]
fn image_and_flow_outputs_are_compared_whole_and_allocations_are_per_measured_tick() {
    let mut reg = registry();
    reg.register(pictures());
    let calls = || OUTPUT_CALLS.load(std::sync::atomic::Ordering::Relaxed);
    let r = check_type(&reg, "pictures", "", Some(&calls)).unwrap();
    // The flow's hidden feedthrough is found; the image, which no input moves, is not blamed.
    let hidden: Vec<&String> = r
        .problems
        .iter()
        .filter(|m| m.contains("changes with input `in` within the tick"))
        .collect();
    assert_eq!(hidden.len(), 1, "{:?}", r.problems);
    assert!(hidden[0].starts_with("output `flow` changes"), "{hidden:?}");
    // One `output` call per measured tick, counted as one "allocation" per tick.
    assert_eq!(r.allocations_per_tick, Some(1.0));
}

#[test]
fn a_type_whose_name_a_pipeline_cannot_spell_fails_the_unknown_key_check() {
    // `type = "quote"d"` is a TOML syntax error on line 5, not the unknown key's error on line 6.
    let mut reg = registry();
    reg.register(faulty("quote\"d", Fault::None));
    // A name that opens another block in the file: the unknown key then belongs to a `gain` two
    // lines further down (line 8), named in the error but not where the kit wrote it.
    let injected = "x\"\n[blocks.c]\ntype = \"gain";
    reg.register(faulty(injected, Fault::None));
    for name in ["quote\"d", injected] {
        let p = check_type(&reg, name, "", None).unwrap().problems;
        assert_eq!(p.len(), 1, "{name}: {p:?}");
        assert!(
            p[0].starts_with("an unknown parameter key is not reported at its line"),
            "{name}: {p:?}"
        );
    }
}
