//! `servoflow merge`: shard folders checked to be the complete set of one ablation, then combined
//! into exactly the files one `ablate` writes.

use std::path::{Path, PathBuf};

use serde_json::Value;

use super::exec::{read_results, RunResult};
use super::grid::Plan;
use super::table::write_outputs;
use super::Failure;

/// What one `merge` produced.
pub struct MergeReport {
    /// The comparison table.
    pub text: String,
    /// Runs that failed (their messages).
    pub failures: Vec<String>,
}

pub(super) fn link_or_copy(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for e in std::fs::read_dir(from)? {
        let e = e?;
        if !e.file_type()?.is_file() {
            continue;
        }
        let name = e.file_name();
        if name.to_string_lossy().starts_with('.') {
            continue;
        }
        let dst = to.join(&name);
        let _ = std::fs::remove_file(&dst);
        if std::fs::hard_link(e.path(), &dst).is_err() {
            let tmp = to.join(format!(
                ".{}.partial-{}",
                name.to_string_lossy(),
                std::process::id()
            ));
            std::fs::copy(e.path(), &tmp)?;
            std::fs::rename(&tmp, &dst)?;
        }
    }
    Ok(())
}

pub(super) fn plan_difference(a: &Plan, b: &Plan) -> String {
    let mut d = vec![];
    if a.pipeline_hash != b.pipeline_hash {
        d.push(format!(
            "the pipeline text differs ({} `{}` vs {} `{}`)",
            a.pipeline, a.pipeline_hash, b.pipeline, b.pipeline_hash
        ));
    }
    if a.distributions_hash != b.distributions_hash {
        d.push("the --distributions files differ".into());
    }
    if a.variants != b.variants {
        d.push(format!(
            "variants {} vs {}",
            a.variants.join(","),
            b.variants.join(",")
        ));
    }
    if a.seed != b.seed || a.seeds != b.seeds {
        d.push(format!(
            "seeds {}+{} vs {}+{}",
            a.seed,
            a.seeds.unwrap_or(1),
            b.seed,
            b.seeds.unwrap_or(1)
        ));
    }
    if a.sets != b.sets {
        d.push("--set options differ".into());
    }
    if a.baseline != b.baseline {
        d.push("--baseline differs".into());
    }
    if a.sweep != b.sweep {
        d.push("--sweep differs".into());
    }
    if d.is_empty() {
        d.push("the options differ".into());
    }
    d.join("; ")
}

/// One shard folder, read: its plan, its place `i` of `n`, and its runs.
struct Shard {
    dir: PathBuf,
    plan: Plan,
    i: u64,
    n: u64,
    runs: Vec<RunResult>,
}

/// Reads and checks `d/shard.json`.
fn read_shard(d: &Path) -> Result<Shard, Failure> {
    let path = d.join("shard.json");
    let text = std::fs::read_to_string(&path).map_err(|e| {
        Failure(format!(
            "{}: {e} (is {} the --out folder of an `ablate --shard i/n`?)",
            path.display(),
            d.display()
        ))
    })?;
    let v: Value = serde_json::from_str(&text)
        .map_err(|e| Failure(format!("{}: not valid JSON: {e}", path.display())))?;
    let (plan, runs) = read_results(&text, "servoflow_shard")
        .map_err(|e| Failure(format!("{}: {e}", path.display())))?;
    let (i, n) = (
        v["shard"][0].as_u64().unwrap_or(0),
        v["shard"][1].as_u64().unwrap_or(0),
    );
    if i == 0 || i > n {
        return Err(Failure(format!(
            "{}: `shard` must be [i, n] with 1 ≤ i ≤ n (file edited?)",
            path.display()
        )));
    }
    if v["fingerprint"].as_str() != Some(plan.fingerprint().as_str()) {
        return Err(Failure(format!(
            "{}: the fingerprint does not match its plan (file edited or from another servoflow version)",
            path.display()
        )));
    }
    Ok(Shard {
        dir: d.to_path_buf(),
        plan,
        i,
        n,
        runs,
    })
}

