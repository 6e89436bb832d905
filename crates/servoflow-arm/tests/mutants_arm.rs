//! Tests written for the survivors of a cargo-mutants sample of servoflow-arm (docs/mutation-testing.md):
//! the default rest configuration, the wrap of IK angles into (−π, π], which
//! DH tables the closed-form IK accepts, a non-zero twist on the last row, the strict threshold of
//! the joint-space pseudo-inverse, the frozen-joint test of the `stop` policy, and the URDF
//! end-effector default, the step clamp of the numeric IK.

mod common;

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{DMatrix, DVector, Isometry3, Matrix6};
use servoflow_arm::{
    Arm, DhRow, IkMethod, JointIbvs, JointLimits, JointStepper, Joints, LimitPolicy, UrdfOptions,
};

fn row(a: f64, d: f64, alpha_deg: f64, offset_deg: f64) -> DhRow {
    DhRow {
        a,
        d,
        alpha: alpha_deg.to_radians(),
        theta_offset: offset_deg.to_radians(),
    }
}

/// The Viper 850 table of robots/viper850.toml, written again here.
fn viper_rows() -> [DhRow; 6] {
    [
        row(0.075, 0.335, -90.0, 0.0),
        row(0.365, 0.0, 0.0, 0.0),
        row(0.090, 0.0, -90.0, -180.0),
        row(0.0, 0.405, 90.0, 0.0),
        row(0.0, 0.0, -90.0, 0.0),
        row(0.0, 0.0, 0.0, -180.0),
    ]
}

fn flange() -> DhRow {
    row(0.0, 0.1816, 0.0, 0.0)
}

fn open_limits() -> JointLimits {
    JointLimits {
        min: Joints::repeat(-PI),
        max: Joints::repeat(PI),
    }
}

fn arm(rows: &[DhRow; 6], limits: JointLimits) -> Arm {
    Arm::from_dh(
        "test",
        rows,
        flange(),
        Isometry3::identity(),
        limits,
        Joints::repeat(1.0),
    )
    .expect("a valid table")
}

/// Largest entry of the difference of two homogeneous matrices.
fn pose_gap(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    (a.to_homogeneous() - b.to_homogeneous()).abs().max()
}

#[test]
fn default_rest_is_the_middle_of_a_range_without_zero() {
    let mut limits = open_limits();
    limits.min[0] = 0.5;
    limits.max[0] = 1.5;
    limits.min[1] = -2.0;
    limits.max[1] = -1.0;
    let a = arm(&viper_rows(), limits);
    assert_eq!(a.rest[0], 1.0, "0.5 (lo + hi) of [0.5, 1.5]");
    assert_eq!(a.rest[1], -1.5, "0.5 (lo + hi) of [-2, -1]");
    assert_eq!(a.rest[2], 0.0, "a range holding 0 rests at 0");
}

/// Every IK solution lies in (−π, π], and the configuration the pose came from is among them.
fn assert_ik_recovers(a: &Arm, q: &Joints, method: IkMethod) {
    let target = a.fme(q);
    let (all, m) = a.ik_flange_all(&target);
    assert_eq!(m, method);
    assert!(!all.is_empty());
    for s in &all {
        assert!(
            s.iter().all(|x| *x > -PI && *x <= PI),
            "a solution outside (-π, π]: {s:?}"
        );
        assert!(
            pose_gap(&a.fme(s), &target) < 1e-9,
            "a solution that misses the pose: {s:?}"
        );
    }
    let found = all
        .iter()
        .any(|s| s.iter().zip(q.iter()).all(|(x, y)| (x - y).abs() < 1e-7));
    assert!(found, "{q:?} not among {all:?}");
}

#[test]
fn ik_angles_are_wrapped_up_from_below_minus_pi() {
    // θ₆ = q₆ + π: for q₆ = 2.5 the closed form's atan2 gives θ₆ − 2π, so q₆ comes out as
    // 2.5 − 2π < −π and only the `+= 2π` of the wrap brings it back.
    let mut rows = viper_rows();
    rows[5].theta_offset = PI;
    let a = arm(&rows, open_limits());
    let q = Joints::from_column_slice(&[0.3, -0.9, 0.6, 0.4, 0.8, 2.5]);
    assert_ik_recovers(&a, &q, IkMethod::Analytic);
}

