//! `[distributions]` (pipeline/distributions.rs): every kind's draws against the documented
//! stream written out here (ChaCha8 seeded by `mix_seed(seed, "distributions.NAME")`, uniforms of
//! 53 bits, Box–Muller normals from one pair of uniforms per draw, an array's elements in order),
//! the `--distributions` file replacing the pipeline's entries, and each mistake at its position.

use rand_chacha::rand_core::{Rng as _, SeedableRng as _};
use rand_chacha::ChaCha8Rng;
use servoflow_core::diag::Source;
use servoflow_core::pipeline::{load, load_with_distributions};
use servoflow_core::seed::mix_seed;
use servoflow_core::{LoadOptions, PipelineDef};

const RUN: &str = "[run]\ndt = 0.1\nduration = 1.0\n\
[blocks.c]\ntype = \"constant\"\nvalue = [1.0]\n";

fn seeded(seed: u64) -> LoadOptions {
    LoadOptions {
        seed: Some(seed),
        ..Default::default()
    }
}

fn text(params: &str, dists: &str) -> String {
    format!("[params]\n{params}\n{RUN}[distributions]\n{dists}\n")
}

fn def(params: &str, dists: &str, seed: u64) -> PipelineDef {
    load(&Source::new("t.toml", text(params, dists)), &seeded(seed))
        .unwrap_or_else(|e| panic!("{e:?}"))
}

/// Each error as `LINE:COL: message`.
fn errs(params: &str, dists: &str) -> Vec<String> {
    load(&Source::new("t.toml", text(params, dists)), &seeded(1))
        .expect_err("rejected")
        .0
        .into_iter()
        .map(|d| format!("{}:{}: {}", d.line, d.col, d.message))
        .collect()
}

fn param(d: &PipelineDef, name: &str) -> toml::Value {
    d.params
        .iter()
        .find(|(k, _)| k == name)
        .map(|(_, v)| v.clone())
        .unwrap_or_else(|| panic!("no param {name}"))
}

fn floats(v: &toml::Value) -> Vec<f64> {
    match v {
        toml::Value::Float(x) => vec![*x],
        toml::Value::Array(a) => a.iter().map(|x| x.as_float().expect("a float")).collect(),
        other => panic!("not a number: {other:?}"),
    }
}

/// The documented stream of param `name` under `seed`.
struct Stream(ChaCha8Rng);

