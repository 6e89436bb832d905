//! The summary's metrics, accumulated tick by tick without allocating: the visual error norm
//! (px), the true depth range (m), and the depth and target-velocity estimation errors.

use serde_json::{json, Map, Value};

use crate::signal::Signal;

#[derive(Clone, Debug, Default)]
struct Stat {
    n: u64,
    sum: f64,
    sumsq: f64,
    max: f64,
    min: f64,
    last: f64,
}

impl Stat {
    fn push(&mut self, x: f64) {
        if self.n == 0 {
            self.max = x;
            self.min = x;
        }
        self.n += 1;
        self.sum += x;
        self.sumsq += x * x;
        // NaN-propagating max/min, so a diverged run cannot look good.
        self.max = if x.is_nan() || self.max.is_nan() {
            f64::NAN
        } else {
            self.max.max(x)
        };
        self.min = if x.is_nan() || self.min.is_nan() {
            f64::NAN
        } else {
            self.min.min(x)
        };
        self.last = x;
    }
    fn mean(&self) -> f64 {
        self.sum / self.n as f64
    }
    fn rms(&self) -> f64 {
        (self.sumsq / self.n as f64).sqrt()
    }
}

/// Streaming metrics over a run.
#[derive(Clone, Debug, Default)]
pub struct MetricsAcc {
    error: Option<usize>,
    true_depth: Option<usize>,
    depth_estimate: Option<usize>,
    true_velocity: Option<usize>,
    velocity_estimate: Option<usize>,
    error_norm: Stat,
    depth: Stat,
    depth_est: Stat,
    depth_err: Stat,
    vel_err: [Stat; 3],
    vel_err_norm: Stat,
}

fn num(x: f64) -> Value {
    // JSON has no NaN or inf: write them as strings so the file stays valid and the problem visible.
    if x.is_finite() {
        json!(x)
    } else {
        json!(x.to_string())
    }
}

impl MetricsAcc {
    /// Metrics reading the given signals (metric key, global signal index).
    pub fn new(ports: &[(String, usize)]) -> Self {
        let find = |k: &str| ports.iter().find(|(n, _)| n == k).map(|(_, i)| *i);
        MetricsAcc {
            error: find("error"),
            true_depth: find("true_depth"),
            depth_estimate: find("depth_estimate"),
            true_velocity: find("true_target_velocity"),
            velocity_estimate: find("target_velocity_estimate"),
            ..Default::default()
        }
    }

    /// Adds one tick.
    pub fn accumulate(&mut self, signals: &[Signal]) {
        if let Some(e) = self.error {
            let n = signals[e]
                .as_vector()
                .iter()
                .map(|x| x * x)
                .sum::<f64>()
                .sqrt();
            self.error_norm.push(n);
        }
        let z = self.true_depth.map(|i| signals[i].as_vector()[0]);
        let zh = self.depth_estimate.map(|i| signals[i].as_vector()[0]);
        if let Some(z) = z {
            self.depth.push(z);
        }
        if let Some(zh) = zh {
            self.depth_est.push(zh);
        }
        if let (Some(z), Some(zh)) = (z, zh) {
            self.depth_err.push((zh - z).abs());
        }
        if let (Some(v), Some(vh)) = (self.true_velocity, self.velocity_estimate) {
            let (v, vh) = (signals[v].as_vector(), signals[vh].as_vector());
            let mut n2 = 0.0;
            for i in 0..3 {
                let d = vh[i] - v[i];
                self.vel_err[i].push(d);
                n2 += d * d;
            }
            self.vel_err_norm.push(n2.sqrt());
        }
    }

    /// Mean of the error norm so far (px), if an error signal is configured.
    pub fn error_mean(&self) -> Option<f64> {
        (self.error.is_some() && self.error_norm.n > 0).then(|| self.error_norm.mean())
    }

    /// The metrics as JSON object entries (keys with no source are omitted).
    pub fn to_json(&self, out: &mut Map<String, Value>) {
        if self.error.is_some() && self.error_norm.n > 0 {
            let s = &self.error_norm;
            out.insert("error_norm_px".into(), json!({"max": num(s.max), "mean": num(s.mean()), "rms": num(s.rms()), "final": num(s.last)}));
        }
        if self.true_depth.is_some() && self.depth.n > 0 {
            out.insert("true_depth_m".into(), json!({"min": num(self.depth.min), "max": num(self.depth.max), "final": num(self.depth.last)}));
        }
        if self.depth_estimate.is_some() && self.depth_est.n > 0 {
            out.insert("depth_estimate_m".into(), json!({"min": num(self.depth_est.min), "max": num(self.depth_est.max), "final": num(self.depth_est.last)}));
        }
        if self.depth_err.n > 0 {
            let s = &self.depth_err;
            out.insert("depth_error_m".into(), json!({"max": num(s.max), "mean": num(s.mean()), "rms": num(s.rms()), "final": num(s.last)}));
        }
        if self.vel_err_norm.n > 0 {
            out.insert(
                "target_velocity_error_mps".into(),
                json!({
                    "rms": [num(self.vel_err[0].rms()), num(self.vel_err[1].rms()), num(self.vel_err[2].rms())],
                    "norm_rms": num(self.vel_err_norm.rms()),
                    "norm_max": num(self.vel_err_norm.max),
                }),
            );
        }
    }
}
