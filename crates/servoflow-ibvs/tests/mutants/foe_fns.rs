//! The FOE estimators of foe.rs (§6) as functions, on hand-computable inputs.

use nalgebra::{Matrix3, Vector3};
use servoflow_ibvs::foe::*;

const L: f64 = 800.0;

/// Points of a 5 × 5 grid (spacing `s`) around c, and first-order flows radial from `foe`
/// (d = k (p − f_FOE)).
fn radial(c: [f64; 2], s: f64, foe: [f64; 2], k: f64) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    let mut p = vec![];
    let mut d = vec![];
    for i in -2..=2 {
        for j in -2..=2 {
            let q = [c[0] + s * i as f64, c[1] + s * j as f64];
            p.push(q);
            d.push([k * (q[0] - foe[0]), k * (q[1] - foe[1])]);
        }
    }
    (p, d)
}

#[test]
fn flow_line_row_is_orthogonal_to_the_foe_direction() {
    // m = [−d_v, d_u, (d_v p_u − d_u p_v)/λ], by hand.
    let m = flow_line_row(&[30.0, -10.0], &[2.0, 5.0], L);
    assert_eq!(m, Vector3::new(-5.0, 2.0, (5.0 * 30.0 + 2.0 * 10.0) / L));
    // A flow radial from f_FOE: m · (f_FOE, λ) = 0.
    let foe = [120.0, -40.0];
    let p = [30.0, 50.0];
    let d = [0.1 * (p[0] - foe[0]), 0.1 * (p[1] - foe[1])];
    let m = flow_line_row(&p, &d, L);
    assert!(m.dot(&Vector3::new(foe[0], foe[1], L)).abs() < 1e-12);
}

#[test]
fn homogeneous_ls_degenerate_inputs() {
    assert!(homogeneous_ls(&[[1.0, 2.0]], &[[0.1, 0.2]], L).is_none());
    assert!(homogeneous_ls(&[], &[], L).is_none());
    let (p, mut d) = radial([0.0, 0.0], 10.0, [100.0, 50.0], 0.01);
    d[3] = [f64::NAN, 0.0];
    assert!(homogeneous_ls(&p, &d, L).is_none());
    d[3] = [f64::INFINITY, 0.0];
    assert!(homogeneous_ls(&p, &d, L).is_none());
    // Two points are enough: q is the cross product of the two rows.
    let (p, d) = radial([0.0, 0.0], 10.0, [100.0, 50.0], 0.01);
    let (q, ratio) = homogeneous_ls(&p[..2], &d[..2], L).unwrap();
    let want = Vector3::new(100.0, 50.0, L).normalize();
    assert!((q - want).norm() < 1e-9 || (q + want).norm() < 1e-9, "{q}");
    assert!(ratio < 1e-6);
}

/// Diagonal matrices: the eigenvector is the axis of the smallest entry, the ratio √(λ3/λ2);
/// a rank-1 matrix is refused.
#[test]
fn smallest_eigenvector_of_diagonal_matrices() {
    for (diag, axis) in [
        ([4.0, 9.0, 1.0], 2),
        ([1.0, 16.0, 4.0], 0),
        ([25.0, 0.25, 4.0], 1),
    ] {
        let a = Matrix3::from_diagonal(&Vector3::from(diag));
        let (q, ratio) = smallest_eigenvector(&a).unwrap();
        assert!((q[axis].abs() - 1.0).abs() < 1e-12, "{diag:?}: {q}");
        let mut s = diag;
        s.sort_by(f64::total_cmp);
        assert!(
            (ratio - (s[0] / s[1]).sqrt()).abs() < 1e-12,
            "{diag:?}: {ratio}"
        );
    }
    // A rotated matrix: eigenvalues 9, 4, 1 along an orthonormal basis.
    let u = Vector3::new(1.0, 2.0, 2.0) / 3.0;
    let v = Vector3::new(2.0, 1.0, -2.0) / 3.0;
    let w = u.cross(&v);
    let a = u * u.transpose() * 9.0 + v * v.transpose() * 4.0 + w * w.transpose();
    let (q, ratio) = smallest_eigenvector(&a).unwrap();
    assert!((q.dot(&w).abs() - 1.0).abs() < 1e-12);
    assert!((ratio - 0.5).abs() < 1e-12);
    // Exactly singular (λ3 = 0): ratio 0.
    let a = u * u.transpose() * 9.0 + v * v.transpose() * 4.0;
    let (q, ratio) = smallest_eigenvector(&a).unwrap();
    assert!((q.dot(&w).abs() - 1.0).abs() < 1e-9);
    assert!(ratio < 1e-6);
    assert!(smallest_eigenvector(&(u * u.transpose())).is_none());
    assert!(smallest_eigenvector(&Matrix3::zeros()).is_none());
    assert!(smallest_eigenvector(&Matrix3::from_element(f64::NAN)).is_none());
}

