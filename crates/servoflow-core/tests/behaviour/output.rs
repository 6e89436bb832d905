//! Run outputs: `signals.csv` text, `summary.json` fields, the resolved `pipeline.toml` (loaded
//! again it must give the same run), and the atomic writers.

use crate::common;

use common::{model, pipeline};
use servoflow_core::output::{
    metrics_json, resolved_pipeline_toml, signals_csv, summary_json, write_atomic, Staged,
};
use servoflow_core::Simulation;

fn run_model(m: servoflow_core::Model) -> Simulation {
    let mut s = Simulation::new(m).unwrap();
    s.run(&mut |_, _| {}).unwrap();
    s
}

#[test]
fn signals_csv_is_a_header_then_one_row_per_tick() {
    let s = common::ran(&pipeline(
        0.5,
        1.0,
        "[blocks.c]\ntype = \"constant\"\nvalue = [1.5, -2]\n[blocks.k]\ntype = \"clock\"\n",
    ));
    assert_eq!(
        signals_csv(&s),
        "t,c.out[0],c.out[1],k.out\n0,1.5,-2,0\n0.5,1.5,-2,0.5\n"
    );
}

/// A pipeline with a fixed-point loop x = 1 + 0.5·x, a NaN source and a metric.
const LOOPED: &str = "[blocks.one]\ntype = \"constant\"\nvalue = 1.0\n\
    [blocks.s]\ntype = \"sum\"\n[blocks.g]\ntype = \"gain\"\nk = 0.5\n\
    [blocks.z]\ntype = \"divide\"\n\
    [[wire]]\nfrom = \"one.out\"\nto = \"s.a\"\n\
    [[wire]]\nfrom = \"s.out\"\nto = \"g.in\"\n\
    [[wire]]\nfrom = \"g.out\"\nto = \"s.b\"\n\
    [[wire]]\nfrom = \"one.out\"\nto = \"z.a\"\n\
    [[wire]]\nfrom = \"g.out\"\nto = \"z.b\"\n\
    [[loop]]\nblocks = [\"s\", \"g\"]\npolicy = \"fixed_point\"\nname = \"fp\"\n\
    [metrics.x]\nsignal = \"s.out\"\nreduce = [\"final\", \"min\"]\n\
    [metrics.v]\nsignal = \"s.out\"\nper_component = true\nreduce = [\"max\"]\n";

#[test]
fn summary_json_has_the_run_its_metrics_events_and_loops() {
    let m = model(&pipeline(0.5, 2.0, LOOPED));
    let def = m.def.clone();
    let s = run_model(m);
    let j = summary_json(&s, &def, 1.25, true);
    assert_eq!(j["samples"], 4);
    assert_eq!(j["completed"], true);
    assert_eq!(j["variant"], "base");
    assert_eq!(j["seed"], def.run.seed);
    assert_eq!(j["dt_s"], 0.5);
    assert_eq!(j["wall_time_s"], 1.25);
    assert!((j["metrics"]["x"]["final"].as_f64().unwrap() - 2.0).abs() < 1e-11);
    assert!(j["metrics"]["v"]["max"].is_array());
    assert_eq!(j["metrics"]["v"]["max"].as_array().unwrap().len(), 1);
    // Events: block events always, the non-finite ones only when they happened.
    let ev = j["events"].as_object().unwrap();
    assert!(!ev.contains_key("s.nonfinite_output"), "{ev:?}");
    let l = &j["loops"]["fp"];
    let st = &s.loop_stats()[0];
    assert_eq!(l["iterations_total"], st.total_iterations);
    assert_eq!(l["iterations_max"], st.max_iterations);
    assert_eq!(l["nonconverged_ticks"], 0);
    assert_eq!(
        l["iterations_mean"].as_f64().unwrap(),
        st.total_iterations as f64 / 4.0
    );
    assert!(st.total_iterations > 4, "the first tick iterates from 0");
    // The metrics object alone, and a NaN value as a string.
    let mut res = s.metrics().results();
    assert_eq!(metrics_json(&res).len(), 2);
    res[0].values[1] = f64::NAN;
    assert_eq!(metrics_json(&res)["x"]["min"], "NaN");
    res[0].spec.in_summary = false;
    assert!(!metrics_json(&res).contains_key("x"));
    res[1].count = 0;
    assert!(metrics_json(&res).is_empty());
}

#[test]
fn summary_json_of_a_run_not_started_has_a_zero_iteration_mean() {
    let m = model(&pipeline(0.5, 2.0, LOOPED));
    let def = m.def.clone();
    let s = Simulation::new(m).unwrap();
    let j = summary_json(&s, &def, 0.0, false);
    assert_eq!(j["samples"], 0);
    assert_eq!(j["loops"]["fp"]["iterations_mean"], 0.0);
}

