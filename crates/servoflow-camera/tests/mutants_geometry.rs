//! geometry.rs against a projection written out here: card point (a, b) → world
//! p_T + R_T (a, b, 0) → camera R_Cᵀ (p_W − p_C) → f = λ (X/Z, Y/Z), with the rotations built by
//! Rodrigues' formula from axis–angle (not from nalgebra's quaternions, which the code uses).
//! Bounds 1e-9 px / 1e-12 m: the references are exact up to rounding.

use servoflow_camera::geometry::{card_homography, exact_flow, pose, project, unproject};

/// [qw, qx, qy, qz] of a rotation by `angle` about the unit `axis`, scaled by `s` (the code must
/// normalise it).
fn quat(axis: [f64; 3], angle: f64, s: f64) -> [f64; 4] {
    let (sn, c) = (0.5 * angle).sin_cos();
    [s * c, s * sn * axis[0], s * sn * axis[1], s * sn * axis[2]]
}

/// Rodrigues: R = I + sin θ K + (1 − cos θ) K².
fn rot(axis: [f64; 3], angle: f64) -> [[f64; 3]; 3] {
    let [x, y, z] = axis;
    let k = [[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]];
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let k2: f64 = (0..3).map(|l| k[i][l] * k[l][j]).sum();
            r[i][j] =
                if i == j { 1.0 } else { 0.0 } + angle.sin() * k[i][j] + (1.0 - angle.cos()) * k2;
        }
    }
    r
}

fn mul(r: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2])
}

fn mul_t(r: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| r[0][i] * v[0] + r[1][i] * v[1] + r[2][i] * v[2])
}

fn unit(v: [f64; 3]) -> [f64; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    v.map(|x| x / n)
}

struct Scene {
    cam: Vec<f64>,
    tgt: Vec<f64>,
    rc: [[f64; 3]; 3],
    pc: [f64; 3],
    rt: [[f64; 3]; 3],
    pt: [f64; 3],
}

fn scene(pc: [f64; 3], ac: [f64; 3], thc: f64, pt: [f64; 3], at: [f64; 3], tht: f64) -> Scene {
    let (ac, at) = (unit(ac), unit(at));
    let qc = quat(ac, thc, 2.5);
    let qt = quat(at, tht, 0.4);
    Scene {
        cam: vec![pc[0], pc[1], pc[2], qc[0], qc[1], qc[2], qc[3]],
        tgt: vec![pt[0], pt[1], pt[2], qt[0], qt[1], qt[2], qt[3]],
        rc: rot(ac, thc),
        pc,
        rt: rot(at, tht),
        pt,
    }
}

/// The camera-frame point of card point (a, b).
fn cam_point(s: &Scene, a: f64, b: f64) -> [f64; 3] {
    let w = mul(&s.rt, [a, b, 0.0]);
    let pw = [s.pt[0] + w[0], s.pt[1] + w[1], s.pt[2] + w[2]];
    mul_t(&s.rc, [pw[0] - s.pc[0], pw[1] - s.pc[1], pw[2] - s.pc[2]])
}

fn scenes() -> Vec<Scene> {
    vec![
        // Camera at the origin looking along +z; the card 1 m ahead, turned 90° about z.
        scene(
            [0.0; 3],
            [0.0, 0.0, 1.0],
            0.0,
            [0.1, -0.05, 1.0],
            [0.0, 0.0, 1.0],
            std::f64::consts::FRAC_PI_2,
        ),
        // Both moved and tilted.
        scene(
            [0.2, -0.1, 0.3],
            [1.0, 2.0, -0.5],
            0.3,
            [0.35, 0.05, 1.4],
            [-0.3, 1.0, 0.2],
            0.5,
        ),
    ]
}

