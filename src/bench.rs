//! `servoflow bench`: the built-in benchmark suite. Every figure is measured in the same run, so
//! ratios compare like with like on a noisy machine. The criterion benches in `benches/` measure
//! the same items for regression tracking.
//!
//! Keys of `--json` (per-tick times are the fastest of repeated whole runs; per-frame image
//! figures are medians over the frames of one run):
//! - `geometric_proposed_us_per_tick`, `geometric_classical_us_per_tick`: `pipelines/r1.toml`
//!   variants, whole tick with the plant as the file configures it, recording to memory;
//! - `geometric_control_us_per_tick`: the `proposed` tick with the plant replaced by a replay of
//!   its recorded outputs (camera model, observers, fusion, law, recording);
//! - `fused_proposed_us_per_tick`: the same math and plant calls hand-written in one loop
//!   ([`crate::fused`]), and `framework_overhead_ratio` = proposed / fused;
//! - `guarded_proposed_us_per_tick`: the proposed pipeline's own blocks called directly in one
//!   hand-ordered loop, recording the same columns ([`crate::fused_guarded`]), and
//!   `framework_overhead_ratio_guarded` = proposed / guarded: the framework's own cost;
//! - `four_points_control_us_per_tick`: the 4-point `current` law with true depths, no plant
//!   (plus a `sine` and a `constant` feeding it);
//! - `scheduler_ns_per_block`: (engine − hand-written) / 10 ns per tick of a 10-block chain of
//!   standard blocks (a constant and nine gains on a 3-vector, nothing recorded);
//! - `plant_pose_update_us_per_tick`, `plant_step_us_per_tick`: the plant block alone with
//!   `physics = "pose_update"` and `"step"`; `geometric_proposed_step_us_per_tick`: the
//!   proposed tick with a rapier step per tick;
//! - `allocations_per_tick`: Rust heap allocations per steady-state tick (counting allocator of
//!   the `servoflow` binary; OpenCV's C++ allocations are invisible to it);
//! - `render_ms`, `dot_us`, `lk_ms`, `foe_us`, `paper_realtime_factor`: `pipelines/paper.toml`
//!   (when it exists), per-frame medians from the engine's per-block profile;
//! - `sweep_runs_per_s`: geometric R1 runs per second on all cores;
//! - `arm_kinematics_us_per_tick`: the arm's per-tick kinematics on the Viper 850 at the ViSP
//!   tutorial's start: `fMc(q)`, `cVe·eJe(q)` and the resolved rate `q̇ = (cVe eJe)⁺ν` (issue 14),
//!   fastest of repeated batches of 100 000 calls.

use std::path::Path;
use std::sync::OnceLock;
use std::time::Instant;

use serde_json::{json, Map, Value};
use servoflow_core::diag::Source;
use servoflow_core::{
    load_model_from_source, Block, BlockType, Events, Inputs, LoadOptions, Out, Outputs, Port,
    Ports, Registry, Simulation, Tick,
};

use crate::fused::{self, FusedConfig, FusedTrace};

static ALLOC_COUNTER: OnceLock<fn() -> u64> = OnceLock::new();

/// Installs the allocation counter the `allocations_per_tick` figure reads (the `servoflow`
/// binary installs its counting global allocator's reader here).
pub fn set_allocation_counter(f: fn() -> u64) {
    let _ = ALLOC_COUNTER.set(f);
}

fn pipeline_text(name: &str) -> Result<String, String> {
    let p = Path::new(name);
    std::fs::read_to_string(p)
        .map_err(|e| format!("{name}: {e} (run `servoflow bench` from the repository root)"))
}

fn build(
    text: &str,
    variant: Option<&str>,
    sets: &[(&str, &str)],
    reg: &Registry,
) -> Result<Simulation, String> {
    let opts = LoadOptions {
        variant: variant.map(str::to_string),
        sets: sets
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect(),
        seed: None,
    };
    let model = load_model_from_source(&Source::new("bench.toml", text), &opts, reg)
        .map_err(|d| d.to_string())?;
    Simulation::new(model)
}

/// µs per tick of a whole run of the pipeline: the fastest of `reps` runs (set-up not timed). The
/// minimum, not the mean, because on a shared 2-core machine a single pre-emption of a few ms
/// shifts a 3000-tick mean by a whole µs.
pub fn us_per_tick(
    text: &str,
    variant: Option<&str>,
    sets: &[(&str, &str)],
    reg: &Registry,
    reps: usize,
) -> Result<f64, String> {
    let mut times = Vec::new();
    for _ in 0..reps {
        let mut sim = build(text, variant, sets, reg)?;
        let n = sim.ticks();
        let t0 = Instant::now();
        sim.run(&mut |_, _| {}).map_err(|e| e.to_string())?;
        times.push(t0.elapsed().as_secs_f64() * 1e6 / n as f64);
    }
    Ok(times.into_iter().fold(f64::INFINITY, f64::min))
}

