//! kinematic_plant.rs through its `Block` interface against closed forms: the camera's screw
//! motion (ν = (v_x, 0, v_z, 0, 0, w) from the identity orientation), the target on its
//! trajectory with a constant angular velocity about the same axis as its initial rotation (so the
//! angles add), and the ground-truth outputs Rᵀ(P − c), Rᵀ Ṗ written out by hand.
//! Ports: input twist; outputs camera_pose, target_pose, depth, target_velocity, target_camera;
//! events camera_target_contact, input_nonfinite.

use servoflow_core::testkit::Harness;
use servoflow_core::{Events, Inputs, Outputs, Tick};
use servoflow_plant::kinematic_plant::{KinematicPlant, Params, Physics, TrajectoryKind};

const DT: f64 = 0.01;

fn tick(k: u64) -> Tick {
    Tick {
        k,
        t: k as f64 * DT,
        dt: DT,
    }
}

/// output then update at tick k; the events raised (contact, nonfinite).
fn step(hs: &mut Harness, k: u64) -> [bool; 2] {
    let mut flags = [false; 2];
    let t = tick(k);
    hs.block.output(
        &t,
        &Inputs::new(&hs.inputs, &hs.connected),
        &mut Outputs::new(&mut hs.outputs),
        &mut Events::new(&mut flags),
    );
    hs.block.update(
        &t,
        &Inputs::new(&hs.inputs, &hs.connected),
        &mut Events::new(&mut flags),
    );
    flags
}

fn output(hs: &mut Harness, k: u64) {
    let mut flags = [false; 2];
    hs.block.output(
        &tick(k),
        &Inputs::new(&hs.inputs, &hs.connected),
        &mut Outputs::new(&mut hs.outputs),
        &mut Events::new(&mut flags),
    );
}

fn close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        assert!((x - y).abs() <= tol, "{what}: {a:?} vs {b:?}");
    }
}

#[test]
fn camera_screw_motion_and_ground_truth_outputs() {
    let (c0, vp, p0) = ([0.1, -0.2, 0.05], [0.02, -0.01, 0.03], [0.3, 0.1, 1.2]);
    let p = Params {
        trajectory: TrajectoryKind::ConstantVelocity,
        offset: p0,
        velocity: vp,
        camera_position: c0,
        ..Default::default()
    };
    let mut hs = Harness::new(Box::new(KinematicPlant::new(p).unwrap()), DT, 1).unwrap();
    let (vx, vz, w) = (0.2, -0.1, 0.5);
    hs.inputs[0]
        .as_vector_mut()
        .copy_from_slice(&[vx, 0.0, vz, 0.0, 0.0, w]);
    // Tick 0: camera at c0, identity orientation.
    output(&mut hs, 0);
    close(
        hs.outputs[0].as_vector(),
        &[c0[0], c0[1], c0[2], 1.0, 0.0, 0.0, 0.0],
        0.0,
        "camera pose",
    );
    close(
        hs.outputs[1].as_vector(),
        &[p0[0], p0[1], p0[2], 1.0, 0.0, 0.0, 0.0],
        0.0,
        "target pose",
    );
    let rel: Vec<f64> = (0..3).map(|i| p0[i] - c0[i]).collect();
    close(hs.outputs[2].as_vector(), &[rel[2]], 1e-15, "depth");
    close(hs.outputs[4].as_vector(), &rel, 1e-15, "target in camera");
    close(hs.outputs[3].as_vector(), &vp, 1e-15, "target velocity");
    // k ticks of the same twist: the camera turned by θ = w k dt about z, moved on the circle.
    let k = 7u64;
    for j in 0..k {
        assert_eq!(step(&mut hs, j), [false, false]);
    }
    output(&mut hs, k);
    let t = k as f64 * DT;
    let th = w * t;
    let c = [
        c0[0] + vx * th.sin() / w,
        c0[1] + vx * (1.0 - th.cos()) / w,
        c0[2] + vz * t,
    ];
    let cam = hs.outputs[0].as_vector().to_vec();
    close(&cam[..3], &c, 1e-14, "camera position");
    close(
        &cam[3..],
        &[(0.5 * th).cos(), 0.0, 0.0, (0.5 * th).sin()],
        1e-14,
        "camera rotation",
    );
    // Ground truth in the camera frame: Rᵀ (P − c), R = rotation by θ about z.
    let pt = [p0[0] + vp[0] * t, p0[1] + vp[1] * t, p0[2] + vp[2] * t];
    let d = [pt[0] - c[0], pt[1] - c[1], pt[2] - c[2]];
    let (s, co) = th.sin_cos();
    let local = |x: [f64; 3]| [co * x[0] + s * x[1], -s * x[0] + co * x[1], x[2]];
    close(
        hs.outputs[4].as_vector(),
        &local(d),
        1e-14,
        "target in camera",
    );
    close(hs.outputs[2].as_vector(), &[d[2]], 1e-14, "depth");
    close(
        hs.outputs[3].as_vector(),
        &local(vp),
        1e-15,
        "target velocity",
    );
    close(
        &hs.outputs[1].as_vector()[..3],
        &pt,
        1e-15,
        "target position",
    );
}