/// The rank guard is strict: a second eigenvalue at exactly 1e-18 of the largest is refused, one
/// just above it is accepted (diag(1, λ2, 0): adj = diag(0, 0, λ2), so λ1 = 1 and λ2 come out of
/// the closed form exactly).
#[test]
fn smallest_eigenvector_rank_guard_is_strict() {
    let at = Matrix3::from_diagonal(&Vector3::new(1.0, 1e-18, 0.0));
    assert!(smallest_eigenvector(&at).is_none());
    let above = Matrix3::from_diagonal(&Vector3::new(1.0, 2e-18, 0.0));
    let (q, ratio) = smallest_eigenvector(&above).expect("λ2 = 2e-18 λ1 passes the guard");
    assert_eq!((q[2].abs(), ratio), (1.0, 0.0));
    // The guard is relative to λ1: with λ1 = 1e6, λ2 = 1e-13 is below 1e-18·λ1 = 1e-12 (refused)
    // and 1e-11 above it (kept).
    let low = Matrix3::from_diagonal(&Vector3::new(1e6, 1e-13, 0.0));
    assert!(smallest_eigenvector(&low).is_none());
    let high = Matrix3::from_diagonal(&Vector3::new(1e6, 1e-11, 0.0));
    assert!(smallest_eigenvector(&high).is_some());
}

#[test]
fn line_ls_closed_form_and_degenerate_case() {
    // Two rows by hand: μ = −Σ(m·n)(m·a)/Σ(m·n)².
    let p = [[10.0, 0.0], [0.0, 20.0]];
    let d = [[1.0, 2.0], [-3.0, 1.0]];
    let a = Vector3::new(0.1, -0.2, 0.3);
    let n = Vector3::new(0.0, 0.6, 0.8);
    let rows: Vec<Vector3<f64>> = vec![
        Vector3::new(-2.0, 1.0, (2.0 * 10.0) / L),
        Vector3::new(-1.0, -3.0, (3.0 * 20.0) / L),
    ];
    let num: f64 = rows.iter().map(|m| m.dot(&n) * m.dot(&a)).sum();
    let den: f64 = rows.iter().map(|m| m.dot(&n).powi(2)).sum();
    let mu = line_ls(&p, &d, L, &a, &n).unwrap();
    assert!((mu + num / den).abs() < 1e-12, "{mu} vs {}", -num / den);
    // Zero flows: Σ(m·n)² = 0.
    assert!(line_ls(&p, &[[0.0; 2]; 2], L, &a, &n).is_none());
    assert!(line_ls(&p, &[[f64::NAN, 0.0], [1.0, 1.0]], L, &a, &n).is_none());
}

#[test]
fn matched_filter_cost_by_hand() {
    // sin² of 90° (1), of acos 0.8 (0.36); a point at q itself adds nothing.
    let p = [[10.0, 0.0], [0.0, 5.0], [0.0, 0.0]];
    let dirs = [[0.0, 1.0], [0.6, 0.8], [1.0, 0.0]];
    let c = matched_filter_cost(&p, &dirs, &[0.0, 0.0]);
    assert!((c - 1.36).abs() < 1e-12, "{c}");
    // Shifted q: r = p − q.
    let c = matched_filter_cost(&[[3.0, 4.0]], &[[1.0, 0.0]], &[0.0, 8.0]);
    // r = (3, −4)/5, cos = 0.6
    assert!((c - 0.64).abs() < 1e-12, "{c}");
}

#[test]
fn unit_directions_counts_the_non_zero_flows() {
    let mut dirs = [[9.0; 2]; 3];
    let n = unit_directions(&[[3.0, -4.0], [0.0, 0.0], [0.0, 2.0]], &mut dirs);
    assert_eq!(n, 2);
    assert_eq!(dirs, [[0.6, -0.8], [0.0, 0.0], [0.0, 1.0]]);
}

