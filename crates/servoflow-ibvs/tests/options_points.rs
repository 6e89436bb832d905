//! The `points` option of the law, the observers and `constant_depth`, and the law's desired
//! pose, changed and checked against closed forms through the block interface (docs/testing.md,
//! "Options coverage"). References: `multipoint.md` §1–2 (desired features of a desired pose,
//! the stacked law) and §4 (one depth observer per point; the DOB stacked over the points, which
//! for N ≥ 2 points off one ray recovers all of v_P), with nalgebra's SVD pseudo-inverse.

#[path = "mutants/common.rs"]
#[allow(dead_code)]
mod common;

use common::{close, jf, pinv_solve, stacked};
use nalgebra::Vector3;
use servoflow_core::params::ParamValues;
use servoflow_core::testkit::Harness;
use servoflow_core::Registry;
use servoflow_ibvs::depth_observer::{self, DepthObserver};
use servoflow_ibvs::disturbance_observer::{self, DisturbanceObserver};
use servoflow_ibvs::ibvs_law::{IbvsLaw, Interaction, Params};

const L: f64 = 800.0;
const DT: f64 = 0.01;

/// Four target points, not coplanar (m, target frame).
fn points() -> Vec<Vec<f64>> {
    vec![
        vec![-0.1, -0.08, 0.0],
        vec![0.12, -0.1, 0.02],
        vec![0.1, 0.11, -0.03],
        vec![-0.09, 0.1, 0.05],
    ]
}

/// The desired features and depths of `pts` seen from cdMo = (Rx(θ), t): cdP = Rx(θ) oP + t,
/// f_d = λ (X/Z, Y/Z) (multipoint.md §2).
fn desired_of(pts: &[Vec<f64>], t: [f64; 3], th: f64) -> (Vec<f64>, Vec<f64>) {
    let (s, c) = th.sin_cos();
    let (mut f, mut z) = (vec![], vec![]);
    for p in pts {
        let q = [
            p[0] + t[0],
            c * p[1] - s * p[2] + t[1],
            s * p[1] + c * p[2] + t[2],
        ];
        f.extend([L * q[0] / q[2], L * q[1] / q[2]]);
        z.push(q[2]);
    }
    (f, z)
}

fn law_output(p: Params, f: &[f64], z: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut hs = Harness::new(Box::new(IbvsLaw::new(p).unwrap()), DT, 1).unwrap();
    hs.inputs[0].as_vector_mut().copy_from_slice(f);
    hs.inputs[1].as_vector_mut().copy_from_slice(z);
    hs.connected[2] = false;
    hs.inputs[3].as_vector_mut().fill(1.0);
    hs.output();
    (
        hs.outputs[0].as_vector().to_vec(),
        hs.outputs[1].as_vector().to_vec(),
    )
}

#[test]
fn desired_pose_and_points_give_the_desired_features_of_the_law() {
    let (t, th, gain) = ([0.02, -0.03, 0.6], 0.3, 0.7);
    let f = [-150.0, -110.0, 160.0, -120.0, 150.0, 170.0, -140.0, 160.0];
    let zhat = [0.9, 1.0, 0.95, 1.05];
    for pts in [points(), points()[..3].to_vec()] {
        let n = pts.len();
        let (fd, zd) = desired_of(&pts, t, th);
        for interaction in [Interaction::Desired, Interaction::Mean] {
            let p = Params {
                focal_px: L,
                gain,
                desired_pose: vec![t[0], t[1], t[2], th, 0.0, 0.0],
                points: pts.clone(),
                interaction,
                ..Default::default()
            };
            let (nu, e) = law_output(p, &f[..2 * n], &zhat[..n]);
            let want_e: Vec<f64> = fd.iter().zip(&f).map(|(a, b)| a - b).collect();
            close(&e, &want_e, 1e-12, "e = f_d − f");
            let jd = stacked(&fd, &zd, L);
            let j = match interaction {
                Interaction::Mean => (stacked(&f[..2 * n], &zhat[..n], L) + jd) * 0.5,
                _ => jd,
            };
            let ke: Vec<f64> = want_e.iter().map(|x| gain * x).collect();
            close(&nu, &pinv_solve(&j, &ke), 1e-9, &format!("ν, N = {n}"));
        }
    }
    // `desired` is ignored once a desired pose is given.
    let base = Params {
        desired_pose: vec![t[0], t[1], t[2], th, 0.0, 0.0],
        points: points(),
        ..Default::default()
    };
    let (_, e) = law_output(base.clone(), &f, &zhat);
    let with_desired = Params {
        desired: vec![1.0; 8],
        ..base
    };
    assert_eq!(law_output(with_desired, &f, &zhat).1, e);
}

