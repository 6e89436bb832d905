//! `[params]`, `$name` references, `--set`, `--seed` and variants (`[variants.NAME]`): what each
//! changes in the loaded pipeline, and each mistake reported with the names that exist.

use crate::common;

use common::{column, has, registry};
use servoflow_core::diag::Source;
use servoflow_core::{load_model_from_source, LoadOptions, Model, Simulation};

fn load(text: &str, opts: &LoadOptions) -> Result<Model, Vec<String>> {
    load_model_from_source(&Source::new("t.toml", text), opts, &registry()).map_err(|d| {
        d.0.into_iter()
            .map(|e| format!("{}: {}", e.line, e.message))
            .collect()
    })
}

fn ok(text: &str, opts: &LoadOptions) -> Model {
    load(text, opts).unwrap_or_else(|e| panic!("{e:#?}"))
}

fn errs(text: &str, opts: &LoadOptions) -> Vec<String> {
    load(text, opts).err().expect("rejected")
}

fn run(m: Model) -> Simulation {
    let mut s = Simulation::new(m).unwrap();
    s.run(&mut |_, _| {}).unwrap();
    s
}

fn set(sets: &[(&str, &str)]) -> LoadOptions {
    LoadOptions {
        sets: sets
            .iter()
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .collect(),
        ..Default::default()
    }
}

const P: &str = "[params]\nk = 2.0\nv = [1, 2]\nstep = 0.5\nseed = 11\n\
[run]\ndt = \"$step\"\nduration = 1.0\nseed = \"$seed\"\n\
[blocks.c]\ntype = \"constant\"\nvalue = \"$v\"\n[blocks.g]\ntype = \"gain\"\nk = \"$k\"\n\
[[wire]]\nfrom = \"c.out\"\nto = \"g.in\"\n\
[variants.big.params]\nk = 10.0\n\
[variants.cut]\nremove_blocks = [\"g\"]\n\
[variants.rewire]\nremove_wires = [\"c.out -> g.in\"]\n[variants.rewire.blocks.z]\ntype = \"constant\"\nvalue = [5, 6]\n\
[[variants.rewire.wire]]\nfrom = \"z.out\"\nto = \"g.in\"\n\
[variants.patch.blocks.g]\nk = -1.0\n";

#[test]
fn references_take_the_params_values_everywhere() {
    let m = ok(P, &LoadOptions::default());
    assert_eq!(
        (m.def.run.dt, m.def.run.seed, m.def.run.ticks),
        (0.5, 11, 2)
    );
    let s = run(m);
    assert_eq!(column(&s, "g.out[1]"), [4.0, 4.0]);
    assert_eq!(
        s.columns(),
        ["t", "c.out[0]", "c.out[1]", "g.out[0]", "g.out[1]"]
    );
}

#[test]
fn sets_and_seed_override_the_file() {
    let m = ok(P, &set(&[("k", "3"), ("v", "[1, 2, 4]")]));
    let s = run(m);
    assert_eq!(column(&s, "g.out[2]"), [12.0, 12.0]);
    let m = ok(
        P,
        &LoadOptions {
            seed: Some(99),
            ..Default::default()
        },
    );
    assert_eq!(m.def.run.seed, 99);
    let m = ok(P, &set(&[("seed", "5")]));
    assert_eq!(m.def.run.seed, 5);
    has(
        &errs(P, &set(&[("kk", "3")])),
        "--set kk=3: [params] has no `kk` (did you mean `k`?); add it to [params] first",
    );
    has(
        &errs(P, &set(&[("k", "inf")])),
        "--set k=inf: the number inf is not finite",
    );
    has(
        &errs(P, &set(&[("v", "[1, nan]")])),
        "--set v=[1, nan]: the number NaN is not finite",
    );
    // A number too large for TOML arrives as text, and is refused as a number all the same.
    has(
        &errs(P, &set(&[("k", "1e400")])),
        "--set k=1e400: the number inf is not finite",
    );
    // A later --set of the same name wins.
    let m = ok(P, &set(&[("k", "3.0"), ("k", "4.0")]));
    assert_eq!(column(&run(m), "g.out[0]"), [4.0, 4.0]);
}