#[test]
fn pose_normalises_the_quaternion() {
    let (q, t) = pose(&[1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 4.0]);
    assert_eq!(t.as_slice(), &[1.0, 2.0, 3.0]);
    // (0, 0, 0, 4) normalised: π about z maps x to −x.
    let x = q * nalgebra::Vector3::x();
    assert!((x - nalgebra::Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-15);
    let axis = unit([1.0, -2.0, 0.5]);
    let qa = quat(axis, 0.7, 3.0);
    let (q, _) = pose(&[0.0, 0.0, 0.0, qa[0], qa[1], qa[2], qa[3]]);
    let r = rot(axis, 0.7);
    for (i, e) in [
        nalgebra::Vector3::x(),
        nalgebra::Vector3::y(),
        nalgebra::Vector3::z(),
    ]
    .iter()
    .enumerate()
    {
        let got = q * e;
        for j in 0..3 {
            assert!((got[j] - r[j][i]).abs() < 1e-14);
        }
    }
}

#[test]
fn the_homography_maps_card_points_to_their_projection_and_depth() {
    let l = 640.0;
    for s in scenes() {
        let h = card_homography(&s.cam, &s.tgt, l);
        for (a, b) in [(0.0, 0.0), (0.03, -0.02), (-0.05, 0.04)] {
            let c = cam_point(&s, a, b);
            let hv = h * nalgebra::Vector3::new(a, b, 1.0);
            assert!((hv.z - c[2]).abs() < 1e-12, "depth {} vs {}", hv.z, c[2]);
            let f = project(&h, a, b).unwrap();
            let want = [l * c[0] / c[2], l * c[1] / c[2]];
            assert!(
                (f[0] - want[0]).abs() < 1e-9 && (f[1] - want[1]).abs() < 1e-9,
                "{f:?} vs {want:?}"
            );
            let back = unproject(&h, f).unwrap();
            assert!(
                (back[0] - a).abs() < 1e-12 && (back[1] - b).abs() < 1e-12,
                "{back:?}"
            );
        }
    }
    // The first scene by hand: e_x = (0, 1, 0), e_y = (−1, 0, 0), o = (0.1, −0.05, 1).
    let h = card_homography(&scenes()[0].cam, &scenes()[0].tgt, l);
    let want = [[0.0, -l, 0.1 * l], [l, 0.0, -0.05 * l], [0.0, 0.0, 1.0]];
    for i in 0..3 {
        for j in 0..3 {
            assert!(
                (h[(i, j)] - want[i][j]).abs() < 1e-12,
                "H[{i}][{j}] = {}",
                h[(i, j)]
            );
        }
    }
}

#[test]
fn points_behind_or_at_the_camera_do_not_project() {
    let h = nalgebra::Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
    // (a, b, 1) ↦ (a, b, 1): depth 1.
    assert_eq!(project(&h, 3.0, -4.0), Some([3.0, -4.0]));
    let behind = nalgebra::Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0);
    assert_eq!(project(&behind, 3.0, -4.0), None);
    // Depth exactly 0, and just above the 1e-9 m floor.
    let z = |d: f64| nalgebra::Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, d);
    assert_eq!(project(&z(0.0), 3.0, -4.0), None);
    assert_eq!(project(&z(1e-10), 3.0, -4.0), None);
    // The floor itself is excluded (depth > 1e-9 m, strictly): q_z = 0·a + 0·b + d = d exactly.
    assert_eq!(project(&z(1e-9), 3.0, -4.0), None);
    assert!(project(&z(1e-9f64.next_up()), 3.0, -4.0).is_some());
    let f = project(&z(1e-8), 1e-8, 2e-8).unwrap();
    assert!((f[0] - 1.0).abs() < 1e-12 && (f[1] - 2.0).abs() < 1e-12);
    // A singular homography, and a ray parallel to the card (q_z = 0), do not unproject.
    let sing = nalgebra::Matrix3::new(1.0, 2.0, 0.0, 2.0, 4.0, 0.0, 0.0, 0.0, 1.0);
    assert_eq!(unproject(&sing, [1.0, 1.0]), None);
    // H⁻¹ (f, 1) = (f_u, f_v, 1 − f_u) for this H: q_z = 0 at f_u = 1.
    let par = nalgebra::Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0);
    assert_eq!(unproject(&par, [1.0, 5.0]), None);
    let got = unproject(&par, [0.5, 5.0]).unwrap();
    assert!(
        (got[0] - 1.0).abs() < 1e-15 && (got[1] - 10.0).abs() < 1e-15,
        "{got:?}"
    );
    assert!(exact_flow(&sing, &h, [1.0, 1.0]).is_none());
}

/// exact_flow: the card point under f_prev, seen through the current homography.
#[test]
fn exact_flow_follows_the_card_point() {
    let l = 800.0;
    let s0 = &scenes()[1];
    let s1 = scene(
        [0.21, -0.1, 0.31],
        [1.0, 2.0, -0.5],
        0.32,
        [0.34, 0.06, 1.38],
        [-0.3, 1.0, 0.2],
        0.52,
    );
    let (h0, h1) = (
        card_homography(&s0.cam, &s0.tgt, l),
        card_homography(&s1.cam, &s1.tgt, l),
    );
    let (a, b) = (0.02, -0.03);
    let c0 = cam_point(s0, a, b);
    let c1 = cam_point(&s1, a, b);
    let f0 = [l * c0[0] / c0[2], l * c0[1] / c0[2]];
    let f1 = exact_flow(&h0, &h1, f0).unwrap();
    let want = [l * c1[0] / c1[2], l * c1[1] / c1[2]];
    assert!(
        (f1[0] - want[0]).abs() < 1e-9 && (f1[1] - want[1]).abs() < 1e-9,
        "{f1:?} vs {want:?}"
    );
    assert!(
        (f1[0] - f0[0]).abs() > 1.0,
        "the pose change must move the point"
    );
}