/// µs per tick of the arm kinematics (FK + cVe·eJe + resolved rate, Viper 850), fastest of `reps`
/// batches of 100 000 calls.
pub fn arm_kinematics_us_per_tick(reps: usize) -> Result<f64, String> {
    use servoflow_arm::{resolved_rate, Arm, DampingPolicy, Joints};
    let arm = Arm::viper850().map_err(|e| e.to_string())?;
    let policy = DampingPolicy::default();
    let deg = [
        41.068877, -83.908197, 135.719845, -9.508247, 138.560274, -15.022597,
    ];
    let q = Joints::from_fn(|i, _| f64::to_radians(deg[i]));
    let nu = nalgebra::Vector6::new(0.01, -0.04, -0.06, 0.07, 0.001, 0.5);
    const N: usize = 100_000;
    let times = (0..reps.max(1)).map(|_| {
        let t0 = Instant::now();
        for _ in 0..N {
            let (f_m_c, cje) = arm.fmc_cje(std::hint::black_box(&q));
            let out = resolved_rate(&cje, std::hint::black_box(&nu), &policy);
            std::hint::black_box((f_m_c, out));
        }
        t0.elapsed().as_secs_f64() * 1e6 / N as f64
    });
    Ok(times.fold(f64::INFINITY, f64::min))
}

/// µs per tick of the hand-fused R1 `proposed` loop (fastest of `reps`, as [`us_per_tick`]).
pub fn fused_us_per_tick(reps: usize) -> f64 {
    let cfg = FusedConfig::r1();
    let mut tr = FusedTrace {
        error_norm: Vec::with_capacity(cfg.ticks),
        depth_estimate: Vec::with_capacity(cfg.ticks),
        twist: Vec::with_capacity(cfg.ticks),
    };
    let times: Vec<f64> = (0..reps)
        .map(|_| {
            let t0 = Instant::now();
            fused::run(&cfg, &mut tr);
            std::hint::black_box(&tr);
            t0.elapsed().as_secs_f64() * 1e6 / cfg.ticks as f64
        })
        .collect();
    times.into_iter().fold(f64::INFINITY, f64::min)
}

/// µs per tick of the R1 `proposed` blocks called directly (fastest of `reps`, as [`us_per_tick`]).
pub fn guarded_us_per_tick(text: &str, reg: &Registry, reps: usize) -> Result<f64, String> {
    let opts = LoadOptions {
        variant: Some("proposed".into()),
        ..Default::default()
    };
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let model = load_model_from_source(&Source::new("r1.toml", text), &opts, reg)
            .map_err(|d| d.to_string())?;
        let mut g = crate::fused_guarded::GuardedLoop::new(model)?;
        let t0 = Instant::now();
        g.run();
        best = best.min(t0.elapsed().as_secs_f64() * 1e6 / g.ticks() as f64);
        std::hint::black_box(&g.data);
    }
    Ok(best)
}

/// The 4-point `current` control tick of `four_points_control_us_per_tick`: the N-point law with
/// true depths (a `constant`) on features that move every tick (a `sine`), no plant, nothing
/// recorded (the tutorial's points and desired pose).
fn four_points_control_text() -> String {
    "[run]\ndt = 0.04\nduration = 120.0\n[record]\nsignals = []\n\
     [blocks.f]\ntype = \"sine\"\namplitude = 2.0\nomega = 1.0\n\
     offset = [-100.0, -80.0, 90.0, -70.0, 80.0, 100.0, -90.0, 95.0]\n\
     [blocks.z]\ntype = \"constant\"\nvalue = [1.0, 1.05, 1.1, 0.95]\n\
     [blocks.law]\ntype = \"ibvs_law\"\nfocal_px = 800.0\ngain = 0.5\n\
     points = [[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]]\n\
     desired_pose = [0.0, 0.0, 0.75, 0.0, 0.0, 0.0]\ninteraction = \"current\"\n\
     [[wire]]\nfrom = \"f.out\"\nto = \"law.feature\"\n\
     [[wire]]\nfrom = \"z.out\"\nto = \"law.depth\"\n"
        .to_string()
}

