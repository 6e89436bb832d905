//! Robot descriptions: the [`Arm`] (chain, camera mount, joint limits, speed limits, rest
//! configuration) and its loader from a TOML description (DH table or URDF reference) or a URDF.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix6, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;

use crate::chain::{twist_transform, DhRow, SerialChain, DOF};
use crate::urdf::{chain_from_urdf, UrdfOptions};
use crate::{ArmError, Joints};

const VIPER850_TOML: &str = include_str!("../../../robots/viper850.toml");
const VIPER850_URDF: &str = include_str!("../../../robots/viper850.urdf");

/// Joint position limits (rad), `min_i < max_i`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lower limits (rad).
    pub min: Joints,
    /// Upper limits (rad).
    pub max: Joints,
}

impl JointLimits {
    /// Whether every joint is within `[min, max]` (inclusive).
    pub fn contains(&self, q: &Joints) -> bool {
        (0..DOF).all(|i| q[i] >= self.min[i] && q[i] <= self.max[i])
    }
}

/// A 6R arm with an eye-in-hand camera, built once, then queried per tick without allocation.
#[derive(Debug, Clone)]
pub struct Arm {
    /// The robot's name (`viper850`, or the file stem).
    pub name: String,
    /// The kinematic chain, base `f` to flange `e`.
    pub chain: SerialChain,
    /// Camera mount `eMc`: the camera pose in the flange frame (m, rad).
    pub e_m_c: Isometry3<f64>,
    /// `cVe`, the 6×6 twist transform of `cMe = eMc⁻¹` (computed once).
    pub c_v_e: Matrix6<f64>,
    /// Joint position limits (rad).
    pub limits: JointLimits,
    /// Default joint-speed limit q̇_max per joint (rad/s).
    pub qdot_max: Joints,
    /// Rest configuration for the nearest-IK rule (rad); ViSP's (0, −90, 180, 0, 90, 0)° for the Viper.
    pub rest: Joints,
    /// Weights on the squared joint differences to `rest` (ViSP: 8, 4, 4, 1, 1, 1).
    pub ik_weights: Joints,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TomlDh {
    a: f64,
    d: f64,
    alpha_deg: f64,
    theta_offset_deg: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TomlMount {
    translation: [f64; 3],
    theta_u: [f64; 3],
}

#[derive(Deserialize)]
#[serde(untagged)]
enum TomlRate {
    One(f64),
    Each([f64; DOF]),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TomlJoints {
    min_deg: Option<[f64; DOF]>,
    max_deg: Option<[f64; DOF]>,
    qdot_max: Option<TomlRate>,
    rest_deg: Option<[f64; DOF]>,
    ik_weights: Option<[f64; DOF]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TomlArm {
    name: Option<String>,
    #[allow(dead_code)]
    description: Option<String>,
    dh: Option<Vec<TomlDh>>,
    flange: Option<TomlDh>,
    urdf: Option<String>,
    base_link: Option<String>,
    end_effector_link: Option<String>,
    camera_link: Option<String>,
    camera_mount: Option<TomlMount>,
    joints: Option<TomlJoints>,
}

fn dh_row(r: &TomlDh) -> DhRow {
    DhRow {
        a: r.a,
        d: r.d,
        alpha: r.alpha_deg.to_radians(),
        theta_offset: r.theta_offset_deg.to_radians(),
    }
}

fn deg(v: [f64; DOF]) -> Joints {
    Joints::from_iterator(v.iter().map(|x| x.to_radians()))
}

impl Arm {
    /// Loads a robot by name or path.
    ///
    /// A path to an existing `.toml` or `.urdf` file is read directly. Otherwise `spec` is a name:
    /// `NAME.toml` then `NAME.urdf` are looked up in `./robots` and in the repository's `robots/`
    /// folder; the built-in `viper850` (arm.md §2) is used when no file is found.
    pub fn load(spec: &str) -> Result<Arm, ArmError> {
        let path = Path::new(spec);
        if path.is_file() {
            return Arm::from_file(path);
        }
        let dirs = [
            PathBuf::from("robots"),
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots"),
        ];
        for dir in &dirs {
            for ext in ["toml", "urdf"] {
                let candidate = dir.join(format!("{spec}.{ext}"));
                if candidate.is_file() {
                    return Arm::from_file(&candidate);
                }
            }
        }
        if spec == "viper850" {
            return Arm::viper850();
        }
        Err(ArmError::NotFound {
            name: spec.to_string(),
            searched: dirs
                .iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", "),
        })
    }

    /// The built-in Viper 850 of arm.md §2 (DH table, camera mount, tutorial joint limits).
    pub fn viper850() -> Result<Arm, ArmError> {
        Arm::from_toml_str(VIPER850_TOML, "<builtin viper850>", None)
    }

    /// The built-in Viper 850 from its URDF (same kinematics as [`Arm::viper850`], numeric IK).
    pub fn viper850_urdf() -> Result<Arm, ArmError> {
        Arm::from_urdf_str(
            VIPER850_URDF,
            "<builtin viper850.urdf>",
            &UrdfOptions::default(),
        )
    }

    /// Loads a `.toml` description or a `.urdf` file (by extension).
    pub fn from_file(path: &Path) -> Result<Arm, ArmError> {
        let text = std::fs::read_to_string(path).map_err(|source| ArmError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let shown = path.display().to_string();
        match path.extension().and_then(|e| e.to_str()) {
            Some("urdf") => Arm::from_urdf_str(&text, &shown, &UrdfOptions::default()),
            _ => Arm::from_toml_str(&text, &shown, path.parent()),
        }
    }

    /// A URDF robot alone: limits and q̇_max from the joints' `<limit>`, rest at zero, unit weights,
    /// `eMc` from the camera link when present (identity otherwise).
    pub fn from_urdf_str(text: &str, shown: &str, opts: &UrdfOptions) -> Result<Arm, ArmError> {
        let u = chain_from_urdf(text, shown, opts)?;
        let name = u.name.clone();
        Arm::assemble(name, u.chain, u.e_m_c, u.limits, u.qdot_max, None, None)
    }

    /// A TOML description (see `robots/viper850.toml`); `dir` resolves a relative `urdf = ...`.
    pub fn from_toml_str(text: &str, shown: &str, dir: Option<&Path>) -> Result<Arm, ArmError> {
        let bad = |message: String| ArmError::Toml {
            path: shown.to_string(),
            message,
        };
        let t: TomlArm = toml::from_str(text).map_err(|e| bad(e.to_string()))?;
        let name = t.name.clone().unwrap_or_else(|| {
            Path::new(shown)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "arm".into())
        });
        let (chain, mut e_m_c, mut limits, mut qdot_max) = match (&t.dh, &t.urdf) {
            (Some(_), Some(_)) => return Err(bad("give either `dh` or `urdf`, not both".into())),
            (None, None) => {
                return Err(bad(
                    "missing the kinematics: add `[[dh]]` rows or `urdf = \"FILE\"`".into(),
                ))
            }
            (Some(rows), None) => {
                let rows: [DhRow; DOF] = rows
                    .iter()
                    .map(dh_row)
                    .collect::<Vec<_>>()
                    .try_into()
                    .map_err(|v: Vec<DhRow>| {
                        bad(format!(
                            "`dh` has {} rows; a 6R arm needs exactly 6",
                            v.len()
                        ))
                    })?;
                let flange = t.flange.as_ref().map(dh_row).unwrap_or(DhRow {
                    a: 0.0,
                    d: 0.0,
                    alpha: 0.0,
                    theta_offset: 0.0,
                });
                let inf = Joints::repeat(f64::INFINITY);
                let lim = JointLimits {
                    min: -inf,
                    max: inf,
                };
                (
                    SerialChain::from_dh(&rows, flange),
                    Isometry3::identity(),
                    lim,
                    Joints::repeat(f64::INFINITY),
                )
            }
            (None, Some(file)) => {
                let p = dir.unwrap_or(Path::new(".")).join(file);
                let text = std::fs::read_to_string(&p).map_err(|source| ArmError::Io {
                    path: p.clone(),
                    source,
                })?;
                let opts = UrdfOptions {
                    base_link: t.base_link.clone(),
                    end_effector_link: t.end_effector_link.clone(),
                    camera_link: t.camera_link.clone(),
                };
                let u = chain_from_urdf(&text, &p.display().to_string(), &opts)?;
                (u.chain, u.e_m_c, u.limits, u.qdot_max)
            }
        };
        if let Some(m) = &t.camera_mount {
            let [x, y, z] = m.translation;
            e_m_c = Isometry3::from_parts(
                Translation3::new(x, y, z),
                UnitQuaternion::from_scaled_axis(Vector3::from(m.theta_u)),
            );
        }
        let j = t.joints.as_ref();
        if let Some(v) = j.and_then(|j| j.min_deg) {
            limits.min = deg(v);
        }
        if let Some(v) = j.and_then(|j| j.max_deg) {
            limits.max = deg(v);
        }
        match j.and_then(|j| j.qdot_max.as_ref()) {
            Some(TomlRate::One(v)) => qdot_max = Joints::repeat(*v),
            Some(TomlRate::Each(v)) => qdot_max = Joints::from(*v),
            None => {}
        }
        let rest = j.and_then(|j| j.rest_deg).map(deg);
        let weights = j.and_then(|j| j.ik_weights).map(Joints::from);
        Arm::assemble(name, chain, e_m_c, limits, qdot_max, rest, weights)
    }

    fn assemble(
        name: String,
        chain: SerialChain,
        e_m_c: Isometry3<f64>,
        limits: JointLimits,
        qdot_max: Joints,
        rest: Option<Joints>,
        weights: Option<Joints>,
    ) -> Result<Arm, ArmError> {
        let invalid = |message: String| ArmError::Invalid {
            robot: name.clone(),
            message,
        };
        for i in 0..DOF {
            if limits.min[i].is_nan() || limits.max[i].is_nan() || limits.min[i] >= limits.max[i] {
                return Err(invalid(format!(
                    "joint {} has min {} ≥ max {} (rad)",
                    i + 1,
                    limits.min[i],
                    limits.max[i]
                )));
            }
            if qdot_max[i].is_nan() || qdot_max[i] <= 0.0 {
                return Err(invalid(format!(
                    "joint {} has q̇_max {} ≤ 0 rad/s",
                    i + 1,
                    qdot_max[i]
                )));
            }
        }
        let rest = rest.unwrap_or_else(|| {
            Joints::from_fn(|i, _| {
                let (lo, hi) = (limits.min[i], limits.max[i]);
                if lo.is_finite() && hi.is_finite() && !(lo..=hi).contains(&0.0) {
                    0.5 * (lo + hi)
                } else {
                    0.0
                }
            })
        });
        let ik_weights = weights.unwrap_or_else(|| Joints::repeat(1.0));
        if ik_weights.iter().any(|w| w.is_nan() || *w < 0.0) {
            return Err(invalid("`ik_weights` must be ≥ 0".into()));
        }
        Ok(Arm {
            c_v_e: twist_transform(&e_m_c.inverse()),
            name,
            chain,
            e_m_c,
            limits,
            qdot_max,
            rest,
            ik_weights,
        })
    }

    /// An arm from a standard DH table given in code or in a pipeline: rows 1..6
    /// (`T_i = Rz(q_i + θ₀,i) Tz(d_i) Tx(a_i) Rx(α_i)`, m and rad), a fixed flange row, the camera
    /// mount `eMc`, joint limits (rad) and speed limits (rad/s). The rest configuration is 0 (or
    /// the middle of a range that excludes 0) and the IK weights are 1; both fields are public.
    pub fn from_dh(
        name: &str,
        rows: &[DhRow; DOF],
        flange: DhRow,
        e_m_c: Isometry3<f64>,
        limits: JointLimits,
        qdot_max: Joints,
    ) -> Result<Arm, ArmError> {
        let chain = SerialChain::from_dh(rows, flange);
        Arm::assemble(name.into(), chain, e_m_c, limits, qdot_max, None, None)
    }

    /// Flange pose `fMe(q)` in the base frame.
    pub fn fme(&self, q: &Joints) -> Isometry3<f64> {
        self.chain.fme(q)
    }

    /// Camera pose `fMc(q) = fMe(q) · eMc` in the base frame.
    pub fn fmc(&self, q: &Joints) -> Isometry3<f64> {
        self.chain.fme(q) * self.e_m_c
    }

    /// The Jacobian `eJe(q)` in the flange frame (see [`SerialChain::fme_eje`]).
    pub fn eje(&self, q: &Joints) -> Matrix6<f64> {
        self.chain.eje(q)
    }

    /// `fMc(q)` and the camera-frame Jacobian `cVe · eJe(q)` (maps q̇ to the camera twist).
    pub fn fmc_cje(&self, q: &Joints) -> (Isometry3<f64>, Matrix6<f64>) {
        let (f_m_e, e_j_e) = self.chain.fme_eje(q);
        (f_m_e * self.e_m_c, self.c_v_e * e_j_e)
    }

    /// Yoshikawa's manipulability `w = √det(eJe eJeᵀ) = |det eJe|` for a 6R arm (m³ units mixed;
    /// 0 at a singularity).
    pub fn manipulability(&self, q: &Joints) -> f64 {
        self.chain.eje(q).determinant().abs()
    }
}
