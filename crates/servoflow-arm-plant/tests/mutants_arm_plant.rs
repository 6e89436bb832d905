//! The `arm_plant` block driven through `Block::output` / `update` and compared with what arm.md
//! and the block's doc define, written again here: the initial camera pose `fMc(0) = fMo·cMo(0)⁻¹`
//! (θu poses), the target motion `fMo(t) = fMo(0) + v t + a⊙(sin(ω⊙t + φ) − sin φ)` and its rate,
//! the ground truth in the camera frame, Euler steps `q_{k+1} = q_k + dt q̇`, the whole-vector
//! speed scale, the camera Jacobian against finite differences of the forward kinematics, and
//! every event at its threshold. Written to kill the mutants of `arm_plant.rs` and `robot.rs`
//! (docs/testing.md, "Mutation testing").

use nalgebra::{Isometry3, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6};
use servoflow_arm::Arm;
use servoflow_arm_plant::arm_plant::{ArmPlant, Params, Physics};
use servoflow_core::{Block, Events, FloatOrArray, Inputs, Outputs, Setup, Signal, Tick};

const DT: f64 = 0.01;

struct In<'a>(&'a [Signal]);
impl Inputs for In<'_> {
    fn signal_at(&self, i: usize) -> &Signal {
        &self.0[i]
    }
    fn connected_at(&self, _: usize) -> bool {
        true
    }
}

/// An allocated `arm_plant` with its port storage and event flags.
struct Drive {
    block: ArmPlant,
    inputs: Vec<Signal>,
    outputs: Vec<Signal>,
    flags: Vec<bool>,
    k: u64,
}

impl Drive {
    fn new(p: Params) -> Drive {
        let mut block = ArmPlant::new(p).expect("builds");
        let dynb: &dyn Block = &block;
        let ins: Vec<_> = dynb.inputs().iter().map(|p| p.shape).collect();
        let outs: Vec<_> = dynb.outputs().iter().map(|p| p.shape).collect();
        let n_events = dynb.events().len();
        let setup = Setup {
            dt: DT,
            seed: 1,
            input_shapes: ins.clone(),
            output_shapes: outs.clone(),
            connected: vec![true; ins.len()],
            name: "arm".into(),
        };
        block.allocate(&setup).expect("allocates");
        let flags = vec![false; n_events];
        Drive {
            block,
            inputs: ins.iter().map(|s| s.allocate()).collect(),
            outputs: outs.iter().map(|s| s.allocate()).collect(),
            flags,
            k: 0,
        }
    }
    fn tick(&self) -> Tick {
        Tick {
            k: self.k,
            t: self.k as f64 * DT,
            dt: DT,
        }
    }
    /// `output` of the current tick with joint rates `qdot`; the events it raised.
    fn output(&mut self, qdot: [f64; 6]) -> Vec<&'static str> {
        self.inputs[0].as_vector_mut().copy_from_slice(&qdot);
        self.flags.iter_mut().for_each(|f| *f = false);
        let t = self.tick();
        self.block.output(
            &t,
            &In(&self.inputs),
            &mut Outputs::new(&mut self.outputs),
            &mut Events::new(&mut self.flags),
        );
        self.raised()
    }
    /// `update` of the current tick (rates as set by `output`), then k ← k + 1; its events.
    fn update(&mut self) -> Vec<&'static str> {
        self.flags.iter_mut().for_each(|f| *f = false);
        let t = self.tick();
        self.block
            .update(&t, &In(&self.inputs), &mut Events::new(&mut self.flags));
        self.k += 1;
        self.raised()
    }
    fn raised(&self) -> Vec<&'static str> {
        let names = (&self.block as &dyn Block).events();
        (0..self.flags.len())
            .filter(|&i| self.flags[i])
            .map(|i| names[i])
            .collect()
    }
    fn out(&self, name: &str) -> &[f64] {
        let i = (&self.block as &dyn Block)
            .outputs()
            .iter()
            .position(|p| p.name == name)
            .unwrap_or_else(|| panic!("no output {name}"));
        self.outputs[i].as_vector()
    }
    fn q(&self) -> Vector6<f64> {
        Vector6::from_column_slice(self.out("q"))
    }
}