/// The 10-block chain of [`scheduler_ns_per_block`]: constant [1, 2, 3] → g1 → … → g9.
fn gain_chain_text(ticks: u64) -> String {
    let mut s = format!(
        "[run]\ndt = 1.0\nduration = {ticks}.0\n[record]\nsignals = []\n\
         [blocks.c]\ntype = \"constant\"\nvalue = [1.0, 2.0, 3.0]\n"
    );
    let mut prev = "c".to_string();
    for (i, k) in CHAIN_GAINS.iter().enumerate() {
        let name = format!("g{}", i + 1);
        s += &format!("[blocks.{name}]\ntype = \"gain\"\nk = {k:?}\n");
        s += &format!("[[wire]]\nfrom = \"{prev}.out\"\nto = \"{name}.in\"\n");
        prev = name;
    }
    s
}

const CHAIN_GAINS: [f64; 9] = [1.01, 0.99, 1.02, 0.98, 1.03, 0.97, 1.01, 0.99, 1.0];

/// Scheduler overhead per block per tick (ns): the 10-block chain through the engine against the
/// same arithmetic written by hand, fastest of `reps` for each.
pub fn scheduler_ns_per_block(reg: &Registry, reps: usize) -> Result<f64, String> {
    let ticks = 200_000u64;
    let text = gain_chain_text(ticks);
    let mut engine = f64::INFINITY;
    let mut hand = f64::INFINITY;
    for _ in 0..reps {
        let mut sim = build(&text, None, &[], reg)?;
        let t0 = Instant::now();
        for _ in 0..ticks {
            std::hint::black_box(sim.step()).map_err(|e| e.to_string())?;
        }
        engine = engine.min(t0.elapsed().as_secs_f64() * 1e9 / ticks as f64);
        let t0 = Instant::now();
        for _ in 0..ticks {
            let mut v = std::hint::black_box([1.0f64, 2.0, 3.0]);
            for k in std::hint::black_box(&CHAIN_GAINS) {
                for x in v.iter_mut() {
                    *x *= k;
                }
            }
            std::hint::black_box(v);
        }
        hand = hand.min(t0.elapsed().as_secs_f64() * 1e9 / ticks as f64);
    }
    Ok((engine - hand) / 10.0)
}

/// A stand-in for `kinematic_plant` that replays recorded outputs (to time the control blocks alone).
struct ReplayPlant {
    rows: Vec<[f64; 21]>,
    ports: Ports,
    outs: [Out; 5],
}

servoflow_core::params! {
    /// Parameters of the bench's `replay_plant`.
    struct ReplayParams {
        /// recorded signals.csv
        csv: String = String::new();
    }
}

impl ReplayPlant {
    fn load(path: &str) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| e.to_string())?;
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().ok_or("empty recording")?.split(',').collect();
        let mut idx = Vec::new();
        for (port, n) in [
            ("camera_pose", 7),
            ("target_pose", 7),
            ("depth", 1),
            ("target_velocity", 3),
            ("target_camera", 3),
        ] {
            for i in 0..n {
                let name = if n == 1 {
                    format!("plant.{port}")
                } else {
                    format!("plant.{port}[{i}]")
                };
                idx.push(
                    header
                        .iter()
                        .position(|h| *h == name)
                        .ok_or(format!("recording lacks {name}"))?,
                );
            }
        }
        let mut rows = Vec::new();
        for l in lines {
            let v: Vec<f64> = l
                .split(',')
                .map(|x| x.parse().unwrap_or(f64::NAN))
                .collect();
            let mut r = [0.0; 21];
            for (j, &i) in idx.iter().enumerate() {
                r[j] = v[i];
            }
            rows.push(r);
        }
        let mut ports = Ports::new();
        ports.input(Port::vector("twist", 6, "ignored"));
        let outs = [
            ("camera_pose", 7),
            ("target_pose", 7),
            ("depth", 1),
            ("target_velocity", 3),
            ("target_camera", 3),
        ]
        .map(|(name, n)| ports.output(Port::vector(name, n, "recorded"), &[]));
        Ok(ReplayPlant { rows, ports, outs })
    }
}

impl Block for ReplayPlant {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn output(&mut self, tick: &Tick, _: &Inputs, out: &mut Outputs, _: &mut Events) {
        let r = &self.rows[(tick.k as usize).min(self.rows.len() - 1)];
        let [cam, tgt, depth, vel, pc] = self.outs;
        out.set(cam, &r[0..7]);
        out.set(tgt, &r[7..14]);
        out.set(depth, &r[14..15]);
        out.set(vel, &r[15..18]);
        out.set(pc, &r[18..21]);
    }
}

