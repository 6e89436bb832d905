//! A driver that also reads the events a block raises (the test kit's `Harness` keeps its flags
//! private), and the independent references the tests compare with.

use nalgebra::{DMatrix, DVector};
use servoflow_core::testkit::Harness;
use servoflow_core::{Events, Inputs, Outputs, Tick};

/// Calls `output` of the harnessed block at tick `k` (period `dt`) and returns the names of the
/// events it raised.
pub fn output_events(hs: &mut Harness, k: u64, dt: f64) -> Vec<&'static str> {
    let names: Vec<&'static str> = hs.block.events().to_vec();
    let mut flags = vec![false; names.len()];
    let t = Tick {
        k,
        t: k as f64 * dt,
        dt,
    };
    let inp = Inputs::new(&hs.inputs, &hs.connected);
    hs.block.output(
        &t,
        &inp,
        &mut Outputs::new(&mut hs.outputs),
        &mut Events::new(&mut flags),
    );
    names
        .into_iter()
        .zip(flags)
        .filter_map(|(n, f)| f.then_some(n))
        .collect()
}

/// The point-feature interaction matrix of eq. 2 (`equations.md` §1), written out from the
/// equation; `jf_matches_finite_differences` checks it against the motion of a projected point.
pub fn jf(u: f64, v: f64, z: f64, l: f64) -> [[f64; 6]; 2] {
    [
        [-l / z, 0.0, u / z, u * v / l, -(l + u * u / l), v],
        [0.0, -l / z, v / z, l + v * v / l, -u * v / l, -u],
    ]
}

/// The stacked 2N × 6 matrix of eq. 2 for features `f` (2N) and depths `z` (N).
pub fn stacked(f: &[f64], z: &[f64], l: f64) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(2 * z.len(), 6);
    for (i, zi) in z.iter().enumerate() {
        let j = jf(f[2 * i], f[2 * i + 1], *zi, l);
        for r in 0..2 {
            for c in 0..6 {
                m[(2 * i + r, c)] = j[r][c];
            }
        }
    }
    m
}

/// x = A⁺ b with nalgebra's SVD pseudo-inverse (an implementation independent of `pinv.rs`).
pub fn pinv_solve(a: &DMatrix<f64>, b: &[f64]) -> Vec<f64> {
    let p = a.clone().pseudo_inverse(1e-12).unwrap();
    (p * DVector::from_column_slice(b)).as_slice().to_vec()
}

/// Asserts |a − b| ≤ tol·max(1, |b|) component-wise.
pub fn close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol * y.abs().max(1.0),
            "{what}[{i}]: {x} vs {y} (all: {a:?} vs {b:?})"
        );
    }
}

/// Eq. 2 against finite differences: a point P (camera frame) seen by a camera moving with twist
/// ν = (v, ω) moves as Ṗ = −v − ω × P; f = λ (X/Z, Y/Z).
#[test]
fn jf_matches_finite_differences() {
    let l = 800.0;
    let p = [0.13, -0.07, 1.1];
    let nu = [0.03, -0.02, 0.05, 0.1, -0.2, 0.15];
    let proj = |q: [f64; 3]| [l * q[0] / q[2], l * q[1] / q[2]];
    let moved = |h: f64| {
        let (v, w) = ([nu[0], nu[1], nu[2]], [nu[3], nu[4], nu[5]]);
        let wxp = [
            w[1] * p[2] - w[2] * p[1],
            w[2] * p[0] - w[0] * p[2],
            w[0] * p[1] - w[1] * p[0],
        ];
        proj([
            p[0] + h * (-v[0] - wxp[0]),
            p[1] + h * (-v[1] - wxp[1]),
            p[2] + h * (-v[2] - wxp[2]),
        ])
    };
    let h = 1e-6;
    let (a, b) = (moved(h), moved(-h));
    let fd = [(a[0] - b[0]) / (2.0 * h), (a[1] - b[1]) / (2.0 * h)];
    let f = proj(p);
    let j = jf(f[0], f[1], p[2], l);
    for r in 0..2 {
        let jn: f64 = (0..6).map(|c| j[r][c] * nu[c]).sum();
        assert!(
            (jn - fd[r]).abs() < 1e-6 * fd[r].abs().max(1.0),
            "{jn} vs {}",
            fd[r]
        );
    }
}
