//! Statistics over seeds: mean, sample standard deviation, the Student-t 95 % interval, and the
//! fixed-decimal number format of every table.

/// Per-seed values of one metric over the cells of a row, and their statistics.
pub(super) struct Stats {
    pub(super) mean: f64,
    pub(super) std: f64,
    pub(super) lo: f64,
    pub(super) hi: f64,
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
pub(super) fn stats(v: &[f64]) -> Stats {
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
pub(super) fn num(x: f64, d: usize) -> String {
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
}