fn replay_registry() -> Registry {
    let mut reg = crate::registry();
    reg.register(BlockType::of(
        "replay_plant",
        "bench only: replays a recorded plant",
        |p: ReplayParams| Ok(ReplayPlant::load(&p.csv)?),
    ));
    reg
}

/// Allocations per tick in the steady state of R1 `proposed` (and of `paper.toml` when present).
fn allocations_per_tick(text: &str, reg: &Registry, count: fn() -> u64) -> Result<f64, String> {
    let mut sim = build(text, Some("proposed"), &[], reg)?;
    for _ in 0..100 {
        sim.step().map_err(|e| e.to_string())?;
    }
    let before = count();
    let n = sim.ticks() - 100;
    for _ in 0..n {
        sim.step().map_err(|e| e.to_string())?;
    }
    Ok((count() - before) as f64 / n as f64)
}

fn median_u32(v: &[u32]) -> f64 {
    let mut v: Vec<u32> = v.to_vec();
    v.sort_unstable();
    v.get(v.len() / 2).copied().unwrap_or(0) as f64
}

/// µs per tick of the `proposed` control blocks alone: the plant replaced by a replay of its
/// recorded outputs (recorded into a temporary folder by one ordinary run first).
fn control_us_per_tick(r1: &str, reg: &Registry, reps: usize) -> Result<f64, String> {
    let dir = std::env::temp_dir().join(format!("servoflow-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let out = crate::run::run_model(
        load_model_from_source(
            &Source::new("r1.toml", r1),
            &LoadOptions {
                variant: Some("proposed".into()),
                ..Default::default()
            },
            reg,
        )
        .map_err(|d| d.to_string())?,
        Some(&dir),
        &mut |_, _| {},
    )?;
    drop(out);
    let csv = dir.join("signals.csv").display().to_string();
    let replay_text = format!("{r1}\n[variants.control]\n[variants.control.blocks.plant]\ntype = \"replay_plant\"\ncsv = \"{}\"\n", csv.replace('\\', "/"));
    let rreg = replay_registry();
    let control = us_per_tick(&replay_text, Some("control"), &[], &rreg, reps);
    let _ = std::fs::remove_dir_all(&dir);
    control
}

/// The plant alone in both physics modes, and the proposed tick with a rapier step.
fn plant_figures(
    m: &mut Map<String, Value>,
    r1: &str,
    reg: &Registry,
    reps: usize,
) -> Result<(), String> {
    let plant_only = |physics: &str| -> Result<f64, String> {
        let text = format!(
            "[run]\ndt = 0.01\nduration = 30.0\n[record]\nsignals = []\n[blocks.nu]\ntype = \"sine\"\namplitude = [0.01, 0.01, 0.0, 0.0, 0.0, 0.001]\nomega = 1.0\n\
             [blocks.plant]\ntype = \"kinematic_plant\"\ntrajectory = \"sinusoid\"\noffset = [0.0, 0.0, 1.476]\namplitude = [0.3, 0.2, -0.25]\nomega = [0.4, 0.6, 0.3]\nphysics = \"{physics}\"\n\
             [[wire]]\nfrom = \"nu.out\"\nto = \"plant.twist\"\n"
        );
        us_per_tick(&text, None, &[], reg, reps)
    };
    m.insert(
        "plant_pose_update_us_per_tick".into(),
        json!(plant_only("pose_update")?),
    );
    m.insert("plant_step_us_per_tick".into(), json!(plant_only("step")?));
    let stepped =
        format!("{r1}\n[variants.stepped]\n[variants.stepped.blocks.plant]\nphysics = \"step\"\n");
    m.insert(
        "geometric_proposed_step_us_per_tick".into(),
        json!(us_per_tick(&stepped, Some("stepped"), &[], reg, reps)?),
    );
    Ok(())
}

/// The image pipeline's figures (`pipelines/paper.toml`, when it exists): real-time factor and
/// per-frame medians of the render, dot, LK and fusion blocks from the engine's profile.
fn paper_figures(m: &mut Map<String, Value>, reg: &Registry) -> Result<(), String> {
    let Ok(paper) = pipeline_text("pipelines/paper.toml") else {
        return Ok(());
    };
    let mut sim = build(&paper, Some("proposed"), &[], reg)?;
    sim.enable_profiling();
    let t0 = Instant::now();
    sim.run(&mut |_, _| {}).map_err(|e| e.to_string())?;
    let wall = t0.elapsed().as_secs_f64();
    let simulated = sim.ticks() as f64 * sim_dt(&paper);
    m.insert("paper_realtime_factor".into(), json!(simulated / wall));
    for (block, samples) in sim.profile().unwrap_or_default() {
        let med = median_u32(samples);
        let (key, scale) = match block {
            "camera" | "render" => ("render_ms", 1e6),
            "dot" | "tracker" => ("dot_us", 1e3),
            "flow" | "lk" => ("lk_ms", 1e6),
            "fusion" => ("foe_us", 1e3),
            _ => continue,
        };
        m.insert(key.into(), json!(med / scale));
    }
    if let Some(count) = ALLOC_COUNTER.get() {
        m.insert(
            "allocations_per_tick_paper".into(),
            json!(allocations_per_tick(&paper, reg, *count)?),
        );
    }
    Ok(())
}

/// Geometric R1 runs per second, `runs` independent runs spread over all cores.
fn sweep_runs_per_s(r1: &str, reg: &Registry, runs: usize) -> Result<f64, String> {
    let threads = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let per = runs.div_ceil(threads);
    let t0 = Instant::now();
    let results: Vec<Result<(), String>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(move || -> Result<(), String> {
                    for _ in 0..per {
                        let mut sim = build(r1, Some("proposed"), &[], reg)?;
                        sim.run(&mut |_, _| {}).map_err(|e| e.to_string())?;
                    }
                    Ok(())
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or(Err("worker panicked".into())))
            .collect()
    });
    for r in results {
        r?;
    }
    Ok((per * threads) as f64 / t0.elapsed().as_secs_f64())
}

