//! Building a model from a pipeline: block types and parameters checked at their positions,
//! wires resolved, vector lengths inferred both ways along wires, and every wiring error with
//! what to change.

use crate::common;

use common::{column, has, load_err, messages, model, pipeline, ran};
use servoflow_core::block::{In, Out, Port, Ports};
use servoflow_core::model::PortId;
use servoflow_core::{Block, BlockType, Events, Inputs, Outputs, Shape, Tick};

/// The messages of a rejected pipeline body, each as `LINE: message`.
fn errors(body: &str) -> Vec<String> {
    messages(&pipeline(0.5, 1.0, body))
}

#[test]
fn block_types_and_parameters_are_checked_where_they_are_written() {
    let e = errors("[blocks.g]\ntype = \"gian\"\n");
    has(
        &e,
        "5: unknown block type `gian` (did you mean `gain`?); `servoflow blocks` lists",
    );
    let e = errors("[blocks.g]\ntype = \"gain\"\nkk = 2\n");
    has(
        &e,
        "6: block `g` (gain) has no parameter `kk` (did you mean `k`?)",
    );
    let e = errors("[blocks.g]\ntype = \"gain\"\nk = \"two\"\n");
    has(
        &e,
        "6: parameter `k` of block `g`: expected float, found a string",
    );
    // A build error naming a parameter is reported at that parameter's value.
    let e = errors("[blocks.s]\ntype = \"saturation\"\nlower = 2\nupper = 1\n[blocks.c]\ntype = \"constant\"\n[[wire]]\nfrom = \"c.out\"\nto = \"s.in\"\n");
    has(
        &e,
        "7: block `s` (saturation): parameter `upper`: lower = 2 > upper = 1",
    );
    // The period check uses the block's own sample period: 0.5 s is 1 tick of 0.5 s, 0.5 of 1 s.
    let ok = "[blocks.c]\ntype = \"constant\"\n[blocks.d]\ntype = \"transport_delay\"\ndelay = 0.5\nsample_period = 0.5\n[[wire]]\nfrom = \"c.out\"\nto = \"d.in\"\n";
    let _ = model(&pipeline(0.25, 1.0, ok));
    let e: Vec<String> = load_err(&pipeline(
        0.5,
        1.0,
        &ok.replace("sample_period = 0.5", "sample_period = 1.0"),
    ))
    .0
    .into_iter()
    .map(|d| format!("{}: {}", d.line, d.message))
    .collect();
    has(&e, "8: block `d` (transport_delay): parameter `delay`: a delay of 0.5 s is 0.5 ticks of dt = 1 s");
}

#[test]
fn wires_name_the_missing_block_or_port_and_the_direction() {
    let base = "[blocks.c]\ntype = \"constant\"\n[blocks.g]\ntype = \"gain\"\n";
    let e = errors(&format!(
        "{base}[[wire]]\nfrom = \"cc.out\"\nto = \"g.in\"\n"
    ));
    has(&e, "no block `cc` (did you mean `c`?)");
    let e = errors(&format!(
        "{base}[[wire]]\nfrom = \"g.in\"\nto = \"g.out\"\n"
    ));
    has(&e, "block `g` (gain) has no output `in` (`in` is an input of it: wires go from an output to an input)");
    has(&e, "block `g` (gain) has no input `out` (`out` is an output of it: wires go from an output to an input)");
    let e = errors(&format!(
        "{base}[[wire]]\nfrom = \"c.out\"\nto = \"g.inn\"\n"
    ));
    has(
        &e,
        "block `g` (gain) has no input `inn` (did you mean `in`?)",
    );
    let e = errors(&format!(
        "{base}[blocks.k]\ntype = \"clock\"\n[[wire]]\nfrom = \"c.out\"\nto = \"g.in\"\n[[wire]]\nfrom = \"k.out\"\nto = \"g.in\"\n"
    ));
    has(&e, "input `g.in` is wired twice: here and at line 10 (`c.out -> g.in`); remove one of the wires");
    let e = errors(base);
    has(
        &e,
        "6: input `g.in` is not wired: add a [[wire]] with to = \"g.in\" (input x)",
    );
    let e = errors("[blocks.c]\ntype = \"constant\"\nvalue = [1, 2]\n[blocks.ss]\ntype = \"state_space\"\n[[wire]]\nfrom = \"c.out\"\nto = \"ss.in\"\n");
    has(&e, "9: shape mismatch: `c.out` is vector[2] but `ss.in` is vector[1]; wire `ss.in` from a port of shape vector[1]");
    let e = errors("[blocks.g]\ntype = \"gain\"\n[[wire]]\nfrom = \"g.out\"\nto = \"g.in\"\n");
    has(
        &e,
        "cannot infer the length of input `g.in` from the wiring",
    );
    has(
        &e,
        "cannot infer the length of output `g.out`: wire its input(s) from ports of known length",
    );
}