#[test]
fn variants_patch_remove_and_rewire() {
    let with = |v: &str| LoadOptions {
        variant: Some(v.into()),
        ..Default::default()
    };
    let s = run(ok(P, &with("big")));
    assert_eq!(column(&s, "g.out[0]"), [10.0, 10.0]);
    let m = ok(P, &with("cut"));
    assert_eq!(m.instances.len(), 1);
    assert!(
        m.def.wires.is_empty(),
        "the wire into the removed block goes too"
    );
    let s = run(ok(P, &with("rewire")));
    assert_eq!(column(&s, "g.out[1]"), [12.0, 12.0]);
    let s = run(ok(P, &with("patch")));
    assert_eq!(column(&s, "g.out[0]"), [-1.0, -1.0]);
    assert_eq!(ok(P, &with("patch")).def.variant.as_deref(), Some("patch"));
    has(
        &errs(P, &with("bigg")),
        "unknown variant `bigg` (did you mean `big`?)",
    );
    let plain = "[run]\ndt = 0.5\nduration = 1.0\n[blocks.c]\ntype = \"constant\"\n";
    has(
        &errs(plain, &with("x")),
        "unknown variant `x`: this file declares no [variants.*]",
    );
    let names: Vec<String> = ok(P, &LoadOptions::default()).def.variant_names;
    assert_eq!(names, ["big", "cut", "rewire", "patch"]);
}

#[test]
fn reference_and_variant_mistakes_name_what_exists() {
    let bad = P.replace("k = \"$k\"", "k = \"$kk\"");
    has(
        &errs(&bad, &LoadOptions::default()),
        "unknown parameter `$kk`: [params] has no `kk` (did you mean `k`?)",
    );
    let bad = P.replace("k = 2.0\n", "k = 2.0\nq = \"$k\"\n");
    has(&errs(&bad, &LoadOptions::default()), "`q = \"$k\"`: [params] values are literal, a `$name` reference works only outside [params]");
    let bad = P.replace(
        "[variants.big.params]\nk = 10.0",
        "[variants.big.params]\nkk = 10.0",
    );
    let with = LoadOptions {
        variant: Some("big".into()),
        ..Default::default()
    };
    has(
        &errs(&bad, &with),
        "variant sets `kk`, which [params] does not have (did you mean `k`?)",
    );
    let bad = P.replace("remove_blocks = [\"g\"]", "remove_blocks = [\"gg\"]");
    let with = LoadOptions {
        variant: Some("cut".into()),
        ..Default::default()
    };
    has(
        &errs(&bad, &with),
        "remove_blocks: no block `gg` (did you mean `g`?)",
    );
    let bad = P.replace(
        "remove_wires = [\"c.out -> g.in\"]",
        "remove_wires = [\"c.out -> g.a\"]",
    );
    let with = LoadOptions {
        variant: Some("rewire".into()),
        ..Default::default()
    };
    has(
        &errs(&bad, &with),
        "remove_wires: no wire `c.out -> g.a` in the base pipeline",
    );
    let bad = "params = 3\n[run]\ndt = 0.5\nduration = 1.0\n[blocks.c]\ntype = \"constant\"\n";
    has(
        &errs(bad, &LoadOptions::default()),
        "[params] must be a table of named values",
    );
}

/// A variant's `[[wire]]` into an input that is already wired replaces that input's wire (and
/// no other): g reads z instead of c, h keeps reading c.
#[test]
fn a_variant_wire_replaces_the_wire_into_its_input_only() {
    let text = "[run]\ndt = 0.5\nduration = 1.0\n\
        [blocks.c]\ntype = \"constant\"\nvalue = [1, 2]\n\
        [blocks.g]\ntype = \"gain\"\nk = 2.0\n[blocks.h]\ntype = \"gain\"\nk = 3.0\n\
        [[wire]]\nfrom = \"c.out\"\nto = \"g.in\"\n[[wire]]\nfrom = \"c.out\"\nto = \"h.in\"\n\
        [variants.swap.blocks.z]\ntype = \"constant\"\nvalue = [5, 6]\n\
        [[variants.swap.wire]]\nfrom = \"z.out\"\nto = \"g.in\"\n";
    let opts = LoadOptions {
        variant: Some("swap".into()),
        ..Default::default()
    };
    let m = ok(text, &opts);
    assert_eq!(m.def.wires.len(), 2, "{:?}", m.def.wires);
    let s = run(m);
    assert_eq!(column(&s, "g.out[1]"), [12.0, 12.0]);
    assert_eq!(column(&s, "h.out[1]"), [6.0, 6.0]);
}

