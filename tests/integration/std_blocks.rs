//! The standard library against analytic and scipy references, run as pipelines: two integrators
//! and gains reproduce the discrete damped oscillator (Euler and trapezoidal), `transfer_function`
//! equals `scipy.signal.lfilter` on a recorded input (`tests/data/lfilter/`), saturation, rate
//! limiter and dead zone on ramps, `white_noise` statistics and seeding, a transport delay in
//! seconds against a wire delay in ticks, feedthrough declarations seen by the loop detector, and
//! bad parameters reported at their position (inline cases in the `cli` catalog style).

use std::path::{Path, PathBuf};

use servoflow::core::diag::Source;
use servoflow::core::{load_model_from_source, LoadOptions, Simulation};

/// Loads and runs `text`; returns the recorded columns (`t` first) and one row per tick.
fn run_with(text: &str, seed: Option<u64>) -> (Vec<String>, Vec<Vec<f64>>) {
    let opts = LoadOptions {
        seed,
        ..Default::default()
    };
    let model = load_model_from_source(
        &Source::new("std_blocks.toml", text),
        &opts,
        &servoflow::registry(),
    )
    .unwrap_or_else(|d| panic!("the pipeline loads:\n{d}\n{text}"));
    let mut sim = Simulation::new(model).expect("allocates");
    sim.run(&mut |_, _| {}).expect("runs");
    let cols = sim.columns().to_vec();
    let rows = sim.data().chunks(cols.len()).map(<[f64]>::to_vec).collect();
    (cols, rows)
}

fn run(text: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    run_with(text, None)
}

/// One recorded column by name.
fn col(run: &(Vec<String>, Vec<Vec<f64>>), name: &str) -> Vec<f64> {
    let i = run
        .0
        .iter()
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no column {name} in {:?}", run.0));
    run.1.iter().map(|r| r[i]).collect()
}

// ---------------------------------------------------------------------------------------------
// Two integrators and gains: x'' = −k·x − c·x'.

const K: f64 = 4.0;
const C: f64 = 0.4;
const DT: f64 = 0.01;
const TICKS: usize = 1000;

fn oscillator(method: &str, with_loop: bool) -> String {
    let mut s = format!(
        r#"
[run]
dt = {DT}
duration = {duration}

[blocks.x]
type = "integrator"
method = "{method}"
initial = 1.0

[blocks.v]
type = "integrator"
method = "{method}"
initial = 0.0

[blocks.kx]
type = "gain"
k = {mk}

[blocks.cv]
type = "gain"
k = {mc}

[blocks.acc]
type = "sum"

# An external force of 0 N: a source of known length, so the loop's vector length is inferred.
[blocks.force]
type = "constant"
value = 0.0

[blocks.total]
type = "sum"

[[wire]]
from = "x.out"
to = "kx.in"

[[wire]]
from = "v.out"
to = "cv.in"

[[wire]]
from = "kx.out"
to = "acc.a"

[[wire]]
from = "cv.out"
to = "acc.b"

[[wire]]
from = "acc.out"
to = "total.a"

[[wire]]
from = "force.out"
to = "total.b"

[[wire]]
from = "total.out"
to = "v.in"

[[wire]]
from = "v.out"
to = "x.in"
"#,
        duration = DT * TICKS as f64,
        mk = -K,
        mc = -C,
    );
    if with_loop {
        s += "\n[[loop]]\nblocks = [\"x\", \"v\", \"kx\", \"cv\", \"acc\", \"total\"]\npolicy = \"fixed_point\"\ntolerance = 1e-15\nmax_iterations = 100\n";
    }
    s
}

