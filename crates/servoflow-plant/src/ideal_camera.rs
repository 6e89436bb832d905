//! `ideal_camera`: exact pinhole projection (geometric mode, no images) of the target's N points
//! (`multipoint.md` §1: cP_i = cMw · wMo · oP_i) and of a planar patch of points attached to the
//! target (for the geometric FOE), with seeded Gaussian pixel noise, a latency in ticks, per-point
//! visibility and true depths. f_i = λ (X_i/Z_i, Y_i/Z_i) in centred pixels.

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

servoflow_core::choice! {
    /// What the `feature` output carries for a point that is not visible.
    pub enum Visibility {
        /// hold the point's last visible measurement (the one-point design, §10)
        Hold = "hold",
        /// output its projection anyway (ViSP's geometric simulation, which has no image bounds)
        Ignore = "ignore",
    }
}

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
        /// target points [x, y, z] in the target frame (N ≥ 1; the default is the target's origin)
        points: Vec<Vec<f64>> = vec![vec![0.0, 0.0, 0.0]], unit = "m", max_len = 1024;
        /// a point not visible: hold its last visible measurement, or ignore visibility (ViSP parity)
        visibility: Visibility = Visibility::Hold;
    }
}

#[derive(Clone)]
struct Frame {
    feature: Vec<f64>,
    visible: Vec<bool>,
    patch: Vec<[f64; 2]>,
    patch_ok: Vec<bool>,
}

/// The ideal camera as a block.
pub struct IdealCamera {
    p: Params,
    points: Vec<Vector3<f64>>,
    offsets: Vec<Vector3<f64>>,
    /// The points and patch offsets rotated into the world's axes by the target's rotation
    /// R·o (m): recomputed only when the target's orientation input changes (bit for bit), so
    /// a translating target pays for the rotations once.
    rotated: Rotated,
    ring: Vec<Frame>,
    frames: u64,
    measured_k: Option<u64>,
    last_visible: Vec<f64>,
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
    depth: Out,
    patch: Out<FlowKind>,
    lost_ev: Event,
    hidden_ev: Event,
    nonfinite_ev: Event,
}

/// The target's points and patch offsets turned by its rotation R (world axes, m), for the
/// orientation `key` (the bits of the pose input's quaternion [qw, qx, qy, qz]).
#[derive(Default)]
struct Rotated {
    key: Option<[u64; 4]>,
    points: Vec<Vector3<f64>>,
    offsets: Vec<Vector3<f64>>,
}

impl Rotated {
    /// Recomputes R·o of every point and offset when the quaternion `q` differs from the last one.
    /// The same function of the same bits, so reusing it changes no result.
    fn refresh(
        &mut self,
        q: &[f64],
        target: &Pose,
        points: &[Vector3<f64>],
        offsets: &[Vector3<f64>],
    ) {
        let key = [
            q[0].to_bits(),
            q[1].to_bits(),
            q[2].to_bits(),
            q[3].to_bits(),
        ];
        if self.key == Some(key) {
            return;
        }
        let r = target.rotation.to_rotation_matrix().into_inner();
        for (d, o) in self.points.iter_mut().zip(points) {
            *d = r * o;
        }
        for (d, o) in self.offsets.iter_mut().zip(offsets) {
            *d = r * o;
        }
        self.key = Some(key);
    }
}

/// The block type `ideal_camera`.
pub fn block_type() -> BlockType {
    BlockType::of(
        "ideal_camera",
        "Ideal pinhole camera (geometric mode): f_i = λ(X_i/Z_i, Y_i/Z_i) of the target's N points (multipoint.md §1) and of a \
         patch_points² grid on a square patch_size patch attached to the target; Gaussian pixel noise (seeded), latency in ticks, \
         per-point visibility (Z > 0 and inside W×H; visibility = hold keeps a hidden point's last measurement, ignore \
         outputs it anyway) and true depths Z_i.",
        IdealCamera::new,
    )
}

/// The target points of the params, in the target frame (m): at least one, each [x, y, z].
fn target_points(p: &Params) -> Result<Vec<Vector3<f64>>, BuildError> {
    if p.points.is_empty() {
        return Err(BuildError::param(
            "points",
            "needs at least one point [x, y, z]",
        ));
    }
    let mut points = Vec::with_capacity(p.points.len());
    for (i, r) in p.points.iter().enumerate() {
        match r.as_slice() {
            [x, y, z] => points.push(Vector3::new(*x, *y, *z)),
            _ => {
                return Err(BuildError::param(
                    "points",
                    format!("point {i} must be [x, y, z] (m), got {} numbers", r.len()),
                ))
            }
        }
    }
    Ok(points)
}

