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

/// The crate's seeded noise stream as its docs (rng.rs) describe it, written here: SplitMix64
/// from the state `seed ^ 0x853c_49e6_748f_ea9b`, uniforms from the top 53 bits, standard normals
/// from Box–Muller pairs (`r·cos` first, then `r·sin` of the same pair).
pub struct Gauss {
    state: u64,
    spare: Option<f64>,
}

impl Gauss {
    /// The stream of a block allocated with `seed`.
    pub fn new(seed: u64) -> Self {
        Gauss {
            state: seed ^ 0x853c_49e6_748f_ea9b,
            spare: None,
        }
    }

    /// The next 64 bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// The next standard normal.
    pub fn next(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let u1 = self.uniform().max(1e-300);
        let a = std::f64::consts::TAU * self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        self.spare = Some(r * a.sin());
        r * a.cos()
    }
}
