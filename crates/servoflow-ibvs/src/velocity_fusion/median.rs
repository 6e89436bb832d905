//! The median guard of §10 (too small a median flow) without sorting.

/// Whether the element of rank `mid` of `norms` in [`f64::total_cmp`] order (what
/// `select_nth_unstable_by(mid, total_cmp)` puts at `mid`) satisfies `x >= thr`, by counting
/// instead of selecting: O(n), no reordering of `norms`.
///
/// The values with `x >= thr` (IEEE, so never a NaN) are one interval of the total order, from
/// `thr` (from −0 when `thr` is ±0) to +∞; the element of rank `mid` lies in it exactly when fewer
/// than `mid + 1` values sort below the interval and more than `mid` values do not sort above it
/// (above +∞ there are only the positive NaNs). Requires `mid < norms.len()`.
pub(super) fn median_at_least(norms: &[f64], mid: usize, thr: f64) -> bool {
    if thr.is_nan() {
        return false;
    }
    let low = if thr == 0.0 { -0.0 } else { thr };
    let (mut below, mut above) = (0usize, 0usize);
    for x in norms {
        below += x.total_cmp(&low).is_lt() as usize;
        above += x.total_cmp(&f64::INFINITY).is_gt() as usize;
    }
    below <= mid && norms.len() - above > mid
}

#[cfg(test)]
mod tests {
    use super::median_at_least;

    /// The reference: select the element of rank `mid`, compare it.
    fn by_selection(norms: &[f64], mid: usize, thr: f64) -> bool {
        let mut v = norms.to_vec();
        v.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
        v[mid] >= thr
    }

    #[test]
    fn counting_agrees_with_selection_on_every_kind_of_value() {
        let nan = f64::NAN;
        let pool = [
            0.0,
            -0.0,
            1e-12,
            1e-6,
            0.5,
            1.0,
            1.0,
            2.0,
            1e300,
            f64::INFINITY,
            nan,
            -nan,
            f64::NEG_INFINITY,
            -1.0,
            5e-324,
        ];
        let thrs = [0.0, -0.0, 1e-12, 1.0, 2.0, f64::INFINITY, nan, 5e-324];
        // Every window of 1..=7 consecutive pool values (cyclically), every rank, every threshold.
        for n in 1..=7 {
            for start in 0..pool.len() {
                let v: Vec<f64> = (0..n).map(|j| pool[(start + j * 3) % pool.len()]).collect();
                for mid in 0..n {
                    for &t in &thrs {
                        let want = by_selection(&v, mid, t);
                        assert_eq!(median_at_least(&v, mid, t), want, "{v:?} mid {mid} thr {t}");
                    }
                }
            }
        }
    }
}
