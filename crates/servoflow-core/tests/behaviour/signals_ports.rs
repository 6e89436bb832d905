//! Signals (`signal.rs`: shapes, copies that keep the allocation, differences) and ports
//! (`block.rs`: handles, feedthrough, optional inputs seen by the engine as unwired zeros).

use crate::common;

use common::{column, pipeline};
use servoflow_core::block::{In, Out, Port, Ports};
use servoflow_core::diag::Source;
use servoflow_core::{
    load_model_from_source, Block, BlockType, Events, FlowSet, Image, Inputs, LoadOptions, Outputs,
    Registry, Setup, Shape, Signal, SignalKind, Simulation, Tick,
};

#[test]
fn shapes_print_fit_and_allocate() {
    assert_eq!(Shape::Vector(Some(3)).to_string(), "vector[3]");
    assert_eq!(Shape::Vector(None).to_string(), "vector[n]");
    assert_eq!(
        Shape::Image {
            width: 4,
            height: 3
        }
        .to_string(),
        "image[4x3]"
    );
    assert_eq!(Shape::Flow { capacity: 10 }.to_string(), "flow[10]");
    let kinds = [SignalKind::Vector, SignalKind::Image, SignalKind::Flow].map(|k| k.to_string());
    assert_eq!(kinds, ["vector", "image", "flow"]);
    assert_eq!(
        Shape::Image {
            width: 1,
            height: 1
        }
        .kind(),
        SignalKind::Image
    );
    // A flow set fits any input with at least its capacity; other shapes must be equal.
    let f = |c| Shape::Flow { capacity: c };
    assert!(f(5).fits(&f(5)) && f(5).fits(&f(8)) && !f(8).fits(&f(5)));
    assert!(Shape::Vector(Some(2)).fits(&Shape::Vector(Some(2))));
    assert!(!Shape::Vector(Some(2)).fits(&Shape::Vector(Some(3))));
    assert!(!Shape::Vector(Some(2)).fits(&f(2)));
    assert_eq!(
        Shape::Vector(Some(2)).allocate(),
        Signal::Vector(vec![0.0; 2])
    );
    let img = Shape::Image {
        width: 4,
        height: 3,
    }
    .allocate();
    assert_eq!(img.as_image().unwrap().data.len(), 12);
    assert_eq!(f(7).allocate().as_flow().unwrap().capacity(), 7);
}

fn flow(cap: usize, len: usize, base: f64) -> FlowSet {
    let mut f = FlowSet::with_capacity(cap);
    f.len = len;
    f.interval = base;
    for j in 0..cap {
        f.prev[j] = [base + j as f64, 0.0];
        f.cur[j] = [base, j as f64];
        f.valid[j] = j % 2 == 0;
        f.ids[j] = j as u64 + 100;
    }
    f
}

#[test]
fn a_copy_between_signals_of_one_shape_allocates_nothing() {
    use servoflow_core::alloc_count::thread_allocations;
    let mut img = Image::new(4, 3);
    img.data[5] = 7;
    let (src_v, src_i, src_f) = (
        Signal::Vector(vec![1.0, 2.0, 3.0]),
        Signal::Image(img),
        Signal::Flow(flow(3, 3, 2.0)),
    );
    let mut dst = [
        Signal::Vector(vec![0.0; 3]),
        Signal::Image(Image::new(4, 3)),
        Signal::Flow(FlowSet::with_capacity(5)),
    ];
    let before = thread_allocations();
    for (d, s) in dst.iter_mut().zip([&src_v, &src_i, &src_f]) {
        d.copy_from(s);
    }
    let allocations = thread_allocations() - before;
    assert_eq!(allocations, 0);
    assert_eq!(dst[0], src_v);
    assert_eq!(dst[1], src_i);
    assert_eq!(dst[2].as_flow().unwrap().len, 3);
}