/// Runs the suite and returns the figures.
pub fn measure(quick: bool) -> Result<Map<String, Value>, String> {
    let reps = if quick { 3 } else { 9 };
    let reg = crate::registry();
    let r1 = pipeline_text("pipelines/r1.toml")?;
    let mut m = Map::new();
    let proposed = us_per_tick(&r1, Some("proposed"), &[], &reg, reps)?;
    let classical = us_per_tick(&r1, Some("classical"), &[], &reg, reps)?;
    let fused_us = fused_us_per_tick(reps * 3);
    m.insert("geometric_proposed_us_per_tick".into(), json!(proposed));
    m.insert("geometric_classical_us_per_tick".into(), json!(classical));
    m.insert("fused_proposed_us_per_tick".into(), json!(fused_us));
    m.insert(
        "framework_overhead_ratio".into(),
        json!(proposed / fused_us),
    );
    let guarded = guarded_us_per_tick(&r1, &reg, reps)?;
    m.insert("guarded_proposed_us_per_tick".into(), json!(guarded));
    m.insert(
        "framework_overhead_ratio_guarded".into(),
        json!(proposed / guarded),
    );
    m.insert(
        "scheduler_ns_per_block".into(),
        json!(scheduler_ns_per_block(&reg, reps)?),
    );
    m.insert(
        "four_points_control_us_per_tick".into(),
        json!(us_per_tick(
            &four_points_control_text(),
            None,
            &[],
            &reg,
            reps
        )?),
    );
    m.insert(
        "geometric_control_us_per_tick".into(),
        json!(control_us_per_tick(&r1, &reg, reps)?),
    );
    plant_figures(&mut m, &r1, &reg, reps)?;
    m.insert(
        "arm_kinematics_us_per_tick".into(),
        json!(arm_kinematics_us_per_tick(if quick { 2 } else { 7 })?),
    );
    if let Some(count) = ALLOC_COUNTER.get() {
        m.insert(
            "allocations_per_tick".into(),
            json!(allocations_per_tick(&r1, &reg, *count)?),
        );
    }
    paper_figures(&mut m, &reg)?;
    let runs: usize = if quick { 16 } else { 48 };
    m.insert(
        "sweep_runs_per_s".into(),
        json!(sweep_runs_per_s(&r1, &reg, runs)?),
    );
    Ok(m)
}

fn sim_dt(text: &str) -> f64 {
    load_model_from_source(
        &Source::new("p.toml", text),
        &LoadOptions::default(),
        &crate::registry(),
    )
    .map(|m| m.def.run.dt)
    .unwrap_or(f64::NAN)
}

/// The `bench` command: prints the figures as text, or one JSON object with `json`.
pub fn main(json: bool) -> Result<(), String> {
    let quick = std::env::var("SERVOFLOW_BENCH_QUICK").is_ok();
    let m = measure(quick)?;
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&Value::Object(m)).unwrap_or_default()
        );
    } else {
        for (k, v) in &m {
            let x = v.as_f64().unwrap_or(f64::NAN);
            println!("{k:<44} {x:>12.4}");
        }
    }
    Ok(())
}
