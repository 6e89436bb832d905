//! The linear-dynamics blocks (`integrator`, `derivative`, `low_pass_filter`, `transport_delay`,
//! `pid`, `state_space`, `transfer_function`) against sequences computed by hand from the
//! equations in their doc comments (docs/standard-library.md); the events they raise are read
//! from a running pipeline. All numbers are binary fractions, so the comparisons are exact.

use crate::common;

use common::{build, build_err, close, event, harness, pipeline, ran, run, run_scalar, run_vec};
use servoflow_core::std_blocks::linear::transport_delay::ticks;
use servoflow_core::testkit::Harness;

#[test]
fn euler_integrator_clamps_its_initial_state_and_counts_limited_ticks() {
    let mut h = harness("integrator", "initial = 5\nupper = 1", 0.25, 1);
    assert_eq!(run_scalar(&mut h, &[-1.0, 0.0]), [1.0, 0.75]);
    let mut h = harness("integrator", "initial = -5\nlower = -1\nupper = 1", 0.25, 1);
    assert_eq!(run_scalar(&mut h, &[0.0]), [-1.0]);
    // c = 1 into an integrator limited at 0.6: 0, 0.25, 0.5, then clamped from the update of
    // tick 2 on, so `limited` is raised on ticks 2..7: 6 of the 8.
    let s = ran(&pipeline(
        0.25,
        2.0,
        "[blocks.c]\ntype = \"constant\"\nvalue = 1.0\n\
         [blocks.i]\ntype = \"integrator\"\nupper = 0.6\n\
         [[wire]]\nfrom = \"c.out\"\nto = \"i.in\"\n",
    ));
    assert_eq!(
        common::column(&s, "i.out"),
        [0.0, 0.25, 0.5, 0.6, 0.6, 0.6, 0.6, 0.6]
    );
    assert_eq!(event(&s, "i.limited"), 6);
}

#[test]
fn trapezoidal_integrator_starts_from_its_initial_value_whatever_the_first_input() {
    // out_0 = initial, out_1 = out_0 + dt/2·(in_1 + in_0), …
    let mut h = harness(
        "integrator",
        "method = \"trapezoidal\"\ninitial = 1",
        0.5,
        1,
    );
    assert_eq!(run_scalar(&mut h, &[4.0, 2.0, -2.0]), [1.0, 2.5, 2.5]);
    // Limited: out_k = sat(out_{k−1} + dt/2·(in_k + in_{k−1})), the state is the clamped output.
    let mut h = harness(
        "integrator",
        "method = \"trapezoidal\"\nupper = 1.25",
        1.0,
        1,
    );
    assert_eq!(
        run_scalar(&mut h, &[1.0, 1.0, 1.0, 1.0, -1.0, -1.0]),
        [0.0, 1.0, 1.25, 1.25, 1.25, 0.25]
    );
    // An initial value beyond the limit is clamped at the first output: one limited tick only.
    let s = ran(&pipeline(
        0.5,
        2.0,
        "[blocks.c]\ntype = \"constant\"\nvalue = 0.0\n\
         [blocks.i]\ntype = \"integrator\"\nmethod = \"trapezoidal\"\ninitial = 5\nupper = 1\n\
         [[wire]]\nfrom = \"c.out\"\nto = \"i.in\"\n",
    ));
    assert_eq!(common::column(&s, "i.out"), [1.0; 4]);
    assert_eq!(event(&s, "i.limited"), 1);
}

#[test]
fn integrator_is_element_wise_and_equal_limits_are_allowed() {
    let mut h = harness("integrator", "initial = [1, -1]", 0.5, 1);
    let y = run(&mut h, &[vec![vec![2.0, 4.0]], vec![vec![0.0, 0.0]]]);
    assert_eq!(y, [[1.0, -1.0], [2.0, 1.0]]);
    let mut h = harness("integrator", "lower = 2\nupper = 2", 0.5, 1);
    assert_eq!(run_scalar(&mut h, &[1.0, -1.0]), [2.0, 2.0]);
    let e = build_err("integrator", "lower = 2\nupper = 1");
    assert!(e.starts_with("upper: lower = 2 > upper = 1"), "{e}");
}