#[test]
fn copies_keep_the_destination_allocation_and_accessors_match_the_kind() {
    // A flow set copies its first `len` entries into a larger set, which keeps its capacity.
    let mut a = Signal::Flow(FlowSet::with_capacity(6));
    a.copy_from(&Signal::Flow(flow(3, 3, 2.0)));
    let fa = a.as_flow().unwrap();
    assert_eq!((fa.capacity(), fa.len, fa.interval), (6, 3, 2.0));
    assert_eq!(fa.cur[..3], [[2.0, 0.0], [2.0, 1.0], [2.0, 2.0]]);
    assert_eq!(fa.prev[2], [4.0, 0.0]);
    assert_eq!(
        (fa.valid[..3].to_vec(), fa.ids[..3].to_vec()),
        (vec![true, false, true], vec![100, 101, 102])
    );
    assert_eq!(fa.cur[3], [0.0, 0.0], "beyond len nothing is copied");
    assert_eq!(fa.valid_count(), 2);
    // Into a smaller one it is replaced as a whole.
    let mut b = Signal::Flow(FlowSet::with_capacity(2));
    b.copy_from(&Signal::Flow(flow(4, 3, 1.0)));
    assert_eq!(b.as_flow().unwrap(), &flow(4, 3, 1.0));
    // Images of one size copy pixels and frame; of another size, the whole image.
    let mut src = Image::new(2, 2);
    src.data = vec![1, 2, 3, 4];
    src.frame = 9;
    let mut i = Signal::Image(Image::new(2, 2));
    i.copy_from(&Signal::Image(src.clone()));
    assert_eq!(i.as_image().unwrap(), &src);
    let mut j = Signal::Image(Image::new(3, 1));
    j.copy_from(&Signal::Image(src.clone()));
    assert_eq!(j.as_image().unwrap(), &src);
    // Vectors of one length copy in place; of another, the whole vector; across kinds too.
    let mut v = Signal::Vector(vec![0.0; 2]);
    v.copy_from(&Signal::Vector(vec![1.0, 2.0]));
    assert_eq!(v.as_vector(), [1.0, 2.0]);
    v.copy_from(&Signal::Vector(vec![3.0]));
    assert_eq!(v.as_vector(), [3.0]);
    v.copy_from(&Signal::Image(src.clone()));
    assert_eq!(v.as_image(), Some(&src));
    assert_eq!(v.as_vector(), [] as [f64; 0]);
    assert!(v.as_flow().is_none() && v.as_vector_mut().is_empty());
    assert!(v.as_image_mut().is_some());
    let mut w = Signal::Flow(flow(2, 1, 0.0));
    assert!(w.as_flow_mut().is_some() && w.as_image().is_none() && w.as_image_mut().is_none());
    w.zero();
    assert_eq!(w.as_flow().unwrap().len, 0);
    let mut z = Signal::Vector(vec![1.0, 2.0]);
    z.as_vector_mut()[1] = 5.0;
    assert_eq!(z.as_vector(), [1.0, 5.0]);
    z.zero();
    assert_eq!(z.as_vector(), [0.0, 0.0]);
    i.zero();
    assert_eq!(i.as_image().unwrap().data, [0, 0, 0, 0]);
    assert_eq!(Signal::default(), Signal::Vector(vec![]));
}

#[test]
fn max_abs_diff_is_the_largest_change_and_infinite_for_nan_or_another_length() {
    let v = |x: &[f64]| Signal::Vector(x.to_vec());
    assert_eq!(v(&[1.0, -2.0, 3.0]).max_abs_diff(&v(&[1.5, 1.0, 3.0])), 3.0);
    assert_eq!(v(&[-1.0]).max_abs_diff(&v(&[-1.0])), 0.0);
    assert_eq!(v(&[1.0]).max_abs_diff(&v(&[1.0, 2.0])), f64::INFINITY);
    assert_eq!(
        v(&[f64::NAN, 0.0]).max_abs_diff(&v(&[f64::NAN, 0.0])),
        f64::INFINITY
    );
    let img = Signal::Image(Image::new(1, 1));
    assert_eq!(img.max_abs_diff(&img.clone()), 0.0);
}

