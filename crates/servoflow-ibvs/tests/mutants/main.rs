//! Tests written against the survivors of `cargo mutants -p servoflow-ibvs` (docs/mutation-testing.md):
//! each drives a block through its `Block` interface or calls a public
//! function, and compares with a closed form or an independent computation written here
//! (nalgebra's SVD pseudo-inverse, finite differences of a projection), never with the crate's own
//! helpers.

mod common;
mod dob_stacked;
mod foe_fns;
mod ibvs_law;
mod interaction;
mod metrics;
mod pinv;
mod target_geometry;
mod velocity_fusion;
mod velocity_fusion_edges;

/// Every block type of the crate is registered and passes the test kit's contract checks
/// (declared feedthrough, determinism, NaN and infinite inputs, unknown keys refused).
#[test]
fn every_block_type_passes_the_contract_checks() {
    let mut reg = servoflow_core::Registry::new();
    servoflow_ibvs::register(&mut reg);
    for (ty, params) in [
        ("ibvs_law", "gain = 0.5\ndesired = [10.0, -5.0]"),
        ("ibvs_law", "interaction = \"mean\"\ndesired = [10.0, -5.0, 30.0, 40.0]\ndesired_depth = [0.5, 0.6]"),
        ("depth_observer", ""),
        ("constant_depth", "depth = 0.7"),
        ("disturbance_observer", ""),
        ("velocity_fusion", "max_tracks = 32"),
    ] {
        let r = servoflow_core::testkit::check_type(&reg, ty, params, None).unwrap();
        assert!(r.problems.is_empty(), "{ty}: {:?}", r.problems);
    }
    assert!(reg.metric_presets().iter().any(|p| p.name == "ibvs"));
}

/// constant_depth outputs Z̄ once per point, with no input.
#[test]
fn constant_depth_repeats_the_depth_per_point() {
    let mut reg = servoflow_core::Registry::new();
    servoflow_ibvs::register(&mut reg);
    let b = servoflow_ibvs::constant_depth::ConstantDepth::new(0.7, 3);
    let mut hs = servoflow_core::testkit::Harness::new(Box::new(b), 0.01, 1).unwrap();
    hs.output();
    assert_eq!(hs.outputs[0].as_vector(), &[0.7, 0.7, 0.7]);
    assert!(!hs.block.has_update());
}
