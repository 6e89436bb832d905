//! `kinematic_plant`: a rapier3d world with a kinematic eye-in-hand camera body, driven by the
//! commanded body twist through the exact SE(3) exponential (`equations.md` §1), and a kinematic
//! target body that follows a trajectory.
//!
//! The plant's state is kept in f64 (nalgebra); rapier3d 0.36 works in f32 (glam), so poses are
//! pushed to rapier every tick and nothing read back from rapier reaches a metric. `physics`
//! chooses what rapier does with them:
//! - `"pose_update"` (default): set the bodies' poses (≈ 0.02 µs); the world stays current for
//!   scene queries, but no contacts are computed. Enough for free-space servoing.
//! - `"step"`: set the next kinematic poses and run a full `step` (≈ 2 µs), which computes
//!   intersections: a camera–target intersection is counted as the event `camera_target_contact`.

use nalgebra::{UnitQuaternion, Vector3};
use rapier3d::glamx::{Quat, Vec3};
use rapier3d::prelude::{
    ActiveCollisionTypes, ColliderBuilder, ColliderHandle, PhysicsWorld, Pose as RPose,
    RigidBodyBuilder, RigidBodyHandle,
};
use servoflow_core::{
    Block, BlockType, Event, Events, In, Inputs, Out, Outputs, Port, Ports, Setup, Tick,
};

use crate::se3::{exp_twist, Pose};
use crate::trajectory::Trajectory;

servoflow_core::choice! {
    /// The form of the target's trajectory.
    pub enum TrajectoryKind {
        /// P = offset + amplitude⊙sin(ω⊙t + phase)
        Sinusoid = "sinusoid",
        /// P = offset + velocity·t
        ConstantVelocity = "constant_velocity",
        /// P = start + velocity·t + amplitude⊙(sin(ω⊙t + phase) − sin phase), start = target_initial_pose's translation (else offset)
        Displacement = "displacement",
        /// piecewise linear through `waypoints`
        Waypoints = "waypoints",
        /// piecewise linear through the rows of the `csv` file
        Csv = "csv",
    }
}

servoflow_core::choice! {
    /// What rapier does with the poses each tick (see the module doc).
    pub enum Physics {
        /// set the bodies' poses only (no contacts)
        PoseUpdate = "pose_update",
        /// a full rapier step with contact detection
        Step = "step",
    }
}

servoflow_core::params! {
    /// Parameters of [`KinematicPlant`].
    pub struct Params {
        /// target trajectory form
        trajectory: TrajectoryKind = TrajectoryKind::Sinusoid;
        /// sinusoid offset / constant-velocity start (world)
        offset: [f64; 3] = [0.0, 0.0, 1.0], unit = "m";
        /// sinusoid amplitude per axis
        amplitude: [f64; 3] = [0.0; 3], unit = "m";
        /// sinusoid angular frequency per axis
        omega: [f64; 3] = [0.0; 3], unit = "rad/s";
        /// sinusoid phase per axis
        phase: [f64; 3] = [0.0; 3], unit = "rad";
        /// constant target velocity (world)
        velocity: [f64; 3] = [0.0; 3], unit = "m/s";
        /// rows [t, x, y, z] of a piecewise-linear trajectory
        waypoints: Vec<Vec<f64>> = Vec::new(), unit = "s, m", max_len = servoflow_core::limits::MAX_HISTORY as usize;
        /// CSV file of timed positions t,x,y,z (s, m) for trajectory = "csv"
        csv: String = String::new();
        /// constant target angular velocity (world frame)
        target_angular_velocity: [f64; 3] = [0.0; 3], unit = "rad/s";
        /// target pose at t = 0 in the world [tx, ty, tz, θux, θuy, θuz] (m, rad, theta-u); empty = at offset, identity orientation. With the world = the initial camera frame it is cMo(0)
        target_initial_pose: Vec<f64> = Vec::new(), unit = "m, rad", max_len = 6;
        /// camera position at t = 0 (world; orientation identity)
        camera_position: [f64; 3] = [0.0; 3], unit = "m";
        /// pose_update: set poses only; step: full rapier step with contact detection
        physics: Physics = Physics::PoseUpdate;
        /// half-size of the target card collider
        target_half_size: f64 = 0.1, unit = "m", gt = 0.0;
        /// radius of the camera collider
        camera_radius: f64 = 0.03, unit = "m", gt = 0.0;
    }
}

