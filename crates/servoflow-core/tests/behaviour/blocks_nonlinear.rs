//! The nonlinear elements (`saturation`, `dead_zone`, `rate_limiter`, `quantizer`, `relay`,
//! `switch`, `lookup_table`) at their boundaries: values exactly at a threshold or limit, scalar
//! parameters broadcast to a wired vector, per-element parameters, NaN inputs, the events they
//! raise, and the parameter errors with their messages.

use crate::common;

use common::{build, build_err, event, harness, pipeline, ran, run, run_scalar, run_vec};

#[test]
fn saturation_broadcasts_scalar_limits_and_counts_saturated_ticks() {
    let y = run_vec(
        "saturation",
        "lower = -1\nupper = 2",
        0.1,
        &[vec![-3.0, 0.5, 5.0]],
    );
    assert_eq!(y, [[-1.0, 0.5, 2.0]]);
    let y = run_vec(
        "saturation",
        "lower = [-1, 0]\nupper = [1, 3]",
        0.1,
        &[vec![-3.0, 4.0]],
    );
    assert_eq!(y, [[-1.0, 3.0]]);
    assert!(run_vec("saturation", "", 0.1, &[vec![f64::NAN]])[0][0].is_nan());
    // Limited on the ticks where the step is at 3 (4 of 6); a value exactly at the limit is not.
    let s = ran(&pipeline(
        0.25,
        1.5,
        "[blocks.e]\ntype = \"step\"\ntime = 0.5\nbefore = 0\nafter = 3\n\
         [blocks.one]\ntype = \"constant\"\nvalue = 1.0\n\
         [blocks.s]\ntype = \"saturation\"\n\
         [blocks.t]\ntype = \"saturation\"\n\
         [[wire]]\nfrom = \"e.out\"\nto = \"s.in\"\n\
         [[wire]]\nfrom = \"one.out\"\nto = \"t.in\"\n",
    ));
    assert_eq!(common::column(&s, "s.out"), [0.0, 0.0, 1.0, 1.0, 1.0, 1.0]);
    assert_eq!(event(&s, "s.saturated"), 4);
    assert_eq!(event(&s, "t.saturated"), 0);
}

#[test]
fn limit_errors_name_the_element_only_for_vectors() {
    for ty in ["saturation", "dead_zone"] {
        let e = build_err(ty, "lower = 2\nupper = 1");
        assert_eq!(
            e, "upper: lower = 2 > upper = 1: the lower bound must not exceed the upper one",
            "{ty}"
        );
        let e = build_err(ty, "lower = [0, 3]\nupper = 2");
        assert!(
            e.starts_with("upper: lower[1] = 3 > upper[1] = 2"),
            "{ty}: {e}"
        );
        let e = build_err(ty, "lower = [0, 1]\nupper = [1, 2, 3]");
        assert!(
            e.starts_with("lower: has 2 elements but another parameter has 3"),
            "{ty}: {e}"
        );
        // Equal limits are allowed.
        assert!(build(ty, "lower = 1\nupper = 1").is_ok(), "{ty}");
    }
    let y = run_vec(
        "saturation",
        "lower = 1\nupper = 1",
        0.1,
        &[vec![-3.0, 5.0]],
    );
    assert_eq!(y, [[1.0, 1.0]]);
}

#[test]
fn dead_zone_is_zero_inside_and_shifted_outside_per_element() {
    let y = run_vec(
        "dead_zone",
        "lower = -1\nupper = 2",
        0.1,
        &[vec![-3.0, 0.0, 5.0]],
    );
    assert_eq!(y, [[-2.0, 0.0, 3.0]]);
    let y = run_vec(
        "dead_zone",
        "lower = [-1, 0, 1]\nupper = [1, 2, 3]",
        0.1,
        &[vec![2.0, -1.0, 2.0]],
    );
    assert_eq!(y, [[1.0, -1.0, 0.0]]);
    // At the edges the output is continuous: 0.
    assert_eq!(
        run_vec("dead_zone", "", 0.1, &[vec![-0.5, 0.5, 0.75, -2.5]]),
        [[0.0, 0.0, 0.25, -2.0]]
    );
    assert!(run_vec("dead_zone", "", 0.1, &[vec![f64::NAN]])[0][0].is_nan());
}

