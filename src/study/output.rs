//! What a study writes (`study.csv`, `study.md`, `study.json`, the Pareto figures; a shard:
//! `study-shard.json` only), and `merge` / `plot` for study folders.
//!
//! `study.csv`, `study.md` and `study.json` hold no wall times and no paths, and every number
//! is aggregated in grid order, so they are byte-identical whatever `--jobs` or sharding.

use std::path::{Path, PathBuf};

use serde_json::{json, Value};
use servoflow_core::output::write_atomic;

use super::exec::StudyRun;
use super::figures::draw_all;
use super::grid::StudyPlan;
use super::table::{rows, study_csv, study_md};
use crate::ablate::Failure;

const STUDY_JSON: &str = "study.json";
const SHARD_JSON: &str = "study-shard.json";

/// Whether `dir` is a study's output folder (it has `study.json`).
pub fn is_study_dir(dir: &Path) -> bool {
    dir.join(STUDY_JSON).is_file()
}

/// Whether `dir` is the output folder of a `study --shard i/n`.
pub fn is_study_shard(dir: &Path) -> bool {
    dir.join(SHARD_JSON).is_file()
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> Result<(), Failure> {
    write_atomic(&dir.join(name), bytes)
        .map_err(|e| Failure(format!("cannot write {}: {e}", dir.join(name).display())))
}

/// The failed runs, as `row label: message`.
pub fn failures(plan: &StudyPlan, runs: &[StudyRun]) -> Vec<String> {
    runs.iter()
        .filter_map(|r| {
            let (row, s) = plan.cell(r.index);
            r.message.as_ref().map(|m| {
                format!(
                    "{} {} {} seed {}: {m}",
                    plan.variants[plan.rows[row].variant].name,
                    plan.point_label(row),
                    plan.level_label(plan.rows[row].level),
                    plan.seed + s as u64
                )
            })
        })
        .collect()
}

fn doc_of(kind: &str, plan: &StudyPlan, runs: &[StudyRun], shard: Option<(u64, u64)>) -> String {
    let mut d = json!({
        kind: 1,
        "fingerprint": plan.fingerprint(),
        "plan": plan,
        "runs": runs.iter().map(|r| r.to_json(plan)).collect::<Vec<_>>(),
    });
    if let (Some((i, n)), Some(o)) = (shard, d.as_object_mut()) {
        o.insert("shard".into(), json!([i, n]));
    }
    serde_json::to_string_pretty(&d).unwrap_or_default() + "\n"
}

/// Writes a complete study (`runs` in grid order); returns `study.md`.
pub fn write_study(dir: &Path, plan: &StudyPlan, runs: &[StudyRun]) -> Result<String, Failure> {
    let rows = rows(plan, runs);
    let md = study_md(plan, &rows);
    write(
        dir,
        STUDY_JSON,
        doc_of("servoflow_study", plan, runs, None).as_bytes(),
    )?;
    write(dir, "study.csv", study_csv(plan, &rows).as_bytes())?;
    write(dir, "study.md", md.as_bytes())?;
    draw_all(dir, plan, &rows).map_err(Failure)?;
    Ok(md)
}

/// Writes shard `(i, n)`'s runs; returns the note to print.
pub fn write_shard(
    dir: &Path,
    plan: &StudyPlan,
    (i, n): (u64, u64),
    runs: &[StudyRun],
) -> Result<String, Failure> {
    write(
        dir,
        SHARD_JSON,
        doc_of("servoflow_study_shard", plan, runs, Some((i, n))).as_bytes(),
    )?;
    Ok(format!(
        "shard {i}/{n}: {} of the {} runs; merge the {n} shard folders with `servoflow merge DIR... --out DIR`\n",
        runs.len(),
        plan.len()
    ))
}

/// Reads a study or shard file: its plan, runs and shard numbers.
fn read(path: &Path, kind: &str) -> Result<(StudyPlan, Vec<StudyRun>, Value), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let v: Value = serde_json::from_str(&text)
        .map_err(|e| format!("{}: not valid JSON: {e}", path.display()))?;
    if v.get(kind).is_none() {
        return Err(format!("{}: not a servoflow study file", path.display()));
    }
    let plan: StudyPlan = serde_json::from_value(v["plan"].clone())
        .map_err(|e| format!("{}: unreadable plan: {e}", path.display()))?;
    let runs = v["runs"]
        .as_array()
        .ok_or_else(|| format!("{}: no runs", path.display()))?
        .iter()
        .map(|r| {
            StudyRun::from_json(r, &plan)
                .ok_or_else(|| format!("{}: unreadable run {r}", path.display()))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok((plan, runs, v))
}

/// Re-draws a study folder's figures from its `study.json`; returns the files written.
pub fn plot_dir(dir: &Path) -> Result<Vec<PathBuf>, String> {
    let (plan, runs, _) = read(&dir.join(STUDY_JSON), "servoflow_study")?;
    if runs.len() != plan.len() {
        return Err(format!(
            "{}: {} runs, the plan has {}",
            dir.display(),
            runs.len(),
            plan.len()
        ));
    }
    draw_all(dir, &plan, &rows(&plan, &runs))
}

/// `servoflow merge` of study shards: checks that the folders are exactly shards 1…n of one
/// plan, then writes the files one `study` writes into `out`; returns (study.md, failures).
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<(String, Vec<String>), Failure> {
    let mut shards: Vec<(PathBuf, StudyPlan, u64, u64, Vec<StudyRun>)> = vec![];
    for d in dirs {
        let (plan, runs, v) =
            read(&d.join(SHARD_JSON), "servoflow_study_shard").map_err(Failure)?;
        let (i, n) = (
            v["shard"][0].as_u64().unwrap_or(0),
            v["shard"][1].as_u64().unwrap_or(0),
        );
        shards.push((d.clone(), plan, i, n, runs));
    }
    let (first_dir, plan, _, n, _) = shards
        .first()
        .cloned()
        .ok_or_else(|| Failure("merge: no shard folders given".into()))?;
    let mut have = vec![None; n as usize];
    for (d, p, i, m, _) in &shards {
        if *p != plan || *m != n {
            return Err(Failure(format!(
                "merge: {} and {} are shards of different studies (the study file, its pipeline or the shard count differ)",
                first_dir.display(),
                d.display()
            )));
        }
        if *i == 0 || *i > n {
            return Err(Failure(format!(
                "merge: {}: shard {i}/{n} is out of range",
                d.display()
            )));
        }
        if let Some(prev) = have[*i as usize - 1].replace(d.clone()) {
            let prev: PathBuf = prev;
            return Err(Failure(format!(
                "merge: shard {i}/{n} is given twice ({} and {})",
                prev.display(),
                d.display()
            )));
        }
    }
    let missing: Vec<String> = (1..=n)
        .filter(|i| have[*i as usize - 1].is_none())
        .map(|i| i.to_string())
        .collect();
    if !missing.is_empty() {
        return Err(Failure(format!(
            "merge: shard(s) {} of {n} missing",
            missing.join(", ")
        )));
    }
    let mut runs: Vec<StudyRun> = shards.into_iter().flat_map(|s| s.4).collect();
    runs.sort_by_key(|r| r.index);
    if runs.len() != plan.len() || runs.iter().enumerate().any(|(j, r)| r.index != j) {
        return Err(Failure(format!(
            "merge: the shards hold {} runs, the plan has {}",
            runs.len(),
            plan.len()
        )));
    }
    std::fs::create_dir_all(out)
        .map_err(|e| format!("cannot create the output folder {}: {e}", out.display()))?;
    let md = write_study(out, &plan, &runs)?;
    Ok((md, failures(&plan, &runs)))
}
