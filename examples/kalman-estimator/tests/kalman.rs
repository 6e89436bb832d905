//! The example's block passes the block test kit, the example's CLI describes it, and its
//! `kalman` variant tracks R1 far better than classical IBVS.

use std::path::Path;

use servoflow::core::testkit::check_type;
use servoflow::core::{Block, Events, Inputs, LoadOptions, Outputs, Port, Ports, Registry, Tick};

#[global_allocator]
static GLOBAL: servoflow::core::alloc_count::CountingAllocator =
    servoflow::core::alloc_count::CountingAllocator;

fn count() -> u64 {
    servoflow::core::alloc_count::thread_allocations()
}

fn registry() -> Registry {
    let mut reg = servoflow::registry();
    servoflow_example_kalman::register(&mut reg);
    reg
}

#[test]
fn the_block_passes_the_kit() {
    let reg = registry();
    for params in ["", "q = 10.0\nr = 1.0", "q = 1e5\nr = 0.01"] {
        let r = check_type(&reg, "kalman_velocity_estimator", params, Some(&count)).unwrap();
        assert!(r.problems.is_empty(), "{params}: {:?}", r.problems);
        assert_eq!(r.allocations_per_tick, Some(0.0));
        // `visible` is declared feedthrough (a lost feature switches to the held estimate), but
        // the kit's inputs keep it ≥ 0.5, so only that pair may be reported as conservative.
        assert!(
            r.conservative_feedthrough
                .iter()
                .all(|(i, _)| i == "visible"),
            "{:?}",
            r.conservative_feedthrough
        );
    }
}

/// The same filter with its feedthrough declared wrongly (no output depends on `feature`): the
/// kit must say so.
struct Misdeclared(Box<dyn Block>, Ports);

impl Misdeclared {
    fn new(inner: Box<dyn Block>) -> Self {
        let mut p = Ports::new();
        let _feature = p.input(Port::vector("feature", 2, "f"));
        let depth = p.input(Port::scalar("depth", "Ẑ"));
        let _twist = p.input(Port::vector("twist", 6, "ν"));
        let visible = p.input(Port::scalar("visible", "1 when measured").optional());
        p.output(Port::vector("velocity", 3, "v̂_P"), &[&depth, &visible]);
        p.output(Port::vector("image_velocity", 2, "d̂"), &[&visible]);
        Misdeclared(inner, p)
    }
}

impl Block for Misdeclared {
    fn ports(&self) -> &Ports {
        &self.1
    }
    fn output(&mut self, t: &Tick, i: &Inputs, o: &mut Outputs, e: &mut Events) {
        self.0.output(t, i, o, e)
    }
    fn update(&mut self, t: &Tick, i: &Inputs, e: &mut Events) {
        self.0.update(t, i, e)
    }
}

#[test]
fn the_kit_catches_a_wrong_feedthrough_declaration_of_this_block() {
    use servoflow::core::BlockType;
    use servoflow_example_kalman::{KalmanVelocityEstimator, Params};
    let good = servoflow_example_kalman::block_type();
    let mut reg = Registry::new();
    reg.register(BlockType::with_schema(
        "misdeclared_kalman",
        "feature → velocity wrongly declared false",
        good.params.clone(),
        |v| {
            let p = <Params as servoflow::core::Params>::from_values(v)?;
            Ok(Box::new(Misdeclared::new(Box::new(
                KalmanVelocityEstimator::new(p),
            ))))
        },
    ));
    let r = check_type(&reg, "misdeclared_kalman", "", Some(&count)).unwrap();
    assert!(
        r.problems
            .iter()
            .any(|p| p.contains("feedthrough(feature, velocity) is declared false")),
        "{:?}",
        r.problems
    );
}

#[test]
fn blocks_json_describes_the_new_block() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_servoflow-kalman"))
        .args(["blocks", "kalman_velocity_estimator", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["type"], "kalman_velocity_estimator");
    let names = |k: &str| -> Vec<String> {
        v[k].as_array()
            .unwrap()
            .iter()
            .map(|p| p["name"].as_str().unwrap().to_string())
            .collect()
    };
    assert_eq!(names("inputs"), ["feature", "depth", "twist", "visible"]);
    assert_eq!(names("outputs"), ["velocity", "image_velocity"]);
    assert_eq!(v["inputs"][3]["optional"], true);
    let q = v["params"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "q")
        .unwrap();
    assert_eq!(q["unit"], "px²/s³");
    let ft = v["feedthrough"].as_array().unwrap();
    assert!(ft.contains(&serde_json::json!(["feature", "velocity"])));
    assert!(!ft.iter().any(|p| p[0] == "twist"));

    // The full list through the same binary has the servoflow blocks and the new one.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_servoflow-kalman"))
        .args(["blocks", "--json"])
        .output()
        .unwrap();
    let all: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let types: Vec<&str> = all
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["type"].as_str().unwrap())
        .collect();
    assert!(types.contains(&"kalman_velocity_estimator"));
    assert!(types.contains(&"disturbance_observer"));
}

fn mean_error(variant: &str, sets: &[(&str, &str)]) -> f64 {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("pipeline.toml");
    let opts = LoadOptions {
        variant: Some(variant.into()),
        sets: sets
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect(),
        seed: None,
    };
    let model = servoflow::core::load_model(&file, &opts, &registry())
        .unwrap_or_else(|d| panic!("{variant}: {d}"));
    let outcome = servoflow::run::run_model(model, None, &mut |_, _| {}).unwrap();
    assert!(outcome.error.is_none(), "{variant}: {:?}", outcome.error);
    outcome.summary["error_norm_px"]["mean"].as_f64().unwrap()
}

#[test]
fn kalman_variant_is_clearly_below_classical_on_r1() {
    let classical = mean_error("classical", &[]);
    let proposed = mean_error("proposed", &[]);
    let kalman = mean_error("kalman", &[]);
    eprintln!(
        "R1 mean ‖e‖ px: classical {classical:.2}, proposed {proposed:.2}, kalman {kalman:.2}"
    );
    assert!((classical - 56.17).abs() < 0.05, "classical {classical}");
    assert!(
        kalman < 0.1 * classical,
        "kalman {kalman} vs classical {classical}"
    );
    assert!(kalman < 3.0, "kalman {kalman}");
    // And at σ = 0.5 px of pixel noise (r = σ² as documented) it still is.
    let noisy = mean_error("kalman", &[("pixel_noise", "0.5")]);
    eprintln!("R1 σ = 0.5 px, kalman mean ‖e‖ {noisy:.2} px");
    assert!(noisy < 3.0, "kalman with pixel noise {noisy}");
}