/// The kinematic plant as a block.
pub struct KinematicPlant {
    p: Params,
    trajectory: Trajectory,
    camera: Pose,
    world: PhysicsWorld,
    camera_body: RigidBodyHandle,
    target_body: RigidBodyHandle,
    camera_collider: ColliderHandle,
    target_collider: ColliderHandle,
    step_physics: bool,
    target_rotation0: Option<UnitQuaternion<f64>>,
    /// The target's pose and velocity at the time `update` last placed it in the physics world
    /// (t_k + dt): the next `output` reuses them when its t_k+1 is that very number (bit for bit).
    next_target: Option<(f64, Pose, Vector3<f64>)>,
    ports: Ports,
    twist: In,
    camera_pose: Out,
    target_pose: Out,
    depth: Out,
    target_velocity: Out,
    target_camera: Out,
    contact: Event,
    nonfinite: Event,
}

/// The block type `kinematic_plant`.
pub fn block_type() -> BlockType {
    BlockType::of(
        "kinematic_plant",
        "Kinematic plant in a rapier3d world: camera body T_{k+1} = T_k·exp(dt[ν]^) (exact SE(3) exponential, §1), target body on a \
         trajectory (sinusoid P = offset + amplitude⊙sin(ω⊙t + phase), constant velocity, waypoints, CSV), optional constant target \
         angular velocity. State in f64; poses pushed to rapier each tick (physics = pose_update) or stepped (physics = step, contacts).",
        |p: Params| KinematicPlant::new(p).map_err(Into::into),
    )
}