/// `$name` references are substituted inside arrays (and nested arrays) too.
#[test]
fn references_inside_arrays_are_substituted() {
    let text = "[params]\na = 4.0\n[run]\ndt = 0.5\nduration = 1.0\n\
        [blocks.c]\ntype = \"constant\"\nvalue = [\"$a\", 2.0]\n";
    let s = run(ok(text, &LoadOptions::default()));
    assert_eq!(column(&s, "c.out[0]"), [4.0, 4.0]);
    assert_eq!(column(&s, "c.out[1]"), [2.0, 2.0]);
}

/// Names that would break a folder or a CSV header are refused, each with its reason; other
/// punctuation, spaces and Unicode letters are fine.
#[test]
fn names_with_a_path_separator_a_csv_delimiter_or_a_control_character_are_refused() {
    use servoflow_core::pipeline::name_problem;
    for (name, why) in [
        ("", "is empty"),
        (".", "is `.` or `..`"),
        ("..", "is `.` or `..`"),
        ("a/b", "holds a path separator"),
        ("a\\b", "holds a path separator"),
        ("a,b", "holds `,` or `\"`"),
        ("a\"b", "holds `,` or `\"`"),
        ("a\nb", "holds a newline or another control character"),
        ("a\tb", "holds a newline or another control character"),
    ] {
        let got = name_problem(name).unwrap_or_else(|| panic!("{name:?} accepted"));
        assert!(got.starts_with(why), "{name:?}: {got}");
    }
    for name in ["a b", "x.y", "...", "ü-ß", "g1_(2)", "a:b"] {
        assert_eq!(name_problem(name), None, "{name:?}");
    }
}

/// x = 1 + 0.5·x under a delay, two metrics and a recorded list naming blocks that only some
/// variants have; the variants replace the loop's policy, patch and add metrics, and remove the
/// gain (its wires, its loop and its metric go with it).
const LOOPED: &str = "[run]\ndt = 1.0\nduration = 2.0\n\
    [record]\nsignals = [\"s.out\", \"g.out\", \"z.out\"]\n\
    [blocks.one]\ntype = \"constant\"\nvalue = 1.0\n\
    [blocks.s]\ntype = \"sum\"\n[blocks.g]\ntype = \"gain\"\nk = 0.5\n\
    [blocks.spare]\ntype = \"constant\"\nvalue = 0.0\n\
    [[wire]]\nfrom = \"one.out\"\nto = \"s.a\"\n\
    [[wire]]\nfrom = \"s.out\"\nto = \"g.in\"\n\
    [[wire]]\nfrom = \"g.out\"\nto = \"s.b\"\n\
    [[loop]]\nblocks = [\"g\", \"s\"]\npolicy = \"delay\"\nwire = \"g.out -> s.b\"\n\
    [metrics.m]\nsignal = \"g.out\"\n[metrics.n]\nsignal = \"one.out\"\n\
    [[variants.fp.loop]]\nblocks = [\"s\", \"g\"]\npolicy = \"fixed_point\"\n\
    [variants.met.metrics.m]\nsignal = \"s.out\"\n[variants.met.metrics.k]\nsignal = \"s.out\"\n\
    [variants.met.blocks.z]\ntype = \"constant\"\nvalue = 3.0\n\
    [variants.cut]\nremove_blocks = [\"g\"]\n\
    [[variants.cut.wire]]\nfrom = \"one.out\"\nto = \"s.b\"\n\
    [variants.spare]\nremove_blocks = [\"spare\"]\n";