impl Stream {
    fn new(seed: u64, name: &str) -> Self {
        Stream(ChaCha8Rng::seed_from_u64(mix_seed(
            seed,
            &format!("distributions.{name}"),
        )))
    }
    fn unit(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 / 9_007_199_254_740_992.0
    }
    fn gauss(&mut self) -> f64 {
        let u1 = 1.0 - self.unit();
        let u2 = self.unit();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

#[test]
fn each_kind_draws_from_its_params_own_stream() {
    let seed = 20_261_225;
    let d = def(
        "a = 0.5\nb = [1.0, 2.0, 3.0]\nc = 4.0\nm = [10.0, -10.0]\nq = \"one\"",
        "a = { uniform = [2.0, 5.0] }\nb = { uniform = [[0.0, 10.0, -4.0], [1.0, 20.0, -3.0]] }\n\
         c = { scale_uniform = [0.5, 1.5] }\nm = { scale_normal = [1.0, [0.1, 0.2]] }\n\
         q = { choice = [\"one\", \"two\", \"three\"] }",
        seed,
    );
    let mut s = Stream::new(seed, "a");
    assert_eq!(floats(&param(&d, "a")), [2.0 + 3.0 * s.unit()]);
    let mut s = Stream::new(seed, "b");
    let want: Vec<f64> = [(0.0, 1.0), (10.0, 20.0), (-4.0, -3.0)]
        .iter()
        .map(|(lo, hi)| lo + (hi - lo) * s.unit())
        .collect();
    assert_eq!(floats(&param(&d, "b")), want);
    let mut s = Stream::new(seed, "c");
    assert_eq!(floats(&param(&d, "c")), [4.0 * (0.5 + s.unit())]);
    let mut s = Stream::new(seed, "m");
    let want: Vec<f64> = [(10.0, 0.1), (-10.0, 0.2)]
        .iter()
        .map(|(base, sd)| base * (1.0 + sd * s.gauss()))
        .collect();
    assert_eq!(floats(&param(&d, "m")), want);
    let mut s = Stream::new(seed, "q");
    let i = (s.unit() * 3.0) as usize;
    assert_eq!(param(&d, "q").as_str(), Some(["one", "two", "three"][i]));
}

#[test]
fn normal_draws_are_mean_plus_sd_times_a_box_muller_normal() {
    for seed in [1, 2, 3] {
        let d = def(
            "x = 0.0\nv = [0.0, 0.0, 0.0]",
            "x = { normal = [3.0, 2.0] }\nv = { normal = [[1.0, 2.0, 3.0], 0.5] }",
            seed,
        );
        let mut s = Stream::new(seed, "x");
        assert_eq!(
            floats(&param(&d, "x")),
            [3.0 + 2.0 * s.gauss()],
            "seed {seed}"
        );
        let mut s = Stream::new(seed, "v");
        let want: Vec<f64> = [1.0, 2.0, 3.0]
            .iter()
            .map(|m| m + 0.5 * s.gauss())
            .collect();
        assert_eq!(floats(&param(&d, "v")), want, "seed {seed}");
    }
}

#[test]
fn a_draw_depends_on_the_seed_and_the_params_name_only() {
    let one = def(
        "a = 0.0\nb = 0.0",
        "a = { uniform = [0.0, 1.0] }\nb = { uniform = [0.0, 1.0] }",
        5,
    );
    let swapped = def(
        "b = 0.0\na = 0.0",
        "b = { uniform = [0.0, 1.0] }\na = { uniform = [0.0, 1.0] }",
        5,
    );
    assert_eq!(param(&one, "a"), param(&swapped, "a"));
    assert_eq!(param(&one, "b"), param(&swapped, "b"));
    assert_ne!(param(&one, "a"), param(&one, "b"));
    let other = def("a = 0.0\nb = 0.0", "a = { uniform = [0.0, 1.0] }", 6);
    assert_ne!(param(&one, "a"), param(&other, "a"));
    // A param without a distribution keeps its value.
    assert_eq!(floats(&param(&other, "b")), [0.0]);
}

#[test]
fn a_distributions_file_replaces_the_pipelines_entries_of_the_same_name() {
    let src = Source::new(
        "t.toml",
        text(
            "a = 0.0\nb = 0.0",
            "a = { uniform = [0.0, 1.0] }\nb = { uniform = [5.0, 6.0] }",
        ),
    );
    let extra = Source::new(
        "d.toml",
        "[distributions]\nb = { uniform = [100.0, 101.0] }\n",
    );
    let d = load_with_distributions(&src, &seeded(9), Some(&extra)).expect("loads");
    let mut s = Stream::new(9, "a");
    assert_eq!(floats(&param(&d, "a")), [s.unit()]);
    let mut s = Stream::new(9, "b");
    assert_eq!(floats(&param(&d, "b")), [100.0 + s.unit()]);
    // The file's errors carry its own name and positions.
    let bad = |body: &str| -> Vec<String> {
        load_with_distributions(&src, &seeded(9), Some(&Source::new("d.toml", body)))
            .expect_err("rejected")
            .0
            .into_iter()
            .map(|d| format!("{}:{}:{}: {}", d.file, d.line, d.col, d.message))
            .collect()
    };
    let e = bad("[distributions]\nb = { uniform = [2.0, 1.0] }\n");
    assert!(
        e[0].starts_with("d.toml:2:17: uniform: lower bound 2 is above the upper bound 1"),
        "{e:?}"
    );
    let e = bad("distributions = 3\n");
    assert!(
        e[0].starts_with("d.toml:1:17: [distributions] must be a table"),
        "{e:?}"
    );
    let e = bad("[distributions]\nb = { uniform = [0.0, 1.0] }\n[run]\ndt = 1.0\n");
    assert!(
        e[0].contains("unknown section `run` in a distributions file"),
        "{e:?}"
    );
    let e = bad("[other]\nx = 1\n");
    assert!(
        e[0].contains("a distributions file needs a [distributions] table"),
        "{e:?}"
    );
    let e = bad("[distributions]\nb = { uniform = [0.0, inf] }\n");
    assert!(e[0].contains("is not finite"), "{e:?}");
}

#[test]
fn each_mistake_is_reported_at_its_value() {
    let one = |params: &str, dists: &str| -> String {
        let e = errs(params, dists);
        assert_eq!(e.len(), 1, "{e:?}");
        e[0].clone()
    };
    // Line 2 is the param, the [distributions] entry is on line 10 (after [params], the param,
    // the six lines of [run] and the block, and the table's header).
    let p = "gain = 1.0";
    let at = |e: &str, want: &str| assert!(e.starts_with(want), "{e}\nwant {want}");
    let string = "gain = \"x\"";
    for (params, dist, want) in [
        (
            p,
            "gian = { uniform = [0.0, 1.0] }",
            "10:1: [distributions] names `gian`, which [params] does not have",
        ),
        (
            p,
            "gain = 3",
            "10:8: distribution of `gain` must be one inline table",
        ),
        (
            p,
            "gain = { uniform = [0.0, 1.0], normal = [0.0, 1.0] }",
            "10:8: distribution of `gain` must be one inline table",
        ),
        (p, "gain = { unifrom = [0.0, 1.0] }", "10:10:"),
        (
            p,
            "gain = { uniform = 2.0 }",
            "10:20: `uniform` takes an array",
        ),
        (
            p,
            "gain = { choice = [] }",
            "10:19: choice needs at least one value",
        ),
        (
            p,
            "gain = { normal = [1.0] }",
            "10:19: `normal` takes two entries, [mean, sd], found 1",
        ),
        (
            p,
            "gain = { uniform = [1.0, 2.0, 3.0] }",
            "10:20: `uniform` takes two entries, [lo, hi], found 3",
        ),
        (
            string,
            "gain = { uniform = [0.0, 1.0] }",
            "10:1: `gain` is a string in [params]",
        ),
        (
            "gain = 2",
            "gain = { uniform = [0.0, 1.0] }",
            "10:1: `gain` is an integer in [params]",
        ),
        (
            "gain = [1.0, 2.0]",
            "gain = { uniform = [[0.0, 1.0, 2.0], 3.0] }",
            "10:21: this array has 3 elements but `gain` has 2",
        ),
        (
            p,
            "gain = { uniform = [[0.0], 3.0] }",
            "10:21: this array has 1 elements but `gain` is a number",
        ),
        (
            p,
            "gain = { uniform = [\"a\", 3.0] }",
            "10:21: expected a number or an array of numbers, found a string",
        ),
        (
            p,
            "gain = { uniform = [2.0, 1.0] }",
            "10:20: uniform: lower bound 2 is above the upper bound 1",
        ),
        (
            p,
            "gain = { normal = [0.0, -1.0] }",
            "10:19: normal: standard deviation -1 is negative",
        ),
        (
            p,
            "gain = { uniform = [-1.7e308, 1.7e308] }",
            "10:20: `uniform` drew",
        ),
    ] {
        at(&one(params, dist), want);
    }
    assert!(one(p, "gian = { uniform = [0.0, 1.0] }").contains("gain"));
    // Equal bounds and a zero deviation are allowed: the value itself.
    let d = def(
        "gain = 1.0\nk = 1.0",
        "gain = { uniform = [2.5, 2.5] }\nk = { normal = [4.0, 0.0] }",
        3,
    );
    assert_eq!(floats(&param(&d, "gain")), [2.5]);
    assert_eq!(floats(&param(&d, "k")), [4.0]);
    let e = load(
        &Source::new("t.toml", format!("distributions = 1\n[params]\n{p}\n{RUN}")),
        &seeded(1),
    )
    .expect_err("rejected");
    assert!(
        e.0[0].message.contains("[distributions] must be a table"),
        "{e:?}"
    );
}

/// Without `--seed` the draws use `[run] seed`, a literal or a `$param` (after `--set`), and seed 0
/// when the file sets none; `--seed` overrides both.
#[test]
fn the_draws_use_the_run_seed_of_the_file() {
    let draw = |run_seed: &str, params: &str, opts: &LoadOptions| -> f64 {
        let t = format!(
            "[params]\nx = 0.0\n{params}\n[run]\ndt = 0.1\nduration = 1.0\n{run_seed}\n\
             [blocks.c]\ntype = \"constant\"\nvalue = [1.0]\n\
             [distributions]\nx = {{ uniform = [0.0, 1.0] }}\n"
        );
        let d = load(&Source::new("t.toml", &t), opts).unwrap_or_else(|e| panic!("{e:?}"));
        floats(&param(&d, "x"))[0]
    };
    let want = |seed: u64| Stream::new(seed, "x").unit();
    let none = LoadOptions::default();
    assert_eq!(draw("seed = 7", "", &none), want(7));
    assert_eq!(draw("seed = \"$s\"", "s = 12", &none), want(12));
    assert_eq!(draw("", "", &none), want(0));
    assert_eq!(draw("seed = 0", "", &none), want(0));
    let set = LoadOptions {
        sets: vec![("s".into(), "13".into())],
        ..Default::default()
    };
    assert_eq!(draw("seed = \"$s\"", "s = 12", &set), want(13));
    assert_eq!(draw("seed = \"$s\"", "s = 12", &seeded(4)), want(4));
    assert_ne!(want(7), want(12));
}
