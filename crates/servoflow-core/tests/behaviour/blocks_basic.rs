//! The basic blocks, the sources, the math and routing blocks against their closed forms: every
//! term, sign, option and edge case that a mutation of `std_blocks/` could change (issue 17).
//! Values are exact (binary fractions) or within 1e-12 of a closed form written here.

use crate::common;

use common::{build, build_err, close, harness, run, run_scalar, run_vec};
use servoflow_core::Shape;

const STATELESS: [&str; 17] = [
    "constant", "gain", "sum", "sine", "step", "ramp", "pulse", "clock", "product", "divide",
    "min", "max", "abs", "sign", "norm", "mux", "demux",
];

#[test]
fn stateless_blocks_declare_no_update_and_stateful_ones_do() {
    // The engine skips `update` for blocks that declare none (docs/architecture.md).
    for ty in STATELESS {
        assert!(!build(ty, "").unwrap().has_update(), "{ty}");
    }
    for ty in [
        "saturation",
        "dead_zone",
        "quantizer",
        "switch",
        "lookup_table",
    ] {
        assert!(!build(ty, "").unwrap().has_update(), "{ty}");
    }
    for ty in [
        "unit_delay",
        "white_noise",
        "integrator",
        "derivative",
        "low_pass_filter",
        "pid",
        "rate_limiter",
        "relay",
        "state_space",
    ] {
        assert!(build(ty, "").unwrap().has_update(), "{ty}");
    }
}

#[test]
fn constant_outputs_its_value() {
    let mut h = harness("constant", "value = [1.5, -2, 4]", 0.1, 1);
    assert_eq!(h.block.outputs()[0].shape, Shape::Vector(Some(3)));
    assert_eq!(run(&mut h, &[vec![], vec![]]), [[1.5, -2.0, 4.0]; 2]);
    let mut h = harness("constant", "value = -0.25", 0.1, 1);
    assert_eq!(run_scalar(&mut h, &[0.0]), [-0.25]);
}

#[test]
fn gain_multiplies_each_element() {
    let y = run_vec("gain", "k = 3", 0.1, &[vec![2.0, -0.5, 0.0]]);
    assert_eq!(y, [[6.0, -1.5, 0.0]]);
}

#[test]
fn sum_weights_each_operand_by_its_sign() {
    let mut h = harness("sum", "signs = [2, -3]", 0.1, 2);
    let y = run(&mut h, &[vec![vec![5.0, 1.0], vec![7.0, -2.0]]]);
    assert_eq!(y, [[10.0 - 21.0, 2.0 + 6.0]]);
    let mut h = harness("sum", "", 0.1, 1);
    assert_eq!(run(&mut h, &[vec![vec![5.0], vec![7.0]]]), [[12.0]]);
}

#[test]
fn unit_delay_outputs_last_input_after_its_initial_vector() {
    let mut h = harness("unit_delay", "initial = [1, 2, 3]", 0.1, 1);
    let y = run(
        &mut h,
        &[
            vec![vec![4.0, 5.0, 6.0]],
            vec![vec![7.0, 8.0, 9.0]],
            vec![vec![0.0; 3]],
        ],
    );
    assert_eq!(y, [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]]);
    // A number is broadcast to the wired length.
    let y = run_vec(
        "unit_delay",
        "initial = 2.5",
        0.1,
        &[vec![1.0; 3], vec![0.0; 3]],
    );
    assert_eq!(y, [[2.5; 3], [1.0; 3]]);
}

#[test]
fn sine_is_offset_plus_amplitude_times_sin_of_omega_t_plus_phase() {
    let p = "amplitude = [2, 0.5, 1]\nomega = 3\nphase = [0.25, 0, -1]\noffset = 0.5";
    let mut h = harness("sine", p, 0.1, 1);
    let ys = run(&mut h, &vec![vec![]; 6]);
    let (amp, phase) = ([2.0, 0.5, 1.0], [0.25, 0.0, -1.0]);
    for (k, y) in ys.iter().enumerate() {
        let t = k as f64 * 0.1;
        let want: Vec<f64> = (0..3)
            .map(|i| 0.5 + amp[i] * (3.0 * t + phase[i]).sin())
            .collect();
        close(y, &want, 1e-14, &format!("tick {k}"));
    }
    let e = build_err("sine", "amplitude = [1, 2]\nomega = [1, 2, 3]");
    assert!(
        e.starts_with("amplitude: has 2 elements but another parameter has 3"),
        "{e}"
    );
    assert_eq!(
        build("sine", "omega = [1, 2]").unwrap().outputs()[0].shape,
        Shape::Vector(Some(2))
    );
}