/// A^k·z0 for a 2×2 matrix A with complex eigenvalues r·e^(±iθ), in closed form
/// (Cayley–Hamilton): A^k = r^(k−1)·sin(kθ)/sin θ·A − r^k·sin((k−1)θ)/sin θ·I.
fn closed_form(a: [[f64; 2]; 2], r: f64, theta: f64, z0: [f64; 2], k: usize) -> [f64; 2] {
    let kf = k as f64;
    let p = r.powi(k as i32 - 1) * (kf * theta).sin() / theta.sin();
    let q = r.powi(k as i32) * ((kf - 1.0) * theta).sin() / theta.sin();
    [
        p * (a[0][0] * z0[0] + a[0][1] * z0[1]) - q * z0[0],
        p * (a[1][0] * z0[0] + a[1][1] * z0[1]) - q * z0[1],
    ]
}

/// The eigenvalue μ = α + iβ (β > 0) of F = [[0, 1], [−k, −c]].
fn mu() -> (f64, f64) {
    (-C / 2.0, (K - C * C / 4.0).sqrt())
}

#[test]
fn euler_integrators_reproduce_the_discrete_damped_oscillator() {
    // No [[loop]]: forward-Euler integrators have no feedthrough.
    let r = run(&oscillator("euler", false));
    let (x, v) = (col(&r, "x.out"), col(&r, "v.out"));
    // z_{k+1} = (I + dt·F)·z_k, eigenvalues 1 + dt·μ.
    let (al, be) = mu();
    let (re, im) = (1.0 + DT * al, DT * be);
    let a = [[1.0, DT], [-K * DT, 1.0 - C * DT]];
    let mut worst = 0.0f64;
    for k in 0..TICKS {
        let z = closed_form(a, re.hypot(im), im.atan2(re), [1.0, 0.0], k);
        worst = worst.max((x[k] - z[0]).abs()).max((v[k] - z[1]).abs());
    }
    eprintln!("euler oscillator: largest deviation from the closed form {worst:e}");
    assert!(worst <= 1e-12, "largest deviation {worst:e}");
    assert!(x[TICKS - 1].abs() < 0.5, "the oscillation decays");
}

#[test]
fn trapezoidal_integrators_reproduce_the_tustin_oscillator() {
    // Trapezoidal integrators have feedthrough: the loop is algebraic and solved by fixed point.
    let r = run(&oscillator("trapezoidal", true));
    let (x, v) = (col(&r, "x.out"), col(&r, "v.out"));
    // z_{k+1} = (I − h·F)⁻¹(I + h·F)·z_k, h = dt/2, eigenvalues (1 + h·μ)/(1 − h·μ).
    let h = DT / 2.0;
    let (al, be) = mu();
    let theta = (h * be).atan2(1.0 + h * al) + (h * be).atan2(1.0 - h * al);
    let r2 =
        ((1.0 + h * al).powi(2) + (h * be).powi(2)) / ((1.0 - h * al).powi(2) + (h * be).powi(2));
    // M = I − h·F = [[1, −h], [h·k, 1 + h·c]], N = I + h·F = [[1, h], [−h·k, 1 − h·c]].
    let det = 1.0 + h * C + h * h * K;
    let mi = [[(1.0 + h * C) / det, h / det], [-h * K / det, 1.0 / det]];
    let n = [[1.0, h], [-h * K, 1.0 - h * C]];
    let a = [
        [
            mi[0][0] * n[0][0] + mi[0][1] * n[1][0],
            mi[0][0] * n[0][1] + mi[0][1] * n[1][1],
        ],
        [
            mi[1][0] * n[0][0] + mi[1][1] * n[1][0],
            mi[1][0] * n[0][1] + mi[1][1] * n[1][1],
        ],
    ];
    let mut worst = 0.0f64;
    for k in 0..TICKS {
        let z = closed_form(a, r2.sqrt(), theta, [1.0, 0.0], k);
        worst = worst.max((x[k] - z[0]).abs()).max((v[k] - z[1]).abs());
    }
    eprintln!("trapezoidal oscillator: largest deviation from the closed form {worst:e}");
    assert!(worst <= 1e-12, "largest deviation {worst:e}");
}

