//! The serial chain: revolute joints between fixed transforms, forward kinematics fMe(q) and the
//! Jacobian eJe(q) in the end-effector frame.

use nalgebra::{Isometry3, Matrix3, Matrix6, Translation3, Unit, UnitQuaternion, Vector3};

use crate::Joints;

/// Number of joints the kinematics supports (6R arms; other counts are rejected at load time).
pub const DOF: usize = 6;

/// One revolute joint: the fixed transform from the previous joint's moving frame (or the base)
/// to this joint's frame at `q = 0`, and the rotation axis in this joint's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct RevoluteJoint {
    /// The joint's name (URDF joint name, or `joint1`..`joint6` for DH).
    pub name: String,
    /// Fixed transform parent frame → joint frame (m, rad), applied before the joint rotation.
    pub origin: Isometry3<f64>,
    /// Rotation axis, unit, in the joint frame (the URDF `<axis>`; `z` for DH).
    pub axis: Unit<Vector3<f64>>,
}

/// One row of a standard DH table: `T = Rz(θ) Tz(d) Tx(a) Rx(α)` with `θ = q + theta_offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DhRow {
    /// Link length `a` (m).
    pub a: f64,
    /// Link offset `d` (m).
    pub d: f64,
    /// Link twist `α` (rad).
    pub alpha: f64,
    /// Constant added to the joint variable: `θ = q + theta_offset` (rad).
    pub theta_offset: f64,
}

impl DhRow {
    /// The part of the row after the joint rotation, `Tz(d) Tx(a) Rx(α)`.
    pub fn tail(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(self.a, 0.0, self.d),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), self.alpha),
        )
    }

    /// The whole row for a joint value `q` (rad): `Rz(q + θ₀) Tz(d) Tx(a) Rx(α)`.
    pub fn transform(&self, q: f64) -> Isometry3<f64> {
        rot_z(q + self.theta_offset) * self.tail()
    }
}

fn rot_z(angle: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), angle),
    )
}

/// A serial chain of [`DOF`] revolute joints:
/// `fMe(q) = base · Π_i (origin_i · Rot(axis_i, q_i)) · tool`.
#[derive(Debug, Clone, PartialEq)]
pub struct SerialChain {
    /// Fixed transform from the robot base `f` to the first joint's parent frame.
    pub base: Isometry3<f64>,
    /// The joints, base to tip (exactly [`DOF`]).
    pub joints: Vec<RevoluteJoint>,
    /// Fixed transform from the last joint's moving frame to the end-effector flange `e`.
    pub tool: Isometry3<f64>,
    /// The DH table the chain was built from, if any (enables the analytic IK).
    pub dh: Option<[DhRow; DOF]>,
    /// The fixed flange row after joint 6 of a DH chain, if any.
    pub dh_flange: Option<DhRow>,
}

impl SerialChain {
    /// The chain of a standard DH table (rows 1..6) followed by a fixed flange row
    /// (its `theta_offset` is the flange's constant θ). The result gives exactly
    /// `fMe(q) = T_1(q_1) ⋯ T_6(q_6) · T_flange`.
    pub fn from_dh(rows: &[DhRow; DOF], flange: DhRow) -> Self {
        let mut joints = Vec::with_capacity(DOF);
        for (i, row) in rows.iter().enumerate() {
            let before = if i == 0 {
                Isometry3::identity()
            } else {
                rows[i - 1].tail()
            };
            joints.push(RevoluteJoint {
                name: format!("joint{}", i + 1),
                origin: before * rot_z(row.theta_offset),
                axis: Vector3::z_axis(),
            });
        }
        SerialChain {
            base: Isometry3::identity(),
            joints,
            tool: rows[DOF - 1].tail() * flange.transform(0.0),
            dh: Some(*rows),
            dh_flange: Some(flange),
        }
    }

    /// Forward kinematics `fMe(q)`: the flange pose in the base frame.
    pub fn fme(&self, q: &Joints) -> Isometry3<f64> {
        let mut m = self.base;
        for (j, qi) in self.joints.iter().zip(q.iter()) {
            m = m * j.origin * UnitQuaternion::from_axis_angle(&j.axis, *qi);
        }
        m * self.tool
    }

    /// Forward kinematics and the Jacobian `eJe(q)` (6×6) in one pass.
    ///
    /// `eJe` maps joint rates (rad/s) to the flange twist `(v, ω)` (m/s, rad/s) of the flange
    /// origin, expressed in the flange frame `e`: `eJe = diag(eRf, eRf) · fJe`, where column `i`
    /// of `fJe` is `(z_i × (p_e − o_i), z_i)` for joint axis `z_i` through `o_i` (base frame).
    pub fn fme_eje(&self, q: &Joints) -> (Isometry3<f64>, Matrix6<f64>) {
        let mut axes = [Vector3::zeros(); DOF];
        let mut origins = [Vector3::zeros(); DOF];
        let mut m = self.base;
        for (i, (j, qi)) in self.joints.iter().zip(q.iter()).enumerate() {
            m *= j.origin;
            axes[i] = m.rotation * j.axis.into_inner();
            origins[i] = m.translation.vector;
            m *= UnitQuaternion::from_axis_angle(&j.axis, *qi);
        }
        let f_m_e = m * self.tool;
        let p_e = f_m_e.translation.vector;
        let e_r_f: Matrix3<f64> = f_m_e.rotation.inverse().to_rotation_matrix().into_inner();
        let mut e_j_e = Matrix6::zeros();
        for i in 0..DOF {
            let v = e_r_f * axes[i].cross(&(p_e - origins[i]));
            let w = e_r_f * axes[i];
            e_j_e.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            e_j_e.fixed_view_mut::<3, 1>(3, i).copy_from(&w);
        }
        (f_m_e, e_j_e)
    }

    /// The Jacobian `eJe(q)` alone (see [`SerialChain::fme_eje`]).
    pub fn eje(&self, q: &Joints) -> Matrix6<f64> {
        self.fme_eje(q).1
    }
}

/// The 6×6 twist transform `aVb` of a pose `aMb`: `[aRb, [t]× aRb; 0, aRb]`, mapping a twist
/// `(v, ω)` expressed at frame `b` to the same rigid motion expressed at frame `a`.
pub fn twist_transform(a_m_b: &Isometry3<f64>) -> Matrix6<f64> {
    let r = a_m_b.rotation.to_rotation_matrix().into_inner();
    let t = a_m_b.translation.vector;
    let mut v = Matrix6::zeros();
    v.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    v.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(t.cross_matrix() * r));
    v.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
    v
}