#[test]
fn rate_limiter_limits_each_direction_with_its_own_rate() {
    // dt = 0.25: at most +0.5 and −0.25 per tick.
    let mut h = harness("rate_limiter", "rising = 2\nfalling = -1", 0.25, 1);
    assert_eq!(
        run_scalar(&mut h, &[0.0, 4.0, 4.0, -4.0, -4.0, 0.4, 0.6]),
        [0.0, 0.5, 1.0, 0.75, 0.5, 0.4, 0.6]
    );
    // Per element, each from its own first input.
    let y = run_vec(
        "rate_limiter",
        "rising = 2\nfalling = -1",
        0.25,
        &[vec![1.0, -1.0], vec![3.0, -3.0]],
    );
    assert_eq!(y, [[1.0, -1.0], [1.5, -1.25]]);
    // A NaN sample is passed on but not kept: the limiter continues from the last finite output.
    let mut h = harness("rate_limiter", "", 0.25, 1);
    let y = run_scalar(&mut h, &[1.0, f64::NAN, 3.0]);
    assert!(y[0] == 1.0 && y[1].is_nan() && y[2] == 1.25, "{y:?}");
    let s = ran(&pipeline(
        0.25,
        1.5,
        "[blocks.e]\ntype = \"step\"\ntime = 0.5\nbefore = 0\nafter = 3\n\
         [blocks.r]\ntype = \"rate_limiter\"\nrising = 4\n\
         [[wire]]\nfrom = \"e.out\"\nto = \"r.in\"\n",
    ));
    // 0, 0, then +1 a tick: 1, 2, 3 (reached without limiting on the last), 3.
    assert_eq!(common::column(&s, "r.out"), [0.0, 0.0, 1.0, 2.0, 3.0, 3.0]);
    assert_eq!(event(&s, "r.limited"), 2);
}

#[test]
fn quantizer_rounds_halves_away_from_zero() {
    assert_eq!(
        run_vec(
            "quantizer",
            "interval = 0.5",
            0.1,
            &[vec![0.25, -0.25, 0.75, 0.2]]
        ),
        [[0.5, -0.5, 1.0, 0.0]]
    );
    assert_eq!(
        run_vec(
            "quantizer",
            "interval = 2",
            0.1,
            &[vec![3.0, 2.9, -5.0, 0.9]]
        ),
        [[4.0, 2.0, -6.0, 0.0]]
    );
}

#[test]
fn relay_switches_at_its_thresholds_inclusive() {
    let p = "on_value = 5\noff_value = -2";
    let mut h = harness("relay", p, 0.1, 1);
    // Starts off; on at exactly 0.5; stays on down to −0.5 exclusive; off at exactly −0.5.
    assert_eq!(
        run_scalar(&mut h, &[0.25, 0.5, 0.25, -0.25, -0.5, 0.25]),
        [-2.0, 5.0, 5.0, 5.0, -2.0, -2.0]
    );
    // One state per element.
    let y = run_vec("relay", "", 0.1, &[vec![1.0, -1.0], vec![0.0, 0.0]]);
    assert_eq!(y, [[1.0, 0.0], [1.0, 0.0]]);
    assert!(build("relay", "on_threshold = 0\noff_threshold = 0").is_ok());
    let e = build_err("relay", "on_threshold = 0\noff_threshold = 0.5");
    assert!(
        e.starts_with("off_threshold: off_threshold = 0.5 > on_threshold = 0"),
        "{e}"
    );
}