/// J_v(f, Z), the translational columns of eq. 2, applied to v.
fn jv_times(f: &[f64], z: f64, v: &Vector3<f64>) -> [f64; 2] {
    let j = jf(f[0], f[1], z, L);
    [
        j[0][0] * v.x + j[0][1] * v.y + j[0][2] * v.z,
        j[1][0] * v.x + j[1][1] * v.y + j[1][2] * v.z,
    ]
}

/// Two samples of a DOB with the first `n` of three points: f0 at tick 0 (w starts at f0, r = 0,
/// ν = 0, so w stays f0), then f1 with f1 − f0 = −J_v(f1, Z) v / h per point. Returns v̂ and r
/// of the second sample: v̂ = −J_v⁺ h r = J_v⁺ J_v v.
fn dob_second_sample(n: usize, v: &Vector3<f64>, h: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let f1 = [60.0, -40.0, -120.0, 90.0, 150.0, 130.0];
    let z = [0.9, 1.1, 1.3];
    let mut f0 = vec![0.0; 2 * n];
    let mut r = vec![0.0; 2 * n];
    for i in 0..n {
        let jv = jv_times(&f1[2 * i..], z[i], v);
        for a in 0..2 {
            r[2 * i + a] = -jv[a] / h;
            f0[2 * i + a] = f1[2 * i + a] - r[2 * i + a];
        }
    }
    let p = disturbance_observer::Params {
        focal_px: L,
        bandwidth: h,
        points: vec![vec![0.0; 3]; n],
        ..Default::default()
    };
    let mut hs = Harness::new(Box::new(DisturbanceObserver::new(p).unwrap()), DT, 1).unwrap();
    hs.inputs[0].as_vector_mut().copy_from_slice(&f0);
    hs.inputs[1].as_vector_mut().copy_from_slice(&z[..n]);
    hs.inputs[2].as_vector_mut().fill(0.0);
    hs.inputs[3].as_vector_mut().fill(1.0);
    hs.step();
    hs.inputs[0].as_vector_mut().copy_from_slice(&f1[..2 * n]);
    hs.output();
    (
        hs.outputs[0].as_vector().to_vec(),
        hs.outputs[1].as_vector().to_vec(),
        r,
    )
}

#[test]
fn disturbance_observer_points_stack_the_estimate() {
    let v = Vector3::new(0.04, -0.03, 0.12);
    let h = 5.0;
    // Three points off one ray: J_v (6 × 3) has rank 3, every component of v_P is recovered.
    let (est, res, r) = dob_second_sample(3, &v, h);
    close(&res, &r, 1e-12, "residual, N = 3");
    close(&est, v.as_slice(), 1e-12, "v̂, N = 3");
    // Two points: still rank 3.
    let (est, _, _) = dob_second_sample(2, &v, h);
    close(&est, v.as_slice(), 1e-12, "v̂, N = 2");
    // One point: only the part of v_P orthogonal to the ray (f, λ) (§4).
    let (est, res, r) = dob_second_sample(1, &v, h);
    close(&res, &r, 1e-12, "residual, N = 1");
    let n = Vector3::new(60.0, -40.0, L).normalize();
    let perp = v - n * v.dot(&n);
    close(&est, perp.as_slice(), 1e-12, "v̂, N = 1");
    assert!((v - perp).norm() > 0.1, "the ray part is not negligible");
}