/// `[tx, ty, tz, θux, θuy, θuz]` as an isometry (translation, then the rotation exp([θu]×)).
fn theta_u_pose(p: &[f64; 6]) -> Isometry3<f64> {
    let u = Vector3::new(p[3], p[4], p[5]);
    let angle = u.norm();
    let rot = if angle == 0.0 {
        UnitQuaternion::identity()
    } else {
        UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(u), angle)
    };
    Isometry3::from_parts(Translation3::new(p[0], p[1], p[2]), rot)
}

/// The pose output `[x, y, z, qw, qx, qy, qz]` as an isometry.
fn pose_of(v: &[f64]) -> Isometry3<f64> {
    let q = nalgebra::Quaternion::new(v[3], v[4], v[5], v[6]);
    assert!((q.norm() - 1.0).abs() < 1e-12, "unit quaternion: {v:?}");
    Isometry3::from_parts(
        Translation3::new(v[0], v[1], v[2]),
        UnitQuaternion::new_unchecked(q),
    )
}

fn assert_pose(got: &Isometry3<f64>, want: &Isometry3<f64>, tol: f64, what: &str) {
    let dt = (got.translation.vector - want.translation.vector).norm();
    let dr = got.rotation.angle_to(&want.rotation);
    assert!(
        dt < tol && dr < tol,
        "{what}: Δt = {dt:e} m, Δθ = {dr:e} rad"
    );
}

fn assert_close(got: &[f64], want: &[f64], tol: f64, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() <= tol, "{what}[{i}]: {g} vs {w}");
    }
}

fn viper() -> Arm {
    Arm::load("viper850").unwrap()
}

const RATES: [f64; 6] = [0.01, -0.02, 0.015, 0.03, -0.01, 0.02];

#[test]
fn initial_pose_is_the_ik_of_fmo_times_cmo_inverse() {
    let p = Params::default();
    let (b2t, c_m_o) = (p.base_to_target, p.initial_pose);
    let mut d = Drive::new(p);
    assert!(d.output([0.0; 6]).is_empty());
    let want_fmc = theta_u_pose(&b2t) * theta_u_pose(&c_m_o).inverse();
    assert_pose(&pose_of(d.out("camera_pose")), &want_fmc, 1e-9, "fMc(0)");
    assert_pose(
        &pose_of(d.out("target_pose")),
        &theta_u_pose(&b2t),
        1e-15,
        "fMo(0)",
    );
    // The target origin in the camera frame is cMo's translation; its depth is cMo's z.
    assert_close(d.out("target_camera"), &c_m_o[..3], 1e-9, "cPo");
    assert_close(d.out("depth"), &[c_m_o[2]], 1e-9, "Z");
    // q is the block's joints, and the camera pose is the arm's FK of them.
    let q = d.q();
    assert_eq!(d.block.joints(), &q);
    assert_pose(&viper().fmc(&q), &want_fmc, 1e-9, "FK(q0)");
    assert_eq!(d.block.arm().name, viper().name);
    // No motion commanded: nothing moves.
    assert_close(d.out("qdot"), &[0.0; 6], 0.0, "qdot");
    assert_close(d.out("camera_twist"), &[0.0; 6], 0.0, "twist");
    assert_eq!(d.out("speed_scale"), &[1.0]);
    assert!(d.update().is_empty());
    d.output([0.0; 6]);
    assert_eq!(d.q(), q);
}