#[test]
fn summary_json_lists_non_finite_events_that_happened_and_no_loops_without_any() {
    let m = model(&pipeline(
        0.5,
        1.0,
        "[blocks.z]\ntype = \"constant\"\nvalue = 0.0\n[blocks.q]\ntype = \"divide\"\n\
         [[wire]]\nfrom = \"z.out\"\nto = \"q.a\"\n[[wire]]\nfrom = \"z.out\"\nto = \"q.b\"\n",
    ));
    let def = m.def.clone();
    let s = run_model(m);
    let j = summary_json(&s, &def, 0.0, false);
    assert_eq!(j["events"]["q.nonfinite_output"], 2);
    assert_eq!(j["completed"], false);
    assert!(
        j.get("loops").is_none() && j.get("metrics").is_none(),
        "{j}"
    );
}

/// Every kind of entry the resolved pipeline writes out.
const FULL: &str = "[params]\ngain = 0.25\n\
    [blocks.src]\ntype = \"sine\"\nomega = 3.0\nsample_period = 0.5\n\
    [blocks.d]\ntype = \"unit_delay\"\n\
    [blocks.s]\ntype = \"sum\"\n[blocks.g]\ntype = \"gain\"\nk = \"$gain\"\n\
    [blocks.s2]\ntype = \"sum\"\n[blocks.g2]\ntype = \"gain\"\nk = 0.5\n\
    [[wire]]\nfrom = \"src.out\"\nto = \"d.in\"\ndelay = 2\n\
    [[wire]]\nfrom = \"d.out\"\nto = \"s.a\"\n\
    [[wire]]\nfrom = \"s.out\"\nto = \"g.in\"\n\
    [[wire]]\nfrom = \"g.out\"\nto = \"s.b\"\n\
    [[wire]]\nfrom = \"src.out\"\nto = \"s2.a\"\n\
    [[wire]]\nfrom = \"s2.out\"\nto = \"g2.in\"\n\
    [[wire]]\nfrom = \"g2.out\"\nto = \"s2.b\"\n\
    [[loop]]\nblocks = [\"s\", \"g\"]\npolicy = \"fixed_point\"\ntolerance = 1e-6\nmax_iterations = 3\non_nonconvergence = \"record\"\n\
    [[loop]]\nblocks = [\"s2\", \"g2\"]\npolicy = \"delay\"\nwire = \"g2.out -> s2.b\"\n\
    [metrics.e]\nsignal = \"s.out\"\nreference = \"d.out\"\nreduce = [\"rms\", \"max\"]\ncolumns = [\"rms\"]\n\
    unit = \"px\"\nfrom = 0.5\nto = 2.0\ncomponents = [0]\nper_component = true\nrate = \"per_tick\"\n\
    table = \"brief\"\ntitle = \"{} e\"\ndigits = 4\n\
    [record]\nsignals = [\"s.out\", \"s2.out\", \"d.out\"]\n";

#[test]
fn the_resolved_pipeline_loads_again_into_the_same_run() {
    let text = pipeline(0.25, 3.0, FULL);
    let m1 = model(&text);
    let resolved = resolved_pipeline_toml(&m1);
    assert!(
        resolved.starts_with("# Resolved pipeline: t.toml (params substituted"),
        "{resolved}"
    );
    for want in [
        "sample_period = 0.5",
        "delay = 2",
        "policy = \"fixed_point\"",
        "on_nonconvergence = \"record\"",
        "max_iterations = 3",
        "wire = \"g2.out -> s2.b\"",
        "per_component = true",
        "rate = \"per_tick\"",
        "digits = 4",
        "gain = 0.25",
    ] {
        assert!(resolved.contains(want), "no `{want}` in\n{resolved}");
    }
    assert_eq!(
        resolved.matches("delay = ").count(),
        1,
        "only the delayed wire has a delay"
    );
    let m2 = model(&resolved);
    assert_eq!(m2.def.metric_defs[0].spec, m1.def.metric_defs[0].spec);
    let (s1, s2) = (run_model(m1), run_model(m2));
    assert_eq!(s1.columns(), s2.columns());
    assert_eq!(s1.data(), s2.data());
    assert_eq!(s1.loop_stats(), s2.loop_stats());
    assert_eq!(s1.metrics().results(), s2.metrics().results());
    // The fixed-point loop with max_iterations = 3 records its iteration count.
    assert!(
        s1.columns().iter().any(|c| c == "loop.g+s.iterations"),
        "{:?}",
        s1.columns()
    );
    // And a default pipeline (no record list, no loops, no metrics) resolves to record "all".
    let m = model(&pipeline(0.5, 1.0, "[blocks.c]\ntype = \"constant\"\n"));
    let r = resolved_pipeline_toml(&m);
    assert!(
        r.contains("signals = \"all\"") && !r.contains("[[loop]]") && !r.contains("[metrics"),
        "{r}"
    );
    assert!(!r.contains("sample_period"), "{r}");
}