#[test]
fn lengths_are_inferred_against_the_file_order_and_within_groups() {
    // sum.out → delay → gain → sum.b, with only sum.a's source known (length 2), wires listed
    // so that the lengths must travel backwards: x_k = [1, 2] + 0.5·x_{k−1}.
    let s = ran(&pipeline(
        1.0,
        3.0,
        "[blocks.g]\ntype = \"gain\"\nk = 0.5\n[blocks.u]\ntype = \"unit_delay\"\n[blocks.s]\ntype = \"sum\"\n\
         [blocks.c]\ntype = \"constant\"\nvalue = [1, 2]\n\
         [[wire]]\nfrom = \"g.out\"\nto = \"s.b\"\n\
         [[wire]]\nfrom = \"u.out\"\nto = \"g.in\"\n\
         [[wire]]\nfrom = \"s.out\"\nto = \"u.in\"\n\
         [[wire]]\nfrom = \"c.out\"\nto = \"s.a\"\n",
    ));
    assert_eq!(column(&s, "s.out[0]"), [1.0, 1.5, 1.75]);
    assert_eq!(column(&s, "s.out[1]"), [2.0, 3.0, 3.5]);
    assert_eq!(column(&s, "g.out[1]"), [0.0, 1.0, 1.5]);
    assert_eq!(s.output_shape("u", "out"), Some(Shape::Vector(Some(2))));
}

#[test]
fn record_entries_are_checked_and_the_model_names_its_ports() {
    let base = "[blocks.c]\ntype = \"constant\"\n[blocks.k]\ntype = \"clock\"\n";
    let e = errors(&format!(
        "{base}[record]\nsignals = [\"c.outt\", \"x.out\"]\n"
    ));
    has(&e, "block `c` has no output `outt` (did you mean `out`?)");
    has(&e, "no block `x`");
    let m = model(&pipeline(
        0.5,
        1.0,
        &format!("{base}[record]\nsignals = [\"k.out\", \"c.out\"]\n"),
    ));
    assert_eq!(m.block_index("k"), Some(1));
    assert_eq!(m.block_index("c"), Some(0));
    assert_eq!(m.block_index("z"), None);
    assert_eq!(
        m.record,
        [PortId { block: 1, port: 0 }, PortId { block: 0, port: 0 }]
    );
    assert_eq!(m.port_name(m.record[0]), "k.out");
    assert_eq!(m.port_name(m.record[1]), "c.out");
}

/// Loads `text` with `--variant variant`.
fn load_variant(
    text: &str,
    variant: &str,
) -> Result<servoflow_core::Model, servoflow_core::Diagnostics> {
    let opts = servoflow_core::LoadOptions {
        variant: Some(variant.into()),
        ..Default::default()
    };
    common::load_with(text, &opts, [])
}

#[test]
fn record_may_name_a_block_only_a_variant_adds() {
    // `g` exists only in variant `v`: the base records `c.out` alone, `v` records both.
    let body = |record: &str| {
        pipeline(
            0.5,
            1.0,
            &format!(
                "[blocks.c]\ntype = \"constant\"\n[record]\nsignals = {record}\n\
                 [variants.v.blocks.g]\ntype = \"gain\"\n\
                 [[variants.v.wire]]\nfrom = \"c.out\"\nto = \"g.in\"\n"
            ),
        )
    };
    let text = body("[\"c.out\", \"g.out\"]");
    let base = model(&text);
    assert_eq!(base.record.len(), 1);
    assert_eq!(base.port_name(base.record[0]), "c.out");
    let v = load_variant(&text, "v").unwrap_or_else(|d| panic!("{d}"));
    let names: Vec<String> = v.record.iter().map(|p| v.port_name(*p)).collect();
    assert_eq!(names, ["c.out", "g.out"]);
    // A wrong port of the variant's block is an error of that variant, not of the base.
    let text = body("[\"c.out\", \"g.outt\"]");
    assert_eq!(model(&text).record.len(), 1);
    let e = load_variant(&text, "v")
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("t.toml:7:")
            && e.contains("block `g` has no output `outt` (did you mean `out`?)"),
        "{e}"
    );
    // A block in no variant stays an error everywhere.
    has(
        &errors("[blocks.c]\ntype = \"constant\"\n[record]\nsignals = [\"x.out\"]\n[variants.v]\n"),
        "no block `x`",
    );
}

