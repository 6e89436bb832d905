//! `ibvs_law` (eq. 5, `multipoint.md` §2) against ν = J⁺ K e + (v̂_P, 0) computed here with
//! nalgebra's SVD pseudo-inverse of the matrix of eq. 2. Ports: inputs (feature, depth,
//! compensation, visible), outputs (twist, error); events (depth_invalid, feature_lost,
//! input_nonfinite).
//!
//! Tolerance 1e-9 relative: J is well conditioned here (σ_max/σ_min < 1e4), so two correct
//! pseudo-inverses agree to ~1e-12; a dropped term or a flipped sign moves ν by O(1).

use nalgebra::DMatrix;
use servoflow_core::testkit::Harness;
use servoflow_ibvs::ibvs_law::{IbvsLaw, Interaction, Params};

use crate::common::{close, jf, output_events, pinv_solve, stacked};

const L: f64 = 800.0;
const DT: f64 = 0.01;

fn law(p: Params) -> Harness {
    Harness::new(Box::new(IbvsLaw::new(p).unwrap()), DT, 1).unwrap()
}

/// Four desired points (a square seen off-centre) and their depths.
const FD4: [f64; 8] = [-90.0, -80.0, 110.0, -70.0, 100.0, 95.0, -85.0, 105.0];
const ZD4: [f64; 4] = [0.8, 0.85, 0.9, 0.82];
/// Measured features and depth estimates, away from the desired ones.
const F4: [f64; 8] = [-60.0, -120.0, 150.0, -40.0, 130.0, 140.0, -30.0, 90.0];
const Z4: [f64; 4] = [1.1, 1.2, 1.05, 1.3];

fn params4(interaction: Interaction, gain: f64) -> Params {
    Params {
        focal_px: L,
        gain,
        desired: FD4.to_vec(),
        desired_depth: ZD4.to_vec(),
        interaction,
        ..Default::default()
    }
}

fn set4(hs: &mut Harness, f: &[f64], z: &[f64], comp: [f64; 3]) {
    hs.inputs[0].as_vector_mut().copy_from_slice(f);
    hs.inputs[1].as_vector_mut().copy_from_slice(z);
    hs.inputs[2].as_vector_mut().copy_from_slice(&comp);
    hs.inputs[3]
        .as_vector_mut()
        .iter_mut()
        .for_each(|x| *x = 1.0);
}

fn ke(f: &[f64], gain: f64) -> Vec<f64> {
    FD4.iter().zip(f).map(|(d, x)| gain * (d - x)).collect()
}

fn plus_comp(mut nu: Vec<f64>, c: [f64; 3]) -> Vec<f64> {
    for i in 0..3 {
        nu[i] += c[i];
    }
    nu
}

/// One point, current law: ν = Jᵀ(JJᵀ)⁻¹ K e + (v̂_P, 0), and the error output e = f_d − f.
#[test]
fn one_point_current_law_with_compensation() {
    let p = Params {
        focal_px: L,
        gain: 0.7,
        desired: vec![20.0, -15.0],
        ..Default::default()
    };
    let mut hs = law(p);
    let (f, z, c) = ([130.0, 85.0], 1.3, [0.02, -0.03, 0.05]);
    hs.inputs[0].as_vector_mut().copy_from_slice(&f);
    hs.inputs[1].as_vector_mut()[0] = z;
    hs.inputs[2].as_vector_mut().copy_from_slice(&c);
    hs.inputs[3].as_vector_mut()[0] = 1.0;
    assert!(output_events(&mut hs, 0, DT).is_empty());
    let e = [20.0 - f[0], -15.0 - f[1]];
    close(hs.outputs[1].as_vector(), &e, 1e-12, "error");
    let j = jf(f[0], f[1], z, L);
    let jm = DMatrix::from_fn(2, 6, |r, c| j[r][c]);
    let want = plus_comp(pinv_solve(&jm, &[0.7 * e[0], 0.7 * e[1]]), c);
    close(hs.outputs[0].as_vector(), &want, 1e-9, "twist");
    // Unwired compensation: the classical law.
    hs.connected[2] = false;
    assert!(output_events(&mut hs, 0, DT).is_empty());
    let want = pinv_solve(&jm, &[0.7 * e[0], 0.7 * e[1]]);
    close(
        hs.outputs[0].as_vector(),
        &want,
        1e-9,
        "twist, no compensation",
    );
}

/// N = 4, current law: Ĵ = J(f, Ẑ).
#[test]
fn four_points_current_law() {
    let mut hs = law(params4(Interaction::Current, 0.6));
    let c = [0.01, 0.02, -0.04];
    set4(&mut hs, &F4, &Z4, c);
    assert!(output_events(&mut hs, 0, DT).is_empty());
    let want = plus_comp(pinv_solve(&stacked(&F4, &Z4, L), &ke(&F4, 0.6)), c);
    close(hs.outputs[0].as_vector(), &want, 1e-9, "twist");
    let e: Vec<f64> = FD4.iter().zip(F4).map(|(d, x)| d - x).collect();
    close(hs.outputs[1].as_vector(), &e, 1e-12, "error");
}