#[test]
fn target_rotation_adds_its_angular_velocity_to_the_initial_pose() {
    let (th0, wz) = (0.4, 0.9);
    let p = Params {
        trajectory: TrajectoryKind::Displacement,
        target_initial_pose: vec![0.1, 0.2, 1.0, 0.0, 0.0, th0],
        velocity: [0.0, 0.0, 0.1],
        amplitude: [0.05, 0.0, 0.0],
        omega: [2.0, 0.0, 0.0],
        target_angular_velocity: [0.0, 0.0, wz],
        ..Default::default()
    };
    let mut hs = Harness::new(Box::new(KinematicPlant::new(p).unwrap()), DT, 1).unwrap();
    hs.inputs[0].as_vector_mut().copy_from_slice(&[0.0; 6]);
    for k in [0u64, 25] {
        let t = k as f64 * DT;
        output(&mut hs, k);
        let a = 0.5 * (th0 + wz * t);
        let want = [
            0.1 + 0.05 * (2.0 * t).sin(),
            0.2,
            1.0 + 0.1 * t,
            a.cos(),
            0.0,
            0.0,
            a.sin(),
        ];
        close(
            hs.outputs[1].as_vector(),
            &want,
            1e-14,
            &format!("target pose at t = {t}"),
        );
        if k == 0 {
            for j in 0..25 {
                step(&mut hs, j);
            }
        }
    }
    // Displacement without an initial pose starts at `offset`.
    let p = Params {
        trajectory: TrajectoryKind::Displacement,
        offset: [0.3, -0.1, 0.8],
        ..Default::default()
    };
    let mut hs = Harness::new(Box::new(KinematicPlant::new(p).unwrap()), DT, 1).unwrap();
    output(&mut hs, 0);
    close(
        &hs.outputs[1].as_vector()[..3],
        &[0.3, -0.1, 0.8],
        0.0,
        "start at offset",
    );
}

#[test]
fn a_non_finite_twist_holds_the_camera() {
    let p = Params {
        camera_position: [0.0, 0.0, 0.2],
        ..Default::default()
    };
    let mut hs = Harness::new(Box::new(KinematicPlant::new(p).unwrap()), DT, 1).unwrap();
    hs.inputs[0]
        .as_vector_mut()
        .copy_from_slice(&[0.1, 0.0, 0.0, 0.0, f64::NAN, 0.0]);
    assert_eq!(step(&mut hs, 0), [false, true]);
    output(&mut hs, 1);
    close(
        hs.outputs[0].as_vector(),
        &[0.0, 0.0, 0.2, 1.0, 0.0, 0.0, 0.0],
        0.0,
        "held",
    );
}

/// physics = step: a target card (half thickness 2 mm) coming at 1 m/s towards a camera ball of
/// radius 3 cm from 0.2 m. Update k hands rapier the poses of t_{k+1}; rapier's step detects
/// intersections on the poses it holds before integrating them, those of t_k (set by update
/// k − 1). So the first contact is the first k with 0.2 − k·0.01 < 0.032: k = 17 (2 mm inside;
/// k = 16 leaves 8 mm). Without `step`, no contact is ever reported.
#[test]
fn step_physics_reports_the_contact_on_its_tick() {
    for physics in [Physics::Step, Physics::PoseUpdate] {
        let p = Params {
            trajectory: TrajectoryKind::ConstantVelocity,
            offset: [0.0, 0.0, 0.2],
            velocity: [0.0, 0.0, -1.0],
            physics,
            ..Default::default()
        };
        let mut hs = Harness::new(Box::new(KinematicPlant::new(p).unwrap()), DT, 1).unwrap();
        hs.inputs[0].as_vector_mut().copy_from_slice(&[0.0; 6]);
        let first = (0..30).find(|k| step(&mut hs, *k)[0]);
        let want = if physics == Physics::Step {
            Some(17)
        } else {
            None
        };
        assert_eq!(first, want, "{physics:?}");
    }
}