#[test]
fn a_length_known_only_downstream_travels_backwards_along_the_wire() {
    // g and its delay d form a loop that no wire of known length enters: their length (2) comes
    // only from `s.a`, which learns it from `s.b`'s source, and the wire g.out → s.a is listed
    // first (looked at before anything is known), so it must be looked at again.
    let s = ran(&pipeline(
        1.0,
        2.0,
        "[blocks.g]\ntype = \"gain\"\nk = 0.5\n[blocks.d]\ntype = \"unit_delay\"\n[blocks.s]\ntype = \"sum\"\n\
         [blocks.c]\ntype = \"constant\"\nvalue = [1, 2]\n\
         [[wire]]\nfrom = \"g.out\"\nto = \"s.a\"\n\
         [[wire]]\nfrom = \"c.out\"\nto = \"s.b\"\n\
         [[wire]]\nfrom = \"g.out\"\nto = \"d.in\"\n\
         [[wire]]\nfrom = \"d.out\"\nto = \"g.in\"\n",
    ));
    for b in ["g", "d"] {
        let shape = s.output_shape(b, "out");
        assert_eq!(shape, Some(Shape::Vector(Some(2))), "{b}.out");
    }
    assert_eq!(column(&s, "s.out[1]"), [2.0, 2.0]);
    assert_eq!(column(&s, "g.out[1]"), [0.0, 0.0]);
}

/// Two independent channels of inferred length: `in1` → `out1` (group 1), `in2` → `out2` (group 2).
struct TwoGroups {
    ports: Ports,
    i: [In; 2],
    o: [Out; 2],
}

impl Block for TwoGroups {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        for c in 0..2 {
            out.set(self.o[c], inp.vector(self.i[c]));
        }
    }
}

#[test]
fn inferring_one_group_leaves_the_other_groups_ports_alone() {
    let two_groups = BlockType::with_schema("two_groups", "test", vec![], |_| {
        let mut ports = Ports::new();
        let i1 = ports.input(Port::inferred("in1", 1, "x1"));
        let i2 = ports.input(Port::inferred("in2", 2, "x2"));
        let o1 = ports.output(Port::inferred("out1", 1, "x1"), &[&i1]);
        let o2 = ports.output(Port::inferred("out2", 2, "x2"), &[&i2]);
        Ok(Box::new(TwoGroups {
            ports,
            i: [i1, i2],
            o: [o1, o2],
        }) as Box<dyn Block>)
    });
    // in1 learns its length (2) first; neither in2 nor out2 may take it (out2's consumer g is
    // wired before in2, so a wrong length would reach g before in2's own arrives).
    let text = pipeline(
        1.0,
        1.0,
        "[blocks.t]\ntype = \"two_groups\"\n[blocks.g]\ntype = \"gain\"\nk = 2\n\
         [blocks.a]\ntype = \"constant\"\nvalue = [1, 2]\n[blocks.b]\ntype = \"constant\"\nvalue = [3, 4, 5]\n\
         [[wire]]\nfrom = \"a.out\"\nto = \"t.in1\"\n[[wire]]\nfrom = \"t.out2\"\nto = \"g.in\"\n\
         [[wire]]\nfrom = \"b.out\"\nto = \"t.in2\"\n",
    );
    let m = common::load_with(&text, &Default::default(), [two_groups])
        .unwrap_or_else(|d| panic!("{d}"));
    let mut s = servoflow_core::Simulation::new(m).unwrap();
    s.run(&mut |_, _| {}).unwrap();
    let v = |p: &str| s.output("t", p).map(|x| x.as_vector().to_vec());
    assert_eq!(v("out1"), Some(vec![1.0, 2.0]));
    assert_eq!(v("out2"), Some(vec![3.0, 4.0, 5.0]));
    assert_eq!(column(&s, "g.out[2]"), [10.0]);
}

#[test]
fn conflicting_lengths_are_reported_as_a_sweep_in_file_order_meets_them() {
    // Lengths 2 (from c2 through u and gx) and 3 (from c3 through v and gz) meet at the grouped
    // inputs of `s`. Sweeping the wires in file order until nothing changes: sweep 1 gives u and
    // v; sweep 2 gives gx, then s (through gx.out -> s.a, listed after u.out -> gx.in), then gz;
    // sweep 3 meets gz.out -> s.b with s already of length 2. A worklist that put the wires after
    // the one it just resolved into the next sweep would reach s.b first and blame s.a instead.
    let e = errors(
        "[blocks.u]\ntype = \"gain\"\n[blocks.v]\ntype = \"gain\"\n[blocks.gx]\ntype = \"gain\"\n\
         [blocks.gz]\ntype = \"gain\"\n[blocks.s]\ntype = \"sum\"\n\
         [blocks.c2]\ntype = \"constant\"\nvalue = [1, 2]\n[blocks.c3]\ntype = \"constant\"\nvalue = [1, 2, 3]\n\
         [[wire]]\nfrom = \"u.out\"\nto = \"gx.in\"\n\
         [[wire]]\nfrom = \"gz.out\"\nto = \"s.b\"\n\
         [[wire]]\nfrom = \"gx.out\"\nto = \"s.a\"\n\
         [[wire]]\nfrom = \"v.out\"\nto = \"gz.in\"\n\
         [[wire]]\nfrom = \"c2.out\"\nto = \"u.in\"\n\
         [[wire]]\nfrom = \"c3.out\"\nto = \"v.in\"\n",
    );
    assert_eq!(e.len(), 1, "{e:#?}");
    has(
        &e,
        "shape mismatch: `gz.out` is vector[3] but `s.b` is vector[2]",
    );
}
