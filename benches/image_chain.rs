//! Per-frame cost of the image chain (docs/image-chain.md): rendering the card
//! (`software_camera`), tracking the dot (`dot_tracker`), Lucas–Kanade on the ROI
//! (`optical_flow`), and the whole `pipelines/paper.toml` run's real-time factor.
//!
//! Run: `cargo bench --bench image_chain` (add `-- --warm-up-time 1 --measurement-time 3` for a
//! quick run). Each block is driven by the block test kit's `Harness` at the R1 initial pose
//! (target card 1.226 m in front of the camera), with the target moving by sub-pixel steps so
//! every frame is new. After criterion's report it prints the per-frame figures against the
//! targets (render ≤ 0.3 ms, dot ≤ 10 µs, LK ≤ 0.15 ms, run ≥ 20× real time).
//!
//! The 4-dot card of `pipelines/four_points_paper.toml` (ViSP's ±0.1 m square on a plain white
//! 0.3 m card) is measured at the tutorial's desired pose (0.75 m: the card's largest image,
//! about 320×320 px): rendering, and tracking the four dots (target ≤ 10 µs per dot).

use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

use criterion::Criterion;
use servoflow::core::diag::Source;
use servoflow::core::testkit::Harness;
use servoflow::core::{load_model_from_source, LoadOptions, ParamValues, Signal};

fn harness(name: &str) -> Harness {
    let reg = servoflow::registry();
    let bt = reg.get(name).expect("registered");
    let block = (bt.build)(&ParamValues::defaults(&bt.params)).expect("builds");
    Harness::new(block, 0.01, 0).expect("allocates")
}

const CAMERA: [f64; 7] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0];

/// Target pose at frame `i`: R1's initial position plus a slow sub-pixel wobble.
fn target(i: u64) -> [f64; 7] {
    let s = (i as f64 * 0.05).sin();
    [
        0.02 * s,
        0.01 * (i as f64 * 0.03).cos(),
        1.226,
        1.0,
        0.0,
        0.0,
        0.0,
    ]
}

/// A camera harness that has rendered frame `i`.
fn render_into(cam: &mut Harness, i: u64) {
    cam.inputs[0].as_vector_mut().copy_from_slice(&CAMERA);
    cam.inputs[1].as_vector_mut().copy_from_slice(&target(i));
    cam.step();
}

/// Two rendered frames (as image signals) half a pixel apart, and the feature of the first.
fn two_frames() -> (Signal, Signal, [f64; 2]) {
    let mut cam = harness("software_camera");
    render_into(&mut cam, 0);
    let a = cam.outputs[0].clone();
    let f = cam.outputs[1].as_vector();
    let f = [f[0], f[1]];
    cam.inputs[1].as_vector_mut()[0] += 0.5 * 1.226 / 800.0;
    cam.step();
    (a, cam.outputs[0].clone(), f)
}

/// Swaps in the other frame and gives it a new frame number (so the block sees a new frame).
fn next_frame(h: &mut Harness, other: &mut Signal, n: &mut u64) {
    std::mem::swap(&mut h.inputs[0], other);
    *n += 1;
    if let Some(img) = h.inputs[0].as_image_mut() {
        img.frame = *n;
    }
}

/// The 4-dot card at the tutorial's desired distance (0.75 m), plain or textured.
fn four_dot_camera(textured: bool) -> Harness {
    use servoflow_camera::software_camera::{Params, SoftwareCamera};
    let points = [[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]]
        .iter()
        .map(|p| vec![p[0], p[1], 0.0])
        .collect();
    let p = Params {
        points,
        card_size: 0.3,
        dot_radius: 0.004,
        ring_radius: 0.012,
        texture_cells: if textured { 12 } else { 0 },
        ..Default::default()
    };
    Harness::new(Box::new(SoftwareCamera::new(p).expect("builds")), 0.01, 0).expect("allocates")
}

/// Renders frame `i` of the 4-dot card (a slow sub-pixel wobble at 0.75 m).
fn render_four(cam: &mut Harness, i: u64) {
    let mut t = target(i);
    t[2] = 0.75;
    cam.inputs[0].as_vector_mut().copy_from_slice(&CAMERA);
    cam.inputs[1].as_vector_mut().copy_from_slice(&t);
    cam.step();
}

/// A 4-dot tracker fed two 4-dot frames half a pixel apart (its `guess` input: the truth).
fn four_dot_tracker() -> (Harness, Signal) {
    use servoflow_camera::dot_tracker::{DotTracker, Params};
    let mut cam = four_dot_camera(false);
    render_four(&mut cam, 0);
    let p = Params {
        dots: 4,
        ..Default::default()
    };
    let mut dot =
        Harness::new(Box::new(DotTracker::new(p).expect("builds")), 0.01, 0).expect("allocates");
    dot.inputs[0] = cam.outputs[0].clone();
    dot.inputs[1].copy_from(&cam.outputs[1]);
    cam.inputs[1].as_vector_mut()[0] += 0.5 * 0.75 / 800.0;
    cam.step();
    (dot, cam.outputs[0].clone())
}

fn paper_model() -> servoflow::core::Model {
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/paper.toml"))
            .expect("pipelines/paper.toml");
    load_model_from_source(
        &Source::new("paper.toml", text),
        &LoadOptions::default(),
        &servoflow::registry(),
    )
    .expect("loads")
}

