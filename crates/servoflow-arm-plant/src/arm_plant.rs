//! `arm_plant`: a 6-DOF eye-in-hand arm as the plant (issue 14, `arm.md`).
//!
//! The state is the joint vector q (rad). Each tick the block shows the camera pose
//! `fMc(q) = fMe(q)·eMc`, the target pose `fMo(t)` and the ground truth the camera and the metrics
//! need (as `kinematic_plant`, in the robot base frame `f`, the world of arm pipelines), plus q,
//! `cVe·eJe(q)` and the manipulability. The commanded joint rates q̇ (rad/s) are then applied as
//! vpSimulatorViper850 does (arm.md §1): whole-vector speed scaling, explicit Euler
//! `q_{k+1} = q_k + dt·q̇_k`, and the joint-limit policy (`stop`: ViSP 3.5's behaviour).
//! The initial joints are the IK solution of `fMc(0) = fMo·cMo(0)⁻¹` nearest ViSP's rest
//! configuration (arm.md §2). The links are rapier kinematic colliders placed by the FK
//! (`physics = "step"`: contact with the target or the floor is an event).

use nalgebra::{Isometry3, Matrix6, Vector3};
use servoflow_arm::{Arm, JointStepper, Joints, LimitPolicy, StepEvent, StepReport, DOF};
use servoflow_core::{
    Block, BlockType, BuildError, Event, Events, FloatOrArray, In, Inputs, Out, Outputs, Port,
    Ports, Setup, Tick,
};

use crate::links::{joint_frames, LinkShapes, LinkWorld};
use crate::robot::{build_arm, initial_joints, pose6};

servoflow_core::choice! {
    /// The joint-limit policy (arm.md §1, docs/arm.md).
    pub enum Limits {
        /// ViSP 3.5's behaviour: one-sample overshoot, back onto the limit, then frozen
        Stop = "stop",
        /// arm.md §1 read literally: every joint back along q̇ until the joint sits on its limit, then frozen
        StopAtLimit = "stop_at_limit",
        /// the crossing joint sits on its limit, the others move on
        Clamp = "clamp",
    }
}

servoflow_core::choice! {
    /// What rapier does with the link poses each tick.
    pub enum Physics {
        /// set the bodies' poses only (no contacts)
        PoseUpdate = "pose_update",
        /// a full rapier step with contact detection (link/camera vs target and floor)
        Step = "step",
    }
}

servoflow_core::params! {
    /// Parameters of [`ArmPlant`].
    pub struct Params {
        /// robot description: a name (viper850) or a path to a .toml or .urdf file
        robot: String = "viper850".into();
        /// standard DH table [a (m), d (m), alpha (rad), theta_offset (rad)]: 6 joint rows and an optional flange row; replaces `robot`
        dh: Vec<Vec<f64>> = Vec::new(), max_len = 7;
        /// camera mount eMc [tx, ty, tz, θux, θuy, θuz] (m, rad); default: the robot's
        camera_mount: Option<[f64; 6]> = None;
        /// joint lower limits, 6 numbers; default: the robot's
        joint_min: Vec<f64> = Vec::new(), unit = "rad", max_len = 6;
        /// joint upper limits, 6 numbers; default: the robot's
        joint_max: Vec<f64> = Vec::new(), unit = "rad", max_len = 6;
        /// joint-speed limit q̇_max, one number or 6 (whole-vector scaling; 0 = off); default: the robot's
        joint_velocity_max: Option<FloatOrArray> = None, unit = "rad/s";
        /// joint-limit policy
        joint_limits: Limits = Limits::Stop;
        /// target pose fMo at t = 0 in the robot base [tx, ty, tz, θux, θuy, θuz]
        base_to_target: [f64; 6] = [0.40, 0.0, -0.15, 2.221441469079183, -2.221441469079183, 0.0], unit = "m, rad";
        /// camera-to-target pose cMo at t = 0 [tx, ty, tz, θux, θuy, θuz]: the initial joints are the IK of fMo·cMo⁻¹
        initial_pose: [f64; 6] = [0.15, -0.1, 1.0, 0.17453292519943295, -0.17453292519943295, 0.8726646259971648], unit = "m, rad";
        /// initial joints, 6 numbers, instead of the IK (optional)
        initial_joints: Vec<f64> = Vec::new(), unit = "rad", max_len = 6;
        /// rest configuration of the nearest-IK rule, 6 numbers; default: the robot's
        ik_rest: Vec<f64> = Vec::new(), unit = "rad", max_len = 6;
        /// constant target velocity (base frame); adds to the sinusoid
        target_velocity: [f64; 3] = [0.0; 3], unit = "m/s";
        /// target displacement a⊙(sin(ω⊙t + φ) − sin φ) (base frame): amplitude a
        target_amplitude: [f64; 3] = [0.0; 3], unit = "m";
        /// target sinusoid angular frequency ω
        target_omega: [f64; 3] = [0.0; 3], unit = "rad/s";
        /// target sinusoid phase φ
        target_phase: [f64; 3] = [0.0; 3], unit = "rad";
        /// manipulability |det eJe| below which `singularity_near` is raised (the resolved-rate block's default damping switch)
        manipulability_min: f64 = 2e-3, unit = "m³", min = 0.0;
        /// viewing distance added to the arm's reach for `target_out_of_reach`
        standoff: f64 = 0.0, unit = "m", min = 0.0;
        /// pose_update: set poses only; step: full rapier step with contact detection
        physics: Physics = Physics::PoseUpdate;
        /// capsule radius of every link
        link_radius: f64 = 0.04, unit = "m", gt = 0.0;
        /// ball radius of the camera
        camera_radius: f64 = 0.03, unit = "m", gt = 0.0;
        /// half-size of the target card collider
        target_half_size: f64 = 0.1, unit = "m", gt = 0.0;
        /// floor height in the base frame (a half-space z ≤ floor_z); none by default
        floor_z: Option<f64> = None, unit = "m";
    }
}