#[test]
fn a_nan_input_does_not_count_as_limited() {
    // 0/0 = NaN into integrators and a PID with limits: the outputs go NaN (nonfinite_output is
    // counted), but no limit was hit.
    let s = ran(&pipeline(
        0.5,
        1.5,
        "[blocks.z]\ntype = \"constant\"\nvalue = 0.0\n\
         [blocks.q]\ntype = \"divide\"\n\
         [blocks.i]\ntype = \"integrator\"\nupper = 1\n\
         [blocks.t]\ntype = \"integrator\"\nmethod = \"trapezoidal\"\nupper = 1\n\
         [blocks.p]\ntype = \"pid\"\nupper = 1\n\
         [blocks.r]\ntype = \"rate_limiter\"\n\
         [blocks.s]\ntype = \"saturation\"\n\
         [[wire]]\nfrom = \"z.out\"\nto = \"q.a\"\n\
         [[wire]]\nfrom = \"z.out\"\nto = \"q.b\"\n\
         [[wire]]\nfrom = \"q.out\"\nto = \"i.in\"\n\
         [[wire]]\nfrom = \"q.out\"\nto = \"t.in\"\n\
         [[wire]]\nfrom = \"q.out\"\nto = \"p.in\"\n\
         [[wire]]\nfrom = \"q.out\"\nto = \"r.in\"\n\
         [[wire]]\nfrom = \"q.out\"\nto = \"s.in\"\n",
    ));
    for e in [
        "i.limited",
        "t.limited",
        "p.saturated",
        "r.limited",
        "s.saturated",
    ] {
        assert_eq!(event(&s, e), 0, "{e}");
    }
    assert_eq!(event(&s, "q.nonfinite_output"), 3);
    assert_eq!(event(&s, "p.nonfinite_output"), 3);
}

#[test]
fn derivative_is_element_wise_with_its_own_history() {
    // τ = 0.5, dt = 0.5: y_k = (0.5·y_{k−1} + x_k − x_{k−1})/1.
    let y = run_vec(
        "derivative",
        "tau = 0.5",
        0.5,
        &[
            vec![3.0, -1.0],
            vec![5.0, -1.0],
            vec![5.0, 1.0],
            vec![4.0, 1.0],
        ],
    );
    assert_eq!(y, [[0.0, 0.0], [2.0, 0.0], [1.0, 2.0], [-0.5, 1.0]]);
}

#[test]
fn low_pass_filters_keep_one_state_per_element() {
    // zoh, a = e^(−dt/τ): y_{k+1} = a·y_k + (1 − a)·x_k from y_0 = initial.
    let a: f64 = (-0.5f64).exp();
    let y = run_vec(
        "low_pass_filter",
        "time_constant = 0.2\ninitial = [1, -2]",
        0.1,
        &[vec![3.0, 0.0], vec![3.0, 0.0], vec![3.0, 0.0]],
    );
    close(&y[0], &[1.0, -2.0], 0.0, "y0");
    close(&y[1], &[a + 3.0 * (1.0 - a), -2.0 * a], 1e-15, "y1");
    close(
        &y[2],
        &[a * (a + 3.0 * (1.0 - a)) + 3.0 * (1.0 - a), -2.0 * a * a],
        1e-15,
        "y2",
    );
    // backward Euler, w = dt/(τ + dt) = 0.25: y_k = y_{k−1} + w·(x_k − y_{k−1}).
    let y = run_vec(
        "low_pass_filter",
        "time_constant = 0.3\nmethod = \"backward_euler\"\ninitial = [2, 0]",
        0.1,
        &[vec![6.0, -4.0], vec![6.0, -4.0]],
    );
    assert_eq!(y, [[3.0, -1.0], [3.75, -1.75]]);
}

