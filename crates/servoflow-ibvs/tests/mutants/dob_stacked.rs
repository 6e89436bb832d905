//! The stacked disturbance observer (N = 3 points, `multipoint.md` §4; three, so that 2N differs from 2 + N) through the block:
//! v̂ = −J_v(f, Ẑ)⁺ h r against the least-squares solution of nalgebra's SVD pseudo-inverse
//! (`common::pinv_solve`) of the 6 × 3 J_v written out from eq. 2 (`common::jf`), and w after the
//! first update from the observer's equation (r = 0 on the first sample). Bound 1e-9: both sides
//! are exact least squares of the same system (a full-rank 6 × 3 J_v).
//! Ports: inputs (feature, depth, twist, visible); outputs (velocity, residual).

use nalgebra::DMatrix;
use servoflow_core::testkit::Harness;
use servoflow_ibvs::disturbance_observer::{DisturbanceObserver, Params};

use crate::common::{close, jf, pinv_solve};

#[test]
fn three_points_estimate_minus_the_jv_pseudo_inverse_of_h_r() {
    let (l, h, dt) = (800.0, 4.0, 0.01);
    let p = Params {
        focal_px: l,
        bandwidth: h,
        points: vec![
            vec![0.0, 0.0, 0.0],
            vec![0.1, 0.0, 0.0],
            vec![0.0, 0.1, 0.0],
        ],
        ..Default::default()
    };
    let mut hs = Harness::new(Box::new(DisturbanceObserver::new(p).unwrap()), dt, 1).unwrap();
    let f0 = [30.0, -20.0, 110.0, 45.0, -60.0, 90.0];
    let z = [0.9, 1.3, 1.1];
    let nu = [0.02, -0.01, 0.03, 0.1, -0.05, 0.2];
    hs.inputs[0].as_vector_mut().copy_from_slice(&f0);
    hs.inputs[1].as_vector_mut().copy_from_slice(&z);
    hs.inputs[2].as_vector_mut().copy_from_slice(&nu);
    hs.inputs[3].as_vector_mut().copy_from_slice(&[1.0; 3]);
    hs.step();
    let mut w = [0.0; 6];
    for i in 0..3 {
        let j = jf(f0[2 * i], f0[2 * i + 1], z[i], l);
        for r in 0..2 {
            let jn: f64 = (0..6).map(|c| j[r][c] * nu[c]).sum();
            w[2 * i + r] = f0[2 * i + r] + dt * jn;
        }
    }
    let f1 = [31.5, -19.0, 108.0, 47.5, -58.0, 88.5];
    hs.inputs[0].as_vector_mut().copy_from_slice(&f1);
    hs.output();
    let r: Vec<f64> = (0..6).map(|i| f1[i] - w[i]).collect();
    close(hs.outputs[1].as_vector(), &r, 1e-9, "r");
    let jv = DMatrix::from_fn(6, 3, |row, c| {
        let i = row / 2;
        jf(f1[2 * i], f1[2 * i + 1], z[i], l)[row % 2][c]
    });
    let hr: Vec<f64> = r.iter().map(|x| h * x).collect();
    let want: Vec<f64> = pinv_solve(&jv, &hr).iter().map(|x| -x).collect();
    assert!(want.iter().any(|x| x.abs() > 1e-3), "{want:?}");
    close(hs.outputs[0].as_vector(), &want, 1e-9, "v̂");
}