#[test]
fn step_switches_at_its_time_within_a_nanotick() {
    // 11·0.03 = 0.32999999999999996 < 0.33 in f64: the tick still counts as reaching 0.33.
    let mut h = harness("step", "time = 0.33\nbefore = 1\nafter = 2", 0.03, 1);
    let y = run_scalar(&mut h, &[0.0; 13]);
    assert_eq!(y[10], 1.0);
    assert_eq!(y[11], 2.0, "{y:?}");
    // A time 5e-9 s (5e-7 of a tick) after tick 5 is not reached at tick 5.
    let mut h = harness("step", "time = 0.050000005", 0.01, 1);
    assert_eq!(run_scalar(&mut h, &[0.0; 7]), [0., 0., 0., 0., 0., 0., 1.]);
    let e = build_err("step", "before = [1, 2]\nafter = [1, 2, 3]");
    assert!(e.starts_with("before: has 2 elements"), "{e}");
}

#[test]
fn ramp_is_initial_plus_slope_times_time_since_start() {
    let mut h = harness(
        "ramp",
        "slope = [2, -1]\nstart = 0.5\ninitial = [1, 3]",
        0.25,
        1,
    );
    let y = run(&mut h, &vec![vec![]; 5]);
    assert_eq!(
        y,
        [[1.0, 3.0], [1.0, 3.0], [1.0, 3.0], [1.5, 2.75], [2.0, 2.5]]
    );
    let e = build_err("ramp", "slope = [1, 2]\ninitial = [1, 2, 3]");
    assert!(e.starts_with("slope: has 2 elements"), "{e}");
}

#[test]
fn pulse_is_off_before_its_delay_whatever_the_phase() {
    // φ = (t − 0.8)/1: at t = 0, φ − ⌊φ⌋ = 0.2 < width, but t < delay: off.
    let mut h = harness(
        "pulse",
        "delay = 0.8\nwidth = 0.5\namplitude = [3, -1]",
        0.1,
        1,
    );
    let y = run(&mut h, &vec![vec![]; 15]);
    for (k, yk) in y.iter().enumerate() {
        let on = (8..13).contains(&k);
        let want = if on { [3.0, -1.0] } else { [0.0, 0.0] };
        assert_eq!(yk, &want, "tick {k}");
    }
    // Period 2, width 0.25: on for 0.5 s of every 2 s.
    let mut h = harness("pulse", "period = 2\nwidth = 0.25", 0.25, 1);
    let y = run_scalar(&mut h, &[0.0; 10]);
    assert_eq!(y, [1., 1., 0., 0., 0., 0., 0., 0., 1., 1.]);
}

#[test]
fn clock_outputs_k_dt() {
    let mut h = harness("clock", "", 0.125, 1);
    assert_eq!(
        run(&mut h, &vec![vec![]; 4]).concat(),
        [0.0, 0.125, 0.25, 0.375]
    );
}

/// `white_noise` draws of `ticks` ticks, flattened.
fn noise(params: &str, ticks: usize) -> Vec<f64> {
    let mut h = harness("white_noise", params, 0.01, 1);
    run(&mut h, &vec![vec![]; ticks]).concat()
}

fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    (
        m,
        (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n).sqrt(),
    )
}

#[test]
fn white_noise_has_its_mean_and_sigma_and_gaussian_quantiles() {
    // 5000 ticks × 4 elements: the standard error of the mean is σ/141, of σ about σ/200; the
    // bounds below are 5 to 6 standard errors wide.
    let (m, s) = (3.0, 2.0);
    let x = noise("mean = 3\nsigma = 2\nsize = 4", 5000);
    assert_eq!(x.len(), 20_000);
    assert!(x.iter().all(|v| v.is_finite()));
    // Each element position (cosine and sine halves of the Box–Muller pairs) on its own.
    for j in 0..4 {
        let xj: Vec<f64> = x.iter().skip(j).step_by(4).copied().collect();
        let (mj, sj) = mean_std(&xj);
        assert!((mj - m).abs() < 0.14, "element {j}: mean {mj}");
        assert!((sj - s).abs() < 0.08, "element {j}: sigma {sj}");
    }
    let (mx, sx) = mean_std(&x);
    assert!((mx - m).abs() < 0.08, "mean {mx}");
    assert!((sx - s).abs() < 0.06, "sigma {sx}");
    let frac = |z: f64| x.iter().filter(|v| ((*v - m) / s).abs() < z).count() as f64 / 2e4;
    assert!(
        (frac(1.0) - 0.6827).abs() < 0.017,
        "within 1σ: {}",
        frac(1.0)
    );
    assert!(
        (frac(2.0) - 0.9545).abs() < 0.008,
        "within 2σ: {}",
        frac(2.0)
    );
    // The two draws of a pair fall in each quadrant a quarter of the time.
    let q = x.chunks(2).filter(|p| p[0] > m && p[1] > m).count() as f64 / 1e4;
    assert!((q - 0.25).abs() < 0.02, "first quadrant: {q}");
}

