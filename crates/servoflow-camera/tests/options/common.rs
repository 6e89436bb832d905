//! Helpers shared by the option tests: poses, the blocks in a test-kit harness, image access.

use nalgebra::{UnitQuaternion, Vector3};
use servoflow_core::testkit::Harness;
use servoflow_core::{Block, Image};

/// Sample period of every harness here (s).
pub const DT: f64 = 0.01;

/// World pose `[x, y, z, qw, qx, qy, qz]` of translation `t` (m) and rotation vector `r` (rad).
pub fn pose(t: [f64; 3], r: [f64; 3]) -> [f64; 7] {
    let q = UnitQuaternion::from_scaled_axis(Vector3::new(r[0], r[1], r[2]));
    [t[0], t[1], t[2], q.w, q.i, q.j, q.k]
}

/// A block in a harness at period [`DT`], seed 1.
pub fn harness(block: impl Block + 'static) -> Harness {
    Harness::new(Box::new(block), DT, 1).expect("allocates")
}

/// The image of output (or input) signal `s`.
pub fn image(s: &servoflow_core::Signal) -> &Image {
    s.as_image().expect("an image signal")
}

/// Sets image input `i` of `h` to `data` with frame number `frame`.
pub fn set_image(h: &mut Harness, i: usize, data: &[u8], frame: u64) {
    let img = h.inputs[i].as_image_mut().expect("an image input");
    img.data.copy_from_slice(data);
    img.frame = frame;
}

/// Mean and (population) standard deviation.
pub fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n;
    (m, v.sqrt())
}