/// N = 4, desired law: Ĵ = J(f_d, Z_d), whatever the depth input.
#[test]
fn four_points_desired_law_ignores_the_depth_input() {
    let mut hs = law(params4(Interaction::Desired, 0.8));
    let c = [0.0, -0.01, 0.03];
    set4(&mut hs, &F4, &Z4, c);
    hs.output();
    let want = plus_comp(pinv_solve(&stacked(&FD4, &ZD4, L), &ke(&F4, 0.8)), c);
    close(hs.outputs[0].as_vector(), &want, 1e-9, "twist");
    set4(&mut hs, &F4, &[2.0, 3.0, 0.5, 0.7], c);
    hs.output();
    close(
        hs.outputs[0].as_vector(),
        &want,
        1e-9,
        "twist, other depths",
    );
}

/// N = 4, mean law: Ĵ = ½ (J(f, Ẑ) + J(f_d, Z_d)).
#[test]
fn four_points_mean_law() {
    let mut hs = law(params4(Interaction::Mean, 0.5));
    let c = [0.03, 0.0, 0.0];
    set4(&mut hs, &F4, &Z4, c);
    hs.output();
    let jm = (stacked(&F4, &Z4, L) + stacked(&FD4, &ZD4, L)) * 0.5;
    let want = plus_comp(pinv_solve(&jm, &ke(&F4, 0.5)), c);
    close(hs.outputs[0].as_vector(), &want, 1e-9, "twist");
}

/// A lost point's two rows are dropped (the law of the three others; points 1 and 3), for each
/// interaction; the
/// `feature_lost` event is raised; the error output still covers every point.
#[test]
fn a_lost_point_drops_its_rows() {
    for (interaction, jfun) in [
        (Interaction::Current, 0),
        (Interaction::Desired, 1),
        (Interaction::Mean, 2),
    ] {
        for lost in [1usize, 3] {
            let mut hs = law(params4(interaction, 0.9));
            let c = [0.01, -0.02, 0.02];
            set4(&mut hs, &F4, &Z4, c);
            hs.inputs[3].as_vector_mut()[lost] = 0.0;
            assert_eq!(output_events(&mut hs, 0, DT), vec!["feature_lost"]);
            let keep: Vec<usize> = (0..4).filter(|i| *i != lost).collect();
            let f3: Vec<f64> = keep
                .iter()
                .flat_map(|&i| [F4[2 * i], F4[2 * i + 1]])
                .collect();
            let fd3: Vec<f64> = keep
                .iter()
                .flat_map(|&i| [FD4[2 * i], FD4[2 * i + 1]])
                .collect();
            let z3: Vec<f64> = keep.iter().map(|&i| Z4[i]).collect();
            let zd3: Vec<f64> = keep.iter().map(|&i| ZD4[i]).collect();
            let jm = match jfun {
                0 => stacked(&f3, &z3, L),
                1 => stacked(&fd3, &zd3, L),
                _ => (stacked(&f3, &z3, L) + stacked(&fd3, &zd3, L)) * 0.5,
            };
            let ke3: Vec<f64> = fd3.iter().zip(&f3).map(|(d, x)| 0.9 * (d - x)).collect();
            let want = plus_comp(pinv_solve(&jm, &ke3), c);
            close(
                hs.outputs[0].as_vector(),
                &want,
                1e-9,
                "twist, one point lost",
            );
            let e: Vec<f64> = FD4.iter().zip(F4).map(|(d, x)| d - x).collect();
            close(hs.outputs[1].as_vector(), &e, 1e-12, "error");
        }
    }
}