#[test]
fn a_twist_on_the_last_row_keeps_the_closed_form_exact() {
    // α₆ is not part of the spherical-wrist pattern: the closed form removes Rx(α₆) from R06.
    let mut rows = viper_rows();
    rows[5].alpha = 0.7;
    let a = arm(&rows, open_limits());
    let q = Joints::from_column_slice(&[0.3, -0.9, 0.6, 0.4, 0.8, 0.2]);
    assert_ik_recovers(&a, &q, IkMethod::Analytic);
    // With d₆ ≠ 0 too: the wrist centre is p₆ − d₆ z₅, z₅ = R06 Rx(α₆)ᵀ ẑ.
    rows[5].d = 0.05;
    let a = arm(&rows, open_limits());
    assert_ik_recovers(&a, &q, IkMethod::Analytic);
}

#[test]
fn a_table_off_the_wrist_pattern_is_solved_numerically() {
    // Only the first twist differs from the pattern: every d and a condition still holds.
    let mut rows = viper_rows();
    rows[0].alpha = (-80.0f64).to_radians();
    let a = arm(&rows, open_limits());
    let q = Joints::from_column_slice(&[0.3, -0.9, 0.6, 0.4, 0.8, 0.2]);
    let (_, m) = a.ik_flange_all(&a.fme(&q));
    assert_eq!(m, IkMethod::Numeric);
    let mut rows = viper_rows();
    rows[3].alpha = FRAC_PI_2 * 0.9;
    let (_, m) = arm(&rows, open_limits()).ik_flange_all(&a.fme(&q));
    assert_eq!(m, IkMethod::Numeric);
}

#[test]
fn the_pseudo_inverse_keeps_only_singular_values_strictly_above_the_threshold() {
    let l = DMatrix::from_fn(2, 6, |i, j| if i == j { 1.0 } else { 0.1 * (i + j) as f64 });
    let ke = DVector::from_vec(vec![0.01, -0.02]);
    let mut ibvs = JointIbvs::new(2);
    let (_, rank) = ibvs.rate(&l, &Matrix6::identity(), &ke);
    assert_eq!(rank, 2);
    // At a threshold of 1 the cut is the largest eigenvalue itself, which is not above it.
    ibvs.rel_threshold = 1.0;
    let (qd, rank) = ibvs.rate(&l, &Matrix6::identity(), &ke);
    assert_eq!(rank, 0);
    assert_eq!(qd, Joints::zeros());
}

#[test]
fn a_frozen_joint_leaves_its_limit_when_one_step_back_stays_inside() {
    // Range 0.05 rad; frozen at the upper limit, a rate of −0.1 rad/s for dt = 0.01 s moves the
    // joint 0.001 back: inside the range, so the robot is free again.
    let mut limits = open_limits();
    limits.min[0] = 0.95;
    limits.max[0] = 1.0;
    let mut s = JointStepper::new(limits, Joints::repeat(10.0), LimitPolicy::Stop);
    let mut q = Joints::zeros();
    q[0] = 0.999;
    let mut up = Joints::zeros();
    up[0] = 1.0;
    for _ in 0..3 {
        s.step(&mut q, &up, 0.01);
    }
    assert_eq!(
        s.frozen_on(),
        Some(0),
        "the push past the limit freezes joint 1"
    );
    assert!(
        (q[0] - 1.0).abs() < 1e-12,
        "joint 1 sits on its limit: {}",
        q[0]
    );
    let mut back = Joints::zeros();
    back[0] = -0.1;
    s.step(&mut q, &back, 0.01);
    assert_eq!(s.frozen_on(), None);
    assert!((q[0] - 0.999).abs() < 1e-12, "one step back: {}", q[0]);
}

#[test]
fn urdf_end_effector_defaults_to_tool0_without_a_flange_link() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../robots/viper850.urdf"
    ))
    .expect("the repository's URDF");
    let with_flange =
        Arm::from_urdf_str(&text, "viper850.urdf", &UrdfOptions::default()).expect("loads");
    let renamed = text.replace("\"flange\"", "\"tool0\"");
    assert_ne!(renamed, text);
    let with_tool0 = Arm::from_urdf_str(&renamed, "tool0.urdf", &UrdfOptions::default())
        .expect("a URDF whose flange link is called tool0 loads");
    let q = Joints::from_column_slice(&[0.3, -0.9, 0.6, 0.4, 0.8, 0.2]);
    assert!(pose_gap(&with_flange.fme(&q), &with_tool0.fme(&q)) < 1e-15);
}