#[test]
fn target_moves_by_its_velocity_and_sinusoid_in_the_base_frame() {
    let p = Params {
        target_velocity: [0.1, -0.05, 0.02],
        target_amplitude: [0.03, 0.02, -0.01],
        target_omega: [2.0, 3.0, 5.0],
        target_phase: [0.3, -0.5, 1.1],
        ..Params::default()
    };
    let (b2t, c_m_o) = (p.base_to_target, p.initial_pose);
    let (v, a, w, ph) = (
        p.target_velocity,
        p.target_amplitude,
        p.target_omega,
        p.target_phase,
    );
    let f_m_c = theta_u_pose(&b2t) * theta_u_pose(&c_m_o).inverse();
    let mut d = Drive::new(p);
    for k in 0..40 {
        d.output([0.0; 6]);
        let t = k as f64 * DT;
        let pos: Vec<f64> = (0..3)
            .map(|i| b2t[i] + v[i] * t + a[i] * ((w[i] * t + ph[i]).sin() - ph[i].sin()))
            .collect();
        let vel = Vector3::from_fn(|i, _| v[i] + a[i] * w[i] * (w[i] * t + ph[i]).cos());
        let fmo = pose_of(d.out("target_pose"));
        assert_close(
            &d.out("target_pose")[..3],
            &pos,
            1e-14,
            "fMo(t) translation",
        );
        // The target keeps its orientation.
        assert!(fmo.rotation.angle_to(&theta_u_pose(&b2t).rotation) < 1e-15);
        let p_c = f_m_c.inverse() * nalgebra::Point3::new(pos[0], pos[1], pos[2]);
        let v_c = f_m_c.inverse().rotation * vel;
        assert_close(d.out("target_camera"), p_c.coords.as_slice(), 1e-9, "cP(t)");
        assert_close(d.out("depth"), &[p_c.z], 1e-9, "Z(t)");
        assert_close(d.out("target_velocity"), v_c.as_slice(), 1e-9, "cv_P(t)");
        d.update();
    }
}

/// The camera twist of unit joint rates by central differences of fMc(q) (camera frame).
fn jacobian_by_differences(arm: &Arm, q: &Vector6<f64>) -> Matrix6<f64> {
    let h = 1e-6;
    let m0 = arm.fmc(q);
    let mut j = Matrix6::zeros();
    for c in 0..6 {
        let mut qp = *q;
        let mut qm = *q;
        qp[c] += h;
        qm[c] -= h;
        let (mp, mm) = (arm.fmc(&qp), arm.fmc(&qm));
        let v = m0.rotation.inverse() * (mp.translation.vector - mm.translation.vector) / (2.0 * h);
        let w = (mm.rotation.inverse() * mp.rotation).scaled_axis() / (2.0 * h);
        let w = m0.rotation.inverse() * (mm.rotation * w);
        for r in 0..3 {
            j[(r, c)] = v[r];
            j[(r + 3, c)] = w[r];
        }
    }
    j
}

#[test]
fn joints_step_by_euler_and_the_jacobian_maps_them_to_the_camera_twist() {
    let arm = viper();
    let mut d = Drive::new(Params::default());
    for _ in 0..5 {
        let q = d.q_after_output(RATES);
        let jac = Matrix6::from_row_slice(d.out("jacobian"));
        let fd = jacobian_by_differences(&arm, &q);
        assert!(
            (jac - fd).amax() < 1e-7,
            "cJe vs differences: {:e}",
            (jac - fd).amax()
        );
        assert_eq!(jac, arm.fmc_cje(&q).1, "cJe exactly the arm's");
        let w = jac.determinant().abs();
        assert!((d.out("manipulability")[0] - w).abs() <= 1e-15 * w.max(1.0));
        assert!((w - arm.manipulability(&q)).abs() < 1e-12);
        // The stepper reports the applied rates as (q_{k+1} − q_k)/dt: rounding of q ≈ 1 rad over
        // dt = 0.01 s leaves ~1e-14 rad/s.
        assert_close(d.out("qdot"), &RATES, 1e-12, "applied rates");
        let twist = jac * Vector6::from_column_slice(d.out("qdot"));
        assert_close(d.out("camera_twist"), twist.as_slice(), 1e-15, "ν = cJe q̇");
        assert_pose(
            &pose_of(d.out("camera_pose")),
            &arm.fmc(&q),
            1e-12,
            "fMc(q)",
        );
        assert!(d.update().is_empty());
        d.output(RATES);
        let want = q + DT * Vector6::from_column_slice(&RATES);
        assert_close(d.out("q"), want.as_slice(), 1e-15, "q + dt q̇");
    }
}

impl Drive {
    fn q_after_output(&mut self, qdot: [f64; 6]) -> Vector6<f64> {
        self.output(qdot);
        self.q()
    }
}

