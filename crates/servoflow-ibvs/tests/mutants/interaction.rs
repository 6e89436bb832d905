//! `interaction.rs` (eq. 2, §1) against the matrix written out in `common::jf` (itself checked
//! by finite differences) and nalgebra's inverses.

use nalgebra::{DMatrix, Matrix2, Vector2, Vector3};
use servoflow_ibvs::interaction::*;

use crate::common::{close, jf, pinv_solve, stacked};

const L: f64 = 700.0;

#[test]
fn every_block_of_the_interaction_matrix_matches_eq_2() {
    for (u, v, z) in [(120.0, -75.0, 1.3), (-40.0, 210.0, 0.6)] {
        let f = Vector2::new(u, v);
        let want = jf(u, v, z, L);
        let j = interaction_matrix(&f, z, L);
        let jv = translational_jacobian(&f, z, L);
        let jw = rotational_jacobian(&f, L);
        let a = a_matrix(&f, L);
        for r in 0..2 {
            for c in 0..6 {
                assert!((j[(r, c)] - want[r][c]).abs() < 1e-12 * want[r][c].abs().max(1.0));
            }
            for c in 0..3 {
                assert!((jv[(r, c)] - want[r][c]).abs() < 1e-12 * want[r][c].abs().max(1.0));
                assert!(
                    (jw[(r, c)] - want[r][c + 3]).abs() < 1e-12 * want[r][c + 3].abs().max(1.0)
                );
                assert!((a[(r, c)] - z * want[r][c]).abs() < 1e-9);
            }
        }
        let n = ray(&f, L);
        let norm = (u * u + v * v + L * L).sqrt();
        close(n.as_slice(), &[u / norm, v / norm, L / norm], 1e-15, "ray");
    }
}

#[test]
fn stacked_matrices_repeat_eq_2_per_point() {
    let f = [30.0, -20.0, -100.0, 60.0, 5.0, 150.0];
    let z = [0.9, 1.4, 2.0];
    let want = stacked(&f, &z, L);
    let mut out = vec![f64::NAN; 18 * 2];
    stacked_interaction(&f, &z, L, &mut out);
    let mut tr = vec![f64::NAN; 18];
    stacked_translational(&f, &z, L, &mut tr);
    for r in 0..6 {
        for c in 0..6 {
            assert!((out[r * 6 + c] - want[(r, c)]).abs() < 1e-12 * want[(r, c)].abs().max(1.0));
        }
        for c in 0..3 {
            assert!((tr[r * 3 + c] - want[(r, c)]).abs() < 1e-12 * want[(r, c)].abs().max(1.0));
        }
    }
}

#[test]
fn inverses_match_nalgebra() {
    let m = Matrix2::new(3.0, -1.5, 2.0, 4.0);
    let inv = inverse_2x2(&m).unwrap();
    let want = m.try_inverse().unwrap();
    assert!((inv - want).norm() < 1e-15);
    assert!(inverse_2x2(&Matrix2::new(1.0, 2.0, 2.0, 4.0)).is_none());
    assert!(inverse_2x2(&Matrix2::new(f64::NAN, 0.0, 0.0, 1.0)).is_none());
    assert!(inverse_2x2(&Matrix2::new(1e300, 0.0, 0.0, 1e300)).is_none());
    // Translational pseudo-inverse: Z Aᵀ(AAᵀ)⁻¹, the minimum-norm solution of J_v v = b.
    let f = Vector2::new(-60.0, 210.0);
    let z = 1.2;
    let jv = DMatrix::from_fn(2, 3, |r, c| jf(f.x, f.y, z, L)[r][c]);
    let p = translational_pinv(&f, z, L).unwrap();
    let want = pinv_solve(&jv, &[3.0, -2.0]);
    close(
        (p * Vector2::new(3.0, -2.0)).as_slice(),
        &want,
        1e-12,
        "J_v† b",
    );
    // Damped pseudo-inverse Jᵀ(JJᵀ + ε²I)⁻¹ with a large ε, against its closed form.
    let j = DMatrix::from_fn(2, 6, |r, c| jf(f.x, f.y, z, L)[r][c]);
    let eps = 300.0;
    let d = damped_pinv(&j, eps).unwrap();
    let want = j.transpose()
        * (&j * j.transpose() + DMatrix::identity(2, 2) * (eps * eps))
            .try_inverse()
            .unwrap();
    assert!((&d - &want).norm() < 1e-12 * want.norm());
    let exact = j.clone().pseudo_inverse(1e-12).unwrap();
    assert!((&d - &exact).norm() > 1e-3 * exact.norm(), "ε must matter");
}

/// ibvs_command: ν = J⁺ diag(k_u, k_v) e + (v̂_P, 0), with distinct gains per axis.
#[test]
fn ibvs_command_applies_each_gain_and_the_compensation() {
    let f = Vector2::new(90.0, -35.0);
    let e = Vector2::new(-12.0, 30.0);
    let z = 0.8;
    let j = DMatrix::from_fn(2, 6, |r, c| jf(f.x, f.y, z, L)[r][c]);
    let comp = Vector3::new(0.1, -0.2, 0.3);
    let nu = ibvs_command(&f, &e, z, L, &Vector2::new(0.5, 2.0), &comp).unwrap();
    let mut want = pinv_solve(&j, &[0.5 * -12.0, 2.0 * 30.0]);
    for i in 0..3 {
        want[i] += comp[i];
    }
    close(nu.as_slice(), &want, 1e-9, "ν");
    let pj = pinv_point(&interaction_matrix(&f, z, L)).unwrap();
    let want = j.pseudo_inverse(1e-12).unwrap();
    for r in 0..6 {
        for c in 0..2 {
            assert!((pj[(r, c)] - want[(r, c)]).abs() < 1e-9 * want.norm());
        }
    }
}
