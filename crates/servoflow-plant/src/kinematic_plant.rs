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
use serde::Deserialize;
use servoflow_core::{Block, BlockType, Events, Inputs, Outputs, ParamSpec, PortSpec, Setup, Tick};

use crate::se3::{exp_twist, Pose};
use crate::trajectory::Trajectory;

/// Parameters of [`KinematicPlant`].
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// "sinusoid", "constant_velocity", "waypoints" or "csv".
    pub trajectory: String,
    /// Sinusoid / constant-velocity offset, m.
    pub offset: [f64; 3],
    /// Sinusoid amplitude, m.
    pub amplitude: [f64; 3],
    /// Sinusoid angular frequency, rad/s.
    pub omega: [f64; 3],
    /// Sinusoid phase, rad.
    pub phase: [f64; 3],
    /// Constant velocity, m/s.
    pub velocity: [f64; 3],
    /// Waypoints [[t, x, y, z], ...] (s, m).
    pub waypoints: Vec<Vec<f64>>,
    /// CSV file of timed positions (t,x,y,z).
    pub csv: String,
    /// Constant target angular velocity (world frame), rad/s.
    pub target_angular_velocity: [f64; 3],
    /// Camera position at t = 0 (world), m.
    pub camera_position: [f64; 3],
    /// "pose_update" or "step" (see the module doc).
    pub physics: String,
    /// Half-size of the target card's collider, m.
    pub target_half_size: f64,
    /// Radius of the camera's collider, m.
    pub camera_radius: f64,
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
    inputs: Vec<PortSpec>,
    outputs: Vec<PortSpec>,
}