#[test]
fn whole_vector_speed_scaling_and_its_event() {
    let p = Params {
        joint_velocity_max: Some(FloatOrArray(vec![0.5])),
        ..Params::default()
    };
    let mut d = Drive::new(p);
    let q0 = d.q_after_output([0.0; 6]);
    // Under the limit: scale 1, no event (also at exactly the limit).
    let slow = [0.5, -0.2, 0.1, 0.0, 0.3, -0.4];
    d.output(slow);
    assert_eq!(d.out("speed_scale"), &[1.0]);
    assert!(d.update().is_empty());
    // Over it: the whole vector scaled by min q̇_max/|q̇_i| = 0.5/2 (joint 2), the event raised.
    let fast = [1.0, -2.0, 0.5, 0.0, 0.25, 0.0];
    let q1 = d.q_after_output(fast);
    assert_close(
        &q1.as_slice()[..1],
        &[q0[0] + DT * 0.5],
        1e-15,
        "q after the slow step",
    );
    assert_eq!(d.out("speed_scale"), &[0.25]);
    let scaled: Vec<f64> = fast.iter().map(|x| 0.25 * x).collect();
    assert_close(
        d.out("qdot"),
        &scaled,
        1e-12,
        "scaled rates (as (q_{k+1} − q_k)/dt)",
    );
    assert_eq!(d.update(), ["joint_speed_saturated"]);
    d.output([0.0; 6]);
    let want: Vec<f64> = (0..6).map(|i| q1[i] + DT * scaled[i]).collect();
    assert_close(d.out("q"), &want, 1e-15, "q after the scaled step");
}