/// The offsets (m, target frame) of a `patch_points` × `patch_points` grid of side `patch_size`
/// centred on a point, row by row (one offset 0 for a 1 × 1 grid).
fn patch_offsets(p: &Params) -> Vec<Vector3<f64>> {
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
    offsets
}

impl IdealCamera {
    /// A camera with the given params.
    pub fn new(p: Params) -> Result<Self, BuildError> {
        let noise = Normal::new(0.0, p.noise_px)
            .map_err(|e| BuildError::param("noise_px", e.to_string()))?;
        let patch_noise = Normal::new(0.0, p.patch_noise_px)
            .map_err(|e| BuildError::param("patch_noise_px", e.to_string()))?;
        let points = target_points(&p)?;
        let np = points.len();
        let offsets = patch_offsets(&p);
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
                2 * np,
                "measured features f = (f_u,1, f_v,1, …) (px, centred); a hidden point held (visibility = hold)",
            ),
            &both,
        );
        let feature_true = ports.output(
            Port::vector(
                "feature_true",
                2 * np,
                "noise-free, latency-free projections of the points (px)",
            ),
            &both,
        );
        let visible = ports.output(
            Port::vector(
                "visible",
                np,
                "per point: 1 when in front of the camera and inside the image (of the frame shown)",
            ),
            &both,
        );
        let depth = ports.output(
            Port::vector(
                "depth",
                np,
                "ground truth: depths Z_i of the points in the camera frame, this tick (m)",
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
            rotated: Rotated {
                key: None,
                points: points.clone(),
                offsets: offsets.clone(),
            },
            points,
            offsets,
            ring: Vec::new(),
            frames: 0,
            measured_k: None,
            last_visible: vec![0.0; 2 * np],
            prev_out: None,
            rng: ChaCha8Rng::seed_from_u64(0),
            noise,
            patch_noise,
            camera_pose,
            target_pose,
            feature,
            feature_true,
            visible,
            depth,
            patch,
            lost_ev: ports.event("feature_lost"),
            hidden_ev: ports.event("point_not_visible"),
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

impl IdealCamera {
    /// Projects the points (with noise) and the patch into the latency ring's next slot.
    fn measure(&mut self, finite: bool, cam: &(Matrix3<f64>, Vector3<f64>), target: &Pose) {
        let j = self.frames;
        let slot = (j % self.ring.len() as u64) as usize;
        let fr = &mut self.ring[slot];
        if !finite {
            fr.visible.iter_mut().for_each(|x| *x = false);
            fr.patch_ok.iter_mut().for_each(|x| *x = false);
            return;
        }
        for (i, o) in self.rotated.points.iter().enumerate() {
            let (t, visible) = project(&self.p, cam, &(target.translation + o));
            fr.visible[i] = visible;
            let f = if self.p.noise_px > 0.0 {
                [
                    t[0] + self.noise.sample(&mut self.rng),
                    t[1] + self.noise.sample(&mut self.rng),
                ]
            } else {
                t
            };
            fr.feature[2 * i..2 * i + 2].copy_from_slice(&f);
        }
        let slots = fr.patch.iter_mut().zip(fr.patch_ok.iter_mut());
        let patch_noise = self.p.patch_noise_px > 0.0;
        for (o, (patch, patch_ok)) in self.rotated.offsets.iter().zip(slots) {
            let (mut q, ok) = project(&self.p, cam, &(target.translation + o));
            if patch_noise {
                q[0] += self.patch_noise.sample(&mut self.rng);
                q[1] += self.patch_noise.sample(&mut self.rng);
            }
            *patch = q;
            *patch_ok = ok;
        }
    }
}

fn project(p: &Params, cam: &(Matrix3<f64>, Vector3<f64>), x: &Vector3<f64>) -> ([f64; 2], bool) {
    let (f, inside, _) = project_depth(p, cam, x);
    (f, inside)
}

/// Projection, visibility and depth Z of a world point.
fn project_depth(
    p: &Params,
    cam: &(Matrix3<f64>, Vector3<f64>),
    x: &Vector3<f64>,
) -> ([f64; 2], bool, f64) {
    let pc = cam.0 * (x - cam.1);
    let f = [p.focal_px * pc.x / pc.z, p.focal_px * pc.y / pc.z];
    // `|f| < W/2` is false for a NaN or infinite f whatever W is: no separate finiteness test.
    let inside = pc.z > 0.0 && f[0].abs() < 0.5 * p.width && f[1].abs() < 0.5 * p.height;
    (f, inside, pc.z)
}

impl Block for IdealCamera {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        let n = self.offsets.len();
        let np = self.points.len();
        let blank = Frame {
            feature: vec![0.0; 2 * np],
            visible: vec![false; np],
            patch: vec![[0.0; 2]; n],
            patch_ok: vec![false; n],
        };
        self.ring = vec![blank.clone(); self.p.latency as usize + 1];
        self.prev_out = Some(blank);
        self.frames = 0;
        self.measured_k = None;
        self.last_visible.iter_mut().for_each(|x| *x = 0.0);
        self.rng = ChaCha8Rng::seed_from_u64(setup.seed);
        Ok(())
    }
    fn output(&mut self, tick: &Tick, inp: &Inputs, out: &mut Outputs, ev: &mut Events) {
        let (cv, tv) = (inp.vector(self.camera_pose), inp.vector(self.target_pose));
        let finite = cv.iter().chain(tv).all(|x| x.is_finite());
        if !finite {
            ev.raise(self.nonfinite_ev);
        }
        let cam = Pose::from_slice(cv).inverse_matrix();
        let target = Pose::from_slice(tv);
        self.rotated
            .refresh(&tv[3..7], &target, &self.points, &self.offsets);
        // The points' exact projections: `feature_true` and `depth`, this tick.
        for (i, o) in self.rotated.points.iter().enumerate() {
            let (t, _, z) = project_depth(&self.p, &cam, &(target.translation + o));
            let (t, z) = if finite {
                (t, z)
            } else {
                ([f64::NAN; 2], f64::NAN)
            };
            out.vector(self.feature_true)[2 * i..2 * i + 2].copy_from_slice(&t);
            out.vector(self.depth)[i] = z;
        }
        if self.measured_k != Some(tick.k) {
            // First call in this tick: take a new measurement into the latency ring.
            self.measure(finite, &cam, &target);
            self.measured_k = Some(tick.k);
        }
        let fr = &self.ring[self.shown_slot(self.frames)];
        let hold = self.p.visibility == Visibility::Hold;
        for (i, vis) in fr.visible.iter().enumerate() {
            if *vis || !hold {
                self.last_visible[2 * i..2 * i + 2].copy_from_slice(&fr.feature[2 * i..2 * i + 2]);
            }
            if !*vis {
                if hold {
                    ev.raise(self.lost_ev);
                }
                ev.raise(self.hidden_ev);
            }
            out.vector(self.visible)[i] = if *vis { 1.0 } else { 0.0 };
        }
        out.set(self.feature, &self.last_visible);
        let prev = self.prev_out.as_ref();
        {
            let flow = out.flow(self.patch);
            let n = fr.patch.len();
            flow.len = n;
            let have_prev = tick.k > 0 && prev.is_some();
            flow.interval = if have_prev { tick.dt } else { 0.0 };
            // Every slice taken once (one bounds check each, none per point).
            flow.cur[..n].copy_from_slice(&fr.patch[..n]);
            for (i, id) in flow.ids[..n].iter_mut().enumerate() {
                *id = i as u64;
            }
            let (prev_pts, valid) = (&mut flow.prev[..n], &mut flow.valid[..n]);
            match prev {
                Some(p) => {
                    prev_pts.copy_from_slice(&p.patch[..n]);
                    let oks = p.patch_ok[..n].iter().zip(&fr.patch_ok[..n]);
                    for (v, (&was, &is)) in valid.iter_mut().zip(oks) {
                        *v = have_prev && was && is;
                    }
                }
                None => {
                    prev_pts.fill([0.0; 2]);
                    valid.fill(false);
                }
            }
        }
    }
    fn update(&mut self, _: &Tick, _: &Inputs, _: &mut Events) {
        // The frame just shown becomes the previous frame of the next tick's flow.
        let slot = self.shown_slot(self.frames);
        if let Some(prev) = self.prev_out.as_mut() {
            prev.patch.copy_from_slice(&self.ring[slot].patch);
            prev.patch_ok.copy_from_slice(&self.ring[slot].patch_ok);
        }
        self.frames += 1;
    }
}