/// The block type `kinematic_plant`.
pub fn block_type() -> BlockType {
    BlockType::new::<Params, _>(
        "kinematic_plant",
        "Kinematic plant in a rapier3d world: camera body T_{k+1} = T_k·exp(dt[ν]^) (exact SE(3) exponential, §1), target body on a \
         trajectory (sinusoid P = offset + amplitude⊙sin(ω⊙t + phase), constant velocity, waypoints, CSV), optional constant target \
         angular velocity. State in f64; poses pushed to rapier each tick (physics = pose_update) or stepped (physics = step, contacts).",
        vec![
            ParamSpec::choice("trajectory", &["sinusoid", "constant_velocity", "waypoints", "csv"], "target trajectory form"),
            ParamSpec::array("offset", Some(3), &[0.0, 0.0, 1.0], "m", "sinusoid offset / constant-velocity start (world)"),
            ParamSpec::array("amplitude", Some(3), &[0.0, 0.0, 0.0], "m", "sinusoid amplitude per axis"),
            ParamSpec::array("omega", Some(3), &[0.0, 0.0, 0.0], "rad/s", "sinusoid angular frequency per axis"),
            ParamSpec::array("phase", Some(3), &[0.0, 0.0, 0.0], "rad", "sinusoid phase per axis"),
            ParamSpec::array("velocity", Some(3), &[0.0, 0.0, 0.0], "m/s", "constant target velocity (world)"),
            ParamSpec::matrix("waypoints", "s, m", "rows [t, x, y, z] of a piecewise-linear trajectory"),
            ParamSpec::string("csv", "", "CSV file of timed positions t,x,y,z (s, m) for trajectory = \"csv\""),
            ParamSpec::array("target_angular_velocity", Some(3), &[0.0, 0.0, 0.0], "rad/s", "constant target angular velocity (world frame)"),
            ParamSpec::array("camera_position", Some(3), &[0.0, 0.0, 0.0], "m", "camera position at t = 0 (world; orientation identity)"),
            ParamSpec::choice("physics", &["pose_update", "step"], "pose_update: set poses only; step: full rapier step with contact detection"),
            ParamSpec::float("target_half_size", 0.1, "m", "half-size of the target card collider"),
            ParamSpec::float("camera_radius", 0.03, "m", "radius of the camera collider"),
        ],
        |p: Params| KinematicPlant::new(p),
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

impl KinematicPlant {
    /// A plant with the given params.
    pub fn new(p: Params) -> Result<Self, String> {
        let trajectory = match p.trajectory.as_str() {
            "sinusoid" => Trajectory::Sinusoid {
                offset: v3(&p.offset),
                amplitude: v3(&p.amplitude),
                omega: v3(&p.omega),
                phase: v3(&p.phase),
            },
            "constant_velocity" => Trajectory::ConstantVelocity {
                offset: v3(&p.offset),
                velocity: v3(&p.velocity),
            },
            "waypoints" => {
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
            _ => Trajectory::from_csv(&p.csv)?,
        };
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
        Ok(KinematicPlant {
            step_physics: p.physics == "step",
            p,
            trajectory,
            camera: Pose::identity(),
            world,
            camera_body,
            target_body,
            camera_collider,
            target_collider,
            inputs: vec![PortSpec::vector(
                "twist",
                6,
                "camera body twist ν = (v [m/s], ω [rad/s]), camera frame, held over the sample",
            )],
            outputs: vec![
                PortSpec::vector(
                    "camera_pose",
                    7,
                    "camera pose in the world [x, y, z (m), qw, qx, qy, qz]",
                ),
                PortSpec::vector(
                    "target_pose",
                    7,
                    "target body pose in the world [x, y, z (m), qw, qx, qy, qz]",
                ),
                PortSpec::vector(
                    "depth",
                    1,
                    "ground truth: depth Z of the target point in the camera frame (m)",
                ),
                PortSpec::vector(
                    "target_velocity",
                    3,
                    "ground truth: target point velocity v_P in the camera frame (m/s)",
                ),
                PortSpec::vector(
                    "target_camera",
                    3,
                    "ground truth: target point P in the camera frame (m)",
                ),
            ],
        })
    }

    fn target_pose(&self, t: f64) -> (Pose, Vector3<f64>) {
        let (p, v) = self.trajectory.at(t);
        let rot = UnitQuaternion::from_scaled_axis(v3(&self.p.target_angular_velocity) * t);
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
    fn inputs(&self) -> &[PortSpec] {
        &self.inputs
    }
    fn outputs(&self) -> &[PortSpec] {
        &self.outputs
    }
    fn feedthrough(&self, _: usize, _: usize) -> bool {
        false
    }
    fn events(&self) -> &[&'static str] {
        &["camera_target_contact", "input_nonfinite"]
    }
    fn allocate(&mut self, _: &Setup) -> Result<(), String> {
        self.camera = Pose {
            rotation: UnitQuaternion::identity(),
            translation: v3(&self.p.camera_position),
        };
        let (target, _) = self.target_pose(0.0);
        self.world.bodies[self.camera_body].set_position(to_rapier(&self.camera), true);
        self.world.bodies[self.target_body].set_position(to_rapier(&target), true);
        Ok(())
    }
    fn output(&mut self, tick: &Tick, _: &dyn Inputs, out: &mut Outputs, _: &mut Events) {
        let (target, vel) = self.target_pose(tick.t);
        let pc = self.camera.to_local(&target.translation);
        let vc = self.camera.rotation.inverse_transform_vector(&vel);
        out.set(0, &self.camera.to_array());
        out.set(1, &target.to_array());
        out.set_scalar(2, pc.z);
        out.set(3, vc.as_slice());
        out.set(4, pc.as_slice());
    }
    fn update(&mut self, tick: &Tick, inp: &dyn Inputs, ev: &mut Events) {
        let nu = inp.vector(0);
        if nu.iter().all(|x| x.is_finite()) {
            let step = exp_twist(
                &Vector3::new(nu[0], nu[1], nu[2]),
                &Vector3::new(nu[3], nu[4], nu[5]),
                tick.dt,
            );
            self.camera = self.camera.compose(&step);
        } else {
            // A non-finite command is not applied: the camera holds its pose.
            ev.raise(1);
        }
        let (target, _) = self.target_pose(tick.t + tick.dt);
        let (cam_r, tgt_r) = (to_rapier(&self.camera), to_rapier(&target));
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
                ev.raise(0);
            }
        } else {
            self.world.bodies[self.camera_body].set_position(cam_r, false);
            self.world.bodies[self.target_body].set_position(tgt_r, false);
        }
    }
}
