//! The arm plant (issue 14, arm.md) against ViSP 3.5's Viper 850 traces of `tests/data/visp`
//! (README there), through the engine: `arm_plant` → `resolved_rate` → back, closed by a
//! 4-point law `ν = −λ L⁺ (s − s*)` (current or mean interaction, true depths).
//!
//! The 4-point law here is test scaffolding (`fourpt_law`, registered in this test only) standing
//! in for the N-point `ibvs_law` of the N-point issue until it lands; with L of full column rank
//! and `cVe·eJe` invertible, `(cVe eJe)⁻¹ L⁺` is ViSP's `(L cVe eJe)⁺` (arm.md §1).

use std::f64::consts::{FRAC_PI_2, FRAC_PI_3, PI};
use std::path::Path;

use nalgebra::{DMatrix, DVector, Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use servoflow::core::diag::Source;
use servoflow::core::{
    load_model_from_source, Block, BlockType, Events, In, Inputs, LoadOptions, Out, Outputs, Port,
    Ports, Registry, Simulation, Tick,
};

use super::four_points::{column, trace_in};

servoflow::core::params! {
    /// Parameters of the test law.
    pub struct LawParams {
        /// λ (1/s)
        lambda: f64 = 0.5;
        /// cdMo [t, θu] (m, rad)
        desired_pose: [f64; 6] = [0.0, 0.0, 0.75, 0.0, 0.0, 0.0];
        /// true: mean interaction ½(L(s, Z) + L(s*, Z*)); false: current
        mean: bool = false;
    }
}

/// ViSP's 4-point task on the square (multipoint.md §3), features from the true poses.
struct FourPtLaw {
    p: LawParams,
    s_star: DVector<f64>,
    l_star: DMatrix<f64>,
    ports: Ports,
    cam: In,
    tgt: In,
    twist: Out,
    err: Out,
}

fn square() -> [Point3<f64>; 4] {
    [
        Point3::new(-0.1, -0.1, 0.0),
        Point3::new(0.1, -0.1, 0.0),
        Point3::new(0.1, 0.1, 0.0),
        Point3::new(-0.1, 0.1, 0.0),
    ]
}

fn pose_tu(p: &[f64]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_scaled_axis(Vector3::new(p[3], p[4], p[5])),
    )
}

fn pose7(p: &[f64]) -> Isometry3<f64> {
    let q = nalgebra::Quaternion::new(p[3], p[4], p[5], p[6]);
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_quaternion(q),
    )
}

/// Features s = (x_i, y_i) and the interaction matrix L (8×6) with true depths.
fn features(c_m_o: &Isometry3<f64>) -> (DVector<f64>, DMatrix<f64>) {
    let mut s = DVector::zeros(8);
    let mut l = DMatrix::zeros(8, 6);
    for (i, pt) in square().iter().enumerate() {
        let c = c_m_o * pt;
        let (x, y, z) = (c.x / c.z, c.y / c.z, c.z);
        s[2 * i] = x;
        s[2 * i + 1] = y;
        let rows = [
            [-1.0 / z, 0.0, x / z, x * y, -(1.0 + x * x), y],
            [0.0, -1.0 / z, y / z, 1.0 + y * y, -x * y, -x],
        ];
        for (r, row) in rows.iter().enumerate() {
            for (c, v) in row.iter().enumerate() {
                l[(2 * i + r, c)] = *v;
            }
        }
    }
    (s, l)
}

impl FourPtLaw {
    fn new(p: LawParams) -> Self {
        let (s_star, l_star) = features(&pose_tu(&p.desired_pose));
        let mut ports = Ports::new();
        let cam = ports.input(Port::vector("camera_pose", 7, "fMc"));
        let tgt = ports.input(Port::vector("target_pose", 7, "fMo"));
        let twist = ports.output(Port::vector("twist", 6, "ν"), &[&cam, &tgt]);
        let err = ports.output(Port::scalar("error_px", "800‖s − s*‖"), &[&cam, &tgt]);
        FourPtLaw {
            p,
            s_star,
            l_star,
            ports,
            cam,
            tgt,
            twist,
            err,
        }
    }
}