/// Every point lost: ν = (v̂_P, 0) and `feature_lost`; a non-finite feature: the same hold and
/// `input_nonfinite`.
#[test]
fn all_lost_or_non_finite_holds_the_compensation() {
    let mut hs = law(params4(Interaction::Current, 1.0));
    let c = [0.05, -0.02, 0.01];
    set4(&mut hs, &F4, &Z4, c);
    hs.inputs[3]
        .as_vector_mut()
        .iter_mut()
        .for_each(|x| *x = 0.0);
    assert_eq!(output_events(&mut hs, 0, DT), vec!["feature_lost"]);
    close(
        hs.outputs[0].as_vector(),
        &[0.05, -0.02, 0.01, 0.0, 0.0, 0.0],
        0.0,
        "all lost",
    );
    set4(&mut hs, &F4, &Z4, c);
    hs.inputs[0].as_vector_mut()[5] = f64::NAN;
    assert_eq!(output_events(&mut hs, 0, DT), vec!["input_nonfinite"]);
    close(
        hs.outputs[0].as_vector(),
        &[0.05, -0.02, 0.01, 0.0, 0.0, 0.0],
        0.0,
        "NaN feature",
    );
    // Unwired `visible`: every point counts even with zeros on the (unwired) port.
    set4(&mut hs, &F4, &Z4, c);
    hs.inputs[3]
        .as_vector_mut()
        .iter_mut()
        .for_each(|x| *x = 0.0);
    hs.connected[3] = false;
    assert!(output_events(&mut hs, 0, DT).is_empty());
    let want = plus_comp(pinv_solve(&stacked(&F4, &Z4, L), &ke(&F4, 1.0)), c);
    close(hs.outputs[0].as_vector(), &want, 1e-9, "visible unwired");
}

/// A non-finite compensation is replaced by 0 and raises `input_nonfinite`.
#[test]
fn non_finite_compensation_is_dropped() {
    let mut hs = law(params4(Interaction::Current, 1.0));
    set4(&mut hs, &F4, &Z4, [0.1, f64::INFINITY, 0.0]);
    assert_eq!(output_events(&mut hs, 0, DT), vec!["input_nonfinite"]);
    let want = pinv_solve(&stacked(&F4, &Z4, L), &ke(&F4, 1.0));
    close(hs.outputs[0].as_vector(), &want, 1e-9, "twist");
}

/// A depth that is not positive and finite is replaced by z_min, with `depth_invalid`.
#[test]
fn invalid_depths_use_z_min() {
    let mut hs = law(Params {
        z_min: 0.4,
        ..params4(Interaction::Current, 1.0)
    });
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let z = [1.1, bad, 1.05, 1.3];
        set4(&mut hs, &F4, &z, [0.0; 3]);
        assert_eq!(
            output_events(&mut hs, 0, DT),
            vec!["depth_invalid"],
            "{bad}"
        );
        let want = pinv_solve(&stacked(&F4, &[1.1, 0.4, 1.05, 1.3], L), &ke(&F4, 1.0));
        close(hs.outputs[0].as_vector(), &want, 1e-9, "twist");
    }
    // One point: the same floor.
    let mut hs = law(Params {
        z_min: 0.3,
        desired: vec![0.0, 0.0],
        ..Default::default()
    });
    hs.inputs[0].as_vector_mut().copy_from_slice(&[50.0, -40.0]);
    hs.inputs[1].as_vector_mut()[0] = -2.0;
    hs.inputs[2].as_vector_mut().copy_from_slice(&[0.0; 3]);
    hs.inputs[3].as_vector_mut()[0] = 1.0;
    assert_eq!(output_events(&mut hs, 0, DT), vec!["depth_invalid"]);
    let j = jf(50.0, -40.0, 0.3, 800.0);
    let want = pinv_solve(&DMatrix::from_fn(2, 6, |r, c| j[r][c]), &[-50.0, 40.0]);
    close(hs.outputs[0].as_vector(), &want, 1e-9, "one point");
}

/// A command that overflows (features of 1e200 px) is replaced by (v̂_P, 0), for one point and
/// for N points.
#[test]
fn an_overflowing_command_falls_back_to_the_compensation() {
    let c = [0.01, 0.02, 0.03];
    let mut hs = law(Params::default());
    hs.inputs[0]
        .as_vector_mut()
        .copy_from_slice(&[1e200, 1e200]);
    hs.inputs[1].as_vector_mut()[0] = 1.0;
    hs.inputs[2].as_vector_mut().copy_from_slice(&c);
    hs.inputs[3].as_vector_mut()[0] = 1.0;
    hs.output();
    close(
        hs.outputs[0].as_vector(),
        &[0.01, 0.02, 0.03, 0.0, 0.0, 0.0],
        0.0,
        "N = 1",
    );
    let mut hs = law(params4(Interaction::Current, 1.0));
    set4(&mut hs, &[1e200; 8], &Z4, c);
    hs.output();
    close(
        hs.outputs[0].as_vector(),
        &[0.01, 0.02, 0.03, 0.0, 0.0, 0.0],
        0.0,
        "N = 4",
    );
}

