//! Reading a run's recording back: `signals.csv` as a [`SignalTable`], and the `[metrics]` of its
//! resolved `pipeline.toml` as the signals the run figures draw.

use std::path::Path;

/// A recorded signal table: column names and row-major data (as in `signals.csv`).
pub struct SignalTable<'a> {
    /// Column names (`t`, `block.port`, `block.port[i]`).
    pub columns: &'a [String],
    /// Row-major values.
    pub data: &'a [f64],
}

impl SignalTable<'_> {
    fn rows(&self) -> usize {
        self.data.len().checked_div(self.columns.len()).unwrap_or(0)
    }
    fn col_at(&self, i: usize) -> Vec<f64> {
        let n = self.columns.len();
        self.data.chunks(n).map(|r| r[i]).collect()
    }
    /// The column `name`.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.columns.iter().position(|c| c == name)?;
        Some(self.col_at(i))
    }
    /// The components of a port (`block.port` or `block.port[0]`, `[1]`, ...), in order.
    pub fn port(&self, port: &str) -> Vec<Vec<f64>> {
        if let Some(c) = self.column(port) {
            return vec![c];
        }
        let mut out = vec![];
        while let Some(c) = self.column(&format!("{port}[{}]", out.len())) {
            out.push(c);
        }
        out
    }
    /// The Euclidean norm of a port per row.
    pub fn norm(&self, port: &str) -> Option<Vec<f64>> {
        let comps = self.port(port);
        if comps.is_empty() {
            return None;
        }
        Some(
            (0..self.rows())
                .map(|r| comps.iter().map(|c| c[r] * c[r]).sum::<f64>().sqrt())
                .collect(),
        )
    }
}

/// Parses a `signals.csv` into column names and row-major data.
pub fn read_signals_csv(path: &Path) -> Result<(Vec<String>, Vec<f64>), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines();
    let columns: Vec<String> = lines
        .next()
        .ok_or_else(|| format!("{}: empty file", path.display()))?
        .split(',')
        .map(str::to_string)
        .collect();
    let mut data = Vec::new();
    for (i, l) in lines.enumerate() {
        let before = data.len();
        for x in l.split(',') {
            data.push(
                x.parse::<f64>()
                    .map_err(|_| format!("{}:{}: `{x}` is not a number", path.display(), i + 2))?,
            );
        }
        if data.len() - before != columns.len() {
            return Err(format!(
                "{}:{}: {} values for {} columns",
                path.display(),
                i + 2,
                data.len() - before,
                columns.len()
            ));
        }
    }
    Ok((columns, data))
}

/// The `[metrics]` of a resolved `pipeline.toml` (metric key → `block.port`): the preset keys,
/// and the `[metrics.NAME]` tables that plot as one: a table of the whole signal (no
/// `reference`, `components` or `rate`) as NAME → its signal (so `[metrics.error]` draws the
/// error-norm figures), and `[metrics.target_velocity_error]` (signal − reference) as the
/// `target_velocity_estimate` and `true_target_velocity` it compares.
pub fn metrics_of(pipeline_toml: &str) -> Vec<(String, String)> {
    let Some(m) = toml::from_str::<toml::Table>(pipeline_toml)
        .ok()
        .and_then(|t| t.get("metrics").and_then(|m| m.as_table()).cloned())
    else {
        return vec![];
    };
    let mut out = vec![];
    for (k, v) in &m {
        if let Some(p) = v.as_str() {
            out.push((k.clone(), p.to_string()));
            continue;
        }
        let Some(t) = v.as_table() else { continue };
        let (Some(signal), reference) = (
            t.get("signal").and_then(|s| s.as_str()),
            t.get("reference").and_then(|s| s.as_str()),
        ) else {
            continue;
        };
        let whole = !t.contains_key("components") && !t.contains_key("rate");
        match reference {
            None if whole => out.push((k.clone(), signal.to_string())),
            Some(r) if whole && k == "target_velocity_error" => {
                out.push(("target_velocity_estimate".into(), signal.to_string()));
                out.push(("true_target_velocity".into(), r.to_string()));
            }
            _ => {}
        }
    }
    out
}
