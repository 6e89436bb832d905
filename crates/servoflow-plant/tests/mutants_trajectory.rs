//! trajectory.rs against its closed forms evaluated by hand per axis (distinct parameters on each
//! axis, so a swapped index or a dropped term shows), velocities also against central differences
//! of the positions, and the CSV reader on files with a header, comments and bad rows.

use nalgebra::Vector3;
use servoflow_plant::trajectory::Trajectory;

fn v3(x: f64, y: f64, z: f64) -> Vector3<f64> {
    Vector3::new(x, y, z)
}

fn close(a: &Vector3<f64>, b: &Vector3<f64>, tol: f64, what: &str) {
    assert!((a - b).norm() <= tol, "{what}: {a} vs {b}");
}

/// The derivative of the position, by central differences (error O(h²) ≈ 1e-10 here).
fn fd(tr: &Trajectory, t: f64) -> Vector3<f64> {
    let h = 1e-5;
    (tr.at(t + h).0 - tr.at(t - h).0) / (2.0 * h)
}

#[test]
fn sinusoid_per_axis() {
    let tr = Trajectory::Sinusoid {
        offset: v3(0.1, -0.2, 1.5),
        amplitude: v3(0.3, 0.2, -0.25),
        omega: v3(0.4, 1.1, 2.3),
        phase: v3(0.5, -0.7, 1.2),
    };
    for t in [0.0, 0.8, 3.7] {
        let (p, v) = tr.at(t);
        let want_p = v3(
            0.1 + 0.3 * (0.4 * t + 0.5f64).sin(),
            -0.2 + 0.2 * (1.1 * t - 0.7f64).sin(),
            1.5 - 0.25 * (2.3 * t + 1.2f64).sin(),
        );
        let want_v = v3(
            0.3 * 0.4 * (0.4 * t + 0.5f64).cos(),
            0.2 * 1.1 * (1.1 * t - 0.7f64).cos(),
            -0.25 * 2.3 * (2.3 * t + 1.2f64).cos(),
        );
        close(&p, &want_p, 1e-15, "P");
        close(&v, &want_v, 1e-15, "Ṗ");
        close(&v, &fd(&tr, t), 1e-9, "Ṗ vs differences");
    }
}

#[test]
fn constant_velocity() {
    let tr = Trajectory::ConstantVelocity {
        offset: v3(1.0, -2.0, 0.5),
        velocity: v3(0.1, 0.2, -0.3),
    };
    let (p, v) = tr.at(2.5);
    close(&p, &v3(1.25, -1.5, -0.25), 1e-15, "P");
    close(&v, &v3(0.1, 0.2, -0.3), 0.0, "Ṗ");
}

#[test]
fn displacement_per_axis() {
    let tr = Trajectory::Displacement {
        start: v3(0.15, -0.1, 1.0),
        velocity: v3(0.05, -0.02, 0.03),
        amplitude: v3(0.1, 0.05, 0.2),
        omega: v3(1.0, 1.5, 0.7),
        phase: v3(0.3, 1.2, -0.4),
    };
    let (a, w, ph) = ([0.1, 0.05, 0.2], [1.0, 1.5, 0.7], [0.3, 1.2, -0.4]);
    let (s, vel) = ([0.15, -0.1, 1.0], [0.05, -0.02, 0.03]);
    for t in [0.0, 1.3, 4.0] {
        let (p, v) = tr.at(t);
        for i in 0..3 {
            let want = s[i] + vel[i] * t + a[i] * ((w[i] * t + ph[i]).sin() - ph[i].sin());
            let want_v = vel[i] + a[i] * w[i] * (w[i] * t + ph[i]).cos();
            assert!(
                (p[i] - want).abs() < 1e-15,
                "t {t} axis {i}: {} vs {want}",
                p[i]
            );
            assert!(
                (v[i] - want_v).abs() < 1e-15,
                "t {t} axis {i}: {} vs {want_v}",
                v[i]
            );
        }
        close(&v, &fd(&tr, t), 1e-9, "Ṗ vs differences");
    }
}