#[test]
fn variants_replace_the_loop_of_the_same_blocks_patch_metrics_and_drop_what_touches_a_removed_block(
) {
    let with = |v: Option<&str>| {
        ok(
            LOOPED,
            &LoadOptions {
                variant: v.map(str::to_string),
                ..Default::default()
            },
        )
    };
    let metrics = |m: &servoflow_core::Model| -> Vec<(String, String)> {
        m.def
            .metric_defs
            .iter()
            .map(|d| (d.spec.name.clone(), d.signal.0.clone()))
            .collect()
    };
    let base = with(None);
    assert_eq!(base.def.loops.len(), 1);
    assert!(matches!(
        base.def.loops[0].policy,
        servoflow_core::graph::LoopPolicy::Delay { .. }
    ));
    assert_eq!(
        metrics(&base),
        [("m".into(), "g.out".into()), ("n".into(), "one.out".into())]
    );
    // z exists only in `met`: the base records s and g and skips z.
    let s = run(base);
    assert_eq!(s.columns(), ["t", "s.out", "g.out"]);
    assert_eq!(column(&s, "s.out"), [1.0, 1.5]);

    let fp = with(Some("fp"));
    assert_eq!(
        fp.def.loops.len(),
        1,
        "the variant's loop replaces the base's"
    );
    assert!(matches!(
        fp.def.loops[0].policy,
        servoflow_core::graph::LoopPolicy::FixedPoint { .. }
    ));
    assert!((column(&run(fp), "s.out")[0] - 2.0).abs() < 1e-6);

    let met = with(Some("met"));
    assert_eq!(
        metrics(&met),
        [
            ("m".into(), "s.out".into()),
            ("n".into(), "one.out".into()),
            ("k".into(), "s.out".into())
        ]
    );
    assert_eq!(run(met).columns(), ["t", "s.out", "g.out", "z.out"]);

    let cut = with(Some("cut"));
    assert!(cut.def.loops.is_empty(), "the loop naming g goes with it");
    assert_eq!(metrics(&cut), [("n".into(), "one.out".into())]);
    let wires: Vec<String> = cut.def.wires.iter().map(|w| w.label()).collect();
    assert_eq!(wires, ["one.out -> s.a", "one.out -> s.b"]);
    let s = run(cut);
    assert_eq!(s.columns(), ["t", "s.out"]);
    assert_eq!(column(&s, "s.out"), [2.0, 2.0]);
    // Removing a block outside the loop keeps the loop and the metrics.
    let spare = with(Some("spare"));
    assert_eq!(spare.def.loops.len(), 1);
    assert_eq!(metrics(&spare).len(), 2);
}

/// `block.port` references: both parts non-empty, one dot, surrounding spaces ignored.
#[test]
fn port_references_need_a_block_a_dot_and_a_port() {
    use servoflow_core::pipeline::split_port;
    let p = split_port(" g.out ").expect("a reference");
    assert_eq!((p.block.as_str(), p.port.as_str()), ("g", "out"));
    for bad in [".out", "g.", ".", "g.out.x", "gout", ""] {
        assert!(split_port(bad).is_none(), "{bad:?}");
    }
}

#[test]
fn a_variant_or_set_mistake_points_at_the_table_it_names() {
    // Two comment lines first, so that the tables' lines differ from line 1.
    let text = format!("# a\n# b\n{P}");
    let with = |v: &str| LoadOptions {
        variant: Some(v.into()),
        ..Default::default()
    };
    // [params] opens line 3; the first [variants.*] header is line 21.
    has(
        &errs(&text, &set(&[("kk", "3")])),
        "3: --set kk=3: [params] has no `kk`",
    );
    has(&errs(&text, &with("bigg")), "21: unknown variant `bigg`");
}

#[test]
fn a_refused_block_name_is_reported_at_its_header_and_the_ablate_baseline_must_be_a_variant() {
    let e = errs(
        "[run]\ndt = 1.0\nduration = 1.0\n[blocks.\"a/b\"]\ntype = \"constant\"\n",
        &LoadOptions::default(),
    );
    has(&e, "4: block name \"a/b\" holds a path separator");
    let base = "[run]\ndt = 1.0\nduration = 1.0\n[blocks.c]\ntype = \"constant\"\n\
                [variants.v.blocks.c]\nvalue = 2.0\n[ablate]\n";
    let m = ok(
        &format!("{base}baseline = \"v\"\n"),
        &LoadOptions::default(),
    );
    let baseline = m.def.ablate_baseline.as_ref().map(|(s, _)| s.as_str());
    assert_eq!(baseline, Some("v"));
    let e = errs(
        &format!("{base}baseline = \"w\"\n"),
        &LoadOptions::default(),
    );
    has(&e, "9: [ablate] baseline: no variant `w`");
}
