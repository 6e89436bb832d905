//! The bench's guarded reference loop (`servoflow::fused_guarded`) runs the R1 `proposed` blocks
//! without the scheduler: it must produce exactly the engine's recording, or the
//! `framework_overhead_ratio_guarded` it anchors would compare unequal work.

use servoflow::core::diag::Source;
use servoflow::core::{load_model_from_source, LoadOptions, Simulation};

#[test]
fn the_guarded_loop_records_exactly_what_the_engine_records() {
    let text = std::fs::read_to_string("pipelines/r1.toml").unwrap();
    let reg = servoflow::registry();
    let opts = LoadOptions {
        variant: Some("proposed".into()),
        sets: vec![("duration".into(), "3.0".into())],
        seed: None,
    };
    let load =
        || load_model_from_source(&Source::new("r1.toml", text.as_str()), &opts, &reg).unwrap();
    let mut sim = Simulation::new(load()).unwrap();
    sim.run(&mut |_, _| {}).unwrap();
    let mut g = servoflow::fused_guarded::GuardedLoop::new(load()).unwrap();
    g.run();
    assert_eq!(sim.data().len(), g.data.len());
    let same = sim
        .data()
        .iter()
        .zip(&g.data)
        .all(|(a, b)| a.to_bits() == b.to_bits());
    assert!(
        same,
        "the guarded loop's recording differs from the engine's"
    );
}