#[test]
fn transport_delay_ticks_accept_whole_ticks_only() {
    assert_eq!(ticks(0.01, 0.01), Ok(1));
    assert_eq!(ticks(1e6, 1.0), Ok(1_000_000));
    let e = ticks(1e6 + 1.0, 1.0).unwrap_err();
    assert!(
        e.contains("1000001 ticks, more than the 1000000 a block may hold"),
        "{e}"
    );
    // Below half a tick but positive: refused, not rounded to zero.
    assert!(ticks(1e-12, 0.01).is_err());
    let e = ticks(0.015, 0.01).unwrap_err();
    assert!(
        e.contains("use a multiple of dt such as 0.01 or 0.02"),
        "{e}"
    );
    let e = ticks(0.004, 0.01).unwrap_err();
    assert!(e.contains("such as 0 or 0.01"), "{e}");
    let e = ticks(0.35, 0.1).unwrap_err();
    assert!(e.contains("such as 0.30000000000000004 or 0.4"), "{e}");
}

#[test]
fn transport_delay_is_refused_at_load_at_its_delay_line() {
    let d = common::load_err(&pipeline(
        0.01,
        0.1,
        "[blocks.c]\ntype = \"constant\"\n[blocks.d]\ntype = \"transport_delay\"\ndelay = 0.015\n\
         [[wire]]\nfrom = \"c.out\"\nto = \"d.in\"\n",
    ));
    assert_eq!(d.0[0].line, 8, "{d}");
    assert!(
        d.0[0].message.contains("not a whole number of ticks"),
        "{d}"
    );
}

#[test]
fn transport_delay_delays_vectors_and_bounds_its_memory() {
    let mut h = harness("transport_delay", "delay = 0.2\ninitial = [9, 8]", 0.1, 1);
    let xs: Vec<Vec<Vec<f64>>> = (1..=5).map(|k| vec![vec![k as f64, -(k as f64)]]).collect();
    assert_eq!(
        run(&mut h, &xs),
        [
            [9.0, 8.0],
            [9.0, 8.0],
            [1.0, -1.0],
            [2.0, -2.0],
            [3.0, -3.0]
        ]
    );
    assert!(build("transport_delay", "delay = 0.2")
        .unwrap()
        .has_update());
    assert!(!build("transport_delay", "").unwrap().has_update());
    // 10⁶ ticks × 4 elements is the most a delay may hold; × 5 is refused.
    let big = |n: usize| {
        let init = vec!["0"; n].join(", ");
        let b = build(
            "transport_delay",
            &format!("delay = 1e6\ninitial = [{init}]"),
        )
        .unwrap();
        Harness::with_len(b, 1.0, 7, 1).map(|_| ())
    };
    assert_eq!(big(4), Ok(()));
    let e = big(5).unwrap_err();
    assert!(
        e.contains("1000000 ticks of a 5-element signal is more than the 4000000 samples"),
        "{e}"
    );
}

#[test]
fn pid_combines_its_three_terms_with_a_filtered_derivative() {
    // kp = 2, ki = 4, kd = 0.5, τ = dt = 0.25; e = 1, 3, 3, 0:
    // D: 0, (0 + 0.5·2)/0.5 = 2, (0.25·2 + 0)/0.5 = 1, (0.25·1 − 1.5)/0.5 = −2.5;
    // I: 0, 1, 4, 7; u = 2e + I + D = 2, 9, 11, 4.5.
    let mut h = harness("pid", "kp = 2\nki = 4\nkd = 0.5\ntau = 0.25", 0.25, 1);
    assert_eq!(
        run_scalar(&mut h, &[1.0, 3.0, 3.0, 0.0]),
        [2.0, 9.0, 11.0, 4.5]
    );
    // One controller per element, from `initial`.
    let mut h = harness("pid", "kp = 1\nki = 2\ninitial = 0.5", 0.5, 2);
    let y = run(&mut h, &[vec![vec![1.0, -2.0]], vec![vec![0.0, 0.0]]]);
    assert_eq!(y, [[1.5, -1.5], [1.5, -1.5]]);
    assert!(build("pid", "kp = 0\nkd = 1").unwrap().feedthrough(0, 0));
    assert!(!build("pid", "kp = 0\nki = 3").unwrap().feedthrough(0, 0));
    let e = build_err("pid", "lower = 1\nupper = 0");
    assert!(e.starts_with("upper: lower = 1 > upper = 0"), "{e}");
}