/// The arm plant as a block.
pub struct ArmPlant {
    arm: Arm,
    stepper: JointStepper,
    q0: Joints,
    q: Joints,
    f_m_o0: Isometry3<f64>,
    target: TargetMotion,
    /// `fMc(q)` and `cVe·eJe(q)` of the current q (refreshed in `allocate` and `update`).
    f_m_c: Isometry3<f64>,
    c_j_e: Matrix6<f64>,
    manipulability: f64,
    reach: f64,
    shoulder: Vector3<f64>,
    manipulability_min: f64,
    standoff: f64,
    links: LinkWorld,
    step_physics: bool,
    io: ArmPorts,
}

/// The ports of an arm plant and the handles it reads and writes them with.
struct ArmPorts {
    ports: Ports,
    rates: In,
    q_out: Out,
    qdot_out: Out,
    camera_pose: Out,
    target_pose: Out,
    depth: Out,
    target_velocity: Out,
    target_camera: Out,
    jacobian: Out,
    camera_twist: Out,
    manip_out: Out,
    speed_scale: Out,
    ev: ArmEvents,
}

struct ArmEvents {
    limit: Event,
    frozen: Event,
    saturated: Event,
    singular: Event,
    reach: Event,
    target_contact: Event,
    scene_contact: Event,
    nonfinite: Event,
}

impl ArmEvents {
    /// Declares the events, in the order `servoflow blocks` lists them.
    fn declare(ports: &mut Ports) -> Self {
        ArmEvents {
            limit: ports.event("joint_limit_reached"),
            frozen: ports.event("joint_limit_frozen"),
            saturated: ports.event("joint_speed_saturated"),
            singular: ports.event("singularity_near"),
            reach: ports.event("target_out_of_reach"),
            target_contact: ports.event("link_target_contact"),
            scene_contact: ports.event("link_scene_contact"),
            nonfinite: ports.event("input_nonfinite"),
        }
    }
}

/// The target's displacement from `fMo(0)`, base frame (interface.md: both motions add).
struct TargetMotion {
    velocity: Vector3<f64>,
    amplitude: Vector3<f64>,
    omega: Vector3<f64>,
    phase: Vector3<f64>,
}

impl TargetMotion {
    /// Displacement d(t) (m) and its rate ḋ(t) (m/s).
    fn at(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        let mut d = self.velocity * t;
        let mut v = self.velocity;
        for i in 0..3 {
            let (a, w, p) = (self.amplitude[i], self.omega[i], self.phase[i]);
            d[i] += a * ((w * t + p).sin() - p.sin());
            v[i] += a * w * (w * t + p).cos();
        }
        (d, v)
    }
}

/// The block type `arm_plant`.
pub fn block_type() -> BlockType {
    BlockType::of(
        "arm_plant",
        "6-DOF eye-in-hand arm (robot by name, URDF or DH table): fMc(q) = fMe(q)·eMc, initial joints by IK of fMo·cMo(0)⁻¹ \
         (ViSP's nearest rule), q_{k+1} = q_k + dt·q̇ with whole-vector speed scaling and a joint-limit policy (stop = ViSP's), \
         target fMo(t) moving in the base frame; links as rapier kinematic colliders (physics = step: contact events).",
        ArmPlant::new,
    )
}