/// The numeric IK tries the rest configuration first, and its damped steps are clamped to 0.5 rad
/// (a trust region), so from a rest within ±0.6 rad of a solution (every joint) it stays in that
/// solution's basin: the first solution is the configuration the target was made from. Checked on
/// 600 such configurations of the Viper 850's URDF (at ±0.7 rad 3 of 600 leave the basin even with
/// the clamp). Other step rules end on another solution (e.g. the flipped wrist) for some of them:
/// undamped full steps for 2, steps of dq/2 for 1, steps of n·dq/2 for 2.
#[test]
fn numeric_ik_from_a_rest_near_a_solution_finds_that_solution_first() {
    let dh = Arm::viper850().expect("the DH description");
    let urdf = Arm {
        rest: dh.rest,
        ik_weights: dh.ik_weights,
        ..Arm::viper850_urdf().expect("the URDF")
    };
    let wrapped = |a: f64| (a + PI).rem_euclid(2.0 * PI) - PI;
    let mut state = 11u64;
    for k in 0..600 {
        let q = dh.rest + common::random_joints(&mut state, 0.6);
        let target = dh.fme(&q);
        let (all, method) = urdf.ik_flange_all(&target);
        assert_eq!(method, IkMethod::Numeric);
        let first = all.first().expect("the rest seed converges");
        assert!(
            (first - q).map(wrapped).amax() < 1e-7,
            "configuration {k}: {q:?} gave {first:?} first"
        );
        assert!(pose_gap(&urdf.fme(first), &target) < 1e-9);
    }
}

