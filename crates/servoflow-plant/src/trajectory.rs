//! Target trajectories: position P(t) (world frame, m) and velocity Ṗ(t) (m/s).

use nalgebra::Vector3;

/// A target trajectory.
#[derive(Clone, Debug, PartialEq)]
pub enum Trajectory {
    /// Per-axis sinusoid (the R1 form): P(t) = offset + amplitude ⊙ sin(ω ⊙ t + phase).
    Sinusoid {
        /// Offset, m.
        offset: Vector3<f64>,
        /// Amplitude, m.
        amplitude: Vector3<f64>,
        /// Angular frequency, rad/s.
        omega: Vector3<f64>,
        /// Phase, rad.
        phase: Vector3<f64>,
    },
    /// Constant velocity: P(t) = offset + velocity·t.
    ConstantVelocity {
        /// Position at t = 0, m.
        offset: Vector3<f64>,
        /// Velocity, m/s.
        velocity: Vector3<f64>,
    },
    /// A displacement from a start position (`multipoint.md`, interface.md `four_points.toml`):
    /// P(t) = start + velocity·t + amplitude ⊙ (sin(ω ⊙ t + phase) − sin(phase)), so P(0) = start.
    Displacement {
        /// Position at t = 0, m.
        start: Vector3<f64>,
        /// Constant velocity, m/s.
        velocity: Vector3<f64>,
        /// Sinusoid amplitude, m.
        amplitude: Vector3<f64>,
        /// Angular frequency, rad/s.
        omega: Vector3<f64>,
        /// Phase, rad.
        phase: Vector3<f64>,
    },
    /// Piecewise-linear through timed points (t [s], x, y, z [m]), held constant outside their span.
    /// A CSV of timed positions loads into this form.
    Waypoints {
        /// Times (s), strictly increasing.
        t: Vec<f64>,
        /// Positions (m).
        p: Vec<Vector3<f64>>,
    },
}

impl Trajectory {
    /// Position (m) and velocity (m/s) at time t (s).
    pub fn at(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        match self {
            Trajectory::Sinusoid {
                offset,
                amplitude,
                omega,
                phase,
            } => {
                let mut p = *offset;
                let mut v = Vector3::zeros();
                for i in 0..3 {
                    let a = omega[i] * t + phase[i];
                    p[i] += amplitude[i] * a.sin();
                    v[i] = amplitude[i] * omega[i] * a.cos();
                }
                (p, v)
            }
            Trajectory::ConstantVelocity { offset, velocity } => (offset + velocity * t, *velocity),
            Trajectory::Displacement {
                start,
                velocity,
                amplitude,
                omega,
                phase,
            } => {
                let mut d = velocity * t;
                let mut v = *velocity;
                for i in 0..3 {
                    let a = omega[i] * t + phase[i];
                    d[i] += amplitude[i] * (a.sin() - phase[i].sin());
                    v[i] += amplitude[i] * omega[i] * a.cos();
                }
                (start + d, v)
            }
            Trajectory::Waypoints { t: ts, p } => {
                if t <= ts[0] {
                    return (p[0], Vector3::zeros());
                }
                let last = ts.len() - 1;
                if t >= ts[last] {
                    return (p[last], Vector3::zeros());
                }
                // Binary search for the segment (no allocation).
                let i = ts.partition_point(|x| *x <= t) - 1;
                let s = (t - ts[i]) / (ts[i + 1] - ts[i]);
                let v = (p[i + 1] - p[i]) / (ts[i + 1] - ts[i]);
                (p[i] + (p[i + 1] - p[i]) * s, v)
            }
        }
    }

    /// Builds waypoints from rows [t, x, y, z], checking that times increase.
    pub fn waypoints(rows: &[[f64; 4]]) -> Result<Self, String> {
        if rows.len() < 2 {
            return Err("a waypoint trajectory needs at least 2 rows of [t, x, y, z]".into());
        }
        for w in rows.windows(2) {
            if !(w[1][0] > w[0][0]) {
                return Err(format!(
                    "waypoint times must increase strictly: {} then {}",
                    w[0][0], w[1][0]
                ));
            }
        }
        Ok(Trajectory::Waypoints {
            t: rows.iter().map(|r| r[0]).collect(),
            p: rows
                .iter()
                .map(|r| Vector3::new(r[1], r[2], r[3]))
                .collect(),
        })
    }

    /// Reads a CSV of timed positions: a header line, then rows `t,x,y,z` (s, m).
    pub fn from_csv(path: &str) -> Result<Self, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read trajectory CSV `{path}`: {e}"))?;
        let mut rows = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let vals: Result<Vec<f64>, _> =
                line.split(',').map(|x| x.trim().parse::<f64>()).collect();
            match vals {
                Ok(v) if v.len() == 4 && v.iter().all(|x| x.is_finite()) => {
                    rows.push([v[0], v[1], v[2], v[3]])
                }
                Ok(_) => {
                    return Err(format!(
                        "{path}:{}: expected 4 finite numbers t,x,y,z",
                        i + 1
                    ))
                }
                Err(_) if rows.is_empty() => continue, // header
                Err(_) => return Err(format!("{path}:{}: not a number row t,x,y,z", i + 1)),
            }
        }
        Self::waypoints(&rows)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn r1_sinusoid_starts_at_the_initial_depth() {
        let t = Trajectory::Sinusoid {
            offset: Vector3::new(0.0, 0.0, 1.476),
            amplitude: Vector3::new(0.3, 0.2, -0.25),
            omega: Vector3::new(0.4, 0.6, 0.3),
            phase: Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
        };
        let (p, v) = t.at(0.0);
        assert!((p - Vector3::new(0.0, 0.0, 1.226)).norm() < 1e-15);
        assert!((v - Vector3::new(0.12, 0.12, 0.0)).norm() < 1e-15);
    }

    #[test]
    fn displacement_starts_at_its_start_and_adds_both_motions() {
        let t = Trajectory::Displacement {
            start: Vector3::new(0.15, -0.1, 1.0),
            velocity: Vector3::new(0.05, 0.0, 0.0),
            amplitude: Vector3::new(0.1, 0.05, 0.0),
            omega: Vector3::new(1.0, 1.5, 0.0),
            phase: Vector3::new(0.0, std::f64::consts::FRAC_PI_2, 0.0),
        };
        let (p, v) = t.at(0.0);
        assert!((p - Vector3::new(0.15, -0.1, 1.0)).norm() < 1e-15);
        assert!((v - Vector3::new(0.15, 0.0, 0.0)).norm() < 1e-15);
        let (p, _) = t.at(2.0);
        let want_x = 0.15 + 0.1 + 0.1 * 2f64.sin();
        assert!((p.x - want_x).abs() < 1e-15);
    }

    #[test]
    fn waypoints_interpolate_linearly() {
        let t = Trajectory::waypoints(&[[0.0, 0.0, 0.0, 1.0], [2.0, 2.0, 0.0, 1.0]]).unwrap();
        let (p, v) = t.at(0.5);
        assert!((p.x - 0.5).abs() < 1e-15 && (v.x - 1.0).abs() < 1e-15);
        assert!(Trajectory::waypoints(&[[0.0, 0.0, 0.0, 1.0], [0.0, 1.0, 0.0, 1.0]]).is_err());
    }
}