fn v3(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

fn pose7(m: &Isometry3<f64>) -> [f64; 7] {
    let (t, q) = (m.translation.vector, m.rotation.quaternion());
    [t.x, t.y, t.z, q.w, q.i, q.j, q.k]
}

/// The reach of the camera from joint 1's origin (m): the sum of the fixed distances between
/// consecutive joint origins (constant for revolute joints), to the flange and to the camera.
fn reach_of(arm: &Arm) -> f64 {
    let j = &arm.chain.joints;
    let mut r: f64 = j[1..]
        .iter()
        .map(|x| x.origin.translation.vector.norm())
        .sum();
    r += arm.chain.tool.translation.vector.norm() + arm.e_m_c.translation.vector.norm();
    r
}

impl ArmPorts {
    /// Declares the joint-rate input, the outputs (each with the inputs it depends on) and the
    /// events.
    fn declare() -> Self {
        let mut ports = Ports::new();
        let rates = ports.input(Port::vector(
            "joint_rates",
            6,
            "commanded joint rates q̇ (rad/s), held over the sample",
        ));
        let st = |ports: &mut Ports, name: &str, n: usize, doc: &str| {
            ports.output(Port::vector(name, n, doc), &[])
        };
        let q_out = st(&mut ports, "q", 6, "joints q (rad)");
        let qdot_out = ports.output(
            Port::vector(
                "qdot",
                6,
                "joint rates applied this sample (rad/s): after speed scaling and the limit policy",
            ),
            &[&rates],
        );
        let camera_pose = st(
            &mut ports,
            "camera_pose",
            7,
            "camera pose fMc in the base [x, y, z (m), qw, qx, qy, qz]",
        );
        let target_pose = st(
            &mut ports,
            "target_pose",
            7,
            "target pose fMo in the base [x, y, z (m), qw, qx, qy, qz]",
        );
        let depth = st(
            &mut ports,
            "depth",
            1,
            "ground truth: depth Z of the target origin in the camera frame (m)",
        );
        let target_velocity = st(
            &mut ports,
            "target_velocity",
            3,
            "ground truth: target velocity v_P in the camera frame (m/s)",
        );
        let target_camera = st(
            &mut ports,
            "target_camera",
            3,
            "ground truth: target origin P in the camera frame (m)",
        );
        let jacobian = st(
            &mut ports,
            "jacobian",
            36,
            "cVe·eJe(q), row-major: q̇ (rad/s) ↦ camera twist (m/s, rad/s)",
        );
        let manip_out = st(
            &mut ports,
            "manipulability",
            1,
            "manipulability |det eJe(q)| (m³)",
        );
        let camera_twist = ports.output(
            Port::vector(
                "camera_twist",
                6,
                "camera twist applied this sample, cVe·eJe(q)·q̇ (m/s, rad/s), camera frame",
            ),
            &[&rates],
        );
        let speed_scale = ports.output(
            Port::scalar(
                "speed_scale",
                "whole-vector joint-speed scale applied this sample (1 = unsaturated)",
            ),
            &[&rates],
        );
        let ev = ArmEvents::declare(&mut ports);
        ArmPorts {
            ports,
            rates,
            q_out,
            qdot_out,
            camera_pose,
            target_pose,
            depth,
            target_velocity,
            target_camera,
            jacobian,
            camera_twist,
            manip_out,
            speed_scale,
            ev,
        }
    }
}

impl ArmPlant {
    /// An arm plant with the given params (robot loaded, initial joints solved).
    pub fn new(p: Params) -> Result<Self, BuildError> {
        let arm = build_arm(&p)?;
        let q0 = initial_joints(&arm, &p)?;
        let policy = match p.joint_limits {
            Limits::Stop => LimitPolicy::Stop,
            Limits::StopAtLimit => LimitPolicy::StopAtLimit,
            Limits::Clamp => LimitPolicy::Clamp,
        };
        let stepper = JointStepper::new(arm.limits, arm.qdot_max, policy);
        let shapes = LinkShapes {
            link_radius: p.link_radius,
            camera_radius: p.camera_radius,
            target_half_size: p.target_half_size,
            floor_z: p.floor_z,
        };
        let links = LinkWorld::new(&arm, &shapes);
        let shoulder = (arm.chain.base * arm.chain.joints[0].origin)
            .translation
            .vector;
        let (f_m_c, c_j_e) = arm.fmc_cje(&q0);
        Ok(ArmPlant {
            reach: reach_of(&arm),
            manipulability: c_j_e.determinant().abs(),
            arm,
            stepper,
            q0,
            q: q0,
            f_m_o0: pose6(&p.base_to_target),
            target: TargetMotion {
                velocity: v3(&p.target_velocity),
                amplitude: v3(&p.target_amplitude),
                omega: v3(&p.target_omega),
                phase: v3(&p.target_phase),
            },
            f_m_c,
            c_j_e,
            shoulder,
            manipulability_min: p.manipulability_min,
            standoff: p.standoff,
            links,
            step_physics: p.physics == Physics::Step,
            io: ArmPorts::declare(),
        })
    }

    /// The robot being driven.
    pub fn arm(&self) -> &Arm {
        &self.arm
    }

    /// The current joints q (rad).
    pub fn joints(&self) -> &Joints {
        &self.q
    }

    /// The target pose `fMo(t)` and its translational velocity (m/s), base frame.
    fn target_at(&self, t: f64) -> (Isometry3<f64>, Vector3<f64>) {
        let (d, v) = self.target.at(t);
        let mut m = self.f_m_o0;
        m.translation.vector += d;
        (m, v)
    }

    /// The step this sample would make from the commanded rates, without changing the state.
    fn preview(&self, qdot: &[f64], dt: f64) -> StepReport {
        let mut st = self.stepper.clone();
        let mut q = self.q;
        st.step(&mut q, &command(qdot), dt)
    }

    fn refresh(&mut self) {
        let (f_m_c, c_j_e) = self.arm.fmc_cje(&self.q);
        self.f_m_c = f_m_c;
        self.c_j_e = c_j_e;
        self.manipulability = c_j_e.determinant().abs();
    }

    fn place_links(&mut self, t: f64, step: Option<f64>) -> crate::links::Contacts {
        let frames = joint_frames(&self.arm, &self.q);
        let (f_m_o, _) = self.target_at(t);
        self.links.place(&frames, &self.f_m_c, &f_m_o, step)
    }
}

/// The commanded rates as a joint vector; a non-finite command counts as zero (and is an event).
fn command(qdot: &[f64]) -> Joints {
    if qdot.iter().all(|x| x.is_finite()) {
        Joints::from_column_slice(qdot)
    } else {
        Joints::zeros()
    }
}

impl Block for ArmPlant {
    fn ports(&self) -> &Ports {
        &self.io.ports
    }
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        self.q = self.q0;
        self.stepper = JointStepper::new(self.arm.limits, self.arm.qdot_max, self.stepper.policy);
        self.refresh();
        self.place_links(0.0, None);
        let _ = setup;
        Ok(())
    }
    fn output(&mut self, tick: &Tick, inp: &Inputs, out: &mut Outputs, ev: &mut Events) {
        let (f_m_o, vel) = self.target_at(tick.t);
        let c_m_f = self.f_m_c.inverse();
        let pc = c_m_f * nalgebra::Point3::from(f_m_o.translation.vector);
        let vc = c_m_f.rotation * vel;
        out.set(self.io.q_out, self.q.as_slice());
        out.set(self.io.camera_pose, &pose7(&self.f_m_c));
        out.set(self.io.target_pose, &pose7(&f_m_o));
        out.set_scalar(self.io.depth, pc.z);
        out.set(self.io.target_velocity, vc.as_slice());
        out.set(self.io.target_camera, pc.coords.as_slice());
        let jac = out.vector(self.io.jacobian);
        for r in 0..6 {
            for c in 0..6 {
                jac[6 * r + c] = self.c_j_e[(r, c)];
            }
        }
        out.set_scalar(self.io.manip_out, self.manipulability);
        let rep = self.preview(inp.vector(self.io.rates), tick.dt);
        out.set(self.io.qdot_out, rep.applied_qdot.as_slice());
        out.set(
            self.io.camera_twist,
            (self.c_j_e * rep.applied_qdot).as_slice(),
        );
        out.set_scalar(self.io.speed_scale, rep.speed_scale);
        if self.manipulability < self.manipulability_min {
            ev.raise(self.io.ev.singular);
        }
        if (f_m_o.translation.vector - self.shoulder).norm() > self.reach + self.standoff {
            ev.raise(self.io.ev.reach);
        }
    }
    fn update(&mut self, tick: &Tick, inp: &Inputs, ev: &mut Events) {
        let cmd = inp.vector(self.io.rates);
        if !cmd.iter().all(|x| x.is_finite()) {
            ev.raise(self.io.ev.nonfinite);
        }
        let rep = self.stepper.step(&mut self.q, &command(cmd), tick.dt);
        if rep.speed_scale < 1.0 {
            ev.raise(self.io.ev.saturated);
        }
        match rep.event {
            Some(StepEvent::LimitReached { .. }) => ev.raise(self.io.ev.limit),
            Some(StepEvent::Frozen { .. }) => ev.raise(self.io.ev.frozen),
            None => {}
        }
        self.refresh();
        let step = self.step_physics.then_some(tick.dt);
        let contacts = self.place_links(tick.t + tick.dt, step);
        if contacts.target {
            ev.raise(self.io.ev.target_contact);
        }
        if contacts.scene {
            ev.raise(self.io.ev.scene_contact);
        }
    }
}

const _: () = assert!(DOF == 6);
