//! The `arm_plant` block driven through `Block::output` / `update` and compared with what arm.md
//! and the block's doc define, written again here: the initial camera pose `fMc(0) = fMo·cMo(0)⁻¹`
//! (θu poses), the target motion `fMo(t) = fMo(0) + v t + a⊙(sin(ω⊙t + φ) − sin φ)` and its rate,
//! the ground truth in the camera frame, Euler steps `q_{k+1} = q_k + dt q̇`, the whole-vector
//! speed scale, the camera Jacobian against finite differences of the forward kinematics, and
//! every event at its threshold. Written to kill the mutants of `arm_plant.rs` and `robot.rs`
//! (docs/mutation-testing.md).

use nalgebra::{Isometry3, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6};
use servoflow_arm::Arm;
use servoflow_arm_plant::arm_plant::{ArmPlant, Params, Physics};
use servoflow_core::{Block, Events, FloatOrArray, Inputs, Outputs, Setup, Signal, Tick};

mod limits;
mod motion;

const DT: f64 = 0.01;

/// An allocated `arm_plant` with its port storage and event flags.
struct Drive {
    block: ArmPlant,
    inputs: Vec<Signal>,
    outputs: Vec<Signal>,
    flags: Vec<bool>,
    k: u64,
}

impl Drive {
    fn new(p: Params) -> Drive {
        let mut block = ArmPlant::new(p).expect("builds");
        let dynb: &dyn Block = &block;
        let ins: Vec<_> = dynb.inputs().iter().map(|p| p.shape).collect();
        let outs: Vec<_> = dynb.outputs().iter().map(|p| p.shape).collect();
        let n_events = dynb.events().len();
        let setup = Setup {
            dt: DT,
            seed: 1,
            input_shapes: ins.clone(),
            output_shapes: outs.clone(),
            connected: vec![true; ins.len()],
            name: "arm".into(),
        };
        block.allocate(&setup).expect("allocates");
        let flags = vec![false; n_events];
        Drive {
            block,
            inputs: ins.iter().map(|s| s.allocate()).collect(),
            outputs: outs.iter().map(|s| s.allocate()).collect(),
            flags,
            k: 0,
        }
    }
    fn tick(&self) -> Tick {
        Tick {
            k: self.k,
            t: self.k as f64 * DT,
            dt: DT,
        }
    }
    /// `output` of the current tick with joint rates `qdot`; the events it raised.
    fn output(&mut self, qdot: [f64; 6]) -> Vec<&'static str> {
        self.inputs[0].as_vector_mut().copy_from_slice(&qdot);
        self.flags.iter_mut().for_each(|f| *f = false);
        let t = self.tick();
        self.block.output(
            &t,
            &Inputs::new(&self.inputs, &[true]),
            &mut Outputs::new(&mut self.outputs),
            &mut Events::new(&mut self.flags),
        );
        self.raised()
    }
    /// `update` of the current tick (rates as set by `output`), then k ← k + 1; its events.
    fn update(&mut self) -> Vec<&'static str> {
        self.flags.iter_mut().for_each(|f| *f = false);
        let t = self.tick();
        self.block.update(
            &t,
            &Inputs::new(&self.inputs, &[true]),
            &mut Events::new(&mut self.flags),
        );
        self.k += 1;
        self.raised()
    }
    fn raised(&self) -> Vec<&'static str> {
        let names = (&self.block as &dyn Block).events();
        (0..self.flags.len())
            .filter(|&i| self.flags[i])
            .map(|i| names[i])
            .collect()
    }
    fn out(&self, name: &str) -> &[f64] {
        let i = (&self.block as &dyn Block)
            .outputs()
            .iter()
            .position(|p| p.name == name)
            .unwrap_or_else(|| panic!("no output {name}"));
        self.outputs[i].as_vector()
    }
    fn q(&self) -> Vector6<f64> {
        Vector6::from_column_slice(self.out("q"))
    }
}

/// `[tx, ty, tz, θux, θuy, θuz]` as an isometry (translation, then the rotation exp([θu]×)).
fn theta_u_pose(p: &[f64; 6]) -> Isometry3<f64> {
    let u = Vector3::new(p[3], p[4], p[5]);
    let angle = u.norm();
    let rot = if angle == 0.0 {
        UnitQuaternion::identity()
    } else {
        UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(u), angle)
    };
    Isometry3::from_parts(Translation3::new(p[0], p[1], p[2]), rot)
}

/// The pose output `[x, y, z, qw, qx, qy, qz]` as an isometry.
fn pose_of(v: &[f64]) -> Isometry3<f64> {
    let q = nalgebra::Quaternion::new(v[3], v[4], v[5], v[6]);
    assert!((q.norm() - 1.0).abs() < 1e-12, "unit quaternion: {v:?}");
    Isometry3::from_parts(
        Translation3::new(v[0], v[1], v[2]),
        UnitQuaternion::new_unchecked(q),
    )
}

fn assert_pose(got: &Isometry3<f64>, want: &Isometry3<f64>, tol: f64, what: &str) {
    let dt = (got.translation.vector - want.translation.vector).norm();
    let dr = got.rotation.angle_to(&want.rotation);
    assert!(
        dt < tol && dr < tol,
        "{what}: Δt = {dt:e} m, Δθ = {dr:e} rad"
    );
}

fn assert_close(got: &[f64], want: &[f64], tol: f64, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() <= tol, "{what}[{i}]: {g} vs {w}");
    }
}

fn viper() -> Arm {
    Arm::load("viper850").unwrap()
}

const RATES: [f64; 6] = [0.01, -0.02, 0.015, 0.03, -0.01, 0.02];
