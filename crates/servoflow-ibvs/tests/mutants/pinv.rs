//! `Pinv` (x = A⁺ b, multipoint.md §2) against the normal equations solved with nalgebra: the QR
//! fast path on a column already along its axis (the sign choice of the Householder vector), the
//! route taken, and the Jacobi route dropping a singular value below RCOND·σ_max.

use nalgebra::{DMatrix, DVector};
use servoflow_ibvs::pinv::Pinv;

/// x = (AᵀA)⁻¹ Aᵀ b for a full-column-rank A (row-major `a`, `rows` × `cols`).
fn normal_equations(a: &[f64], rows: usize, cols: usize, b: &[f64]) -> Vec<f64> {
    let m = DMatrix::from_row_slice(rows, cols, a);
    let ata = m.transpose() * &m;
    let x = ata.try_inverse().expect("full column rank")
        * m.transpose()
        * DVector::from_column_slice(b);
    x.iter().copied().collect()
}

/// `x` is the least-squares solution of the 3×2 system `a x = b` (row-major), to 1e-12 of each
/// component (at least absolute), against the normal equations.
#[track_caller]
fn assert_least_squares(x: &[f64; 2], a: &[f64; 6], b: &[f64; 3]) {
    let want = normal_equations(a, 3, 2, b);
    for (g, w) in x.iter().zip(&want) {
        assert!(
            (g - w).abs() <= 1e-12 * w.abs().max(1.0),
            "{x:?} vs {want:?}"
        );
    }
}

#[test]
fn a_column_along_its_axis_is_reflected_away_from_it() {
    // Column 0 is e₀ up to 1e-9: with the reflection towards +‖a₀‖ its Householder vector would
    // cancel to zero (‖a₀‖ rounds to a₀₀ = 1), leaving row 2 out of the least squares.
    let a = [1.0, 0.5, 1e-9, 1.0, 0.0, 1.0];
    let b = [1.0, 2.0, 3.0];
    let mut p = Pinv::new(3, 2);
    let mut x = [0.0; 2];
    p.solve(&a, 3, &b, &mut x);
    assert!(!p.used_svd, "a well-conditioned A takes the QR route");
    assert_least_squares(&x, &a, &b);
}

#[test]
fn a_well_conditioned_square_matrix_takes_the_qr_route() {
    let a = [2.0, 1.0, 0.0, 1.0, 3.0, 1.0, 0.0, 1.0, 4.0];
    let b = [1.0, -1.0, 2.0];
    let mut p = Pinv::new(3, 3);
    let mut x = [0.0; 3];
    p.solve(&a, 3, &b, &mut x);
    assert!(!p.used_svd);
    let want = normal_equations(&a, 3, 3, &b);
    for (g, w) in x.iter().zip(&want) {
        assert!((g - w).abs() <= 1e-13, "{x:?} vs {want:?}");
    }
}

#[test]
fn a_singular_value_below_rcond_is_dropped() {
    // σ = 1 and 1e-8 (ratio below RCOND = 1e-6): the QR certificate fails, the Jacobi route keeps
    // only σ = 1, so x = [b₀, 0] and not b₁/1e-8 in the second entry.
    let a = [1.0, 0.0, 0.0, 1e-8];
    let b = [1.0, 1.0];
    let mut p = Pinv::new(2, 2);
    let mut x = [0.0; 2];
    p.solve(&a, 2, &b, &mut x);
    assert!(p.used_svd);
    assert_eq!(x, [1.0, 0.0]);
}

#[test]
fn the_rank_certificate_is_scale_free() {
    // σ = 1e6 and 1e-2 (ratio 1e-8 < RCOND): ‖R‖ is large and ‖R⁻¹‖ small, so only their
    // product (the condition bound) sends this A to the Jacobi route, which drops σ = 1e-2.
    let a = [1e6, 0.0, 0.0, 1e-2];
    let b = [1.0, 1.0];
    let mut p = Pinv::new(2, 2);
    let mut x = [0.0; 2];
    p.solve(&a, 2, &b, &mut x);
    assert!(p.used_svd);
    assert_eq!(x, [1e-6, 0.0]);
}

#[test]
fn the_rank_certificate_is_the_product_of_the_two_norms() {
    // σ = 1e4 and 1e-3 (ratio 1e-7 < RCOND): ‖R‖_F² ≈ 1e8 and ‖R⁻¹‖_F² ≈ 1e6, so their product
    // (1e14) fails the certificate while their sum (≈ 1e8) would pass it; the Jacobi route
    // drops σ = 1e-3: x = [b₀/1e4, 0], not the full-rank [1e-4, 1e3].
    let a = [1e4, 0.0, 0.0, 1e-3];
    let mut p = Pinv::new(2, 2);
    let mut x = [0.0; 2];
    p.solve(&a, 2, &[1.0, 1.0], &mut x);
    assert!(p.used_svd);
    assert_eq!(x, [1e-4, 0.0]);
    // The same with the large singular value in the last column: ‖R‖_F then comes from R's last
    // row, which the certificate must read as well.
    let a = [1e-3, 0.0, 0.0, 1e4];
    p.solve(&a, 2, &[1.0, 1.0], &mut x);
    assert!(p.used_svd);
    assert_eq!(x, [0.0, 1e-4]);
}