#[test]
fn waypoints_segments_and_ends() {
    let tr = Trajectory::waypoints(&[
        [1.0, 0.0, 0.0, 1.0],
        [2.0, 1.0, -1.0, 1.0],
        [4.0, 1.0, 3.0, 0.0],
        [4.5, -1.0, 3.0, 0.5],
    ])
    .unwrap();
    // Held before the first and after the last time, with zero velocity.
    for (t, want) in [
        (0.0, v3(0.0, 0.0, 1.0)),
        (1.0, v3(0.0, 0.0, 1.0)),
        (4.5, v3(-1.0, 3.0, 0.5)),
        (9.0, v3(-1.0, 3.0, 0.5)),
    ] {
        let (p, v) = tr.at(t);
        close(&p, &want, 0.0, "held");
        close(&v, &Vector3::zeros(), 0.0, "held velocity");
    }
    // Inside each segment: linear, with the segment's slope.
    for (t, wp, wv) in [
        (1.25, v3(0.25, -0.25, 1.0), v3(1.0, -1.0, 0.0)),
        (2.0, v3(1.0, -1.0, 1.0), v3(0.0, 2.0, -0.5)),
        (3.0, v3(1.0, 1.0, 0.5), v3(0.0, 2.0, -0.5)),
        (4.25, v3(0.0, 3.0, 0.25), v3(-4.0, 0.0, 1.0)),
    ] {
        let (p, v) = tr.at(t);
        close(&p, &wp, 1e-15, &format!("P({t})"));
        close(&v, &wv, 1e-15, &format!("Ṗ({t})"));
    }
    // Construction checks.
    assert!(Trajectory::waypoints(&[[0.0, 0.0, 0.0, 0.0]]).is_err());
    assert!(Trajectory::waypoints(&[]).is_err());
    assert!(
        Trajectory::waypoints(&[[0.0; 4], [1.0, 0.0, 0.0, 0.0], [0.5, 0.0, 0.0, 0.0]]).is_err()
    );
    assert!(Trajectory::waypoints(&[[0.0; 4], [f64::NAN, 0.0, 0.0, 0.0]]).is_err());
    assert!(Trajectory::waypoints(&[[0.0; 4], [1e-9, 0.0, 0.0, 0.0]]).is_ok());
}

fn csv(name: &str, text: &str) -> String {
    let dir = std::env::temp_dir().join(format!("servoflow-plant-mutants-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

#[test]
fn csv_reader() {
    let good = csv(
        "good.csv",
        "t,x,y,z\n# a comment\n\n0, 0, 0, 1\n 2.0,2.0,0,1 \n",
    );
    let tr = Trajectory::from_csv(&good).unwrap();
    assert_eq!(
        tr,
        Trajectory::Waypoints {
            t: vec![0.0, 2.0],
            p: vec![v3(0.0, 0.0, 1.0), v3(2.0, 0.0, 1.0)]
        }
    );
    let e = Trajectory::from_csv(&csv("three.csv", "t,x,y,z\n0,0,0,1\n1,2,3\n")).unwrap_err();
    assert!(
        e.ends_with("three.csv:3: expected 4 finite numbers t,x,y,z"),
        "{e}"
    );
    let e = Trajectory::from_csv(&csv("inf.csv", "0,0,0,1\n1,2,3,inf\n")).unwrap_err();
    assert!(e.contains("inf.csv:2:"), "{e}");
    let e = Trajectory::from_csv(&csv("word.csv", "t,x,y,z\n0,0,0,1\n1,a,3,4\n")).unwrap_err();
    assert!(e.ends_with("word.csv:3: not a number row t,x,y,z"), "{e}");
    let e = Trajectory::from_csv(&csv("one.csv", "t,x,y,z\n0,0,0,1\n")).unwrap_err();
    assert!(e.contains("at least 2 rows"), "{e}");
    let e = Trajectory::from_csv("/nonexistent/servoflow.csv").unwrap_err();
    assert!(
        e.starts_with("cannot read trajectory CSV `/nonexistent/servoflow.csv`"),
        "{e}"
    );
}

/// Comment lines and blank lines after the first data row are skipped as well (not taken for a
/// bad row, nor for a header once rows have started); the line numbers of a later error still
/// count them.
#[test]
fn csv_comments_and_blank_lines_between_rows() {
    let text = "t,x,y,z\n0,0,0,1\n# between\n\n   \n1,1,0,1\n#  tail\n";
    let tr = Trajectory::from_csv(&csv("mid.csv", text)).unwrap();
    assert_eq!(
        tr,
        Trajectory::Waypoints {
            t: vec![0.0, 1.0],
            p: vec![v3(0.0, 0.0, 1.0), v3(1.0, 0.0, 1.0)]
        }
    );
    let e = Trajectory::from_csv(&csv("late.csv", "0,0,0,1\n# c\n\n2,x,0,1\n")).unwrap_err();
    assert!(e.ends_with("late.csv:4: not a number row t,x,y,z"), "{e}");
}