#[test]
fn bad_parameters_are_refused() {
    let wp = |rows: Vec<Vec<f64>>| Params {
        trajectory: TrajectoryKind::Waypoints,
        waypoints: rows,
        ..Default::default()
    };
    assert!(KinematicPlant::new(wp(vec![vec![0.0, 0.0, 0.0, 1.0], vec![1.0, 0.0, 0.0]])).is_err());
    assert!(KinematicPlant::new(wp(vec![vec![0.0, 0.0, 0.0, 1.0]])).is_err());
    let ok =
        KinematicPlant::new(wp(vec![vec![0.0, 0.0, 0.0, 1.0], vec![2.0, 2.0, 0.0, 1.0]])).unwrap();
    let mut hs = Harness::new(Box::new(ok), DT, 1).unwrap();
    output(&mut hs, 50);
    close(
        &hs.outputs[1].as_vector()[..3],
        &[0.5, 0.0, 1.0],
        1e-15,
        "waypoints at 0.5 s",
    );
    close(
        hs.outputs[3].as_vector(),
        &[1.0, 0.0, 0.0],
        1e-15,
        "waypoint velocity",
    );
    let pose = |v: Vec<f64>| Params {
        target_initial_pose: v,
        ..Default::default()
    };
    assert!(KinematicPlant::new(pose(vec![0.0; 5])).is_err());
    assert!(KinematicPlant::new(pose(vec![0.0; 6])).is_ok());
    let csv = Params {
        trajectory: TrajectoryKind::Csv,
        csv: "/nonexistent/servoflow-trajectory.csv".into(),
        ..Default::default()
    };
    assert!(KinematicPlant::new(csv).is_err());
    // The sinusoid form by its four parameters.
    let p = Params {
        offset: [0.0, 0.0, 1.0],
        amplitude: [0.1, 0.2, 0.0],
        omega: [1.0, 2.0, 0.0],
        phase: [0.0, 0.5, 0.0],
        ..Default::default()
    };
    let mut hs = Harness::new(Box::new(KinematicPlant::new(p).unwrap()), DT, 1).unwrap();
    output(&mut hs, 30);
    let t: f64 = 0.3;
    close(
        &hs.outputs[1].as_vector()[..3],
        &[0.1 * t.sin(), 0.2 * (2.0 * t + 0.5).sin(), 1.0],
        1e-15,
        "sinusoid",
    );
    let plant = KinematicPlant::new(Params::default()).unwrap();
    assert_eq!(plant.camera().translation, nalgebra::Vector3::zeros());
}

/// The target position and velocity outputs at tick k (target_pose's translation, the ground-truth
/// velocity; the camera stays at the origin with identity orientation, so both are world values).
fn target_at(hs: &mut Harness, k: u64) -> (Vec<f64>, Vec<f64>) {
    output(hs, k);
    (
        hs.outputs[1].as_vector()[..3].to_vec(),
        hs.outputs[3].as_vector().to_vec(),
    )
}

/// waypoints and csv: piecewise linear through the timed points, velocity the slope of the
/// segment, held (velocity 0) before the first and after the last time. Rows t = 0.1, 0.3, 0.7 s
/// to (0, 0, 1), (0.2, −0.1, 1.2), (0.2, 0.3, 1.0): at t = 0.2 s the first segment's middle, at
/// 0.5 s the second's.
#[test]
fn waypoints_and_csv_are_piecewise_linear_and_held_outside() {
    let rows = [
        [0.1, 0.0, 0.0, 1.0],
        [0.3, 0.2, -0.1, 1.2],
        [0.7, 0.2, 0.3, 1.0],
    ];
    let path = std::env::temp_dir().join(format!(
        "servoflow-options-trajectory-{}.csv",
        std::process::id()
    ));
    let mut text = String::from("t,x,y,z\n# a comment\n");
    for r in rows {
        text += &format!("{},{},{},{}\n", r[0], r[1], r[2], r[3]);
    }
    std::fs::write(&path, text).unwrap();
    let csv = Params {
        trajectory: TrajectoryKind::Csv,
        csv: path.display().to_string(),
        ..Default::default()
    };
    let wp = Params {
        trajectory: TrajectoryKind::Waypoints,
        waypoints: rows.iter().map(|r| r.to_vec()).collect(),
        ..Default::default()
    };
    for (what, p) in [("csv", csv), ("waypoints", wp)] {
        let mut hs = Harness::new(Box::new(KinematicPlant::new(p).unwrap()), DT, 1).unwrap();
        hs.inputs[0].as_vector_mut().copy_from_slice(&[0.0; 6]);
        for (k, pos, vel) in [
            (0, [0.0, 0.0, 1.0], [0.0; 3]),
            (20, [0.1, -0.05, 1.1], [1.0, -0.5, 1.0]),
            (50, [0.2, 0.1, 1.1], [0.0, 1.0, -0.5]),
            (90, [0.2, 0.3, 1.0], [0.0; 3]),
        ] {
            let (p, v) = target_at(&mut hs, k);
            close(&p, &pos, 1e-12, &format!("{what}: position at tick {k}"));
            close(&v, &vel, 1e-12, &format!("{what}: velocity at tick {k}"));
        }
    }
    // A row that is not 4 numbers is refused with the file and the line.
    std::fs::write(&path, "t,x,y,z\n0,0,0,1\n1,0,0\n").unwrap();
    let e = KinematicPlant::new(Params {
        trajectory: TrajectoryKind::Csv,
        csv: path.display().to_string(),
        ..Default::default()
    })
    .err()
    .expect("refused");
    assert!(e.contains(&format!("{}:3", path.display())), "{e}");
    std::fs::remove_file(&path).ok();
}