#[test]
fn joint_velocity_max_per_joint_and_zero_for_off() {
    // Six limits: joint 3's (0.1) is the tightest relative to its rate.
    let p = Params {
        joint_velocity_max: Some(FloatOrArray(vec![1.0, 1.0, 0.1, 1.0, 1.0, 1.0])),
        ..Params::default()
    };
    let mut d = Drive::new(p);
    d.output([0.5, 0.0, 0.4, 0.0, 0.0, 0.0]);
    assert_eq!(d.out("speed_scale"), &[0.25]);
    // 0 turns the scaling off: any rate passes (the robot's own 0.7 rad/s would scale 10 rad/s).
    let p = Params {
        joint_velocity_max: Some(FloatOrArray(vec![0.0])),
        ..Params::default()
    };
    let mut d = Drive::new(p);
    d.output([10.0, -10.0, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(d.out("speed_scale"), &[1.0]);
    let mut d = Drive::new(Params::default());
    d.output([7.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert!((d.out("speed_scale")[0] - 0.1).abs() < 1e-15);
    for bad in [vec![-0.1], vec![f64::NAN], vec![1.0; 5]] {
        let p = Params {
            joint_velocity_max: Some(FloatOrArray(bad.clone())),
            ..Params::default()
        };
        let e = ArmPlant::new(p)
            .err()
            .unwrap_or_else(|| panic!("{bad:?} accepted"));
        assert!(e.to_string().contains("joint_velocity_max"), "{e}");
    }
}

#[test]
fn non_finite_rates_are_an_event_and_count_as_zero() {
    let mut d = Drive::new(Params::default());
    let q0 = d.q_after_output([f64::NAN, 0.1, 0.0, 0.0, 0.0, 0.0]);
    assert_close(d.out("qdot"), &[0.0; 6], 0.0, "applied");
    assert_eq!(d.update(), ["input_nonfinite"]);
    d.output(RATES);
    assert_eq!(d.q(), q0);
    assert!(d.update().is_empty());
}

#[test]
fn singularity_event_below_manipulability_min_only() {
    let arm = viper();
    let q0 = Drive::new(Params::default()).q_after_output([0.0; 6]);
    let w = arm.fmc_cje(&q0).1.determinant().abs();
    assert!(
        w > 2e-3,
        "the default pose is not near a singularity: w = {w}"
    );
    for (min, raised) in [(w, false), (w * (1.0 + 1e-9), true), (0.0, false)] {
        let mut d = Drive::new(Params {
            manipulability_min: min,
            ..Params::default()
        });
        let ev = d.output([0.0; 6]);
        assert_eq!(
            ev.contains(&"singularity_near"),
            raised,
            "min {min} vs w {w}"
        );
    }
}

/// The distance the block's reach test compares: |fMo(0).t − joint 1's origin| against the sum
/// of the fixed distances between consecutive joint origins, the flange and the camera (m).
fn reach_and_distance(arm: &Arm, b2t: &[f64; 6]) -> (f64, f64) {
    let j = &arm.chain.joints;
    let mut reach: f64 = j[1..]
        .iter()
        .map(|x| x.origin.translation.vector.norm())
        .sum();
    // Summed in this order, the block's threshold and this one are the same f64.
    reach += arm.chain.tool.translation.vector.norm() + arm.e_m_c.translation.vector.norm();
    let shoulder = (arm.chain.base * j[0].origin).translation.vector;
    let dist = (Vector3::new(b2t[0], b2t[1], b2t[2]) - shoulder).norm();
    (reach, dist)
}

#[test]
fn target_out_of_reach_beyond_reach_plus_standoff() {
    // A Viper whose first joint sits 0.2 m above the base, so that the shoulder is not the origin.
    let urdf = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../robots/viper850.urdf"
    ))
    .unwrap();
    let first = r#"<origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>"#;
    assert!(urdf.contains(first));
    let raised_urdf = urdf.replacen(first, r#"<origin xyz="0.0 0.0 0.2" rpy="0.0 0.0 0.0"/>"#, 1);
    let path = std::env::temp_dir().join(format!("mutants_arm_plant_{}.urdf", std::process::id()));
    std::fs::write(&path, raised_urdf).unwrap();
    let robot = path.to_str().unwrap().to_string();
    let arm = Arm::load(&robot).unwrap();
    assert!(
        (arm.chain.base * arm.chain.joints[0].origin)
            .translation
            .vector
            .z
            == 0.2
    );
    let b2t = [1.5, -0.4, 0.9, 0.0, 0.0, 0.0];
    let (reach, dist) = reach_and_distance(&arm, &b2t);
    assert!(
        reach > 1.0 && dist > reach,
        "reach {reach}, distance {dist}"
    );
    let q0 = [0.1, -0.6, 1.2, 0.0, 0.5, 0.2];
    let mk = |standoff: f64| Params {
        robot: robot.clone(),
        initial_joints: q0.to_vec(),
        base_to_target: b2t,
        standoff,
        ..Params::default()
    };
    let margin = dist - reach;
    // A standoff that puts the threshold exactly on the distance: not out of reach (`>`).
    let mut exact = margin;
    for _ in 0..64 {
        if reach + exact == dist {
            break;
        }
        exact = if reach + exact < dist {
            f64::from_bits(exact.to_bits() + 1)
        } else {
            f64::from_bits(exact.to_bits() - 1)
        };
    }
    assert_eq!(reach + exact, dist);
    for (standoff, raised) in [
        (0.0, true),
        (margin - 1e-9, true),
        (exact, false),
        (margin + 1e-9, false),
    ] {
        let mut d = Drive::new(mk(standoff));
        let ev = d.output([0.0; 6]);
        assert_eq!(
            ev.contains(&"target_out_of_reach"),
            raised,
            "standoff {standoff}, margin {margin}"
        );
        assert_close(d.out("q"), &q0, 0.0, "initial_joints");
    }
    let _ = std::fs::remove_file(&path);
    // The default scene is within reach.
    let mut d = Drive::new(Params::default());
    assert!(d.output([0.0; 6]).is_empty());
}

#[test]
fn joint_limit_reached_then_frozen() {
    let q0 = Drive::new(Params::default()).q_after_output([0.0; 6]);
    let mut max: Vec<f64> = q0.iter().map(|x| x + 1.0).collect();
    max[0] = q0[0] + 0.015;
    let min: Vec<f64> = q0.iter().map(|x| x - 1.0).collect();
    let mut d = Drive::new(Params {
        joint_min: min,
        joint_max: max.clone(),
        ..Params::default()
    });
    let mut seen = Vec::new();
    for _ in 0..6 {
        d.output([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        seen.push(d.update());
    }
    d.output([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let flat: Vec<&str> = seen.iter().flatten().copied().collect();
    let first_limit = flat.iter().position(|e| *e == "joint_limit_reached");
    let first_frozen = flat.iter().position(|e| *e == "joint_limit_frozen");
    assert!(
        matches!((first_limit, first_frozen), (Some(a), Some(b)) if a < b),
        "events per tick: {seen:?}"
    );
    // Frozen on the limit.
    assert!(
        (d.q()[0] - max[0]).abs() < 1e-12,
        "q0 = {} vs max {}",
        d.q()[0],
        max[0]
    );
}

#[test]
fn limits_and_rest_override_the_robot() {
    let q0 = Drive::new(Params::default()).q_after_output([0.0; 6]);
    // initial_joints outside joint_min/joint_max is rejected; inside it is used.
    let tight: Vec<f64> = q0.iter().map(|x| x + 0.5).collect();
    let e = ArmPlant::new(Params {
        joint_min: tight.clone(),
        initial_joints: q0.as_slice().to_vec(),
        ..Params::default()
    })
    .err()
    .expect("q0 below joint_min");
    assert!(e.to_string().contains("initial_joints"), "{e}");
    let e = ArmPlant::new(Params {
        joint_max: q0.iter().map(|x| x - 0.5).collect(),
        initial_joints: q0.as_slice().to_vec(),
        ..Params::default()
    })
    .err()
    .expect("q0 above joint_max");
    assert!(e.to_string().contains("initial_joints"), "{e}");
    // min = max for a joint is rejected.
    let e = ArmPlant::new(Params {
        joint_min: q0.as_slice().to_vec(),
        joint_max: q0.as_slice().to_vec(),
        initial_joints: q0.as_slice().to_vec(),
        ..Params::default()
    })
    .err()
    .expect("min = max");
    assert!(e.to_string().contains("joint 1 has min"), "{e}");
    for (name, p) in [
        (
            "joint_min",
            Params {
                joint_min: vec![-1.0; 5],
                ..Params::default()
            },
        ),
        (
            "joint_max",
            Params {
                joint_max: vec![1.0; 5],
                ..Params::default()
            },
        ),
        (
            "ik_rest",
            Params {
                ik_rest: vec![0.0; 5],
                ..Params::default()
            },
        ),
        (
            "initial_joints",
            Params {
                initial_joints: vec![0.0; 5],
                ..Params::default()
            },
        ),
    ] {
        let e = ArmPlant::new(p).err().expect(name);
        assert!(e.to_string().contains(name), "{name}: {e}");
    }
    // ik_rest picks the IK solution nearest it: rest at another solution selects that one.
    let p = Params::default();
    let arm = viper();
    let f_m_c = theta_u_pose(&p.base_to_target) * theta_u_pose(&p.initial_pose).inverse();
    let sols = arm.ik_camera(&f_m_c).unwrap();
    let other = sols
        .valid
        .iter()
        .find(|s| (*s - q0).amax() > 0.5)
        .copied()
        .expect("a second IK solution");
    let mut d = Drive::new(Params {
        ik_rest: other.as_slice().to_vec(),
        ..Params::default()
    });
    let q = d.q_after_output([0.0; 6]);
    assert!((q - other).amax() < 1e-9, "{q:?} vs {other:?}");
    assert_pose(
        &pose_of(d.out("camera_pose")),
        &f_m_c,
        1e-9,
        "fMc at the other solution",
    );
}

/// Standard DH: T_i = Rz(q_i + θ_i) Tz(d_i) Tx(a_i) Rx(α_i), written out as matrices.
fn dh(a: f64, d: f64, alpha: f64, theta: f64) -> nalgebra::Matrix4<f64> {
    let (ct, st, ca, sa) = (theta.cos(), theta.sin(), alpha.cos(), alpha.sin());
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

#[test]
fn a_dh_table_replaces_the_robot_with_its_flange_row() {
    let rows = vec![
        vec![0.1, 0.3, -1.2, 0.0],
        vec![0.4, 0.0, 0.0, -0.3],
        vec![0.05, 0.02, 1.0, 0.2],
        vec![0.0, 0.35, -1.4, 0.0],
        vec![0.0, 0.0, 1.3, 0.1],
        vec![0.0, 0.12, 0.0, 0.0],
        vec![0.01, 0.05, 0.2, 0.4],
    ];
    let q = [0.2, -0.4, 0.7, 0.1, -0.5, 0.3];
    for n in [6, 7] {
        let mut d = Drive::new(Params {
            dh: rows[..n].to_vec(),
            initial_joints: q.to_vec(),
            camera_mount: Some([0.0; 6]),
            ..Params::default()
        });
        d.output([0.0; 6]);
        let mut m = nalgebra::Matrix4::<f64>::identity();
        for (i, r) in rows[..n].iter().enumerate() {
            let qi = if i < 6 { q[i] } else { 0.0 };
            m *= dh(r[0], r[1], r[2], qi + r[3]);
        }
        let got = pose_of(d.out("camera_pose")).to_homogeneous();
        assert!((got - m).amax() < 1e-12, "{n} rows: {got} vs {m}");
    }
    // A camera mount moves the camera by eMc.
    let mount = [0.01, -0.02, 0.05, 0.0, 0.0, 0.3];
    let mut d = Drive::new(Params {
        dh: rows[..6].to_vec(),
        initial_joints: q.to_vec(),
        camera_mount: Some(mount),
        ..Params::default()
    });
    d.output([0.0; 6]);
    let mut m = nalgebra::Matrix4::<f64>::identity();
    for (i, r) in rows[..6].iter().enumerate() {
        m *= dh(r[0], r[1], r[2], q[i] + r[3]);
    }
    let want: nalgebra::Matrix4<f64> = m * theta_u_pose(&mount).to_homogeneous();
    let got = pose_of(d.out("camera_pose")).to_homogeneous();
    assert!((got - want).amax() < 1e-12, "with eMc: {got} vs {want}");
    // The camera twist of the mounted camera is cVe eJe q̇: check against differences.
    let jac = Matrix6::from_row_slice(d.out("jacobian"));
    let arm = d.block.arm().clone();
    let fd = jacobian_by_differences(&arm, &Vector6::from_column_slice(&q));
    assert!((jac - fd).amax() < 1e-7);
    // Wrong sizes are errors naming the table.
    for bad in [rows[..5].to_vec(), {
        let mut r = rows[..6].to_vec();
        r[2] = vec![0.1, 0.2, 0.3];
        r
    }] {
        let e = ArmPlant::new(Params {
            dh: bad,
            initial_joints: q.to_vec(),
            ..Params::default()
        })
        .err()
        .expect("bad table");
        assert!(e.to_string().contains("dh"), "{e}");
    }
    let e = ArmPlant::new(Params {
        dh: {
            let mut r = rows.clone();
            r[6] = vec![0.1, 0.2];
            r
        },
        initial_joints: q.to_vec(),
        ..Params::default()
    })
    .err()
    .expect("bad flange row");
    assert!(e.to_string().contains("row 7"), "{e}");
}

#[test]
fn contacts_only_with_physics_step() {
    let q0 = Drive::new(Params::default()).q_after_output([0.0; 6]);
    let arm = viper();
    let cam = arm.fmc(&q0).translation.vector;
    // The target card on the camera: a contact when stepping, none when only posing the bodies.
    let on_camera = [cam.x, cam.y, cam.z, 0.0, 0.0, 0.0];
    for (physics, want) in [(Physics::Step, true), (Physics::PoseUpdate, false)] {
        let mut d = Drive::new(Params {
            initial_joints: q0.as_slice().to_vec(),
            base_to_target: on_camera,
            physics,
            ..Params::default()
        });
        let mut any = false;
        for _ in 0..3 {
            d.output([0.0; 6]);
            any |= d.update().contains(&"link_target_contact");
        }
        assert_eq!(any, want, "{physics:?}");
    }
    // A floor above the arm touches its links; one far below does not; neither touches the target.
    for (floor, want) in [(5.0, true), (-5.0, false)] {
        let mut d = Drive::new(Params {
            physics: Physics::Step,
            floor_z: Some(floor),
            ..Params::default()
        });
        for k in 0..3 {
            d.output([0.0; 6]);
            let ev = d.update();
            assert_eq!(
                ev.contains(&"link_scene_contact"),
                want,
                "floor {floor}, tick {k}"
            );
            assert!(
                !ev.contains(&"link_target_contact"),
                "floor {floor}, tick {k}: {ev:?}"
            );
        }
    }
}

#[test]
fn registered_under_its_names() {
    let mut reg = servoflow_core::Registry::new();
    servoflow_arm_plant::register(&mut reg);
    for name in ["arm_plant", "resolved_rate"] {
        assert!(reg.get(name).is_some(), "{name} not registered");
    }
}

#[test]
fn contacts_are_those_of_the_poses_the_tick_outputs() {
    // The target card crosses the camera along the optical axis at 10 m/s: at t = 0.03 s (tick 3)
    // its origin is on the camera centre; 0.1 m (one sample) before or after, the ball (0.03 m)
    // and the card (0.004 m thick) are apart. `update` of tick k moves the bodies towards their
    // poses at t_{k+1} with a rapier step, whose contact detection runs on the poses it starts
    // from: those of t_k (placed by the previous update, or by `allocate` for tick 0), the poses
    // the block outputs at tick k. So the first contact is the event of tick 3 (later ones are
    // the card behind the camera, among the links).
    let q0 = Drive::new(Params::default()).q_after_output([0.0; 6]);
    let f_m_c = viper().fmc(&q0);
    let z_c = f_m_c.rotation * Vector3::z();
    let start = f_m_c.translation.vector + 0.3 * z_c;
    // The card faces the camera: its normal (target z) along the optical axis.
    let r = f_m_c.rotation.scaled_axis();
    let mut d = Drive::new(Params {
        initial_joints: q0.as_slice().to_vec(),
        base_to_target: [start.x, start.y, start.z, r.x, r.y, r.z],
        target_velocity: [-10.0 * z_c.x, -10.0 * z_c.y, -10.0 * z_c.z],
        target_half_size: 0.05,
        physics: Physics::Step,
        ..Params::default()
    });
    let mut contact = Vec::new();
    for _ in 0..8 {
        d.output([0.0; 6]);
        contact.push(d.update().contains(&"link_target_contact"));
    }
    assert_eq!(
        contact[..4],
        [false, false, false, true],
        "contact per tick"
    );
}

#[test]
fn the_last_link_is_a_capsule_to_the_flange() {
    // A 1 cm card halfway between joint 6's origin (the wrist centre) and the flange, 90 mm from
    // each: only the last link's capsule (radius 40 mm, wrist centre to flange) touches it; the
    // camera ball (30 mm, 46 mm off the flange axis) and the forearm (beyond the wrist centre)
    // do not.
    let q0 = Drive::new(Params::default()).q_after_output([0.0; 6]);
    let arm = viper();
    let flange = arm.fme(&q0).translation.vector;
    let mut m = arm.chain.base;
    for (j, qi) in arm.chain.joints.iter().zip(q0.iter()) {
        m = m * j.origin * UnitQuaternion::from_axis_angle(&j.axis, *qi);
    }
    let wrist = m.translation.vector;
    let mid = 0.5 * (wrist + flange);
    assert!(
        (flange - wrist).norm() > 0.15,
        "last link {} m",
        (flange - wrist).norm()
    );
    let cam = arm.fmc(&q0).translation.vector;
    assert!(
        (cam - mid).norm() > 0.03 + 0.02,
        "camera {} m away",
        (cam - mid).norm()
    );
    for (at, want) in [(mid, true), (mid + Vector3::new(0.0, 0.0, 0.5), false)] {
        let mut d = Drive::new(Params {
            initial_joints: q0.as_slice().to_vec(),
            base_to_target: [at.x, at.y, at.z, 0.0, 0.0, 0.0],
            target_half_size: 0.005,
            physics: Physics::Step,
            ..Params::default()
        });
        let mut seen = Vec::new();
        for _ in 0..3 {
            d.output([0.0; 6]);
            seen.push(d.update().contains(&"link_target_contact"));
        }
        assert_eq!(seen, [want; 3], "card at {at:?} (want {want})");
    }
}
