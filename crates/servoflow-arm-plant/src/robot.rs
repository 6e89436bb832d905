//! The robot of an `arm_plant`: the [`Arm`] from `robot` or a DH table in the pipeline, with the
//! pipeline's overrides of the camera mount and the joint and speed limits, and the initial
//! joints (IK of `fMc(0) = fMo · cMo(0)⁻¹`, arm.md §2, or given).

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use servoflow_arm::{Arm, DhRow, Joints, DOF};
use servoflow_core::BuildError;

use crate::arm_plant::Params;

/// A pose `[tx, ty, tz, θux, θuy, θuz]` (m, rad; translation + theta-u) as an isometry.
pub fn pose6(p: &[f64; 6]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_scaled_axis(Vector3::new(p[3], p[4], p[5])),
    )
}

fn six(name: &str, v: &[f64]) -> Result<Joints, BuildError> {
    if v.len() != DOF {
        return Err(BuildError::param(
            name,
            format!("needs {DOF} numbers (one per joint), got {}", v.len()),
        ));
    }
    Ok(Joints::from_column_slice(v))
}

fn dh_row(r: &[f64], i: usize) -> Result<DhRow, BuildError> {
    if r.len() != 4 {
        return Err(BuildError::param(
            "dh",
            format!(
                "row {} must be [a (m), d (m), alpha (rad), theta_offset (rad)], got {} numbers",
                i + 1,
                r.len()
            ),
        ));
    }
    Ok(DhRow {
        a: r[0],
        d: r[1],
        alpha: r[2],
        theta_offset: r[3],
    })
}

/// The arm an `arm_plant` with these params drives: `dh` (6 joint rows and an optional 7th
/// flange row) when given, else `robot` (a name or a `.toml`/`.urdf` path, `Arm::load`); then
/// `camera_mount`, `joint_min`, `joint_max` and `joint_velocity_max` override the description's
/// values when given (`joint_velocity_max = 0` turns speed scaling off).
pub fn build_arm(p: &Params) -> Result<Arm, BuildError> {
    let mut arm = if p.dh.is_empty() {
        Arm::load(&p.robot).map_err(|e| BuildError::param("robot", e.to_string()))?
    } else {
        if p.dh.len() != DOF && p.dh.len() != DOF + 1 {
            return Err(BuildError::param(
                "dh",
                format!(
                    "needs {DOF} joint rows (and optionally a 7th, fixed flange row), got {}",
                    p.dh.len()
                ),
            ));
        }
        let mut rows = [DhRow {
            a: 0.0,
            d: 0.0,
            alpha: 0.0,
            theta_offset: 0.0,
        }; DOF];
        for (i, r) in p.dh.iter().take(DOF).enumerate() {
            rows[i] = dh_row(r, i)?;
        }
        let flange = match p.dh.get(DOF) {
            Some(r) => dh_row(r, DOF)?,
            None => DhRow {
                a: 0.0,
                d: 0.0,
                alpha: 0.0,
                theta_offset: 0.0,
            },
        };
        let limits = servoflow_arm::JointLimits {
            min: Joints::repeat(f64::NEG_INFINITY),
            max: Joints::repeat(f64::INFINITY),
        };
        Arm::from_dh(
            "dh",
            &rows,
            flange,
            Isometry3::identity(),
            limits,
            Joints::repeat(f64::INFINITY),
        )
        .map_err(|e| BuildError::param("dh", e.to_string()))?
    };
    if let Some(m) = &p.camera_mount {
        arm.e_m_c = pose6(m);
        arm.c_v_e = servoflow_arm::twist_transform(&arm.e_m_c.inverse());
    }
    if !p.joint_min.is_empty() {
        arm.limits.min = six("joint_min", &p.joint_min)?;
    }
    if !p.joint_max.is_empty() {
        arm.limits.max = six("joint_max", &p.joint_max)?;
    }
    for i in 0..DOF {
        if !(arm.limits.min[i] < arm.limits.max[i]) {
            return Err(BuildError::param(
                "joint_max",
                format!(
                    "joint {} has min {} ≥ max {} rad",
                    i + 1,
                    arm.limits.min[i],
                    arm.limits.max[i]
                ),
            ));
        }
    }
    if let Some(v) = &p.joint_velocity_max {
        let v = match v.0.as_slice() {
            [x] => Joints::repeat(*x),
            v => six("joint_velocity_max", v)?,
        };
        if v.iter().any(|x| !(*x >= 0.0)) {
            return Err(BuildError::param(
                "joint_velocity_max",
                "must be ≥ 0 rad/s (0 = no speed scaling)",
            ));
        }
        arm.qdot_max = v.map(|x| if x == 0.0 { f64::INFINITY } else { x });
    }
    if !p.ik_rest.is_empty() {
        arm.rest = six("ik_rest", &p.ik_rest)?;
    }
    Ok(arm)
}

/// The initial joints: `initial_joints` when given (checked against the limits), else the IK
/// solution of `fMc(0) = fMo · cMo(0)⁻¹` nearest the rest configuration (arm.md §2).
pub fn initial_joints(arm: &Arm, p: &Params) -> Result<Joints, BuildError> {
    if !p.initial_joints.is_empty() {
        let q = six("initial_joints", &p.initial_joints)?;
        if !arm.limits.contains(&q) {
            return Err(BuildError::param(
                "initial_joints",
                "is outside the joint limits",
            ));
        }
        return Ok(q);
    }
    let f_m_c0 = pose6(&p.base_to_target) * pose6(&p.initial_pose).inverse();
    let sols = arm.ik_camera(&f_m_c0).map_err(|e| {
        BuildError::param(
            "initial_pose",
            format!("{e}: move the target (`base_to_target`) or the camera (`initial_pose`)"),
        )
    })?;
    Ok(sols.best())
}
