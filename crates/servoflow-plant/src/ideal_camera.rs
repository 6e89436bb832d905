//! `ideal_camera`: exact pinhole projection (geometric mode, no images) of the target point and of
//! a planar patch of points attached to the target (for the geometric FOE), with seeded Gaussian
//! pixel noise, a latency in ticks and a visibility flag. f = λ (X/Z, Y/Z) in centred pixels.

use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use servoflow_core::block::FlowKind;
use servoflow_core::limits::MAX_HISTORY;
use servoflow_core::{
    Block, BlockType, BuildError, Event, Events, In, Inputs, Out, Outputs, Port, Ports, Setup, Tick,
};

use crate::se3::Pose;

servoflow_core::params! {
    /// Parameters of [`IdealCamera`].
    pub struct Params {
        /// focal length λ
        focal_px: f64 = 800.0, unit = "px", gt = 0.0;
        /// image width W
        width: f64 = 640.0, unit = "px", gt = 0.0;
        /// image height H
        height: f64 = 480.0, unit = "px", gt = 0.0;
        /// σ of the Gaussian noise on the feature
        noise_px: f64 = 0.0, unit = "px", min = 0.0;
        /// σ of the Gaussian noise on each patch point
        patch_noise_px: f64 = 0.0, unit = "px", min = 0.0;
        /// measurement latency
        latency: u64 = 0, unit = "ticks", max = MAX_HISTORY as f64;
        /// side of the square patch around the target point (in the target's x-y plane)
        patch_size: f64 = 0.05, unit = "m", min = 0.0;
        /// points per side of the patch (0 = no patch; at most 100, i.e. 10 000 points)
        patch_points: u64 = 5, max = 100.0;
    }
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
    ports: Ports,
    camera_pose: In,
    target_pose: In,
    feature: Out,
    feature_true: Out,
    visible: Out,
    patch: Out<FlowKind>,
    lost_ev: Event,
    nonfinite_ev: Event,
}

/// The block type `ideal_camera`.
pub fn block_type() -> BlockType {
    BlockType::of(
        "ideal_camera",
        "Ideal pinhole camera (geometric mode): f = λ(X/Z, Y/Z) of the target point and of a patch_points² grid on a square \
         patch_size patch attached to the target; Gaussian pixel noise (seeded), latency in ticks, visibility (Z > 0 and inside W×H).",
        IdealCamera::new,
    )
}

impl IdealCamera {
    /// A camera with the given params.
    pub fn new(p: Params) -> Result<Self, BuildError> {
        let noise = Normal::new(0.0, p.noise_px)
            .map_err(|e| BuildError::param("noise_px", e.to_string()))?;
        let patch_noise = Normal::new(0.0, p.patch_noise_px)
            .map_err(|e| BuildError::param("patch_noise_px", e.to_string()))?;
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
        let mut ports = Ports::new();
        let camera_pose = ports.input(Port::vector(
            "camera_pose",
            7,
            "camera pose in the world [x, y, z, qw, qx, qy, qz]",
        ));
        let target_pose = ports.input(Port::vector(
            "target_pose",
            7,
            "target pose in the world [x, y, z, qw, qx, qy, qz]",
        ));
        let both: [&dyn servoflow_core::block::AnyInput; 2] = [&camera_pose, &target_pose];
        let feature = ports.output(
            Port::vector(
                "feature",
                2,
                "measured feature f (px, centred), held while not visible",
            ),
            &both,
        );
        let feature_true = ports.output(
            Port::vector(
                "feature_true",
                2,
                "noise-free, latency-free projection of the target point (px)",
            ),
            &both,
        );
        let visible = ports.output(
            Port::scalar(
                "visible",
                "1 when the target point is in front of the camera and inside the image",
            ),
            &both,
        );
        let patch = ports.output(
            Port::flow(
                "patch",
                cap,
                "patch points, previous → current measurement (px)",
            ),
            &both,
        );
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
            camera_pose,
            target_pose,
            feature,
            feature_true,
            visible,
            patch,
            lost_ev: ports.event("feature_lost"),
            nonfinite_ev: ports.event("input_nonfinite"),
            ports,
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
    fn ports(&self) -> &Ports {
        &self.ports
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
        let (cv, tv) = (inp.vector(self.camera_pose), inp.vector(self.target_pose));
        let finite = cv.iter().chain(tv).all(|x| x.is_finite());
        let cam = Pose::from_slice(cv).inverse_matrix();
        let target = Pose::from_slice(tv);
        let target_r = target.rotation.to_rotation_matrix().into_inner();
        // The target point's exact projection: the `feature_true` output and, on a new tick, the
        // measurement.
        let projected = if finite {
            Some(project(&self.p, &cam, &target.translation))
        } else {
            ev.raise(self.nonfinite_ev);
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
            ev.raise(self.lost_ev);
        }
        out.set(self.feature, &self.last_visible);
        out.set(self.feature_true, &truth);
        out.set_scalar(self.visible, if fr.visible { 1.0 } else { 0.0 });
        let prev = self.prev_out.as_ref();
        {
            let flow = out.flow(self.patch);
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