#[test]
fn white_noise_draws_on_every_tick_from_the_first_and_odd_sizes_fill_every_element() {
    let x = noise("size = 3", 4);
    // Tick 0 already shows a draw (not the zeros of an unseeded buffer), and every tick a new one.
    assert!(x[..3].iter().all(|v| *v != 0.0), "{x:?}");
    for k in 1..4 {
        assert!(
            (0..3).all(|i| x[3 * k + i] != x[3 * (k - 1) + i]),
            "tick {k}: {x:?}"
        );
    }
    let (m, s) = mean_std(&noise("size = 3\nmean = -1\nsigma = 0.5", 4000)[2..]);
    assert!((m + 1.0).abs() < 0.03 && (s - 0.5).abs() < 0.02, "{m} {s}");
}

#[test]
fn white_noise_is_box_muller_on_the_seeded_chacha8_stream() {
    // The documented algorithm, written here from its doc comment: u = (next_u64 >> 11)·2⁻⁵³,
    // per pair r = √(−2·ln(1 − u₁)), a = 2π·u₂, out = mean + σ·r·(cos a, sin a), from a ChaCha8
    // stream seeded with the setup's seed (the harness passes 7).
    use rand_chacha::rand_core::{Rng as _, SeedableRng as _};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut u = || (rng.next_u64() >> 11) as f64 / 9007199254740992.0;
    let (m, s) = (0.5, 1.5);
    let mut want = Vec::new();
    for _tick in 0..4 {
        for pair in 0..2 {
            let r = (-2.0 * (1.0 - u()).ln()).sqrt();
            let a = 2.0 * std::f64::consts::PI * u();
            want.push(m + s * r * a.cos());
            if pair == 0 {
                want.push(m + s * r * a.sin());
            }
        }
    }
    let got = noise("mean = 0.5\nsigma = 1.5\nsize = 3", 4);
    close(&got, &want, 1e-12, "draws");
}

#[test]
fn norm_handles_zero_infinite_and_nan_vectors() {
    let n = |ord: &str, x: &[f64]| {
        run_vec("norm", &format!("ord = \"{ord}\""), 0.1, &[x.to_vec()])[0][0]
    };
    assert_eq!(n("2", &[0.0, 0.0, 0.0]), 0.0);
    assert_eq!(n("2", &[f64::INFINITY, 1.0]), f64::INFINITY);
    assert_eq!(n("2", &[1.0, f64::NEG_INFINITY]), f64::INFINITY);
    assert_eq!(n("2", &[-3.0, 4.0, 12.0]), 13.0);
    assert_eq!(n("1", &[-3.0, 4.0, 0.5]), 7.5);
    assert_eq!(n("inf", &[-3.0, 4.0, -7.5]), 7.5);
    assert_eq!(n("inf", &[0.0, 0.0]), 0.0);
    for ord in ["1", "2", "inf"] {
        assert!(n(ord, &[1.0, f64::NAN]).is_nan(), "{ord}");
    }
    // The default is the Euclidean norm; the output is one scalar.
    let b = build("norm", "").unwrap();
    assert_eq!(b.outputs()[0].shape, Shape::Vector(Some(1)));
    assert_eq!(run_vec("norm", "", 0.1, &[vec![6.0, 8.0]])[0], [10.0]);
}