/// The 2-D search: an FOE on the fine grid is found exactly; an FOE outside the window on each
/// side ends on the border.
#[test]
fn matched_filter_2d_exact_and_on_each_border() {
    let run = |foe: [f64; 2]| {
        let (p, d) = radial([0.0, 0.0], 50.0, foe, 0.02);
        let mut dirs = vec![[0.0; 2]; d.len()];
        unit_directions(&d, &mut dirs);
        matched_filter_2d(&p, &dirs, 320.0, 240.0, 16.0, 1.0)
    };
    let r = run([37.0, -83.0]);
    assert!(!r.on_border);
    assert!(
        (r.foe[0] - 37.0).abs() < 1e-9 && (r.foe[1] + 83.0).abs() < 1e-9,
        "{:?}",
        r.foe
    );
    for (foe, edge) in [
        ([-900.0, 10.0], 0),
        ([900.0, 10.0], 0),
        ([10.0, -900.0], 1),
        ([10.0, 900.0], 1),
    ] {
        let r = run(foe);
        assert!(r.on_border, "{foe:?}: {:?}", r.foe);
        let lim = if edge == 0 { 320.0 } else { 240.0 };
        assert!(
            (r.foe[edge].abs() - lim).abs() <= 1.0,
            "{foe:?}: {:?}",
            r.foe
        );
        assert_eq!(r.foe[edge].signum(), foe[edge].signum());
    }
}

/// The line search: an FOE a whole number of fine steps along the line is found exactly (both
/// directions); beyond t_max it ends on the border.
#[test]
fn matched_filter_line_exact_and_border() {
    let fp = [20.0, 10.0];
    for t in [100.0, -75.0] {
        let foe = [fp[0] + 0.6 * t, fp[1] + 0.8 * t];
        let (p, d) = radial(fp, 8.0, foe, 0.02);
        let mut dirs = vec![[0.0; 2]; d.len()];
        unit_directions(&d, &mut dirs);
        let r = matched_filter_line(&p, &dirs, &fp, &[0.6, 0.8], 4000.0, 16.0, 1.0);
        assert!(!r.on_border);
        assert!(
            (r.foe[0] - foe[0]).abs() < 1e-9 && (r.foe[1] - foe[1]).abs() < 1e-9,
            "{t}: {:?}",
            r.foe
        );
        let r = matched_filter_line(&p, &dirs, &fp, &[0.6, 0.8], 40.0, 16.0, 1.0);
        assert!(r.on_border, "{t}: {:?}", r.foe);
        let tf = (r.foe[0] - fp[0]) / 0.6;
        assert!(
            (tf.abs() - 40.0).abs() < 1e-9 && tf.signum() == t.signum(),
            "{t}: {tf}"
        );
    }
}

#[test]
fn divergence_fit_slope_and_degenerate_cases() {
    // d = a + b (p − f_P) exactly, with f_P off the centroid.
    let fp = [5.0, -3.0];
    let pts = [[0.0, 0.0], [10.0, 2.0], [-4.0, 7.0], [3.0, -9.0]];
    let (a, b) = ([0.4, -0.7], -0.035);
    let fl: Vec<[f64; 2]> = pts
        .iter()
        .map(|p| [a[0] + b * (p[0] - fp[0]), a[1] + b * (p[1] - fp[1])])
        .collect();
    let got = divergence_fit(&pts, &fl, &fp).unwrap();
    assert!((got - b).abs() < 1e-14, "{got}");
    // A rotation field (d ⊥ p − c) has zero divergence.
    let fl: Vec<[f64; 2]> = pts.iter().map(|p| [-(p[1] - 1.0), p[0] - 2.0]).collect();
    assert!(divergence_fit(&pts, &fl, &fp).unwrap().abs() < 1e-14);
    assert!(divergence_fit(&pts[..1], &fl[..1], &fp).is_none());
    // Two points are enough: the slope of the pair.
    let two: Vec<[f64; 2]> = pts[..2]
        .iter()
        .map(|p| [a[0] + b * (p[0] - fp[0]), a[1] + b * (p[1] - fp[1])])
        .collect();
    let got = divergence_fit(&pts[..2], &two, &fp).expect("two points spread");
    assert!((got - b).abs() < 1e-14, "{got}");
    assert!(divergence_fit(&[[1.0, 1.0]; 3], &[[0.0, 1.0], [1.0, 0.0], [2.0, 2.0]], &fp).is_none());
    let mut bad = fl.clone();
    bad[0][0] = f64::NAN;
    assert!(divergence_fit(&pts, &bad, &fp).is_none());
}

