//! Shared by the `options_*` tests of the arm plant: a driver that reads outputs by port name and
//! the events each call raises, and the independent references the tests compare with, written
//! out from `arm.md` (standard DH `T_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i)`, theta-u poses), not
//! taken from `servoflow-arm`.
#![allow(dead_code)]

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use servoflow_arm_plant::arm_plant::{ArmPlant, Params};
use servoflow_core::testkit::Harness;
use servoflow_core::{Events, Inputs, Outputs, Tick};

/// An arm plant driven by hand at a fixed sample period.
pub struct Drive {
    /// The harnessed block.
    pub hs: Harness,
    dt: f64,
    k: u64,
}

impl Drive {
    /// The plant of `p`, sampled every `dt` s, joint rates zero.
    pub fn new(p: Params, dt: f64) -> Self {
        let b = ArmPlant::new(p).unwrap_or_else(|e| panic!("{e}"));
        let mut hs = Harness::new(Box::new(b), dt, 1).unwrap();
        hs.inputs[0].as_vector_mut().fill(0.0);
        Drive { hs, dt, k: 0 }
    }

    fn tick(&self) -> Tick {
        Tick {
            k: self.k,
            t: self.k as f64 * self.dt,
            dt: self.dt,
        }
    }

    fn named(&self, flags: &[bool]) -> Vec<&'static str> {
        self.hs
            .block
            .events()
            .iter()
            .zip(flags)
            .filter_map(|(n, f)| f.then_some(*n))
            .collect()
    }

    /// Sets the commanded joint rates q̇ (rad/s).
    pub fn rates(&mut self, q: [f64; 6]) {
        self.hs.inputs[0].as_vector_mut().copy_from_slice(&q);
    }

    /// `output` at the current tick; the events it raised.
    pub fn output(&mut self) -> Vec<&'static str> {
        let mut flags = vec![false; self.hs.block.events().len()];
        let t = self.tick();
        self.hs.block.output(
            &t,
            &Inputs::new(&self.hs.inputs, &self.hs.connected),
            &mut Outputs::new(&mut self.hs.outputs),
            &mut Events::new(&mut flags),
        );
        self.named(&flags)
    }

    /// `update` at the current tick, then the next tick; the events it raised.
    pub fn update(&mut self) -> Vec<&'static str> {
        let mut flags = vec![false; self.hs.block.events().len()];
        let t = self.tick();
        self.hs.block.update(
            &t,
            &Inputs::new(&self.hs.inputs, &self.hs.connected),
            &mut Events::new(&mut flags),
        );
        self.k += 1;
        self.named(&flags)
    }

    /// `output` then `update`; the events of both.
    pub fn step(&mut self) -> Vec<&'static str> {
        let mut ev = self.output();
        ev.extend(self.update());
        ev
    }

    /// `output` at the current tick, then the output port `name`.
    pub fn out_now(&mut self, name: &str) -> Vec<f64> {
        self.output();
        self.out(name)
    }

    /// The output port `name` after the last `output`.
    pub fn out(&self, name: &str) -> Vec<f64> {
        let i = self
            .hs
            .block
            .outputs()
            .iter()
            .position(|p| p.name == name)
            .unwrap_or_else(|| panic!("no output {name}"));
        self.hs.outputs[i].as_vector().to_vec()
    }
}

/// A pose [tx, ty, tz, θux, θuy, θuz] (m, rad) as an isometry (theta-u: the rotation of angle
/// ‖θu‖ about θu/‖θu‖).
pub fn tu(p: [f64; 6]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_scaled_axis(Vector3::new(p[3], p[4], p[5])),
    )
}

/// One standard DH transform `Rz(θ) Tz(d) Tx(a) Rx(α)` (arm.md §2), row `[a, d, α, θ_offset]`
/// at joint angle `q`.
pub fn dh(row: &[f64], q: f64) -> Isometry3<f64> {
    let rz = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), q + row[3]);
    let rx = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), row[2]);
    Isometry3::from_parts(Translation3::identity(), rz)
        * Translation3::new(row[0], 0.0, row[1])
        * Isometry3::from_parts(Translation3::identity(), rx)
}

/// `fMc(q) = Π T_i(q_i) · T_flange · eMc` of a DH table (6 rows and an optional flange row).
pub fn fk(rows: &[Vec<f64>], q: &[f64], e_m_c: &Isometry3<f64>) -> Isometry3<f64> {
    let mut m = Isometry3::identity();
    for (r, qi) in rows.iter().zip(q) {
        m *= dh(r, *qi);
    }
    if let Some(f) = rows.get(6) {
        m *= dh(f, 0.0);
    }
    m * e_m_c
}

/// An isometry as the plant's 7-number pose [x, y, z, qw, qx, qy, qz].
pub fn pose7(m: &Isometry3<f64>) -> Vec<f64> {
    let (t, q) = (m.translation.vector, m.rotation.quaternion());
    vec![t.x, t.y, t.z, q.w, q.i, q.j, q.k]
}

/// Asserts that a 7-number pose output [x, y, z, qw, qx, qy, qz] is `want`: translation within
/// `tol` m, rotation within `tol` rad.
pub fn assert_pose(out: &[f64], want: &Isometry3<f64>, tol: f64, what: &str) {
    let t = Vector3::new(out[0], out[1], out[2]);
    let q =
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(out[3], out[4], out[5], out[6]));
    let dt = (t - want.translation.vector).norm();
    let dr = q.angle_to(&want.rotation);
    assert!(
        dt <= tol && dr <= tol,
        "{what}: {out:?} vs {want}: {dt:e} m, {dr:e} rad"
    );
}

/// Asserts |a − b| ≤ tol component-wise.
pub fn close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    for (x, y) in a.iter().zip(b) {
        assert!((x - y).abs() <= tol, "{what}: {a:?} vs {b:?}");
    }
}

/// A planar arm of six 0.1 m links (`a = 0.1`, `d = α = 0`): at q = 0 it lies on the base x
/// axis from the origin to x = 0.6 m, where the camera (identity mount) sits; its reach is 0.6 m.
pub fn planar() -> Vec<Vec<f64>> {
    vec![vec![0.1, 0.0, 0.0, 0.0]; 6]
}

/// The planar arm at q = 0 (`initial_joints`), target far away, other params default.
pub fn planar_params() -> Params {
    Params {
        dh: planar(),
        camera_mount: Some([0.0; 6]),
        initial_joints: vec![0.0; 6],
        base_to_target: [0.3, 0.0, 1.0, 0.0, 0.0, 0.0],
        ..Default::default()
    }
}