#[test]
fn relay_thresholds_set_where_it_switches_on_and_off() {
    // on at x ≥ 2, off at x ≤ 1, else unchanged (starts off): by hand from the doc comment. With
    // the default thresholds (0.5, −0.5) the first 1.5 would switch it on and 1.0 would not switch
    // it off.
    let p = "on_threshold = 2\noff_threshold = 1\non_value = 3\noff_value = -1";
    let mut h = harness("relay", p, 0.1, 1);
    assert_eq!(
        run_scalar(&mut h, &[1.5, 2.0, 1.5, 1.0, 1.5, 1.999, 2.5, 0.5]),
        [-1.0, 3.0, 3.0, -1.0, -1.0, -1.0, 3.0, -1.0]
    );
    // Negative thresholds: on at x ≥ −1, off at x ≤ −3.
    let p = "on_threshold = -1\noff_threshold = -3";
    let mut h = harness("relay", p, 0.1, 1);
    assert_eq!(
        run_scalar(&mut h, &[-2.0, -1.0, -2.9, -3.0, -1.5]),
        [0.0, 1.0, 1.0, 0.0, 0.0]
    );
}

#[test]
fn switch_passes_a_from_the_threshold_on() {
    let mut h = harness("switch", "threshold = 2", 0.1, 2);
    let (a, b) = (vec![1.0, 2.0], vec![3.0, 4.0]);
    let y = run(
        &mut h,
        &[
            vec![a.clone(), vec![2.0], b.clone()],
            vec![a.clone(), vec![1.5], b.clone()],
            vec![a.clone(), vec![7.0], b.clone()],
        ],
    );
    assert_eq!(y, [a.clone(), b, a]);
}

#[test]
fn lookup_table_interpolates_non_uniform_segments_and_extrapolates_both_ends() {
    let p = "x = [1, 2, 4]\ny = [3, 5, 1]";
    let u = vec![0.0, 1.0, 1.5, 2.0, 3.0, 3.5, 4.0, 6.0];
    assert_eq!(
        run_vec("lookup_table", p, 0.1, std::slice::from_ref(&u)),
        [[3.0, 3.0, 4.0, 5.0, 3.0, 2.0, 1.0, 1.0]]
    );
    assert_eq!(
        run_vec(
            "lookup_table",
            &format!("{p}\nextrapolation = \"linear\""),
            0.1,
            &[u]
        ),
        [[1.0, 3.0, 4.0, 5.0, 3.0, 2.0, 1.0, -3.0]]
    );
    for ex in ["clamp", "linear"] {
        let y = run_vec(
            "lookup_table",
            &format!("{p}\nextrapolation = \"{ex}\""),
            0.1,
            &[vec![f64::NAN]],
        );
        assert!(y[0][0].is_nan(), "{ex}");
    }
}

#[test]
fn lookup_table_errors_say_what_is_wrong_with_the_table() {
    assert!(build("lookup_table", "x = [0, 1]\ny = [2, 3]").is_ok());
    assert_eq!(
        build_err("lookup_table", "x = [0]\ny = [1]"),
        "x: needs at least 2 breakpoints"
    );
    assert_eq!(
        build_err("lookup_table", "x = [0, 2, 1]\ny = [0, 1, 2]"),
        "x: breakpoints must be strictly increasing: x[2] = 1 ≤ x[1] = 2"
    );
    assert!(build_err("lookup_table", "x = [0, 1, 1]\ny = [0, 1, 2]")
        .starts_with("x: breakpoints must be strictly increasing: x[2] = 1 ≤ x[1] = 1"));
    // NaN is not greater than anything: refused as well.
    assert_eq!(
        build_err("lookup_table", "x = [0, nan]\ny = [0, 1]"),
        "x: breakpoints must be strictly increasing: x[1] = NaN ≤ x[0] = 0"
    );
    assert_eq!(
        build_err("lookup_table", "x = [0, 1]\ny = [0, 1, 2]"),
        "y: has 3 values but x has 2 breakpoints"
    );
}