fn benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("image_chain");
    let mut cam = harness("software_camera");
    let mut i = 0u64;
    g.bench_function("render_640x480_frame", |b| {
        b.iter(|| {
            i += 1;
            render_into(&mut cam, i);
            black_box(&cam.outputs[0]);
        })
    });
    let (a, mut other, _) = two_frames();
    let mut dot = harness("dot_tracker");
    dot.inputs[0] = a.clone();
    let mut n = 0u64;
    g.bench_function("dot_tracker_frame", |b| {
        b.iter(|| {
            next_frame(&mut dot, &mut other, &mut n);
            dot.step();
            black_box(&dot.outputs[0]);
        })
    });
    let (a, mut other, f) = two_frames();
    let mut lk = harness("optical_flow");
    lk.inputs[0] = a;
    lk.inputs[1].as_vector_mut().copy_from_slice(&f);
    lk.inputs[2].as_vector_mut()[0] = 1.0;
    g.bench_function("optical_flow_roi_frame", |b| {
        b.iter(|| {
            next_frame(&mut lk, &mut other, &mut n);
            lk.step();
            black_box(&lk.outputs[0]);
        })
    });
    let mut cam4 = four_dot_camera(false);
    g.bench_function("render_four_dot_card_frame", |b| {
        b.iter(|| {
            i += 1;
            render_four(&mut cam4, i);
            black_box(&cam4.outputs[0]);
        })
    });
    let (mut dot4, mut other4) = four_dot_tracker();
    g.bench_function("dot_tracker_four_dots_frame", |b| {
        b.iter(|| {
            next_frame(&mut dot4, &mut other4, &mut n);
            dot4.step();
            black_box(&dot4.outputs[0]);
        })
    });
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(15));
    g.bench_function("paper_toml_run_3000_ticks", |b| {
        b.iter_with_setup(paper_model, |m| {
            let out = servoflow::run::run_model(m, None, &mut |_, _| {}).expect("runs");
            black_box(out.summary);
        })
    });
    g.finish();
}

/// Best mean time per call over `reps` repetitions of `n` calls, in µs.
fn best_us(reps: usize, n: u64, mut f: impl FnMut()) -> f64 {
    (0..reps)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..n {
                f();
            }
            t.elapsed().as_secs_f64() * 1e6 / n as f64
        })
        .fold(f64::INFINITY, f64::min)
}

fn summary() {
    println!("\nimage chain, per frame (best of 5):");
    let mut cam = harness("software_camera");
    let mut i = 0u64;
    let render = best_us(5, 2000, || {
        i += 1;
        render_into(&mut cam, i);
    });
    let (a, mut other, f) = two_frames();
    let mut dot = harness("dot_tracker");
    dot.inputs[0] = a.clone();
    let mut n = 0u64;
    let dot_us = best_us(5, 20000, || {
        next_frame(&mut dot, &mut other, &mut n);
        dot.step();
    });
    let mut lk = harness("optical_flow");
    lk.inputs[0] = a;
    lk.inputs[1].as_vector_mut().copy_from_slice(&f);
    lk.inputs[2].as_vector_mut()[0] = 1.0;
    let lk_us = best_us(5, 5000, || {
        next_frame(&mut lk, &mut other, &mut n);
        lk.step();
    });
    let tracks = lk.outputs[0]
        .as_flow()
        .map(|fl| fl.valid_count())
        .unwrap_or(0);
    let run = (0..3)
        .map(|_| {
            let m = paper_model();
            let t = Instant::now();
            let out = servoflow::run::run_model(m, None, &mut |_, _| {}).expect("runs");
            black_box(out.summary);
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min);
    let mut cam4 = four_dot_camera(false);
    let render4 = best_us(5, 2000, || {
        i += 1;
        render_four(&mut cam4, i);
    });
    let mut cam4t = four_dot_camera(true);
    let render4t = best_us(5, 500, || {
        i += 1;
        render_four(&mut cam4t, i);
    });
    let (mut dot4, mut other4) = four_dot_tracker();
    let dot4_us = best_us(5, 20000, || {
        next_frame(&mut dot4, &mut other4, &mut n);
        dot4.step();
    });
    let tracked = dot4.outputs[1].as_vector().iter().sum::<f64>();
    println!("  render 640×480 (card box only) {render:8.1} µs   (target ≤ 300)");
    println!("  render 4-dot card, 0.75 m      {render4:8.1} µs   (target ≤ 300; textured card {render4t:.1} µs)");
    println!(
        "  dot tracker, 4 dots ({tracked} tracked) {dot4_us:8.2} µs = {:.2} µs per dot (target ≤ 10 per dot)",
        dot4_us / 4.0
    );
    println!("  dot tracker                    {dot_us:8.2} µs   (target ≤ 10)");
    println!("  LK on the ROI ({tracks:2} tracks)        {lk_us:8.1} µs   (target ≤ 150)");
    println!(
        "  paper.toml (3000 ticks, 30 s)  {:8.3} s = {:.3} ms/tick, {:.1}× real time (target ≥ 20×)",
        run,
        run / 3.0,
        30.0 / run
    );
}

fn main() {
    // No plots: criterion's plotters backend needs system fonts, which CI machines may lack.
    let mut c = Criterion::default().without_plots().configure_from_args();
    benches(&mut c);
    if std::env::args().any(|a| a == "--bench") {
        summary();
    }
    c.final_summary();
}