#[test]
fn depth_observer_points_run_one_observer_per_point() {
    // Three points with their own features, one shared input u = (v_c − v̂_P, ω_c): each output
    // of the 3-point block is, to the bit, that of a 1-point block fed that point (multipoint.md
    // §4), and the three differ.
    let block = |n: usize| {
        let p = depth_observer::Params {
            points: vec![vec![0.0; 3]; n],
            ..Default::default()
        };
        Harness::new(Box::new(DepthObserver::new(p).unwrap()), DT, 1).unwrap()
    };
    let mut all = block(3);
    let mut one: Vec<Harness> = (0..3).map(|_| block(1)).collect();
    let feature = |k: usize, i: usize| {
        let t = k as f64 * DT;
        let b = [40.0, -120.0, 150.0][i];
        [b + 30.0 * t, -0.5 * b - 20.0 * t * t]
    };
    let u = [0.05, -0.03, 0.08, 0.02, -0.04, 0.03];
    let vp = [0.01, 0.02, -0.01];
    let set = |hs: &mut Harness, f: &[f64]| {
        hs.inputs[0].as_vector_mut().copy_from_slice(f);
        hs.inputs[1].as_vector_mut().copy_from_slice(&u);
        hs.inputs[2].as_vector_mut().copy_from_slice(&vp);
        hs.inputs[3].as_vector_mut().fill(1.0);
    };
    for k in 0..40 {
        let f: Vec<f64> = (0..3).flat_map(|i| feature(k, i)).collect();
        set(&mut all, &f);
        all.output();
        for (i, hs) in one.iter_mut().enumerate() {
            set(hs, &feature(k, i));
            hs.output();
            assert_eq!(all.outputs[0].as_vector()[i], hs.outputs[0].as_vector()[0]);
            assert_eq!(
                &all.outputs[1].as_vector()[3 * i..3 * i + 3],
                hs.outputs[1].as_vector()
            );
            assert_eq!(all.outputs[2].as_vector()[i], hs.outputs[2].as_vector()[0]);
            hs.update();
        }
        all.update();
    }
    let z = all.outputs[0].as_vector();
    assert!(z[0] != z[1] && z[1] != z[2], "{z:?}");
}

/// A block of this crate built from TOML params, as a pipeline would.
fn build(ty: &str, params: &str) -> Result<Harness, String> {
    let mut reg = Registry::new();
    servoflow_ibvs::register(&mut reg);
    let bt = reg.get(ty).unwrap();
    let table: toml::Table = params.parse().unwrap();
    let given: Vec<(String, toml::Value)> = table.into_iter().collect();
    let b =
        (bt.build)(&ParamValues::from_checked(&bt.params, &given)).map_err(|e| e.to_string())?;
    Harness::new(b, DT, 1)
}

#[test]
fn constant_depth_points_set_the_number_of_depths() {
    for (pts, n) in [
        ("[[0.0, 0.0, 0.0]]", 1),
        ("[[0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.1]]", 3),
    ] {
        let mut hs = build("constant_depth", &format!("depth = 0.7\npoints = {pts}")).unwrap();
        hs.output();
        assert_eq!(hs.outputs[0].as_vector(), vec![0.7; n].as_slice());
    }
    // The observers' and the law's ports follow N too.
    for ty in ["depth_observer", "disturbance_observer"] {
        let hs = build(ty, "points = [[0.1, 0.0, 0.0], [0.0, 0.1, 0.0]]").unwrap();
        assert_eq!(hs.inputs[0].as_vector().len(), 4, "{ty}: feature");
    }
    let e = build("constant_depth", "points = [[0.1, 0.0]]")
        .err()
        .expect("refused");
    assert!(e.contains("points"), "{e}");
}
