//! `target_geometry`: points and θu poses read from parameters, and the desired features
//! f_d,i = λ (X_i/Z_i, Y_i/Z_i), Z_d,i = Z_i of cdP_i = cdRo oP_i + cdto (multipoint.md §2),
//! against a rotation written here with Rodrigues' formula.

use servoflow_ibvs::target_geometry::{desired_from_pose, read_points, read_pose};

/// R = I + sin θ [u]× + (1 − cos θ) [u]×², θu = `w`.
fn rodrigues(w: [f64; 3]) -> [[f64; 3]; 3] {
    let th = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
    let u = [w[0] / th, w[1] / th, w[2] / th];
    let k = [[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]];
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let k2: f64 = (0..3).map(|l| k[i][l] * k[l][j]).sum();
            r[i][j] = f64::from(u8::from(i == j)) + th.sin() * k[i][j] + (1.0 - th.cos()) * k2;
        }
    }
    r
}

#[test]
fn desired_features_of_a_rotated_pose() {
    let rows = vec![
        vec![-0.1, -0.05, 0.02],
        vec![0.12, -0.1, -0.03],
        vec![0.05, 0.11, 0.0],
    ];
    let pts = read_points("points", &rows).unwrap();
    assert_eq!(pts.len(), 3);
    for (p, r) in pts.iter().zip(&rows) {
        assert_eq!(p.as_slice(), r.as_slice());
    }
    let pose6 = [0.03, -0.02, 0.8, 0.2, -0.3, 0.4];
    let pose = read_pose("desired_pose", &pose6).unwrap();
    let rot = rodrigues([pose6[3], pose6[4], pose6[5]]);
    let m = pose.0.to_rotation_matrix();
    for i in 0..3 {
        for j in 0..3 {
            assert!((m[(i, j)] - rot[i][j]).abs() < 1e-15, "R[{i}][{j}]");
        }
        assert_eq!(pose.1[i], pose6[i]);
    }
    let lambda = 650.0;
    let (f, z) = desired_from_pose(&pose, &pts, lambda).unwrap();
    assert_eq!((f.len(), z.len()), (6, 3));
    for (i, r) in rows.iter().enumerate() {
        let c: Vec<f64> = (0..3)
            .map(|a| (0..3).map(|b| rot[a][b] * r[b]).sum::<f64>() + pose6[a])
            .collect();
        assert!((z[i] - c[2]).abs() < 1e-15, "Z[{i}]");
        assert!((f[2 * i] - lambda * c[0] / c[2]).abs() < 1e-12, "x[{i}]");
        assert!(
            (f[2 * i + 1] - lambda * c[1] / c[2]).abs() < 1e-12,
            "y[{i}]"
        );
    }
}

#[test]
fn a_point_on_or_behind_the_image_plane_is_an_error() {
    let pose = read_pose("desired_pose", &[0.0, 0.0, 0.5, 0.0, 0.0, 0.0]).unwrap();
    for (zp, ok) in [(-0.4, true), (-0.5, false), (-0.7, false)] {
        let pts = read_points("points", &[vec![0.0, 0.0, 0.1], vec![0.1, 0.0, zp]]).unwrap();
        let r = desired_from_pose(&pose, &pts, 800.0);
        assert_eq!(r.is_ok(), ok, "Z = {}", 0.5 + zp);
        if let Err(e) = r {
            let msg = e.to_string();
            assert!(
                msg.contains("desired_pose") && msg.contains("point 1"),
                "{msg}"
            );
        }
    }
}

#[test]
fn wrong_sizes_are_errors_naming_the_parameter() {
    let e = read_points("points", &[]).unwrap_err().to_string();
    assert!(e.contains("points") && e.contains("at least one"), "{e}");
    let e = read_points("pts", &[vec![0.0; 3], vec![1.0; 4]])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("pts") && e.contains("point 1") && e.contains("4 numbers"),
        "{e}"
    );
    for n in [5, 7] {
        let e = read_pose("cdmo", &vec![0.0; n]).unwrap_err().to_string();
        assert!(
            e.contains("cdmo") && e.contains(&format!("{n} numbers")),
            "{e}"
        );
    }
    assert!(read_pose("cdmo", &[0.0; 6]).is_ok());
}