#[test]
fn the_resolved_pipeline_names_its_variant() {
    let text = pipeline(
        0.5,
        1.0,
        "[blocks.c]\ntype = \"constant\"\n[variants.other.blocks.c]\nvalue = 2.0\n",
    );
    let opts = servoflow_core::LoadOptions {
        variant: Some("other".into()),
        ..Default::default()
    };
    let m = servoflow_core::load_model_from_source(
        &servoflow_core::diag::Source::new("t.toml", text),
        &opts,
        &common::registry(),
    )
    .unwrap();
    let r = resolved_pipeline_toml(&m);
    assert!(
        r.starts_with("# Resolved pipeline: t.toml, variant `other` (params"),
        "{r}"
    );
    let def = m.def.clone();
    let s = run_model(m);
    assert_eq!(summary_json(&s, &def, 0.0, true)["variant"], "other");
}

fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("sf-mutcore-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn write_atomic_leaves_only_the_finished_file() {
    let d = scratch("atomic");
    let p = d.join("a.txt");
    write_atomic(&p, b"one").unwrap();
    write_atomic(&p, b"two").unwrap();
    assert_eq!(std::fs::read(&p).unwrap(), b"two");
    let names: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .flatten()
        .map(|e| e.file_name())
        .collect();
    assert_eq!(names, ["a.txt"]);
    std::fs::remove_dir_all(&d).unwrap();
    // The temporary file is made next to the target, so the rename never crosses file systems:
    // a target in shared memory (another file system than the working folder) works too.
    let shm = std::path::Path::new("/dev/shm");
    if shm.is_dir() {
        let p = shm.join(format!("sf-mutcore-{}.txt", std::process::id()));
        write_atomic(&p, b"three").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"three");
        std::fs::remove_file(&p).unwrap();
    }
}

#[test]
fn staged_folders_replace_the_old_one_as_a_whole() {
    let d = scratch("staged");
    let target = d.join("run");
    let st = Staged::new(&target).unwrap();
    assert!(st
        .path()
        .file_name()
        .unwrap()
        .to_string_lossy()
        .starts_with(".run.staging-"));
    std::fs::write(st.path().join("x"), "1").unwrap();
    assert!(!target.exists());
    st.commit().unwrap();
    assert_eq!(std::fs::read_to_string(target.join("x")).unwrap(), "1");
    // A second run replaces the folder: the old file is gone.
    let st = Staged::new(&target).unwrap();
    std::fs::write(st.path().join("y"), "2").unwrap();
    st.commit().unwrap();
    assert!(!target.join("x").exists() && target.join("y").exists());
    // A file replacing a file of the same name.
    let st = Staged::new(&target).unwrap();
    std::fs::write(st.path().join("y"), "3").unwrap();
    st.commit().unwrap();
    assert_eq!(std::fs::read_to_string(target.join("y")).unwrap(), "3");
    let st = Staged::new(&target).unwrap();
    std::fs::write(st.path().join("y"), "2").unwrap();
    st.commit().unwrap();
    // Dropped without a commit: the folder stays, the staging folder goes.
    let st = Staged::new(&target).unwrap();
    let staging = st.path().to_path_buf();
    drop(st);
    assert!(!staging.exists() && target.join("y").exists());
    // A leftover staging folder of a crashed run is removed by the next one.
    let stale = d.join(".run.staging-1");
    std::fs::create_dir(&stale).unwrap();
    let st = Staged::new(&target).unwrap();
    assert!(!stale.exists());
    // A folder where a file goes is refused and the old folder is kept.
    std::fs::create_dir(st.path().join("y")).unwrap();
    let e = st.commit().unwrap_err();
    assert!(e.to_string().contains("by a folder"), "{e}");
    assert_eq!(std::fs::read_to_string(target.join("y")).unwrap(), "2");
    // A target that is a file is refused.
    std::fs::write(d.join("file"), "").unwrap();
    assert!(Staged::new(&d.join("file"))
        .unwrap_err()
        .to_string()
        .contains("is not a folder"));
    std::fs::remove_dir_all(&d).unwrap();
}