impl Block for FourPtLaw {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        let c_m_o = pose7(inp.vector(self.cam)).inverse() * pose7(inp.vector(self.tgt));
        let (s, mut l) = features(&c_m_o);
        if self.p.mean {
            l = 0.5 * (l + &self.l_star);
        }
        let e = &s - &self.s_star;
        let svd = l.svd(true, true);
        let cut = 1e-6 * svd.singular_values.max();
        let pinv = svd.pseudo_inverse(cut).expect("svd");
        let v = -self.p.lambda * pinv * &e;
        out.set(self.twist, v.as_slice());
        out.set_scalar(self.err, 800.0 * e.norm());
    }
}

fn registry() -> Registry {
    let mut reg = servoflow::registry();
    reg.register(BlockType::of(
        "fourpt_law",
        "test: ViSP's 4-point law",
        |p: LawParams| Ok(FourPtLaw::new(p)),
    ));
    reg
}

/// `Rx(a)·Ry(b)·Rz(c)` with a translation, as `[t, θu]`.
fn rxyz(t: [f64; 3], a: f64, b: f64, c: f64) -> [f64; 6] {
    let r = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), a)
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), b)
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), c);
    let u = r.scaled_axis();
    [t[0], t[1], t[2], u.x, u.y, u.z]
}

fn tu_deg(t: [f64; 3], d: [f64; 3]) -> [f64; 6] {
    let r = PI / 180.0;
    [t[0], t[1], t[2], d[0] * r, d[1] * r, d[2] * r]
}

/// One ViSP case: the trace file and what the pipeline needs to reproduce it.
struct Case {
    file: &'static str,
    f_m_o: [f64; 6],
    c_m_o0: [f64; 6],
    cd_m_o: [f64; 6],
    lambda: f64,
    dt: f64,
    mean: bool,
    policy: &'static str,
    /// (joint 0-based, upper, degrees): a tutorial limit overridden.
    limit: Option<(usize, bool, f64)>,
}

fn tutorial(file: &'static str, lambda: f64, dt: f64) -> Case {
    Case {
        file,
        f_m_o: rxyz([0.40, 0.0, -0.15], -PI, 0.0, FRAC_PI_2),
        c_m_o0: tu_deg([0.15, -0.1, 1.0], [10.0, -10.0, 50.0]),
        cd_m_o: [0.0, 0.0, 0.75, 0.0, 0.0, 0.0],
        lambda,
        dt,
        mean: false,
        policy: "stop",
        limit: None,
    }
}

fn pose2(file: &'static str, mean: bool) -> Case {
    Case {
        file,
        f_m_o: rxyz([0.55, 0.20, -0.05], -PI, 0.15, FRAC_PI_3),
        c_m_o0: tu_deg([-0.10, 0.08, 0.9], [-12.0, 8.0, -35.0]),
        cd_m_o: tu_deg([0.02, 0.0, 0.6], [0.0, 0.0, 5.0]),
        mean,
        ..tutorial(file, 0.5, 0.04)
    }
}

fn limited(file: &'static str, policy: &'static str, limit: (usize, bool, f64)) -> Case {
    Case {
        policy,
        limit: Some(limit),
        ..tutorial(file, 0.5, 0.04)
    }
}

/// A ViSP arm trace: header and rows.
fn csv(file: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    trace_in("tests/data/visp", file)
}

const MIN_DEG: [f64; 6] = [-180.0, -135.0, -40.0, -190.0, -180.0, -184.0];
const MAX_DEG: [f64; 6] = [180.0, 0.0, 270.0, 190.0, 180.0, 184.0];

fn list(v: &[f64]) -> String {
    let s: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", s.join(", "))
}