/// Checks that `shards` are every shard of one ablation, each once; returns the plan and `n`.
fn check_set(shards: &[Shard]) -> Result<(Plan, u64), Failure> {
    let Some(first) = shards.first() else {
        return Err(Failure("merge: no shard folders given".into()));
    };
    let (plan, n) = (first.plan.clone(), first.n);
    for s in &shards[1..] {
        if s.plan != plan {
            return Err(Failure(format!(
                "cannot merge {} with {}: they are shards of different ablations: {}",
                s.dir.display(),
                first.dir.display(),
                plan_difference(&plan, &s.plan)
            )));
        }
        if s.n != n {
            return Err(Failure(format!(
                "cannot merge {} (one of {} shards) with {} (one of {n} shards)",
                s.dir.display(),
                s.n,
                first.dir.display()
            )));
        }
    }
    let mut seen: Vec<Option<&PathBuf>> = vec![None; n as usize];
    for s in shards {
        let slot = &mut seen[(s.i - 1) as usize];
        if let Some(other) = slot {
            return Err(Failure(format!(
                "shard {}/{n} is given twice: {} and {}",
                s.i,
                other.display(),
                s.dir.display()
            )));
        }
        *slot = Some(&s.dir);
    }
    let missing: Vec<String> = seen
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_none())
        .map(|(i, _)| format!("{}/{n}", i + 1))
        .collect();
    if !missing.is_empty() {
        return Err(Failure(format!(
            "missing shard{} {} (run `servoflow ablate ... --shard I/{n}` for each and pass every folder)",
            if missing.len() == 1 { "" } else { "s" },
            missing.join(", ")
        )));
    }
    Ok((plan, n))
}

/// Every run of the grid from its shard, in grid order, with the folder it came from.
fn collect(
    plan: &Plan,
    n: u64,
    shards: &[Shard],
) -> Result<(Vec<RunResult>, Vec<PathBuf>), Failure> {
    let mut results: Vec<Option<(RunResult, PathBuf)>> = vec![None; plan.len()];
    for s in shards {
        for r in &s.runs {
            if r.index >= plan.len() || (r.index as u64) % n != s.i - 1 {
                return Err(Failure(format!(
                    "{}: run {} does not belong to shard {}/{n}",
                    s.dir.display(),
                    r.index,
                    s.i
                )));
            }
            results[r.index] = Some((r.clone(), s.dir.clone()));
        }
    }
    results
        .into_iter()
        .enumerate()
        .map(|(j, r)| {
            r.ok_or_else(|| {
                Failure(format!(
                    "run {} ({}) is missing from its shard",
                    j,
                    plan.run_name(j)
                ))
            })
        })
        .collect::<Result<Vec<_>, _>>()
        .map(|v| v.into_iter().unzip())
}

/// Runs `servoflow merge`: checks that the shard folders are the complete set of one ablation
/// and writes that ablation's files into `out`.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<MergeReport, Failure> {
    let shards = dirs
        .iter()
        .map(|d| read_shard(d))
        .collect::<Result<Vec<_>, _>>()?;
    let (plan, n) = check_set(&shards)?;
    let (results, from) = collect(&plan, n, &shards)?;
    std::fs::create_dir_all(out.join("runs"))
        .map_err(|e| format!("cannot create the output folder {}: {e}", out.display()))?;
    let out_canon = out.canonicalize().ok();
    for (j, d) in from.iter().enumerate() {
        if d.canonicalize().ok() == out_canon {
            continue;
        }
        let name = plan.run_name(j);
        let src = d.join("runs").join(&name);
        if src.is_dir() {
            link_or_copy(&src, &out.join("runs").join(&name))
                .map_err(|e| format!("cannot copy {}: {e}", src.display()))?;
        }
    }
    let failures = results
        .iter()
        .filter_map(|r| {
            r.message
                .as_ref()
                .map(|m| format!("{}: {m}", plan.run_name(r.index)))
        })
        .collect();
    let text = write_outputs(&plan, &results, out)?;
    Ok(MergeReport { text, failures })
}
