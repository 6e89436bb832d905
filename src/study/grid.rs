//! The study's grid: rows (variant × sweep point × noise level, in that nesting) times seeds.
//! Run `j` is row `j / seeds`, seed index `j % seeds`; shard `i/n` runs the `j` with
//! `j mod n = i − 1`. The plan is plain data (serialised into `study.json` and shard files), so
//! shards can be checked against each other and `plot` can redraw without the study file.

use serde::{Deserialize, Serialize};
use servoflow_core::LoadOptions;

use super::schema::StudyDef;

/// One row of the study: a variant at one sweep point and one noise level.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RowKey {
    /// Index of the study variant.
    pub variant: usize,
    /// The swept params' values at this point, as (name, TOML text), in the variant's order.
    pub point: Vec<(String, String)>,
    /// Index of the noise level.
    pub level: usize,
}

/// A study variant as the plan keeps it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanVariant {
    /// The study's name (the `variant` column).
    pub name: String,
    /// Legend text.
    pub label: String,
    /// The pipeline variant applied (`None`: the base pipeline).
    pub pipeline_variant: Option<String>,
    /// Params of this variant only.
    pub sets: Vec<(String, String)>,
    /// A reference bound, never on the Pareto front.
    pub bound: bool,
}

/// Everything that determines a study's results: shards must agree on all of it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StudyPlan {
    /// The study file's stem (titles only).
    pub study: String,
    /// The pipeline file's stem (titles only).
    pub pipeline: String,
    /// FNV-1a hash of the pipeline text.
    pub pipeline_hash: String,
    /// FNV-1a hash of the study text.
    pub study_hash: String,
    /// The variants, in table order.
    pub variants: Vec<PlanVariant>,
    /// Params of every run.
    pub sets: Vec<(String, String)>,
    /// Every swept param over all variants, in order of first appearance (CSV columns).
    pub sweep_params: Vec<String>,
    /// The noise params (CSV columns) and their levels: `levels[i]` holds one value per param.
    pub noise_params: Vec<String>,
    /// The noise levels.
    pub levels: Vec<Vec<String>>,
    /// First seed.
    pub seed: u64,
    /// Number of seeds.
    pub seeds: u64,
    /// The metric columns.
    pub metrics: Vec<String>,
    /// The metric pairs plotted, (x, y).
    pub plots: Vec<(String, String)>,
    /// The rows, in grid order.
    pub rows: Vec<RowKey>,
}

/// The Cartesian product of the lists (first list outermost); one empty point without lists.
fn product(lists: &[super::schema::ParamList]) -> Vec<Vec<(String, String)>> {
    let mut out: Vec<Vec<(String, String)>> = vec![vec![]];
    for l in lists {
        out = out
            .into_iter()
            .flat_map(|p| {
                l.values.iter().map(move |v| {
                    let mut q = p.clone();
                    q.push((l.param.clone(), v.clone()));
                    q
                })
            })
            .collect();
    }
    out
}

impl StudyPlan {
    /// The plan of a parsed study (`seed`: the first seed, already resolved).
    pub fn new(def: &StudyDef, pipeline_text: &str, seed: u64) -> StudyPlan {
        let stem = |p: &std::path::Path| {
            p.file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_default()
        };
        let mut sweep_params: Vec<String> = vec![];
        for v in &def.variants {
            for l in &v.sweep {
                if !sweep_params.contains(&l.param) {
                    sweep_params.push(l.param.clone());
                }
            }
        }
        let levels: Vec<Vec<String>> = (0..def.n_levels())
            .map(|i| def.noise.iter().map(|n| n.values[i].clone()).collect())
            .collect();
        let mut rows = vec![];
        for (vi, v) in def.variants.iter().enumerate() {
            for point in product(&v.sweep) {
                for level in 0..levels.len() {
                    rows.push(RowKey {
                        variant: vi,
                        point: point.clone(),
                        level,
                    });
                }
            }
        }
        StudyPlan {
            study: stem(std::path::Path::new(&def.source.name)),
            pipeline: stem(&def.pipeline),
            pipeline_hash: fnv(pipeline_text),
            study_hash: fnv(&def.source.text),
            variants: def
                .variants
                .iter()
                .map(|v| PlanVariant {
                    name: v.name.clone(),
                    label: v.label.clone(),
                    pipeline_variant: v.pipeline_variant.clone(),
                    sets: v.sets.clone(),
                    bound: v.bound,
                })
                .collect(),
            sets: def
                .sets
                .iter()
                .map(|(k, v, _)| (k.clone(), v.clone()))
                .collect(),
            sweep_params,
            noise_params: def.noise.iter().map(|n| n.param.clone()).collect(),
            levels,
            seed,
            seeds: def.seeds,
            metrics: def.metrics.clone(),
            plots: def
                .plots
                .iter()
                .map(|p| (p.x.clone(), p.y.clone()))
                .collect(),
            rows,
        }
    }

    /// Runs in the grid.
    pub fn len(&self) -> usize {
        self.rows.len() * self.seeds as usize
    }

    /// Whether the grid is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// (row, seed index) of run `j`.
    pub fn cell(&self, j: usize) -> (usize, usize) {
        (j / self.seeds as usize, j % self.seeds as usize)
    }

    /// The `--set` list of row `r`: the study's, the variant's, the sweep point's, the noise
    /// level's (later entries win).
    pub fn sets_of(&self, r: usize) -> Vec<(String, String)> {
        let row = &self.rows[r];
        let mut sets = self.sets.clone();
        sets.extend(self.variants[row.variant].sets.iter().cloned());
        sets.extend(row.point.iter().cloned());
        sets.extend(
            self.noise_params
                .iter()
                .cloned()
                .zip(self.levels[row.level].iter().cloned()),
        );
        sets
    }

    /// The load options of run `j`.
    pub fn load_options(&self, j: usize) -> LoadOptions {
        let (r, s) = self.cell(j);
        LoadOptions {
            variant: self.variants[self.rows[r].variant].pipeline_variant.clone(),
            sets: self.sets_of(r),
            seed: Some(self.seed + s as u64),
        }
    }

    /// The text of row `r`'s noise level, `pixel_noise=0.5` (`none` without noise params).
    pub fn level_label(&self, level: usize) -> String {
        if self.noise_params.is_empty() {
            return "none".into();
        }
        self.noise_params
            .iter()
            .zip(&self.levels[level])
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(",")
    }

    /// A short text for row `r`'s sweep point, `dob_bandwidth=5` (empty without a sweep).
    pub fn point_label(&self, r: usize) -> String {
        self.rows[r]
            .point
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(",")
    }

    /// The fingerprint shards are checked against (hash of the plan as JSON).
    pub fn fingerprint(&self) -> String {
        fnv(&serde_json::to_string(self).unwrap_or_default())
    }
}

/// FNV-1a, 64 bit, as hex.
pub fn fnv(text: &str) -> String {
    let mut h: u64 = 0xcbf29ce484222325;
    for b in text.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    format!("{h:016x}")
}
