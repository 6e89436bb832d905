//! `servoflow merge`: shard folders checked to be the complete set of one ablation, then combined
//! into exactly the files one `ablate` writes.

use std::path::{Path, PathBuf};

use serde_json::Value;

use super::exec::{read_results, RunResult};
use servoflow_core::output::Staged;

use super::grid::{fnv, fnv_bytes, Plan};
use super::table::write_outputs;
use super::Failure;
use crate::run::progress_bar;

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
    if a.columns != b.columns {
        d.push("the metric columns differ".into());
    }
    if a.sweep != b.sweep {
        d.push("--sweep differs".into());
    }
    if a.pipeline != b.pipeline {
        d.push(format!(
            "they were run from pipeline files named `{}` and `{}`: run every shard from the same file",
            a.pipeline, b.pipeline
        ));
    }
    if a.has_variants != b.has_variants {
        d.push("one pipeline declares variants, the other does not".into());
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
    // The document's checksum first: an edited value (a number, a "NaN" string) is reported as
    // the edit it is, whatever it does to the parse of the runs.
    if v.get("servoflow_shard").is_some() {
        verify_document(&path, &v)?;
    }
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
    verify_shard(d, &path, &v, &plan, &runs)?;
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

/// FNV-1a of a run folder's files (names and bytes, in name order; hidden files skipped); the
/// empty string when the folder does not exist (a run that could not be built writes none).
fn run_digest(run: &Path) -> std::io::Result<String> {
    if !run.exists() {
        return Ok(String::new());
    }
    let mut names: Vec<_> = std::fs::read_dir(run)?
        .map(|e| e.map(|e| e.file_name()))
        .collect::<Result<_, _>>()?;
    names.retain(|n| !n.to_string_lossy().starts_with('.'));
    names.sort();
    let mut all = Vec::new();
    for n in names {
        all.extend_from_slice(n.to_string_lossy().as_bytes());
        all.push(0);
        all.extend_from_slice(&std::fs::read(run.join(&n))?);
        all.push(0);
    }
    Ok(fnv_bytes(&all))
}

/// The checksum of every run folder of a shard (in the order of `results`), for `shard.json`.
pub(super) fn run_checksums(dir: &Path, results: &[RunResult]) -> Result<Vec<String>, Failure> {
    results
        .iter()
        .map(|r| {
            let run = dir.join("runs").join(&r.name);
            run_digest(&run).map_err(|e| Failure(format!("cannot read {}: {e}", run.display())))
        })
        .collect()
}

/// The checksum of a `shard.json` document: FNV-1a of its JSON text without `checksum`, so an
/// edited number, run name or plan is caught.
pub(super) fn shard_checksum(doc: &Value) -> String {
    let mut d = doc.clone();
    if let Some(o) = d.as_object_mut() {
        o.remove("checksum");
    }
    fnv(&serde_json::to_string(&d).unwrap_or_default())
}

/// Checks the checksum of a `shard.json` document (`path`, parsed as `v`).
fn verify_document(path: &Path, v: &Value) -> Result<(), Failure> {
    if v["checksum"].as_str() != Some(shard_checksum(v).as_str()) {
        return Err(Failure(format!(
            "{}: the checksum does not match the content (file edited, damaged, or written by an older servoflow): rerun that shard",
            path.display()
        )));
    }
    Ok(())
}

/// Checks a shard's checksums: the document's, each run's name, and each run folder's files.
fn verify_shard(
    d: &Path,
    path: &Path,
    v: &Value,
    plan: &Plan,
    runs: &[RunResult],
) -> Result<(), Failure> {
    verify_document(path, v)?;
    let sums = v["checksums"].as_array().cloned().unwrap_or_default();
    if sums.len() != runs.len() {
        return Err(Failure(format!(
            "{}: {} run checksums for {} runs: rerun that shard",
            path.display(),
            sums.len(),
            runs.len()
        )));
    }
    for (r, sum) in runs.iter().zip(&sums) {
        if r.index >= plan.len() || r.name != plan.run_name(r.index) {
            return Err(Failure(format!(
                "{}: run {} is named `{}`, not the plan's: rerun that shard",
                path.display(),
                r.index,
                r.name
            )));
        }
        let run = d.join("runs").join(&r.name);
        let now = run_digest(&run).unwrap_or_else(|_| "unreadable".into());
        if sum.as_str() != Some(now.as_str()) {
            return Err(Failure(format!(
                "{}: the files of run {} are {} since the shard was written: rerun that shard",
                run.display(),
                r.name,
                if now.is_empty() { "missing" } else { "changed" }
            )));
        }
    }
    Ok(())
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
    let staged = Staged::new(out)
        .map_err(|e| format!("cannot create the output folder {}: {e}", out.display()))?;
    let stage = staged.path().to_path_buf();
    std::fs::create_dir_all(stage.join("runs"))
        .map_err(|e| format!("cannot create the output folder {}: {e}", out.display()))?;
    let show = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let bar = progress_bar(show, from.len() as u64, "runs");
    for (j, d) in from.iter().enumerate() {
        let name = plan.run_name(j);
        let src = d.join("runs").join(&name);
        if src.is_dir() {
            link_or_copy(&src, &stage.join("runs").join(&name))
                .map_err(|e| format!("cannot copy {}: {e}", src.display()))?;
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let failures = super::exec::failures(&plan, &results);
    let (text, _) = write_outputs(&plan, &results, &stage)?;
    staged.commit().map_err(|e| {
        Failure(format!(
            "cannot write the output folder {}: {e}",
            out.display()
        ))
    })?;
    Ok(MergeReport { text, failures })
}