#[test]
fn port_handles_feedthrough_and_events_index_their_declarations() {
    let mut p = Ports::new();
    let a = p.input(Port::scalar("a", "a"));
    let b = p.input(Port::vector("b", 2, "b").optional());
    let c = p.input(Port::inferred("c", 1, "c"));
    let y = p.output(Port::scalar("y", "y"), &[&c]);
    let z = p.output_on_all(Port::vector("z", 2, "z"));
    let e0 = p.event("first");
    let e1 = p.event("second");
    assert_eq!(
        p.inputs()
            .iter()
            .map(|s| s.name.as_str())
            .collect::<Vec<_>>(),
        ["a", "b", "c"]
    );
    assert_eq!(
        p.outputs()
            .iter()
            .map(|s| s.name.as_str())
            .collect::<Vec<_>>(),
        ["y", "z"]
    );
    assert!(p.inputs()[1].optional && !p.inputs()[0].optional);
    assert_eq!(p.events(), ["first", "second"]);
    assert!(p.feedthrough(2, 0) && !p.feedthrough(0, 0) && !p.feedthrough(1, 0));
    assert!(p.feedthrough(0, 1) && p.feedthrough(2, 1) && !p.feedthrough(3, 1));
    assert!(!p.feedthrough(0, 2), "no such output");
    // Handles address their own slots.
    let mut sig = [Signal::Vector(vec![0.0]), Signal::Vector(vec![0.0; 2])];
    let mut out = Outputs::new(&mut sig);
    out.set_scalar(y, 4.0);
    out.set(z, &[5.0, 6.0]);
    assert_eq!(sig[0].as_vector(), [4.0]);
    assert_eq!(sig[1].as_vector(), [5.0, 6.0]);
    let mut flags = [false; 2];
    let mut ev = Events::new(&mut flags);
    ev.raise(e1);
    assert_eq!(flags, [false, true]);
    let mut ev = Events::new(&mut flags);
    ev.raise(e0);
    assert_eq!(flags, [true, true]);
    let setup = Setup {
        dt: 0.1,
        seed: 0,
        input_shapes: vec![
            Shape::Vector(Some(1)),
            Shape::Vector(Some(2)),
            Shape::Vector(Some(5)),
        ],
        output_shapes: vec![Shape::Vector(Some(1)), Shape::Flow { capacity: 3 }],
        connected: vec![true, false, true],
        name: "x".into(),
    };
    assert_eq!(
        (setup.input_len(a), setup.input_len(b), setup.input_len(c)),
        (1, 2, 5)
    );
    assert_eq!(setup.output_len(y), 1);
    let zf: Out = z;
    assert_eq!(setup.output_len(zf), 0, "not a vector");
    assert!(setup.is_connected(a) && !setup.is_connected(b) && setup.is_connected(c));
}

/// out = in (or −1 when `in` is unwired), and the `connected` flag its `allocate` saw.
struct Optional {
    ports: Ports,
    x: In,
    y: Out,
    flag: Out,
    seen: bool,
}

impl Block for Optional {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        self.seen = setup.is_connected(self.x);
        Ok(())
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        let v = if inp.is_connected(self.x) {
            inp.scalar(self.x)
        } else {
            -1.0 - inp.scalar(self.x)
        };
        out.set_scalar(self.y, v);
        out.set_scalar(self.flag, if self.seen { 1.0 } else { 0.0 });
    }
}

#[test]
fn an_unwired_optional_input_reads_zero_and_is_reported_unconnected() {
    let mut reg = Registry::new();
    servoflow_core::std_blocks::register(&mut reg);
    reg.register(BlockType::with_schema("optional", "test", vec![], |_| {
        let mut ports = Ports::new();
        let x = ports.input(Port::scalar("in", "x").optional());
        let y = ports.output(Port::scalar("out", "x or −1"), &[&x]);
        let flag = ports.output(Port::scalar("wired", "1 if wired"), &[]);
        Ok(Box::new(Optional {
            ports,
            x,
            y,
            flag,
            seen: false,
        }) as Box<dyn Block>)
    }));
    let text = pipeline(
        0.5,
        1.0,
        "[blocks.k]\ntype = \"ramp\"\ninitial = 3\n[blocks.w]\ntype = \"optional\"\n[blocks.u]\ntype = \"optional\"\n\
         [[wire]]\nfrom = \"k.out\"\nto = \"w.in\"\n",
    );
    let m = load_model_from_source(&Source::new("t.toml", text), &LoadOptions::default(), &reg)
        .unwrap_or_else(|d| panic!("{d}"));
    let mut s = Simulation::new(m).unwrap();
    s.run(&mut |_, _| {}).unwrap();
    assert_eq!(column(&s, "w.out"), [3.0, 3.5]);
    assert_eq!(column(&s, "w.wired"), [1.0, 1.0]);
    assert_eq!(column(&s, "u.out"), [-1.0, -1.0]);
    assert_eq!(column(&s, "u.wired"), [0.0, 0.0]);
}