#[test]
fn an_inverse_of_r_that_overflows_into_nan_cannot_certify_the_rank() {
    // Upper triangular with two diagonal entries of 1e-150 and a 1e10 coupling: R⁻¹'s entries
    // overflow, (R⁻¹)₁₃ and (R⁻¹)₂₃ to ∞ of the same sign, so (R⁻¹)₀₃ = −(∞) + ∞ is NaN while
    // ‖R‖_F² ≈ 1e20 stays finite. NaN · ‖R‖² compares false with anything, so only the test that
    // both norms are finite sends A to the Jacobi route (the QR route would return a NaN x).
    let a = [
        1.0, 1.0, -1.0, 0.0, //
        0.0, 1.0, -1.0, 0.0, //
        0.0, 0.0, 1e-150, -1e10, //
        0.0, 0.0, 0.0, 1e-150,
    ];
    let mut p = Pinv::new(4, 4);
    let mut x = [0.0; 4];
    p.solve(&a, 4, &[1.0; 4], &mut x);
    assert!(p.used_svd);
}

#[test]
fn fewer_rows_than_the_buffers_hold() {
    // Buffers for 8 × 2, a 3 × 2 least squares in them (the DOB and the law solve with fewer
    // rows when points are lost), after a larger solve left other values in the buffers.
    let mut p = Pinv::new(8, 2);
    let big: Vec<f64> = (0..16).map(|i| (i as f64 * 0.7).sin() + 2.0).collect();
    let mut x = [0.0; 2];
    p.solve(&big, 8, &[1.0; 8], &mut x);
    let a = [1.0, 0.5, 1e-9, 1.0, 0.0, 1.0];
    let b = [1.0, 2.0, 3.0];
    p.solve(&a, 3, &b, &mut x);
    assert_least_squares(&x, &a, &b);
}

#[test]
#[should_panic(expected = "assertion failed")]
fn more_rows_than_the_buffers_hold_is_refused() {
    let mut p = Pinv::new(2, 2);
    p.solve(&[1.0; 6], 3, &[1.0; 3], &mut [0.0; 2]);
}

#[test]
#[should_panic(expected = "assertion failed")]
fn a_matrix_slice_shorter_than_rows_times_cols_is_refused() {
    let mut p = Pinv::new(3, 2);
    p.solve(&[1.0; 5], 3, &[1.0; 3], &mut [0.0; 2]);
}

#[test]
#[should_panic(expected = "assertion failed")]
fn a_right_hand_side_shorter_than_rows_is_refused() {
    let mut p = Pinv::new(3, 2);
    p.solve(&[1.0; 6], 3, &[1.0; 2], &mut [0.0; 2]);
}

/// The certificate reads ‖R‖_F from every entry of R: a dense A = U diag(1e4, 1e-3) Vᵀ (U, V
/// rotations by 30° and −50°, so no entry of R is zero) has ‖R‖_F² ≈ 1e8 and ‖R⁻¹‖_F² ≈ 1e6, and
/// fails the certificate (√1e14 · 1e-6 = 10 ≥ 1); counting R's three entries instead of their
/// squares (√(3·1e6) · 1e-6 < 1) would pass it and solve the full-rank system. The Jacobi route
/// keeps σ₁ only: x = (u₁ᵀb / 1e4) v₁.
#[test]
fn a_dense_ill_conditioned_matrix_fails_the_certificate() {
    let rot = |deg: f64| {
        let (s, c) = deg.to_radians().sin_cos();
        [[c, -s], [s, c]]
    };
    let (u, v) = (rot(30.0), rot(-50.0));
    let sigma = [1e4, 1e-3];
    let mut a = [0.0; 4];
    for i in 0..2 {
        for j in 0..2 {
            a[i * 2 + j] = (0..2).map(|k| u[i][k] * sigma[k] * v[j][k]).sum();
        }
    }
    let b = [1.0, 2.0];
    let mut p = Pinv::new(2, 2);
    let mut x = [0.0; 2];
    p.solve(&a, 2, &b, &mut x);
    assert!(p.used_svd);
    let u1b = u[0][0] * b[0] + u[1][0] * b[1];
    let want = [u1b / 1e4 * v[0][0], u1b / 1e4 * v[1][0]];
    for (g, w) in x.iter().zip(&want) {
        assert!((g - w).abs() <= 1e-12 * w.abs(), "{x:?} vs {want:?}");
    }
}

/// The Jacobi rotations' skip test is relative to the columns' norms: on a rank-1 A = 1e-9·[1 1; 1 1]
/// (γ = α = β = 2e-18) the columns must still be rotated onto each other, giving A⁺ = Aᵀ/‖A‖_F²
/// and x = A⁺[1, 1] = [5e8, 5e8]; an absolute threshold would keep both columns as singular
/// vectors and give [1e9, 1e9].
#[test]
fn a_tiny_rank_one_matrix_is_still_rotated() {
    let a = [1e-9, 1e-9, 1e-9, 1e-9];
    let mut p = Pinv::new(2, 2);
    let mut x = [0.0; 2];
    p.solve(&a, 2, &[1.0, 1.0], &mut x);
    assert!(p.used_svd);
    for g in x {
        assert!((g - 5e8).abs() <= 1e-12 * 5e8, "{x:?}");
    }
    // Far smaller (entries 1e-20: α = β = γ = 2e-40): the threshold scales with √(αβ) = α, not
    // with √(α + β) (1e-15·2e-20 = 2e-35 would exceed γ and skip the rotation).
    let a = [1e-20; 4];
    p.solve(&a, 2, &[1.0, 1.0], &mut x);
    assert!(p.used_svd);
    for g in x {
        assert!((g - 5e19).abs() <= 1e-12 * 5e19, "{x:?}");
    }
}