#[test]
fn binary_math_blocks_are_element_wise_on_both_operands() {
    let bin = |ty: &str, a: &[f64], b: &[f64]| {
        let mut h = harness(ty, "", 0.1, a.len());
        run(&mut h, &[vec![a.to_vec(), b.to_vec()]]).remove(0)
    };
    assert_eq!(bin("product", &[3.0, -2.0], &[0.5, 4.0]), [1.5, -8.0]);
    assert_eq!(bin("divide", &[3.0, -2.0], &[0.5, 4.0]), [6.0, -0.5]);
    let q = bin("divide", &[1.0, 0.0], &[0.0, 0.0]);
    assert!(q[0] == f64::INFINITY && q[1].is_nan());
    assert_eq!(bin("min", &[3.0, -2.0], &[0.5, 4.0]), [0.5, -2.0]);
    assert_eq!(bin("max", &[3.0, -2.0], &[0.5, 4.0]), [3.0, 4.0]);
    for ty in ["min", "max"] {
        let y = bin(ty, &[1.0, f64::NAN], &[f64::NAN, 1.0]);
        assert!(y[0].is_nan() && y[1].is_nan(), "{ty}: {y:?}");
    }
}

#[test]
fn unary_math_blocks_map_each_element() {
    assert_eq!(
        run_vec("abs", "", 0.1, &[vec![-2.5, 0.0, 3.0]])[0],
        [2.5, 0.0, 3.0]
    );
    let s = run_vec("sign", "", 0.1, &[vec![-0.1, 0.0, 7.0, f64::NAN]])[0].clone();
    assert_eq!(s[..3], [-1.0, 0.0, 1.0]);
    assert!(s[3].is_nan());
}

#[test]
fn mux_and_demux_sizes_are_checked() {
    assert!(build_err("mux", "sizes = []").starts_with("sizes: needs at least one part"));
    assert!(build_err("demux", "sizes = [2, 1.5]")
        .starts_with("sizes: element 1 must be a whole number, got 1.5"));
    // Up to the vector limit, and not one element more.
    assert!(build("mux", "sizes = [65535, 1]").is_ok());
    let e = build_err("demux", "sizes = [65536, 1]");
    assert!(
        e.contains("add up to 65537 elements, more than the vector limit of 65536"),
        "{e}"
    );
    let b = build("mux", "sizes = [3, 2]").unwrap();
    assert_eq!(b.outputs()[0].shape, Shape::Vector(Some(5)));
    assert_eq!(b.inputs()[1].shape, Shape::Vector(Some(2)));
    let b = build("demux", "sizes = [3, 2]").unwrap();
    assert_eq!(b.inputs()[0].shape, Shape::Vector(Some(5)));
    assert_eq!(b.outputs()[1].shape, Shape::Vector(Some(2)));
}

#[test]
fn mux_and_demux_keep_the_order_of_three_parts() {
    let mut h = harness("mux", "sizes = [1, 2, 1]", 0.1, 1);
    let y = run(&mut h, &[vec![vec![1.0], vec![2.0, 3.0], vec![4.0]]]);
    assert_eq!(y[0], [1.0, 2.0, 3.0, 4.0]);
    let mut h = harness("demux", "sizes = [2, 1, 2]", 0.1, 1);
    let x = vec![vec![vec![1.0, 2.0, 3.0, 4.0, 5.0]]];
    assert_eq!(common::run_port(&mut h, &x, 0)[0], [1.0, 2.0]);
    assert_eq!(common::run_port(&mut h, &x, 1)[0], [3.0]);
    assert_eq!(common::run_port(&mut h, &x, 2)[0], [4.0, 5.0]);
}

#[test]
fn mix_seed_is_fnv1a_of_the_name_then_splitmix64() {
    use servoflow_core::seed::mix_seed;
    // Published vectors: FNV-1a-64("") = cbf29ce484222325, FNV-1a-64("a") = af63dc4c8601ec8c,
    // FNV-1a-64("foobar") = 85944171f73967e8; SplitMix64's first output from state 0 is
    // e220a8397b1dcdaf. So a seed equal to the name's hash gives that output.
    for (name, h) in [
        ("", 0xcbf29ce484222325u64),
        ("a", 0xaf63dc4c8601ec8c),
        ("foobar", 0x85944171f73967e8),
    ] {
        assert_eq!(mix_seed(h, name), 0xe220a8397b1dcdaf, "{name}");
    }
    // SplitMix64 from state 0x9e3779b97f4a7c15 (its second output from 0): 6e789e6aa1b965f4.
    assert_eq!(
        mix_seed(0x9e3779b97f4a7c15 ^ 0xaf63dc4c8601ec8c, "a"),
        0x6e789e6aa1b965f4
    );
    assert_ne!(mix_seed(1, "ab"), mix_seed(1, "ba"));
}
