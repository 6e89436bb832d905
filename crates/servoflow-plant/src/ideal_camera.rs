//! `ideal_camera`: exact pinhole projection (geometric mode, no images) of the target point and of
//! a planar patch of points attached to the target (for the geometric FOE), with seeded Gaussian
//! pixel noise, a latency in ticks and a visibility flag. f = λ (X/Z, Y/Z) in centred pixels.

use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::Deserialize;
use servoflow_core::{
    Block, BlockType, Events, Inputs, Outputs, ParamSpec, PortSpec, Setup, Shape, Tick,
};

use crate::se3::Pose;

/// Parameters of [`IdealCamera`].
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// λ, px.
    pub focal_px: f64,
    /// Image width W, px.
    pub width: f64,
    /// Image height H, px.
    pub height: f64,
    /// σ of the Gaussian noise on the feature, px.
    pub noise_px: f64,
    /// σ of the Gaussian noise on each patch point, px.
    pub patch_noise_px: f64,
    /// Measurement latency, ticks of the camera's sample period.
    pub latency: u64,
    /// Side of the square patch, m.
    pub patch_size: f64,
    /// Points per side of the patch (0 = no patch).
    pub patch_points: u64,
}

#[derive(Clone)]
struct Frame {
    feature: [f64; 2],
    visible: bool,
    patch: Vec<[f64; 2]>,
    patch_ok: Vec<bool>,
}

/// The ideal camera as a block.
pub struct IdealCamera {
    p: Params,
    offsets: Vec<Vector3<f64>>,
    ring: Vec<Frame>,
    frames: u64,
    measured_k: Option<u64>,
    last_visible: [f64; 2],
    prev_out: Option<Frame>,
    rng: ChaCha8Rng,
    noise: Normal<f64>,
    patch_noise: Normal<f64>,
    inputs: Vec<PortSpec>,
    outputs: Vec<PortSpec>,
}

/// The block type `ideal_camera`.
pub fn block_type() -> BlockType {
    BlockType::new::<Params, _>(
        "ideal_camera",
        "Ideal pinhole camera (geometric mode): f = λ(X/Z, Y/Z) of the target point and of a patch_points² grid on a square \
         patch_size patch attached to the target; Gaussian pixel noise (seeded), latency in ticks, visibility (Z > 0 and inside W×H).",
        vec![
            ParamSpec::float("focal_px", 800.0, "px", "focal length λ"),
            ParamSpec::float("width", 640.0, "px", "image width W"),
            ParamSpec::float("height", 480.0, "px", "image height H"),
            ParamSpec::float("noise_px", 0.0, "px", "σ of the Gaussian noise on the feature"),
            ParamSpec::float("patch_noise_px", 0.0, "px", "σ of the Gaussian noise on each patch point"),
            ParamSpec::uint("latency", 0, "ticks", "measurement latency"),
            ParamSpec::float("patch_size", 0.05, "m", "side of the square patch around the target point (in the target's x-y plane)"),
            ParamSpec::uint("patch_points", 5, "-", "points per side of the patch (0 = no patch)"),
        ],
        |p: Params| IdealCamera::new(p),
    )
}

impl IdealCamera {
    /// A camera with the given params.
    pub fn new(p: Params) -> Result<Self, String> {
        if !(p.focal_px > 0.0 && p.width > 0.0 && p.height > 0.0) {
            return Err("focal_px, width and height must be > 0".into());
        }
        let noise = Normal::new(0.0, p.noise_px).map_err(|e| format!("noise_px: {e}"))?;
        let patch_noise =
            Normal::new(0.0, p.patch_noise_px).map_err(|e| format!("patch_noise_px: {e}"))?;
        let n = p.patch_points as usize;
        let mut offsets = Vec::with_capacity(n * n);
        for j in 0..n {
            for i in 0..n {
                let s = |k: usize| {
                    if n > 1 {
                        p.patch_size * (k as f64 / (n - 1) as f64 - 0.5)
                    } else {
                        0.0
                    }
                };
                offsets.push(Vector3::new(s(i), s(j), 0.0));
            }
        }
        let cap = offsets.len();
        Ok(IdealCamera {
            offsets,
            ring: Vec::new(),
            frames: 0,
            measured_k: None,
            last_visible: [0.0; 2],
            prev_out: None,
            rng: ChaCha8Rng::seed_from_u64(0),
            noise,
            patch_noise,
            inputs: vec![
                PortSpec::vector(
                    "camera_pose",
                    7,
                    "camera pose in the world [x, y, z, qw, qx, qy, qz]",
                ),
                PortSpec::vector(
                    "target_pose",
                    7,
                    "target pose in the world [x, y, z, qw, qx, qy, qz]",
                ),
            ],
            outputs: vec![
                PortSpec::vector(
                    "feature",
                    2,
                    "measured feature f (px, centred), held while not visible",
                ),
                PortSpec::vector(
                    "feature_true",
                    2,
                    "noise-free, latency-free projection of the target point (px)",
                ),
                PortSpec::vector(
                    "visible",
                    1,
                    "1 when the target point is in front of the camera and inside the image",
                ),
                PortSpec::typed(
                    "patch",
                    Shape::Flow { capacity: cap },
                    "patch points, previous → current measurement (px)",
                ),
            ],
            p,
        })
    }