#[test]
fn mu_from_direction_closed_form_and_guard() {
    // v_R = a + μ n ∥ q with a ⊥ n: a = (0.1, 0, 0), n = z, q ∥ (0.1, 0, 0.2) → μ = 0.2.
    let a = Vector3::new(0.1, 0.0, 0.0);
    let n = Vector3::new(0.0, 0.0, 1.0);
    for s in [1.0, -3.0] {
        let q = Vector3::new(0.1, 0.0, 0.2) * s;
        let mu = mu_from_direction(&a, &n, &q, 0.01).unwrap();
        assert!((mu - 0.2).abs() < 1e-12, "{mu}");
    }
    // The guard compares ‖n × q‖ with min_sin ‖q‖: sin = 0.1/√(0.05) ≈ 0.447 here.
    let q = Vector3::new(0.1, 0.0, 0.2);
    assert!(mu_from_direction(&a, &n, &q, 0.44).is_some());
    assert!(mu_from_direction(&a, &n, &(q * 10.0), 0.44).is_some());
    assert!(mu_from_direction(&a, &n, &q, 0.45).is_none());
    assert!(mu_from_direction(&a, &n, &(q * 10.0), 0.45).is_none());
    assert!(mu_from_direction(&a, &n, &Vector3::new(f64::NAN, 0.0, 1.0), 0.1).is_none());
}

#[test]
fn direction_of_pixel_is_the_unit_ray() {
    let q = direction_of_pixel(&[300.0, -400.0], 1200.0);
    assert!((q - Vector3::new(3.0, -4.0, 12.0) / 13.0).norm() < 1e-15);
}

/// With no information (every direction zero, so every candidate costs the same) both searches
/// keep their first candidate: the 2-D search the window's corner (−W/2, −H/2), the line search
/// t = −t_max; both on the border. A later candidate replaces the best only if strictly cheaper.
#[test]
fn equal_costs_keep_the_first_candidate() {
    // Points off every grid node, so that no candidate coincides with a point (which would
    // drop that point's term).
    let p: Vec<[f64; 2]> = (0..6)
        .map(|i| [0.3 + 7.1 * i as f64, 0.7 - 5.3 * i as f64])
        .collect();
    let dirs = vec![[0.0; 2]; p.len()];
    let r = matched_filter_2d(&p, &dirs, 320.0, 240.0, 16.0, 1.0);
    assert_eq!(r.foe, [-320.0, -240.0]);
    assert!(r.on_border);
    let (fp, dp) = ([20.0, 10.0], [0.6, 0.8]);
    let r = matched_filter_line(&p, &dirs, &fp, &dp, 400.0, 16.0, 1.0);
    assert_eq!(r.foe, [fp[0] - 400.0 * 0.6, fp[1] - 400.0 * 0.8]);
    assert!(r.on_border);
}

/// The fine search starts 2·s1 before the coarse minimum c (§6a): with s1 = 1.25 and s2 = 0.5 its
/// nodes are c − 2.5 + 0.5 i, so an FOE half a fine step past a coarse node (55.5 = 55 + 0.5 on
/// the coarse nodes −320 + 1.25 j, −52 = −52.5 + 0.5) is a fine node and is found exactly; a fine
/// grid started elsewhere (c − 3.25, say) would miss it by 0.25 px. The same for the line search
/// (t = 100.5 past the coarse node 100 of −400 + 1.25 j). Flows radial from the FOE on points
/// around it (the cost is then isotropic about it, so the nearest coarse node is the minimum).
#[test]
fn the_fine_grid_starts_two_coarse_steps_before_the_coarse_minimum() {
    let foe = [55.5, -52.0];
    let (p, d) = radial(foe, 50.0, foe, 0.02);
    let mut dirs = vec![[0.0; 2]; d.len()];
    unit_directions(&d, &mut dirs);
    let r = matched_filter_2d(&p, &dirs, 320.0, 240.0, 1.25, 0.5);
    assert_eq!(r.foe, foe);
    assert!(!r.on_border);
    let (fp, dp) = ([20.0, 10.0], [0.6, 0.8]);
    let t = 100.5;
    let foe = [fp[0] + t * dp[0], fp[1] + t * dp[1]];
    let (p, d) = radial(fp, 8.0, foe, 0.02);
    unit_directions(&d, &mut dirs);
    let r = matched_filter_line(&p, &dirs, &fp, &dp, 400.0, 1.25, 0.5);
    assert_eq!(r.foe, foe);
    assert!(!r.on_border);
}

/// `n` copies of each point, in order.
fn stacked(at: &[([f64; 2], usize)]) -> Vec<[f64; 2]> {
    at.iter()
        .flat_map(|(p, n)| std::iter::repeat_n(*p, *n))
        .collect()
}