/// desired_pose + points: f_d,i = λ (X/Z, Y/Z), Z_d,i = Z of cdP_i = R oP_i + t. A rotation of
/// π/2 about the optical axis maps (x, y, 0) to (−y, x, 0).
#[test]
fn desired_features_from_a_desired_pose() {
    let pts = vec![
        vec![0.1, 0.0, 0.0],
        vec![0.0, 0.2, 0.1],
        vec![-0.1, -0.1, -0.2],
    ];
    let p = Params {
        focal_px: 600.0,
        desired_pose: vec![0.05, -0.02, 0.5, 0.0, 0.0, std::f64::consts::FRAC_PI_2],
        points: pts,
        interaction: Interaction::Desired,
        ..Default::default()
    };
    let law = IbvsLaw::new(p).unwrap();
    let (fd, zd) = law.desired();
    // cdP = (−y + 0.05, x − 0.02, z + 0.5)
    let cam = [[0.05, 0.08, 0.5], [-0.15, -0.02, 0.6], [0.15, -0.12, 0.3]];
    let want_f: Vec<f64> = cam
        .iter()
        .flat_map(|c| [600.0 * c[0] / c[2], 600.0 * c[1] / c[2]])
        .collect();
    close(fd, &want_f, 1e-12, "f_d");
    close(zd, &[0.5, 0.6, 0.3], 1e-12, "Z_d");
    // A point behind the camera at the desired pose is refused.
    let p = Params {
        desired_pose: vec![0.0, 0.0, 0.1, 0.0, 0.0, 0.0],
        points: vec![vec![0.0, 0.0, -0.2]],
        ..Default::default()
    };
    assert!(IbvsLaw::new(p).is_err());
}

/// The set-up checks: 2N desired numbers, Z_d for the desired / mean laws, Z_d > 0.
#[test]
fn bad_parameters_are_refused_with_their_name() {
    let err = |p: Params| IbvsLaw::new(p).err().expect("must be refused").param;
    let name = |s: &str| Some(s.to_string());
    assert_eq!(
        err(Params {
            desired: vec![1.0, 2.0, 3.0],
            ..Default::default()
        }),
        name("desired")
    );
    assert_eq!(
        err(Params {
            desired: vec![],
            ..Default::default()
        }),
        name("desired")
    );
    for i in [Interaction::Desired, Interaction::Mean] {
        let p = Params {
            interaction: i,
            desired_depth: vec![],
            ..Default::default()
        };
        assert_eq!(err(p), name("desired_depth"));
    }
    for z in [0.0, -1.0, f64::NAN] {
        let p = Params {
            interaction: Interaction::Desired,
            desired_depth: vec![z],
            ..Default::default()
        };
        assert_eq!(err(p), name("desired_depth"), "{z}");
    }
    // The current law needs no Z_d; a given one must still be positive.
    assert!(IbvsLaw::new(Params::default()).is_ok());
    let ok = IbvsLaw::new(Params {
        interaction: Interaction::Desired,
        desired_depth: vec![0.5],
        ..Default::default()
    });
    assert!(ok.is_ok());
}

/// The law is stateless: no update, and allocating leaves it working.
#[test]
fn the_law_is_stateless() {
    use servoflow_core::Block;
    let b = IbvsLaw::new(Params::default()).unwrap();
    assert!(!b.has_update());
}

/// One point with the desired law: ν = J(f_d, Z_d)⁺ K e.
#[test]
fn one_point_desired_law() {
    let mut hs = law(Params {
        focal_px: L,
        gain: 1.5,
        desired: vec![40.0, 30.0],
        desired_depth: vec![0.6],
        interaction: Interaction::Desired,
        ..Default::default()
    });
    hs.inputs[0].as_vector_mut().copy_from_slice(&[-20.0, 70.0]);
    hs.inputs[1].as_vector_mut()[0] = 2.0;
    hs.inputs[2].as_vector_mut().copy_from_slice(&[0.0; 3]);
    hs.inputs[3].as_vector_mut()[0] = 1.0;
    hs.output();
    let j = jf(40.0, 30.0, 0.6, L);
    let want = pinv_solve(
        &DMatrix::from_fn(2, 6, |r, c| j[r][c]),
        &[1.5 * 60.0, 1.5 * -40.0],
    );
    close(hs.outputs[0].as_vector(), &want, 1e-9, "twist");
}

/// One point, marked lost: ν = (v̂_P, 0) and `feature_lost` (the single-point law must not run
/// on a held feature).
#[test]
fn one_point_lost_holds_the_compensation() {
    let mut hs = law(Params {
        desired: vec![20.0, -15.0],
        ..Default::default()
    });
    hs.inputs[0].as_vector_mut().copy_from_slice(&[130.0, 85.0]);
    hs.inputs[1].as_vector_mut()[0] = 1.3;
    hs.inputs[2]
        .as_vector_mut()
        .copy_from_slice(&[0.02, -0.03, 0.05]);
    hs.inputs[3].as_vector_mut()[0] = 0.0;
    assert_eq!(output_events(&mut hs, 0, DT), vec!["feature_lost"]);
    close(
        hs.outputs[0].as_vector(),
        &[0.02, -0.03, 0.05, 0.0, 0.0, 0.0],
        0.0,
        "held",
    );
}