/// The arm pipeline of a case (`rows` ticks).
fn pipeline(case: &Case, rows: usize) -> String {
    let (mut lo, mut hi) = (MIN_DEG, MAX_DEG);
    if let Some((j, upper, d)) = case.limit {
        if upper {
            hi[j] = d;
        } else {
            lo[j] = d;
        }
    }
    let rad = |v: [f64; 6]| v.map(f64::to_radians);
    format!(
        r#"
[run]
dt = {dt:?}
duration = {dur:?}

[blocks.arm]
type = "arm_plant"
robot = "viper850"
base_to_target = {fmo}
initial_pose = {cmo}
joint_min = {lo}
joint_max = {hi}
joint_velocity_max = 0.7
joint_limits = "{policy}"

[blocks.law]
type = "fourpt_law"
lambda = {lambda:?}
desired_pose = {cdmo}
mean = {mean}

[blocks.rate]
type = "resolved_rate"

[[wire]]
from = "arm.camera_pose"
to = "law.camera_pose"
[[wire]]
from = "arm.target_pose"
to = "law.target_pose"
[[wire]]
from = "law.twist"
to = "rate.twist"
[[wire]]
from = "arm.jacobian"
to = "rate.jacobian"
[[wire]]
from = "rate.qdot"
to = "arm.joint_rates"

[record]
signals = ["arm.q", "arm.qdot", "law.error_px", "arm.speed_scale"]
"#,
        dt = case.dt,
        dur = case.dt * rows as f64,
        fmo = list(&case.f_m_o),
        cmo = list(&case.c_m_o0),
        lo = list(&rad(lo)),
        hi = list(&rad(hi)),
        policy = case.policy,
        lambda = case.lambda,
        cdmo = list(&case.cd_m_o),
        mean = case.mean,
    )
}

fn simulate(text: &str) -> Simulation {
    let model = load_model_from_source(
        &Source::new("arm_case.toml", text),
        &LoadOptions::default(),
        &registry(),
    )
    .unwrap_or_else(|d| panic!("{d}"));
    let mut sim = Simulation::new(model).expect("allocates");
    sim.run(&mut |_, _| {}).expect("runs");
    sim
}

/// `pipelines/arm_four_points.toml` with the case's params set (`--set`).
fn shipped_pipeline(case: &Case, rows: usize) -> Simulation {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/arm_four_points.toml");
    let text = std::fs::read_to_string(&path).expect("pipelines/arm_four_points.toml");
    let (mut lo, mut hi) = (MIN_DEG, MAX_DEG);
    if let Some((j, upper, d)) = case.limit {
        if upper {
            hi[j] = d;
        } else {
            lo[j] = d;
        }
    }
    let rad = |v: [f64; 6]| v.map(f64::to_radians);
    let sets = [
        ("dt", format!("{:?}", case.dt)),
        ("duration", format!("{:?}", case.dt * rows as f64)),
        ("ibvs_gain", format!("{:?}", case.lambda)),
        ("base_to_target", list(&case.f_m_o)),
        ("initial_pose", list(&case.c_m_o0)),
        ("desired_pose", list(&case.cd_m_o)),
        (
            "interaction",
            if case.mean { "mean" } else { "current" }.to_string(),
        ),
        ("joint_min", list(&rad(lo))),
        ("joint_max", list(&rad(hi))),
        ("joint_limits", case.policy.to_string()),
    ];
    let opts = LoadOptions {
        sets: sets
            .iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect(),
        ..LoadOptions::default()
    };
    let model = load_model_from_source(
        &Source::new("arm_four_points.toml", &text),
        &opts,
        &servoflow::registry(),
    )
    .unwrap_or_else(|d| panic!("{d}"));
    let mut sim = Simulation::new(model).expect("allocates");
    sim.run(&mut |_, _| {}).expect("runs");
    sim
}

/// ‖e‖ (px) per row: the test law's scalar, or the norm of the shipped law's 8 components.
fn error_norm(sim: &Simulation) -> Vec<f64> {
    if sim.columns().iter().any(|c| c == "law.error_px") {
        return column(sim, "law.error_px");
    }
    let comps: Vec<Vec<f64>> = (0..8)
        .map(|i| column(sim, &format!("law.error[{i}]")))
        .collect();
    (0..comps[0].len())
        .map(|k| comps.iter().map(|c| c[k] * c[k]).sum::<f64>().sqrt())
        .collect()
}