fn pid_run(params: &str, e: &[f64]) -> Vec<f64> {
    let mut h = harness("pid", params, 0.25, 1);
    run_scalar(&mut h, e)
}

#[test]
fn clamping_holds_the_integral_only_while_the_error_drives_it_out() {
    // kp = 0, ki = 1, dt = 0.25, limits ±1: I = 0, .25, .5, .75, 1 (u = v), 1.25 (u ≠ v, held),
    // then e = −1 drives it back in: 1.0, 0.75, 0.5.
    let mut e = vec![1.0; 6];
    e.extend([-1.0; 4]);
    let p = "kp = 0\nki = 1\nupper = 1\nlower = -1";
    assert_eq!(
        pid_run(p, &e),
        [0.0, 0.25, 0.5, 0.75, 1.0, 1.0, 1.0, 1.0, 0.75, 0.5]
    );
    // Below a positive lower limit: the negative error is held, the positive one integrates.
    let p = "kp = 0\nki = 1\nlower = 0.5\nupper = 2";
    assert_eq!(
        pid_run(p, &[-1.0, -1.0, 1.0, 1.0, 1.0, 1.0]),
        [0.5, 0.5, 0.5, 0.5, 0.5, 0.75]
    );
}

#[test]
fn back_calculation_bleeds_the_integral_by_kb_times_the_cut() {
    // I_{k+1} = I_k + dt·(ki·e_k + kb·(u_k − v_k)), kb = 2: I = … 1, 1.25, 1.375, then with
    // e = −1: 1.375 − .25 − .1875 = .9375, .6875, .4375.
    let mut e = vec![1.0; 6];
    e.extend([-1.0; 4]);
    let p = "kp = 0\nki = 1\nupper = 1\nanti_windup = \"back_calculation\"\nkb = 2";
    assert_eq!(
        pid_run(p, &e),
        [0.0, 0.25, 0.5, 0.75, 1.0, 1.0, 1.0, 0.9375, 0.6875, 0.4375]
    );
    // Without anti-windup: I reaches 1.5 and comes down by .25 a tick.
    let p = "kp = 0\nki = 1\nupper = 1\nanti_windup = \"none\"";
    assert_eq!(
        pid_run(p, &e),
        [0.0, 0.25, 0.5, 0.75, 1.0, 1.0, 1.0, 1.0, 1.0, 0.75]
    );
}

#[test]
fn pid_counts_its_saturated_ticks() {
    // The clamping sequence above: u ≠ v on ticks 5 and 6 only.
    let s = ran(&pipeline(
        0.25,
        2.5,
        "[blocks.e]\ntype = \"step\"\ntime = 1.5\nbefore = 1\nafter = -1\n\
         [blocks.p]\ntype = \"pid\"\nkp = 0\nki = 1\nupper = 1\nlower = -1\n\
         [[wire]]\nfrom = \"e.out\"\nto = \"p.in\"\n",
    ));
    assert_eq!(
        common::column(&s, "p.out"),
        [0.0, 0.25, 0.5, 0.75, 1.0, 1.0, 1.0, 1.0, 0.75, 0.5]
    );
    assert_eq!(event(&s, "p.saturated"), 2);
}

