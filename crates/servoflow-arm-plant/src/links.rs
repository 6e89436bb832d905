//! The arm's links as rapier3d kinematic colliders, placed by the forward kinematics each tick,
//! so that contact with the target or the scene (a floor) is an event.
//!
//! Link i (i = 1..6) is a capsule of radius `link_radius` from joint i's origin to joint i+1's
//! (the flange for link 6), attached to joint i's moving frame; the camera is a ball at `fMc`;
//! the target a thin card at `fMo`; the floor, when given, a fixed half-space `z ≤ floor_z`.
//! Link 1 stands on the base and is not tested against the floor. All are sensors: rapier only
//! reports intersections, nothing is pushed.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use rapier3d::glamx::Vec3;
use rapier3d::prelude::{
    ActiveCollisionTypes, ColliderBuilder, ColliderHandle, PhysicsWorld, RigidBodyBuilder,
    RigidBodyHandle,
};
use servoflow_arm::{Arm, Joints, DOF};
use servoflow_plant::kinematic_plant::to_rapier;
use servoflow_plant::se3::Pose;

/// Sizes of the collision shapes (m).
#[derive(Debug, Clone, Copy)]
pub struct LinkShapes {
    /// Capsule radius of every link (m).
    pub link_radius: f64,
    /// Ball radius of the camera (m).
    pub camera_radius: f64,
    /// Half-size of the square target card (m).
    pub target_half_size: f64,
    /// Height of the floor plane in the base frame, if any (m).
    pub floor_z: Option<f64>,
}

/// Which contacts a rapier step found.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Contacts {
    /// A link or the camera intersects the target card.
    pub target: bool,
    /// A link (2..6) or the camera intersects the floor.
    pub scene: bool,
}

/// The rapier world of an arm plant.
pub struct LinkWorld {
    world: PhysicsWorld,
    links: [(RigidBodyHandle, ColliderHandle); DOF],
    camera: (RigidBodyHandle, ColliderHandle),
    target: (RigidBodyHandle, ColliderHandle),
    floor: Option<ColliderHandle>,
}

fn pose(m: &Isometry3<f64>) -> Pose {
    Pose {
        rotation: m.rotation,
        translation: m.translation.vector,
    }
}

fn v32(v: &Vector3<f64>) -> Vec3 {
    Vec3::new(v.x as f32, v.y as f32, v.z as f32)
}

/// The moving frame of every joint (after its rotation) for joints `q`, base frame.
pub fn joint_frames(arm: &Arm, q: &Joints) -> [Isometry3<f64>; DOF] {
    let mut frames = [Isometry3::identity(); DOF];
    let mut m = arm.chain.base;
    for (i, (j, qi)) in arm.chain.joints.iter().zip(q.iter()).enumerate() {
        m = m * j.origin * UnitQuaternion::from_axis_angle(&j.axis, *qi);
        frames[i] = m;
    }
    frames
}

impl LinkWorld {
    /// A world for `arm` with the given shapes.
    pub fn new(arm: &Arm, shapes: &LinkShapes) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = Vec3::ZERO;
        let types = ActiveCollisionTypes::default()
            | ActiveCollisionTypes::KINEMATIC_KINEMATIC
            | ActiveCollisionTypes::KINEMATIC_FIXED;
        let r = shapes.link_radius as f32;
        let links = std::array::from_fn(|i| {
            // The next joint's origin (or the flange) in joint i's moving frame.
            let end = match arm.chain.joints.get(i + 1) {
                Some(next) => next.origin.translation.vector,
                None => arm.chain.tool.translation.vector,
            };
            world.insert(
                RigidBodyBuilder::kinematic_position_based(),
                ColliderBuilder::capsule_from_endpoints(Vec3::ZERO, v32(&end), r)
                    .sensor(true)
                    .active_collision_types(types),
            )
        });
        let camera = world.insert(
            RigidBodyBuilder::kinematic_position_based(),
            ColliderBuilder::ball(shapes.camera_radius as f32)
                .sensor(true)
                .active_collision_types(types),
        );
        let hs = shapes.target_half_size as f32;
        let target = world.insert(
            RigidBodyBuilder::kinematic_position_based(),
            ColliderBuilder::cuboid(hs, hs, 0.002)
                .sensor(true)
                .active_collision_types(types),
        );
        let floor = shapes.floor_z.map(|z| {
            world
                .insert(
                    RigidBodyBuilder::fixed().translation(Vec3::new(0.0, 0.0, z as f32)),
                    ColliderBuilder::halfspace(rapier3d::na::Unit::new_unchecked(Vec3::Z))
                        .sensor(true)
                        .active_collision_types(types),
                )
                .1
        });
        LinkWorld {
            world,
            links,
            camera,
            target,
            floor,
        }
    }

    /// Places every body: the links from `frames` ([`joint_frames`]), the camera at `f_m_c`
    /// and the target at `f_m_o`. With `step`, runs a rapier step of `dt` (s) towards these
    /// poses and returns the contacts; otherwise only sets the poses (no contacts computed).
    pub fn place(
        &mut self,
        frames: &[Isometry3<f64>; DOF],
        f_m_c: &Isometry3<f64>,
        f_m_o: &Isometry3<f64>,
        step: Option<f64>,
    ) -> Contacts {
        let bodies = self
            .links
            .iter()
            .map(|l| l.0)
            .zip(frames.iter().copied())
            .chain([(self.camera.0, *f_m_c), (self.target.0, *f_m_o)]);
        for (h, m) in bodies {
            let p = to_rapier(&pose(&m));
            if step.is_some() {
                self.world.bodies[h].set_next_kinematic_position(p);
            } else {
                self.world.bodies[h].set_position(p, false);
            }
        }
        let Some(dt) = step else {
            return Contacts::default();
        };
        self.world.integration_parameters.dt = dt as f32;
        self.world.step();
        let hit =
            |a: ColliderHandle, b: ColliderHandle| self.world.intersection_pair(a, b) == Some(true);
        let movers = self.links.iter().map(|l| l.1).chain([self.camera.1]);
        let target = movers.clone().any(|c| hit(c, self.target.1));
        let scene = self
            .floor
            .is_some_and(|f| movers.skip(1).any(|c| hit(c, f)));
        Contacts { target, scene }
    }
}