/// Runs a case with the test law; returns the worst joint difference (rad) and the simulation.
fn run_case(case: &Case) -> (f64, Simulation) {
    let rows = csv(case.file).1.len();
    let sim = simulate(&pipeline(case, rows));
    (compare(case, &sim), sim)
}

/// Checks a run against its trace: q to 1e-6 rad on every row, the applied rates, ‖e‖.
fn compare(case: &Case, sim: &Simulation) -> f64 {
    let (head, rows) = csv(case.file);
    let col = |n: &str| head.iter().position(|x| x == n).unwrap();
    let mut worst: f64 = 0.0;
    for j in 0..6 {
        let ours = column(sim, &format!("arm.q[{j}]"));
        assert_eq!(ours.len(), rows.len(), "{}: rows", case.file);
        let c = col(&format!("q{}", j + 1));
        for (k, row) in rows.iter().enumerate() {
            worst = worst.max((ours[k] - row[c]).abs());
        }
    }
    // Applied rates, where the trace has them (every trace but the shared tutorial one). At the
    // step that enters the limit state ViSP's column omits the step's shortening by τ (README);
    // ours is the rate actually integrated, so that step is checked by q of the next row only.
    if head.iter().any(|h| h == "qdot_applied1") {
        let ls = col("limit_state");
        let entering =
            |k: usize| rows[k][ls] == 0.0 && rows.get(k + 1).is_some_and(|r| r[ls] != 0.0);
        for j in 0..6 {
            let ours = column(sim, &format!("arm.qdot[{j}]"));
            let c = col(&format!("qdot_applied{}", j + 1));
            for (k, row) in rows.iter().enumerate().filter(|(k, _)| !entering(*k)) {
                let d = (ours[k] - row[c]).abs() * case.dt;
                assert!(
                    d < 1e-6,
                    "{} row {k} joint {j}: dt·Δq̇ = {d:e} rad",
                    case.file
                );
            }
        }
    }
    let e = error_norm(sim);
    let ec = col("err_norm_px");
    for (k, row) in rows.iter().enumerate() {
        assert!((e[k] - row[ec]).abs() < 1e-5, "{} row {k}: ‖e‖", case.file);
    }
    eprintln!("{}: worst joint difference {worst:e} rad", case.file);
    assert!(worst < 1e-6, "{}: worst {worst:e} rad", case.file);
    worst
}

#[test]
fn tutorial_initial_joints_and_error_at_row_149() {
    let (_, sim) = run_case(&tutorial("arm_tut_current.csv", 0.5, 0.04));
    let want = [
        41.068877, -83.908197, 135.719845, -9.508247, 138.560274, -15.022597,
    ];
    for (j, w) in want.iter().enumerate() {
        let q0 = column(&sim, &format!("arm.q[{j}]"))[0].to_degrees();
        assert!((q0 - w).abs() < 1e-6, "joint {}: {q0}° vs {w}°", j + 1);
    }
    let e = column(&sim, "law.error_px");
    assert_eq!(e.len(), 150);
    assert!(
        (e[149] - 18.49).abs() < 0.005,
        "‖e‖ at row 149 = {}",
        e[149]
    );
}

#[test]
fn other_step_sizes_match_visp() {
    run_case(&tutorial("arm_tut_dt002_n300.csv", 0.5, 0.02));
    run_case(&tutorial("arm_tut_dt005_n120.csv", 0.5, 0.05));
}

#[test]
fn other_pose_current_and_mean_match_visp() {
    run_case(&pose2("arm_pose2_current.csv", false));
    run_case(&pose2("arm_pose2_mean.csv", true));
}

#[test]
fn joint_speed_saturation_matches_visp() {
    let (_, sim) = run_case(&tutorial("arm_sat_current.csv", 1.5, 0.04));
    let scale = column(&sim, "arm.speed_scale");
    let saturated = scale.iter().filter(|s| **s < 1.0).count();
    assert_eq!(saturated, 36, "rows 0–35 are scaled (README)");
    let ev: Vec<_> = sim.events().collect();
    assert!(ev.contains(&("arm.joint_speed_saturated", 36)), "{ev:?}");
}