/// The standard DH matrix `Rz(θ) Tz(d) Tx(a) Rx(α)`, written out.
fn dh_matrix(a: f64, d: f64, alpha: f64, theta: f64) -> nalgebra::Matrix4<f64> {
    let (st, ct, sa, ca) = (theta.sin(), theta.cos(), alpha.sin(), alpha.cos());
    nalgebra::Matrix4::new(
        ct,
        -st * ca,
        st * sa,
        a * ct,
        st,
        ct * ca,
        -ct * sa,
        a * st,
        0.0,
        sa,
        ca,
        d,
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

/// θ = q + θ₀ for offsets that are not a half turn (with θ₀ = ±π, q − θ₀ gives the same
/// rotation): the forward kinematics against the product of the DH matrices written out, the
/// flange's own θ₀ included, and the closed-form IK recovering the configuration.
#[test]
fn dh_offsets_off_a_half_turn_enter_fk_and_the_closed_form() {
    let mut rows = viper_rows();
    let offsets = [0.3, -0.4, 0.7, 0.2, -0.6, 0.5];
    for (r, o) in rows.iter_mut().zip(offsets) {
        r.theta_offset = o;
    }
    let mut fl = flange();
    fl.theta_offset = 0.25;
    let a = Arm::from_dh(
        "offsets",
        &rows,
        fl,
        Isometry3::identity(),
        open_limits(),
        Joints::repeat(1.0),
    )
    .expect("a valid table");
    let q = Joints::from_column_slice(&[0.3, -0.9, 0.6, 0.4, 0.8, 0.2]);
    let mut want = nalgebra::Matrix4::identity();
    for (i, r) in rows.iter().enumerate() {
        want *= dh_matrix(r.a, r.d, r.alpha, q[i] + r.theta_offset);
    }
    want *= dh_matrix(fl.a, fl.d, fl.alpha, fl.theta_offset);
    let got = a.fme(&q).to_homogeneous();
    assert!((got - want).abs().max() < 1e-12, "{got} vs {want}");
    let t = rows[2].transform(0.1).to_homogeneous();
    let w = dh_matrix(rows[2].a, rows[2].d, rows[2].alpha, 0.1 + 0.7);
    assert!((t - w).abs().max() < 1e-15, "DhRow::transform: {t} vs {w}");
    assert_ik_recovers(&a, &q, IkMethod::Analytic);
}

/// At the wrist singularity (θ₅ = 0 or π: axes 4 and 6 aligned) only θ₄ ± θ₆ is defined; the
/// closed form keeps θ₄ = 0, so a configuration with q₄ = 0 is among the solutions, and every
/// solution gives the pose.
#[test]
fn the_closed_form_at_the_wrist_singularity_keeps_theta4_at_zero() {
    let a = arm(&viper_rows(), open_limits());
    for q5 in [0.0, PI] {
        let q = Joints::from_column_slice(&[0.3, -0.9, 0.6, 0.0, q5, 0.5]);
        assert_ik_recovers(&a, &q, IkMethod::Analytic);
    }
}

/// A zero upper-arm length a₂ is outside the closed form (it divides by 2 a₂ l₃): such a table is
/// solved numerically, and what it finds gives the pose.
#[test]
fn a_zero_upper_arm_is_solved_numerically() {
    let mut rows = viper_rows();
    rows[1].a = 0.0;
    let a = arm(&rows, open_limits());
    let q = Joints::from_column_slice(&[0.3, -0.9, 0.6, 0.4, 0.8, 0.2]);
    let target = a.fme(&q);
    let (all, m) = a.ik_flange_all(&target);
    assert_eq!(m, IkMethod::Numeric);
    assert!(!all.is_empty());
    for s in &all {
        assert!(pose_gap(&a.fme(s), &target) < 1e-9, "{s:?} misses the pose");
    }
}

/// A configuration in the arm's x–z plane (q₁ = q₄ = q₆ = 0): the wrist's closed form gives
/// θ₆ = atan2(0, −1) = π exactly on some branches, which stays π, the top of (−π, π] (a wrap
/// sending π to −π fails the range check of `assert_ik_recovers`).
#[test]
fn a_half_turn_is_wrapped_to_plus_pi() {
    let a = arm(&viper_rows(), open_limits());
    let q = Joints::from_column_slice(&[0.0, -1.9, 2.6, 0.0, 0.8, 0.0]);
    assert_ik_recovers(&a, &q, IkMethod::Analytic);
    let (all, _) = a.ik_flange_all(&a.fme(&q));
    assert!(
        all.iter().any(|s| s.iter().any(|x| *x == PI)),
        "a joint at π exactly: {all:?}"
    );
}

/// The pattern's lengths and twists are compared to within 1e-9 (strictly): d₂ = 1e-9 m is off
/// the pattern, 0.5e-9 m on it.
#[test]
fn the_wrist_pattern_tolerance_is_strict() {
    let q = Joints::from_column_slice(&[0.3, -0.9, 0.6, 0.4, 0.8, 0.2]);
    let mut rows = viper_rows();
    rows[1].d = 1e-9;
    let a = arm(&rows, open_limits());
    assert_eq!(a.ik_flange_all(&a.fme(&q)).1, IkMethod::Numeric);
    rows[1].d = 0.5e-9;
    let a = arm(&rows, open_limits());
    assert_eq!(a.ik_flange_all(&a.fme(&q)).1, IkMethod::Analytic);
}

/// The limit check of `ik_flange`: a joint outside its range is tried 2π lower and 2π higher
/// (ranges wider than (−π, π]), and solutions no shift brings inside are dropped.
#[test]
fn ik_solutions_are_shifted_by_two_pi_into_wide_ranges_or_dropped() {
    let q = Joints::from_column_slice(&[0.3, -0.9, 0.6, 0.4, 0.8, 0.2]);
    let free = arm(&viper_rows(), open_limits());
    let (all, _) = free.ik_flange_all(&free.fme(&q));
    assert_eq!(all.len(), 8);
    // Joint 1 in [−350°, 10°] and joint 4 in [−150°, 210°] (full turns): q₁ = 17.2° is only
    // inside 2π lower, q₄ = −157.1° and −159.9° only 2π higher.
    let mut lim = open_limits();
    lim.min[0] = (-350.0f64).to_radians();
    lim.max[0] = 10.0f64.to_radians();
    lim.min[3] = (-150.0f64).to_radians();
    lim.max[3] = 210.0f64.to_radians();
    let wide = arm(&viper_rows(), lim);
    let sol = wide
        .ik_flange(&wide.fme(&q))
        .expect("solutions in the limits");
    assert_eq!(sol.valid.len(), 8, "every solution fits, some shifted");
    let mut shifted = (0, 0);
    for v in &sol.valid {
        assert!(lim.contains(v), "{v:?} outside the limits");
        assert!(pose_gap(&wide.fme(v), &wide.fme(&q)) < 1e-9);
        shifted.0 += (v[0] < -PI) as usize;
        shifted.1 += (v[3] > PI) as usize;
    }
    assert_eq!(shifted, (4, 2), "the shifted solutions");
    // Joint 1 in [0, 1] rad: the solutions with q₁ = 0.3 remain, the flipped shoulders do not.
    let mut lim = open_limits();
    lim.min[0] = 0.0;
    lim.max[0] = 1.0;
    let narrow = arm(&viper_rows(), lim);
    let sol = narrow
        .ik_flange(&narrow.fme(&q))
        .expect("solutions in the limits");
    assert_eq!(sol.valid.len(), 4);
    assert!(sol.valid.iter().all(|v| (v[0] - 0.3).abs() < 1e-9));
    // Ranges that hold no solution: an error, not a panic.
    let mut lim = open_limits();
    lim.min[0] = 1.0;
    lim.max[0] = 1.1;
    let none = arm(&viper_rows(), lim);
    let e = none.ik_flange(&none.fme(&q)).unwrap_err().to_string();
    assert!(
        e.contains("8 solutions, none within the joint limits"),
        "{e}"
    );
}

/// At the wrist singularity both wrist branches give the same joints: `valid` keeps one.
#[test]
fn duplicate_solutions_are_kept_once() {
    let a = arm(&viper_rows(), open_limits());
    let q = Joints::from_column_slice(&[0.3, -0.9, 0.6, 0.0, 0.0, 0.5]);
    let sol = a.ik_flange(&a.fme(&q)).expect("solutions");
    assert!(sol.valid.len() < sol.all.len(), "{:?}", sol.all);
    for (i, u) in sol.valid.iter().enumerate() {
        for v in &sol.valid[..i] {
            assert!((u - v).amax() > 1e-9, "{u:?} twice");
        }
    }
}

/// The elbow straight (γ = 0) and folded (γ = π): the law of cosines gives k = ±1 up to rounding,
/// which the closed form accepts within 1e-12.
#[test]
fn a_straight_or_folded_elbow_is_solved() {
    let a = arm(&viper_rows(), open_limits());
    let rows = viper_rows();
    let beta = rows[3].d.atan2(rows[2].a);
    for gamma in [0.0, PI] {
        // θ₃ = γ − β, q₃ = θ₃ − θ₀ with θ₀ = −π.
        let q3 = gamma - beta + PI;
        let q3 = if q3 > PI { q3 - 2.0 * PI } else { q3 };
        let q = Joints::from_column_slice(&[0.3, -0.9, q3, 0.4, 0.8, 0.2]);
        let target = a.fme(&q);
        let (all, _) = a.ik_flange_all(&target);
        let found = all
            .iter()
            .any(|s| s.iter().zip(q.iter()).all(|(x, y)| (x - y).abs() < 1e-6));
        assert!(found, "γ = {gamma}: {q:?} not among {all:?}");
    }
}

/// The numeric IK's 64 grid seeds lie in the joint ranges (clipped to (−π, π]) and are spread
/// over them. With ranges of ±1 rad around a solution and the rest next to it, the rest seed finds
/// that solution and the grid seeds others besides (wrist flips, 3.14 rad away in some joint).
/// With ranges of ±0.3 rad every seed is within 0.6 rad of the solution in every joint, where the
/// clamped damped steps stay in its basin (as in
/// `numeric_ik_from_a_rest_near_a_solution_finds_that_solution_first`): it is the only one found.
#[test]
fn the_numeric_seeds_cover_the_joint_ranges() {
    let dh = Arm::viper850().expect("the DH description");
    let mut urdf = Arm::viper850_urdf().expect("the URDF");
    for q in [
        [0.3, -0.9, 0.6, 0.4, 0.8, 0.2],
        [1.5, -1.2, 0.9, 1.2, 1.0, 0.8],
    ] {
        let q = Joints::from_column_slice(&q);
        let target = dh.fme(&q);
        urdf.rest = q + Joints::repeat(0.05);
        for (r, several) in [(1.0, true), (0.3, false)] {
            urdf.limits.min = q - Joints::repeat(r);
            urdf.limits.max = q + Joints::repeat(r);
            let (all, method) = urdf.ik_flange_all(&target);
            assert_eq!(method, IkMethod::Numeric);
            assert!((all[0] - q).amax() < 1e-9, "the rest seed's solution first");
            assert_eq!(all.len() >= 2, several, "{q:?} ±{r} rad: {all:?}");
            for s in &all {
                assert!(pose_gap(&urdf.fme(s), &target) < 1e-9);
            }
        }
    }
}