fn v3(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

/// The f32 rapier pose of an f64 pose (rapier only: nothing read back reaches a metric).
pub fn to_rapier(p: &Pose) -> RPose {
    let q = p.rotation.quaternion();
    // f32 only inside rapier; the f64 pose stays authoritative.
    RPose::from_parts(
        Vec3::new(
            p.translation.x as f32,
            p.translation.y as f32,
            p.translation.z as f32,
        ),
        Quat::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
    )
}

/// The target trajectory the params choose (waypoints and CSV checked).
fn trajectory_of(p: &Params) -> Result<Trajectory, String> {
    Ok(match p.trajectory {
        TrajectoryKind::Sinusoid => Trajectory::Sinusoid {
            offset: v3(&p.offset),
            amplitude: v3(&p.amplitude),
            omega: v3(&p.omega),
            phase: v3(&p.phase),
        },
        TrajectoryKind::ConstantVelocity => Trajectory::ConstantVelocity {
            offset: v3(&p.offset),
            velocity: v3(&p.velocity),
        },
        TrajectoryKind::Waypoints => {
            let rows: Result<Vec<[f64; 4]>, String> = p
                .waypoints
                .iter()
                .map(|r| {
                    if r.len() == 4 {
                        Ok([r[0], r[1], r[2], r[3]])
                    } else {
                        Err(format!(
                            "each waypoint must be [t, x, y, z], got {} numbers",
                            r.len()
                        ))
                    }
                })
                .collect();
            Trajectory::waypoints(&rows?)?
        }
        TrajectoryKind::Displacement => Trajectory::Displacement {
            start: match p.target_initial_pose.as_slice() {
                [x, y, z, ..] => Vector3::new(*x, *y, *z),
                _ => v3(&p.offset),
            },
            velocity: v3(&p.velocity),
            amplitude: v3(&p.amplitude),
            omega: v3(&p.omega),
            phase: v3(&p.phase),
        },
        TrajectoryKind::Csv => Trajectory::from_csv(&p.csv)?,
    })
}

/// The target's orientation at t = 0 from `target_initial_pose` (`None`: identity).
fn initial_rotation(p: &Params) -> Result<Option<UnitQuaternion<f64>>, String> {
    Ok(match p.target_initial_pose.as_slice() {
        [] => None,
        [_, _, _, a, b, c] => Some(UnitQuaternion::from_scaled_axis(Vector3::new(*a, *b, *c))),
        other => {
            return Err(format!(
                "target_initial_pose must be [tx, ty, tz, θux, θuy, θuz] (m, rad), got {} numbers",
                other.len()
            ))
        }
    })
}

impl KinematicPlant {
    /// A plant with the given params.
    pub fn new(p: Params) -> Result<Self, String> {
        let trajectory = trajectory_of(&p)?;
        let target_rotation0 = initial_rotation(&p)?;
        let mut world = PhysicsWorld::new();
        world.gravity = Vec3::ZERO;
        let types = ActiveCollisionTypes::default() | ActiveCollisionTypes::KINEMATIC_KINEMATIC;
        let (camera_body, camera_collider) = world.insert(
            RigidBodyBuilder::kinematic_position_based(),
            ColliderBuilder::ball(p.camera_radius as f32)
                .sensor(true)
                .active_collision_types(types),
        );
        let hs = p.target_half_size as f32;
        let (target_body, target_collider) = world.insert(
            RigidBodyBuilder::kinematic_position_based(),
            ColliderBuilder::cuboid(hs, hs, 0.002)
                .sensor(true)
                .active_collision_types(types),
        );
        let mut ports = Ports::new();
        let twist = ports.input(Port::vector(
            "twist",
            6,
            "camera body twist ν = (v [m/s], ω [rad/s]), camera frame, held over the sample",
        ));
        let camera_pose = ports.output(
            Port::vector(
                "camera_pose",
                7,
                "camera pose in the world [x, y, z (m), qw, qx, qy, qz]",
            ),
            &[],
        );
        let target_pose = ports.output(
            Port::vector(
                "target_pose",
                7,
                "target body pose in the world [x, y, z (m), qw, qx, qy, qz]",
            ),
            &[],
        );
        let depth = ports.output(
            Port::scalar(
                "depth",
                "ground truth: depth Z of the target point in the camera frame (m)",
            ),
            &[],
        );
        let target_velocity = ports.output(
            Port::vector(
                "target_velocity",
                3,
                "ground truth: target point velocity v_P in the camera frame (m/s)",
            ),
            &[],
        );
        let target_camera = ports.output(
            Port::vector(
                "target_camera",
                3,
                "ground truth: target point P in the camera frame (m)",
            ),
            &[],
        );
        Ok(KinematicPlant {
            step_physics: p.physics == Physics::Step,
            target_rotation0,
            next_target: None,
            p,
            trajectory,
            camera: Pose::identity(),
            world,
            camera_body,
            target_body,
            camera_collider,
            target_collider,
            twist,
            camera_pose,
            target_pose,
            depth,
            target_velocity,
            target_camera,
            contact: ports.event("camera_target_contact"),
            nonfinite: ports.event("input_nonfinite"),
            ports,
        })
    }

    fn target_pose(&self, t: f64) -> (Pose, Vector3<f64>) {
        let (p, v) = self.trajectory.at(t);
        let mut rot = UnitQuaternion::from_scaled_axis(v3(&self.p.target_angular_velocity) * t);
        if let Some(r0) = self.target_rotation0 {
            rot *= r0;
        }
        (
            Pose {
                rotation: rot,
                translation: p,
            },
            v,
        )
    }

    /// The camera pose (f64, authoritative).
    pub fn camera(&self) -> &Pose {
        &self.camera
    }
}

impl Block for KinematicPlant {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn allocate(&mut self, _: &Setup) -> Result<(), String> {
        self.camera = Pose {
            rotation: UnitQuaternion::identity(),
            translation: v3(&self.p.camera_position),
        };
        let (target, vel) = self.target_pose(0.0);
        self.next_target = Some((0.0, target, vel));
        self.world.bodies[self.camera_body].set_position(to_rapier(&self.camera), true);
        self.world.bodies[self.target_body].set_position(to_rapier(&target), true);
        Ok(())
    }
    fn output(&mut self, tick: &Tick, _: &Inputs, out: &mut Outputs, _: &mut Events) {
        // The trajectory is a pure function of t: the pose `update` computed for this very t is
        // the one this call would compute.
        let (target, vel) = match &self.next_target {
            Some((t, pose, vel)) if t.to_bits() == tick.t.to_bits() => (*pose, *vel),
            _ => self.target_pose(tick.t),
        };
        let pc = self.camera.to_local(&target.translation);
        let vc = self.camera.rotation.inverse_transform_vector(&vel);
        out.set(self.camera_pose, &self.camera.to_array());
        out.set(self.target_pose, &target.to_array());
        out.set_scalar(self.depth, pc.z);
        out.set(self.target_velocity, vc.as_slice());
        out.set(self.target_camera, pc.as_slice());
    }
    fn update(&mut self, tick: &Tick, inp: &Inputs, ev: &mut Events) {
        let nu = inp.vector(self.twist);
        if nu.iter().all(|x| x.is_finite()) {
            let step = exp_twist(
                &Vector3::new(nu[0], nu[1], nu[2]),
                &Vector3::new(nu[3], nu[4], nu[5]),
                tick.dt,
            );
            self.camera = self.camera.compose(&step);
        } else {
            // A non-finite command is not applied: the camera holds its pose.
            ev.raise(self.nonfinite);
        }
        let t_next = tick.t + tick.dt;
        let (target, vel) = self.target_pose(t_next);
        let (cam_r, tgt_r) = (to_rapier(&self.camera), to_rapier(&target));
        self.next_target = Some((t_next, target, vel));
        if self.step_physics {
            self.world.integration_parameters.dt = tick.dt as f32;
            self.world.bodies[self.camera_body].set_next_kinematic_position(cam_r);
            self.world.bodies[self.target_body].set_next_kinematic_position(tgt_r);
            self.world.step();
            if self
                .world
                .intersection_pair(self.camera_collider, self.target_collider)
                == Some(true)
            {
                ev.raise(self.contact);
            }
        } else {
            self.world.bodies[self.camera_body].set_position(cam_r, false);
            self.world.bodies[self.target_body].set_position(tgt_r, false);
        }
    }
}