#[test]
fn state_space_applies_all_four_matrices() {
    // x_0 = [1, 2], u = [1, 2], [0, −1], [3, 0]; by hand:
    // y_0 = [1 + 1, −1 + 0.25] = [2, −0.75], x_1 = [0.5 + 0.5 + 1, 2 + 0.5 + 4] = [2, 6.5];
    // y_1 = [2 − 0.5, 2 − 6.5] = [1.5, −4.5], x_2 = [1 + 1.625, 6.5 − 2] = [2.625, 4.5];
    // y_2 = [2.625, −1.875 + 0.75] = [2.625, −1.125].
    let p = "a = [[0.5, 0.25], [0, 1]]\nb = [[1, 0], [0.5, 2]]\nc = [[1, 0], [1, -1]]\n\
             d = [[0, 0.5], [0.25, 0]]\ninitial = [1, 2]";
    let mut h = harness("state_space", p, 0.1, 1);
    let us = [
        vec![vec![1.0, 2.0]],
        vec![vec![0.0, -1.0]],
        vec![vec![3.0, 0.0]],
    ];
    assert_eq!(
        run(&mut h, &us),
        [[2.0, -0.75], [1.5, -4.5], [2.625, -1.125]]
    );
    assert!(h.block.feedthrough(0, 0));
}

#[test]
fn state_space_dimensions_are_checked_at_the_matrix_at_fault() {
    for (p, want) in [
        ("a = []", "a: needs at least one state"),
        ("a = [[1, 0], [0]]", "a: row 1 has 1 columns, expected 2"),
        ("b = [[]]", "b: needs 1 to 1024 columns"),
        ("a = [[1, 0], [0, 1]]", "b: has 1 rows, expected 2"),
        ("c = []", "c: needs at least one row"),
        ("d = [[1], [2]]", "d: has 2 rows, expected 1"),
        ("d = [[1, 2]]", "d: row 0 has 2 columns, expected 1"),
        (
            "initial = [1, 2, 3]",
            "initial: has 3 elements, expected 1 (one per state)",
        ),
    ] {
        let e = build_err("state_space", p);
        assert!(e.starts_with(want), "{p}: {e}");
    }
    let row = |n: usize| vec!["1"; n].join(", ");
    let b = build("state_space", &format!("b = [[{}]]", row(1024))).unwrap();
    assert_eq!(
        b.inputs()[0].shape,
        servoflow_core::Shape::Vector(Some(1024))
    );
    let e = build_err("state_space", &format!("b = [[{}]]", row(1025)));
    assert!(e.starts_with("b: needs 1 to 1024 columns"), "{e}");
}

#[test]
fn transfer_function_filters_each_element_on_its_own() {
    let p = "num = [0.5, 0.25, 0.125]\nden = [2, -1, 0.5]";
    let xs: Vec<Vec<f64>> = (0..12)
        .map(|k| vec![k as f64, (k % 3) as f64 - 1.0, 4.0 - k as f64])
        .collect();
    let y = run_vec("transfer_function", p, 0.1, &xs);
    for e in 0..3 {
        let mut h = harness("transfer_function", p, 0.1, 1);
        let xe: Vec<f64> = xs.iter().map(|x| x[e]).collect();
        let ye: Vec<f64> = y.iter().map(|v| v[e]).collect();
        assert_eq!(ye, run_scalar(&mut h, &xe), "element {e}");
    }
    // By hand for element 0 (x = 0, 1, 2): b = [.25, .125, .0625], a = [1, −.5, .25]:
    // y_0 = 0, y_1 = .25, y_2 = .5 + .125 + .5·.25 = .75.
    assert_eq!(
        y[..3].iter().map(|v| v[0]).collect::<Vec<_>>(),
        [0.0, 0.25, 0.75]
    );
    // A static gain has no state to update.
    let g = build("transfer_function", "num = [3]\nden = [1.5]").unwrap();
    assert!(!g.has_update() && g.feedthrough(0, 0));
    assert_eq!(
        run_vec(
            "transfer_function",
            "num = [3]\nden = [1.5]",
            0.1,
            &[vec![1.0, -2.0]]
        ),
        [[2.0, -4.0]]
    );
    assert!(build("transfer_function", "").unwrap().has_update());
    let e = build_err("transfer_function", "den = []");
    assert!(e.starts_with("den: needs at least one coefficient"), "{e}");
}