    /// Index of the ring slot shown at frame `j` (the frame `latency` frames old, or the first one).
    fn shown_slot(&self, j: u64) -> usize {
        let len = self.ring.len() as u64;
        let lat = self.p.latency;
        (if j >= lat { (j - lat) % len } else { 0 }) as usize
    }
}

fn project(p: &Params, cam: &(Matrix3<f64>, Vector3<f64>), x: &Vector3<f64>) -> ([f64; 2], bool) {
    let pc = cam.0 * (x - cam.1);
    let f = [p.focal_px * pc.x / pc.z, p.focal_px * pc.y / pc.z];
    let inside = pc.z > 0.0
        && f[0].abs() < 0.5 * p.width
        && f[1].abs() < 0.5 * p.height
        && f[0].is_finite()
        && f[1].is_finite();
    (f, inside)
}

impl Block for IdealCamera {
    fn inputs(&self) -> &[PortSpec] {
        &self.inputs
    }
    fn outputs(&self) -> &[PortSpec] {
        &self.outputs
    }
    fn feedthrough(&self, _: usize, _: usize) -> bool {
        true
    }
    fn events(&self) -> &[&'static str] {
        &["feature_lost", "input_nonfinite"]
    }
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        let n = self.offsets.len();
        let blank = Frame {
            feature: [0.0; 2],
            visible: false,
            patch: vec![[0.0; 2]; n],
            patch_ok: vec![false; n],
        };
        self.ring = vec![blank.clone(); self.p.latency as usize + 1];
        self.prev_out = Some(blank);
        self.frames = 0;
        self.measured_k = None;
        self.rng = ChaCha8Rng::seed_from_u64(setup.seed);
        Ok(())
    }
    fn output(&mut self, tick: &Tick, inp: &dyn Inputs, out: &mut Outputs, ev: &mut Events) {
        let (cv, tv) = (inp.vector(0), inp.vector(1));
        let finite = cv.iter().chain(tv).all(|x| x.is_finite());
        let cam = Pose::from_slice(cv).inverse_matrix();
        let target = Pose::from_slice(tv);
        let target_r = target.rotation.to_rotation_matrix().into_inner();
        // The target point's exact projection: the `feature_true` output and, on a new tick, the
        // measurement.
        let projected = if finite {
            Some(project(&self.p, &cam, &target.translation))
        } else {
            ev.raise(1);
            None
        };
        let truth = projected.map(|p| p.0).unwrap_or([f64::NAN; 2]);
        if self.measured_k != Some(tick.k) {
            // First call in this tick: take a new measurement into the latency ring.
            let j = self.frames;
            let slot = (j % self.ring.len() as u64) as usize;
            let fr = &mut self.ring[slot];
            if let Some((t, visible)) = projected {
                fr.visible = visible;
                fr.feature = if self.p.noise_px > 0.0 {
                    [
                        t[0] + self.noise.sample(&mut self.rng),
                        t[1] + self.noise.sample(&mut self.rng),
                    ]
                } else {
                    t
                };
                for (i, o) in self.offsets.iter().enumerate() {
                    let (mut q, ok) = project(&self.p, &cam, &(target.translation + target_r * o));
                    if self.p.patch_noise_px > 0.0 {
                        q[0] += self.patch_noise.sample(&mut self.rng);
                        q[1] += self.patch_noise.sample(&mut self.rng);
                    }
                    fr.patch[i] = q;
                    fr.patch_ok[i] = ok;
                }
            } else {
                fr.visible = false;
                fr.patch_ok.iter_mut().for_each(|x| *x = false);
            }
            self.measured_k = Some(tick.k);
        }
        let fr = &self.ring[self.shown_slot(self.frames)];
        if fr.visible {
            self.last_visible = fr.feature;
        } else {
            ev.raise(0);
        }
        out.set(0, &self.last_visible);
        out.set(1, &truth);
        out.set_scalar(2, if fr.visible { 1.0 } else { 0.0 });
        let prev = self.prev_out.as_ref();
        if let Some(flow) = out.signal(3).as_flow_mut() {
            let n = fr.patch.len();
            flow.len = n;
            let have_prev = tick.k > 0 && prev.is_some();
            flow.interval = if have_prev { tick.dt } else { 0.0 };
            for i in 0..n {
                flow.cur[i] = fr.patch[i];
                let pv = prev
                    .map(|p| (p.patch[i], p.patch_ok[i]))
                    .unwrap_or(([0.0; 2], false));
                flow.prev[i] = pv.0;
                flow.valid[i] = have_prev && pv.1 && fr.patch_ok[i];
                flow.ids[i] = i as u64;
            }
        }
    }
    fn update(&mut self, _: &Tick, _: &dyn Inputs, _: &mut Events) {
        // The frame just shown becomes the previous frame of the next tick's flow.
        let slot = self.shown_slot(self.frames);
        if let Some(prev) = self.prev_out.as_mut() {
            prev.patch.copy_from_slice(&self.ring[slot].patch);
            prev.patch_ok.copy_from_slice(&self.ring[slot].patch_ok);
        }
        self.frames += 1;
    }
}