/// With zero flows every term of the cost is 1 except where the candidate is the point (its term
/// is skipped), so C(q) = N − (points at q): stacked points put the coarse and the fine minimum
/// exactly where the test wants them. Two points on the coarse node (0, 0) and three on a node of
/// the fine grid only (s1 = 16, s2 = 1): the fine grid reaches it 20 px away on each side of
/// each axis (20 ≤ 2·s1 = 32) and not 33 px away (the coarse node stays).
#[test]
fn the_fine_window_spans_two_coarse_steps_on_each_side() {
    let search = |p: &[[f64; 2]], s2: f64| {
        let dirs = vec![[0.0; 2]; p.len()];
        matched_filter_2d(p, &dirs, 320.0, 240.0, 16.0, s2)
    };
    for off in [[20.0, 0.0], [-20.0, 0.0], [0.0, 20.0], [0.0, -20.0]] {
        let r = search(&stacked(&[([0.0, 0.0], 2), (off, 3)]), 1.0);
        assert_eq!(r.foe, off);
        assert!(!r.on_border);
        let far = [off[0] * 33.0 / 20.0, off[1] * 33.0 / 20.0];
        let r = search(&stacked(&[([0.0, 0.0], 2), (far, 3)]), 1.0);
        assert_eq!(r.foe, [0.0, 0.0], "{far:?}");
    }
    // The minimum of three points found on a fine node, with two on a coarse node, and whether
    // it is on the border.
    let found = |two: [f64; 2], three: [f64; 2], s2: f64, border: bool| {
        let r = search(&stacked(&[(two, 2), (three, 3)]), s2);
        assert_eq!(r.foe, three);
        assert_eq!(r.on_border, border, "{three:?}");
    };
    // The border band is half a fine step wide: with s2 = 0.5 a minimum one fine step inside
    // each edge (the coarse node on the edge holding two points) is not on the border, one on
    // the edge is.
    for (edge, inside) in [
        ([-320.0, 0.0], [-319.5, 0.0]),
        ([320.0, 0.0], [319.5, 0.0]),
        ([0.0, -240.0], [0.0, -239.5]),
        ([0.0, 240.0], [0.0, 239.5]),
    ] {
        found(edge, inside, 0.5, false);
        found(inside, edge, 0.5, true);
    }
    // Well inside (±200 between the coarse nodes ±208 and ±192 on each axis): not on the border.
    for (node, inside) in [
        ([-208.0, 0.0], [-200.0, 0.0]),
        ([208.0, 0.0], [200.0, 0.0]),
        ([0.0, -208.0], [0.0, -200.0]),
        ([0.0, 208.0], [0.0, 200.0]),
    ] {
        found(node, inside, 1.0, false);
    }
}

/// The line search's fine window and border band, with stacked points on the line (zero flows:
/// C(q) = N − the points at q): two points on the coarse node t = 0 and three at t = ±20 (a fine
/// node only, s1 = 16, s2 = 1) are found; at ±33 (beyond 2·s1) the coarse node stays. With
/// s2 = 0.5 a minimum half a fine step inside an end (t = ±319.5, the coarse node on the end
/// holding two points) is not on the border, one on the end is.
#[test]
fn the_line_searchs_fine_window_spans_two_coarse_steps_on_each_side() {
    let (fp, dp) = ([20.0, 10.0], [0.6, 0.8]);
    let at = |t: f64| [fp[0] + t * dp[0], fp[1] + t * dp[1]];
    let search = |stack: &[(f64, usize)], s2: f64| {
        let p = stacked(&stack.iter().map(|&(t, n)| (at(t), n)).collect::<Vec<_>>());
        let dirs = vec![[0.0; 2]; p.len()];
        matched_filter_line(&p, &dirs, &fp, &dp, 320.0, 16.0, s2)
    };
    for t in [20.0, -20.0] {
        let r = search(&[(0.0, 2), (t, 3)], 1.0);
        assert_eq!(r.foe, at(t));
        assert!(!r.on_border);
        let far = t * 33.0 / 20.0;
        assert_eq!(search(&[(0.0, 2), (far, 3)], 1.0).foe, at(0.0), "{far}");
    }
    for (end, inside) in [(320.0, 319.5), (-320.0, -319.5)] {
        let r = search(&[(end, 2), (inside, 3)], 0.5);
        assert_eq!(r.foe, at(inside));
        assert!(!r.on_border, "{inside}");
        let r = search(&[(inside, 2), (end, 3)], 0.5);
        assert_eq!(r.foe, at(end));
        assert!(r.on_border, "{end}");
    }
}
