//! Statistics over seeds: mean, sample standard deviation, the Student-t 95 % interval, and the
//! fixed-decimal number format of every table.

/// Per-seed values of one metric over the cells of a row, and their statistics.
pub(crate) struct Stats {
    pub(crate) mean: f64,
    pub(crate) std: f64,
    pub(crate) lo: f64,
    pub(crate) hi: f64,
}

/// The 0.975 quantile of Student's t with `df` degrees of freedom.
pub(super) fn t975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    if df == 0 {
        return f64::NAN;
    }
    if df <= 30 {
        return T[df - 1];
    }
    let z: f64 = 1.959964;
    let d = df as f64;
    z + (z.powi(3) + z) / (4.0 * d)
        + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * d * d)
}

/// Mean, sample standard deviation and the 95 % confidence interval of the mean (Student t).
pub(crate) fn stats(v: &[f64]) -> Stats {
    let n = v.len();
    if n == 0 {
        return Stats {
            mean: f64::NAN,
            std: f64::NAN,
            lo: f64::NAN,
            hi: f64::NAN,
        };
    }
    let mean = v.iter().sum::<f64>() / n as f64;
    if n == 1 {
        return Stats {
            mean,
            std: 0.0,
            lo: mean,
            hi: mean,
        };
    }
    let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64;
    let std = var.sqrt();
    let half = t975(n - 1) * std / (n as f64).sqrt();
    Stats {
        mean,
        std,
        lo: mean - half,
        hi: mean + half,
    }
}

/// A number with `d` decimals; never `-0.000`; NaN and infinities spelled out.
pub(crate) fn num(x: f64, d: usize) -> String {
    if x.is_nan() {
        return "NaN".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf".into() } else { "-inf".into() };
    }
    let s = format!("{x:.d$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_fixed_and_never_negative_zero() {
        assert_eq!(num(-0.0000001, 3), "0.000");
        assert_eq!(num(1.23456789, 6), "1.234568");
        assert_eq!(num(f64::NAN, 3), "NaN");
        let s = stats(&[1.0, 2.0, 3.0]);
        assert!((s.std - 1.0).abs() < 1e-12);
        assert!((s.hi - (2.0 + 4.303 / 3f64.sqrt())).abs() < 1e-9);
    }

    #[test]
    fn infinities_and_negative_numbers_keep_their_sign() {
        assert_eq!(num(f64::INFINITY, 2), "inf");
        assert_eq!(num(f64::NEG_INFINITY, 2), "-inf");
        assert_eq!(num(-10.0, 0), "-10");
        assert_eq!(num(-0.25, 2), "-0.25");
        assert_eq!(num(-0.0, 1), "0.0");
    }

    #[test]
    fn the_t_quantile_follows_the_published_table() {
        // Student's t, 0.975 quantile: the tabulated values up to 30 degrees of freedom, then the
        // Cornish–Fisher expansion, within 1e-4 of the exact quantiles (published to 6 digits).
        assert!(t975(0).is_nan());
        for (df, t) in [
            (1, 12.706),
            (2, 4.303),
            (5, 2.571),
            (10, 2.228),
            (29, 2.045),
            (30, 2.042),
        ] {
            assert_eq!(t975(df), t, "df {df}");
        }
        for (df, t) in [
            (31, 2.039513),
            (40, 2.021075),
            (60, 2.000298),
            (120, 1.979930),
            (1000, 1.962339),
        ] {
            assert!((t975(df) - t).abs() < 1e-4, "df {df}: {} vs {t}", t975(df));
        }
    }

    #[test]
    fn statistics_of_none_one_and_two_values() {
        let s = stats(&[]);
        assert!(s.mean.is_nan() && s.std.is_nan() && s.lo.is_nan() && s.hi.is_nan());
        let s = stats(&[2.5]);
        assert_eq!((s.mean, s.std, s.lo, s.hi), (2.5, 0.0, 2.5, 2.5));
        // Two values 1 and 4: mean 2.5, sample std √4.5, half width t(1)·std/√2 = 12.706·1.5.
        let s = stats(&[1.0, 4.0]);
        assert_eq!(s.mean, 2.5);
        assert!((s.std - 4.5f64.sqrt()).abs() < 1e-15);
        assert!((s.lo - (2.5 - 12.706 * 1.5)).abs() < 1e-12);
        assert!((s.hi - (2.5 + 12.706 * 1.5)).abs() < 1e-12);
        // The spread is summed from the deviations: at a mean of 1e9 whose value f64 rounds
        // (1e9 + 1/3), Σ x² − n·x̄² (or Σ (x + x̄)(x − x̄)) would lose every digit.
        let s = stats(&[1e9, 1e9, 1e9 + 1.0]);
        assert!((s.std - (1.0f64 / 3.0).sqrt()).abs() < 1e-12, "{}", s.std);
        // 31 values: the expansion's quantile (df 30 is the table's last row).
        let v: Vec<f64> = (0..31).map(|i| i as f64).collect();
        let s = stats(&v);
        let std = (v.iter().map(|x| (x - 15.0) * (x - 15.0)).sum::<f64>() / 30.0).sqrt();
        assert!((s.hi - 15.0 - 2.042 * std / 31f64.sqrt()).abs() < 1e-12);
    }
}