#[test]
fn a_trapezoidal_loop_without_a_loop_entry_is_an_algebraic_loop() {
    let err = load_model_from_source(
        &Source::new("osc.toml", oscillator("trapezoidal", false)),
        &LoadOptions::default(),
        &servoflow::registry(),
    )
    .err()
    .expect("an undeclared algebraic loop");
    assert!(err.to_string().contains("algebraic loop"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// transfer_function against scipy.signal.lfilter.

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/lfilter")
}

fn numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

fn toml_array(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", parts.join(", "))
}

#[test]
fn transfer_function_equals_lfilter_on_a_recorded_input() {
    let text = std::fs::read_to_string(data_dir().join("cases.json")).expect("reference data");
    let data: serde_json::Value = serde_json::from_str(&text).expect("json");
    let x = numbers(&data["x"]);
    // The recorded input is played back by a lookup table over the clock (dt = 1 s, so the
    // breakpoints t_k = k are exact and the table returns x_k exactly).
    let t: Vec<f64> = (0..x.len()).map(|k| k as f64).collect();
    let cases = data["cases"].as_array().expect("cases");
    assert!(cases.len() >= 4);
    for case in cases {
        let (num, den, want) = (
            numbers(&case["num"]),
            numbers(&case["den"]),
            numbers(&case["y"]),
        );
        let p = format!(
            "[run]\ndt = 1.0\nduration = {n}.0\n\n[blocks.clock]\ntype = \"clock\"\n\n\
             [blocks.input]\ntype = \"lookup_table\"\nx = {t}\ny = {x}\n\n\
             [blocks.tf]\ntype = \"transfer_function\"\nnum = {num}\nden = {den}\n\n\
             [[wire]]\nfrom = \"clock.out\"\nto = \"input.in\"\n\n\
             [[wire]]\nfrom = \"input.out\"\nto = \"tf.in\"\n",
            n = x.len(),
            t = toml_array(&t),
            x = toml_array(&x),
            num = toml_array(&num),
            den = toml_array(&den),
        );
        let r = run(&p);
        assert_eq!(col(&r, "input.out"), x, "the input plays back exactly");
        let y = col(&r, "tf.out");
        assert_eq!(y.len(), want.len());
        let worst = y
            .iter()
            .zip(&want)
            .map(|(g, w)| (g - w).abs() / (1.0 + w.abs()))
            .fold(0.0f64, f64::max);
        eprintln!(
            "lfilter {}: largest relative deviation {worst:e}",
            case["name"]
        );
        for (k, (g, w)) in y.iter().zip(&want).enumerate() {
            assert!(
                (g - w).abs() <= 1e-12 * (1.0 + w.abs()),
                "{}: k = {k}: {g} vs lfilter {w}",
                case["name"]
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Nonlinear elements on ramps.

/// ramp (slope 1 from −3 at t = 0, dt = 0.1, 60 ticks) → `block`; returns (ramp, block output).
fn on_ramp(block: &str) -> (Vec<f64>, Vec<f64>) {
    let p = format!(
        "[run]\ndt = 0.1\nduration = 6.0\n\n[blocks.r]\ntype = \"ramp\"\nslope = 1.0\ninitial = -3.0\n\n\
         [blocks.b]\n{block}\n\n[[wire]]\nfrom = \"r.out\"\nto = \"b.in\"\n"
    );
    let r = run(&p);
    (col(&r, "r.out"), col(&r, "b.out"))
}

#[test]
fn saturation_on_a_ramp_is_the_clamped_ramp() {
    let (x, y) = on_ramp("type = \"saturation\"\nlower = -1.5\nupper = 2.0");
    for (x, y) in x.iter().zip(&y) {
        assert_eq!(*y, x.clamp(-1.5, 2.0));
    }
    assert!(y.contains(&-1.5) && y.contains(&2.0) && y.iter().any(|v| v.abs() < 1.0));
}

#[test]
fn dead_zone_on_a_ramp_is_zero_inside_and_shifted_outside() {
    let (x, y) = on_ramp("type = \"dead_zone\"\nlower = -1.0\nupper = 0.5");
    for (x, y) in x.iter().zip(&y) {
        let want = if *x > 0.5 {
            x - 0.5
        } else if *x < -1.0 {
            x + 1.0
        } else {
            0.0
        };
        assert!((y - want).abs() < 1e-15, "x = {x}: {y} vs {want}");
    }
}

#[test]
fn rate_limiter_follows_a_slow_ramp_and_limits_a_fast_one() {
    // Slope 1/s is below the limit: the output is the ramp.
    let (x, y) = on_ramp("type = \"rate_limiter\"\nrising = 1.5\nfalling = -1.5");
    assert_eq!(x, y);
    // Limited to 0.4/s: from y_0 = x_0 = −3 the output rises 0.04 per tick.
    let (_, y) = on_ramp("type = \"rate_limiter\"\nrising = 0.4\nfalling = -1.0");
    for (k, v) in y.iter().enumerate() {
        assert!((v - (-3.0 + 0.04 * k as f64)).abs() < 1e-12, "k = {k}: {v}");
    }
}

// ---------------------------------------------------------------------------------------------
// white_noise.

fn noise(extra: &str, seed: u64, ticks: u64) -> Vec<f64> {
    let p = format!(
        "[run]\ndt = 1.0\nduration = {ticks}.0\n\n[record]\nsignals = [\"n.out\"]\n\n\
         [blocks.n]\ntype = \"white_noise\"\nsigma = 0.7\nmean = 1.5\n\n{extra}"
    );
    col(&run_with(&p, Some(seed)), "n.out")
}

#[test]
fn white_noise_mean_and_sigma_are_within_three_standard_errors() {
    let n = 100_000;
    for seed in [0, 1, 2] {
        let v = noise("", seed, n);
        let nf = n as f64;
        let mean = v.iter().sum::<f64>() / nf;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (nf - 1.0);
        let (sigma, mu) = (0.7, 1.5);
        // Standard errors: σ/√N for the mean, σ/√(2(N−1)) for the sample standard deviation.
        assert!(
            (mean - mu).abs() < 3.0 * sigma / nf.sqrt(),
            "seed {seed}: mean {mean}"
        );
        assert!(
            (var.sqrt() - sigma).abs() < 3.0 * sigma / (2.0 * (nf - 1.0)).sqrt(),
            "seed {seed}: σ {}",
            var.sqrt()
        );
    }
}

#[test]
fn white_noise_is_bit_identical_per_seed_and_independent_of_other_blocks() {
    let a = noise("", 5, 1000);
    assert_eq!(a, noise("", 5, 1000));
    assert_ne!(a, noise("", 6, 1000));
    // Another noise block before it in the file reseeds nothing: the stream depends on the seed
    // and the block's own name.
    let other = "[blocks.aaa]\ntype = \"white_noise\"\nsize = 4\n";
    assert_eq!(a, noise(other, 5, 1000));
}

// ---------------------------------------------------------------------------------------------
// transport_delay.

#[test]
fn a_transport_delay_of_50_ms_at_dt_10_ms_is_a_5_tick_delay() {
    let p = "[run]\ndt = 0.01\nduration = 1.0\n\n\
             [blocks.s]\ntype = \"sine\"\namplitude = [1.0, 2.0]\nomega = 7.0\noffset = 0.5\n\n\
             [blocks.td]\ntype = \"transport_delay\"\ndelay = 0.05\n\n\
             [blocks.g]\ntype = \"gain\"\nk = 1.0\n\n\
             [[wire]]\nfrom = \"s.out\"\nto = \"td.in\"\n\n\
             [[wire]]\nfrom = \"s.out\"\nto = \"g.in\"\ndelay = 5\n";
    let r = run(p);
    for i in 0..2 {
        let (td, wire) = (
            col(&r, &format!("td.out[{i}]")),
            col(&r, &format!("g.out[{i}]")),
        );
        assert_eq!(td, wire, "element {i}");
        assert_eq!(td[4], 0.0);
        assert_ne!(td[5], 0.0);
    }
}

#[test]
fn a_loop_through_a_strictly_proper_transfer_function_needs_no_loop_entry() {
    let p = |num: &str| {
        format!(
            "[run]\ndt = 0.01\nduration = 0.1\n\n[blocks.c]\ntype = \"constant\"\nvalue = 1.0\n\n\
             [blocks.e]\ntype = \"sum\"\nsigns = [1.0, -1.0]\n\n\
             [blocks.tf]\ntype = \"transfer_function\"\nnum = {num}\nden = [1.0, -0.9]\n\n\
             [[wire]]\nfrom = \"c.out\"\nto = \"e.a\"\n\n[[wire]]\nfrom = \"e.out\"\nto = \"tf.in\"\n\n\
             [[wire]]\nfrom = \"tf.out\"\nto = \"e.b\"\n"
        )
    };
    let r = run(&p("[0.0, 0.1]"));
    assert!(col(&r, "tf.out")[9] > 0.0);
    let err = load_model_from_source(
        &Source::new("tf.toml", p("[0.1, 0.1]")),
        &LoadOptions::default(),
        &servoflow::registry(),
    )
    .err()
    .expect("num[0] ≠ 0 closes an algebraic loop");
    assert!(err.to_string().contains("algebraic loop"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// The example pipelines and the documentation's snippets.

fn load_file(path: &str, variant: Option<&str>) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(path))
        .expect("the example exists");
    let opts = LoadOptions {
        variant: variant.map(str::to_string),
        ..Default::default()
    };
    let model = load_model_from_source(&Source::new(path, text), &opts, &servoflow::registry())
        .unwrap_or_else(|d| panic!("{path} {variant:?} loads:\n{d}"));
    let mut sim = Simulation::new(model).expect("allocates");
    sim.run(&mut |_, _| {}).expect("runs");
    let cols = sim.columns().to_vec();
    let rows = sim.data().chunks(cols.len()).map(<[f64]>::to_vec).collect();
    (cols, rows)
}

#[test]
fn the_pid_example_behaves_as_control_theory_says() {
    let f = "pipelines/examples/mass_spring_pid.toml";
    let final_error = |v: &str| *col(&load_file(f, Some(v)), "error.out").last().unwrap();
    // P: the steady state of k·x = kp·(1 − x) leaves an error k/(k + kp) = 1/11.
    assert!(
        (final_error("p") - 1.0 / 11.0).abs() < 1e-4,
        "{}",
        final_error("p")
    );
    // The integral removes it (PI still converges slowly on its integral mode at t = 20 s).
    assert!(final_error("pi").abs() < 5e-3, "pi: {}", final_error("pi"));
    for v in ["pid", "unsaturated"] {
        assert!(final_error(v).abs() < 1e-4, "{v}: {}", final_error(v));
    }
    // The actuator limit holds in the saturated variants and is exceeded without it.
    let u = |v: &str| {
        col(&load_file(f, Some(v)), "actuator.out")
            .iter()
            .fold(0.0f64, |m, x| m.max(x.abs()))
    };
    assert!(u("pid") <= 2.0 && u("pid") == 2.0);
    assert!(u("unsaturated") > 2.0);
}

#[test]
fn the_low_pass_example_trades_noise_for_lag() {
    let f = "pipelines/examples/noisy_first_order.toml";
    let rms = |v: &str| {
        let e = col(&load_file(f, Some(v)), "estimation_error.out");
        (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt()
    };
    let (raw, base, slow) = (rms("raw"), rms("base"), rms("slow"));
    assert!(
        base < raw && base < slow,
        "raw {raw}, base {base}, slow {slow}"
    );
}

#[test]
fn the_standard_library_page_examples_run() {
    let blocks = crate::common::fenced_blocks("docs/standard-library.md", "toml");
    assert!(blocks.len() >= 4);
    for b in &blocks {
        let r = run(b);
        assert!(r.1.len() > 10);
    }
}

#[path = "std_blocks_bad.rs"]
mod bad;
