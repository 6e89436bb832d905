//! URDF → [`SerialChain`]: the path of joints from a base link to an end-effector link, fixed
//! joints folded into the next revolute joint's origin, the camera link's pose as `eMc`.

use std::collections::HashMap;

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::chain::{RevoluteJoint, SerialChain, DOF};
use crate::description::JointLimits;
use crate::{ArmError, Joints};

/// Which links of a URDF bound the chain. `None` picks the default named on each field.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct UrdfOptions {
    /// Robot base link `f` (default: the root link, the one no joint has as child).
    pub base_link: Option<String>,
    /// End-effector flange link `e` (default: `flange`, else `tool0`, else the only leaf link).
    pub end_effector_link: Option<String>,
    /// Camera link `c`, attached to `e` by fixed joints (default: `camera` if present; none gives
    /// `eMc = I`).
    pub camera_link: Option<String>,
}

/// What a URDF gives: the chain, `eMc`, and the joints' `<limit>`s.
pub(crate) struct UrdfArm {
    pub name: String,
    pub chain: SerialChain,
    pub e_m_c: Isometry3<f64>,
    pub limits: JointLimits,
    pub qdot_max: Joints,
}

fn pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = *p.xyz;
    let [r, pi, ya] = *p.rpy;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, pi, ya),
    )
}

/// The joints from `from` (excluded) down to `to`, in base-to-tip order.
fn path<'a>(
    by_child: &HashMap<&str, &'a urdf_rs::Joint>,
    from: &str,
    to: &str,
) -> Option<Vec<&'a urdf_rs::Joint>> {
    let mut out = Vec::new();
    let mut link = to;
    while link != from {
        let j = by_child.get(link)?;
        out.push(*j);
        link = j.parent.link.as_str();
    }
    out.reverse();
    Some(out)
}

pub(crate) fn chain_from_urdf(
    text: &str,
    shown: &str,
    opts: &UrdfOptions,
) -> Result<UrdfArm, ArmError> {
    let err = |message: String| ArmError::Urdf {
        path: shown.to_string(),
        message,
    };
    let robot = urdf_rs::read_from_string(text).map_err(|e| err(e.to_string()))?;
    let by_child: HashMap<&str, &urdf_rs::Joint> = robot
        .joints
        .iter()
        .map(|j| (j.child.link.as_str(), j))
        .collect();
    let (base, ee) = end_links(&robot, &by_child, opts).map_err(err)?;
    let joints = path(&by_child, &base, &ee)
        .ok_or_else(|| err(format!("link `{ee}` is not below link `{base}`")))?;
    let mut pending = Isometry3::identity();
    let mut chain_joints = Vec::with_capacity(DOF);
    let (mut min, mut max, mut vel) = (Vec::new(), Vec::new(), Vec::new());
    for j in joints {
        use urdf_rs::JointType as T;
        match j.joint_type {
            T::Fixed => pending *= pose(&j.origin),
            T::Revolute | T::Continuous => {
                let axis = Vector3::from(*j.axis.xyz);
                let axis = Unit::try_new(axis, 1e-12)
                    .ok_or_else(|| err(format!("joint `{}` has a zero axis", j.name)))?;
                chain_joints.push(RevoluteJoint {
                    name: j.name.clone(),
                    origin: pending * pose(&j.origin),
                    axis,
                });
                pending = Isometry3::identity();
                if j.joint_type == T::Revolute {
                    min.push(j.limit.lower);
                    max.push(j.limit.upper);
                } else {
                    min.push(f64::NEG_INFINITY);
                    max.push(f64::INFINITY);
                }
                let v = j.limit.velocity;
                vel.push(if v > 0.0 { v } else { f64::INFINITY });
            }
            ref other => {
                return Err(err(format!(
                "joint `{}` is {other:?}; only revolute, continuous and fixed joints are supported",
                j.name
            )))
            }
        }
    }
    if chain_joints.len() != DOF {
        return Err(err(format!(
            "{} movable joints from `{base}` to `{ee}`; the arm kinematics needs exactly {DOF}",
            chain_joints.len()
        )));
    }
    let e_m_c = camera_mount(&robot, &by_child, &ee, opts).map_err(err)?;
    Ok(UrdfArm {
        name: robot.name.clone(),
        chain: SerialChain {
            base: Isometry3::identity(),
            joints: chain_joints,
            tool: pending,
            dh: None,
            dh_flange: None,
        },
        e_m_c,
        limits: JointLimits {
            min: Joints::from_vec(min),
            max: Joints::from_vec(max),
        },
        qdot_max: Joints::from_vec(vel),
    })
}

/// The base and end-effector links: the options' or the defaults of [`UrdfOptions`].
fn end_links(
    robot: &urdf_rs::Robot,
    by_child: &HashMap<&str, &urdf_rs::Joint>,
    opts: &UrdfOptions,
) -> Result<(String, String), String> {
    let err = std::convert::identity::<String>;
    let has_link = |n: &str| robot.links.iter().any(|l| l.name == n);
    let base = match &opts.base_link {
        Some(b) => b.clone(),
        None => {
            let roots: Vec<_> = robot
                .links
                .iter()
                .filter(|l| !by_child.contains_key(l.name.as_str()))
                .collect();
            match roots.as_slice() {
                [one] => one.name.clone(),
                _ => return Err(err(format!("{} root links; set `base_link`", roots.len()))),
            }
        }
    };
    let ee = match &opts.end_effector_link {
        Some(e) => e.clone(),
        None if has_link("flange") => "flange".into(),
        None if has_link("tool0") => "tool0".into(),
        None => {
            let leaves: Vec<_> = robot
                .links
                .iter()
                .filter(|l| !robot.joints.iter().any(|j| j.parent.link == l.name))
                .collect();
            match leaves.as_slice() {
                [one] => one.name.clone(),
                _ => return Err(err(
                    "no `flange` or `tool0` link and several leaf links; set `end_effector_link`"
                        .into(),
                )),
            }
        }
    };
    for l in [&base, &ee] {
        if !has_link(l) {
            return Err(err(format!("no link named `{l}`")));
        }
    }
    Ok((base, ee))
}

/// `eMc`: the product of the fixed joints from the flange link to the camera link (identity
/// without a camera link).
fn camera_mount(
    robot: &urdf_rs::Robot,
    by_child: &HashMap<&str, &urdf_rs::Joint>,
    ee: &str,
    opts: &UrdfOptions,
) -> Result<Isometry3<f64>, String> {
    let err = std::convert::identity::<String>;
    let has_link = |n: &str| robot.links.iter().any(|l| l.name == n);
    let camera = match &opts.camera_link {
        Some(c) => Some(c.clone()),
        None if has_link("camera") => Some("camera".into()),
        None => None,
    };
    let mut e_m_c = Isometry3::identity();
    if let Some(c) = camera {
        let cj = path(by_child, ee, &c)
            .ok_or_else(|| err(format!("camera link `{c}` is not below `{ee}`")))?;
        for j in cj {
            if j.joint_type != urdf_rs::JointType::Fixed {
                return Err(err(format!(
                    "joint `{}` to the camera must be fixed",
                    j.name
                )));
            }
            e_m_c *= pose(&j.origin);
        }
    }
    Ok(e_m_c)
}