#[test]
fn stop_policy_on_a_limit_is_visp_behaviour() {
    for (file, limit, first_frozen) in [
        ("arm_limit_q1min_visp.csv", (0, false, 20.0), 62),
        ("arm_limit_q3max_visp.csv", (2, true, 170.0), 53),
    ] {
        let (_, sim) = run_case(&limited(file, "stop", limit));
        let q = column(&sim, &format!("arm.q[{}]", limit.0));
        let l = limit.2.to_radians();
        // ViSP's one-sample overshoot, then on the limit.
        assert!(if limit.1 {
            q[first_frozen - 1] > l
        } else {
            q[first_frozen - 1] < l
        });
        assert!((q[first_frozen] - l).abs() < 1e-12, "{file}: on the limit");
        assert!((q[99] - l).abs() < 1e-12, "{file}: stays frozen");
        let ev: Vec<_> = sim.events().collect();
        assert!(
            ev.contains(&("arm.joint_limit_reached", 1)),
            "{file}: {ev:?}"
        );
    }
}

#[test]
fn stop_at_limit_policy_matches_the_literal_spec_traces() {
    for (file, limit) in [
        ("arm_limit_q1min_spec.csv", (0, false, 20.0)),
        ("arm_limit_q3max_spec.csv", (2, true, 170.0)),
    ] {
        run_case(&limited(file, "stop_at_limit", limit));
    }
}

/// Every case, through the shipped `pipelines/arm_four_points.toml` (ibvs_law → resolved_rate).
fn every_case() -> Vec<Case> {
    vec![
        tutorial("arm_tut_current.csv", 0.5, 0.04),
        tutorial("arm_tut_dt002_n300.csv", 0.5, 0.02),
        tutorial("arm_tut_dt005_n120.csv", 0.5, 0.05),
        pose2("arm_pose2_current.csv", false),
        pose2("arm_pose2_mean.csv", true),
        tutorial("arm_sat_current.csv", 1.5, 0.04),
        limited("arm_limit_q1min_visp.csv", "stop", (0, false, 20.0)),
        limited("arm_limit_q3max_visp.csv", "stop", (2, true, 170.0)),
        limited(
            "arm_limit_q1min_spec.csv",
            "stop_at_limit",
            (0, false, 20.0),
        ),
        limited(
            "arm_limit_q3max_spec.csv",
            "stop_at_limit",
            (2, true, 170.0),
        ),
    ]
}

#[test]
fn shipped_arm_four_points_pipeline_matches_every_visp_arm_trace() {
    for case in every_case() {
        let rows = csv(case.file).1.len();
        let sim = shipped_pipeline(&case, rows);
        let w = compare(&case, &sim);
        eprintln!("shipped pipeline, {}: {w:e} rad", case.file);
    }
}

#[test]
fn shipped_defaults_are_the_visp_tutorial() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/arm_four_points.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let model = load_model_from_source(
        &Source::new("arm_four_points.toml", &text),
        &LoadOptions::default(),
        &servoflow::registry(),
    )
    .unwrap_or_else(|d| panic!("{d}"));
    let mut sim = Simulation::new(model).unwrap();
    sim.run(&mut |_, _| {}).unwrap();
    compare(&tutorial("arm_tut_current.csv", 0.5, 0.04), &sim);
    let e = error_norm(&sim);
    assert!(
        (e[149] - 18.49).abs() < 0.005,
        "‖e‖ at row 149 = {}",
        e[149]
    );
}

#[test]
fn a_run_with_an_arm_draws_its_joint_trajectories_with_the_limits() {
    let out = std::env::temp_dir().join(format!("servoflow-arm-joints-{}", std::process::id()));
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_servoflow"))
        .args([
            "run",
            "pipelines/arm_four_points.toml",
            "--set",
            "duration=0.4",
            "--out",
        ])
        .arg(&out)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("servoflow runs");
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let png = std::fs::metadata(out.join("joints.png")).expect("joints.png drawn");
    assert!(png.len() > 10_000, "joints.png is {} bytes", png.len());
    let _ = std::fs::remove_dir_all(&out);
}
