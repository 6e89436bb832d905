//! The R1 scheme hand-written in one loop, no framework: the per-sample ordering of
//! `equations.md` §9 for the `proposed` scheme (depth observer + DOB + homogeneous-LS FOE with
//! lag-consistent fusion + compensated law) or the `classical` one, with the same plant calls
//! (SE(3) exponential, rapier pose update). It is the baseline of `framework_overhead_ratio`
//! (`servoflow bench`). It calls the library's own functions, so it is not an independent check of
//! them: `tests/integration/r1.rs` compares it (and the pipelines) with the stored traces of
//! `scripts/r1_reference.py`, a separate numpy implementation of §9.

use nalgebra::{Vector2, Vector3, Vector6};
use rapier3d::prelude::{ColliderBuilder, PhysicsWorld, RigidBodyBuilder};
use servoflow_ibvs::depth_observer::{observer_step, Params as ObsParams};
use servoflow_ibvs::foe::{homogeneous_ls, mu_from_direction};
use servoflow_ibvs::interaction::{
    ibvs_command, interaction_matrix, ray, rotational_jacobian, translational_pinv,
};
use servoflow_plant::se3::{exp_twist, Pose};
use servoflow_plant::trajectory::Trajectory;

/// Scenario and gains of a fused run (the names of `pipelines/r1.toml`'s `[params]`).
#[derive(Clone, Debug)]
pub struct FusedConfig {
    /// λ, px.
    pub focal_px: f64,
    /// dt, s.
    pub dt: f64,
    /// Number of ticks.
    pub ticks: usize,
    /// Z̄ and Ẑ₀, m.
    pub depth_guess: f64,
    /// Target trajectory.
    pub trajectory: Trajectory,
    /// K, 1/s.
    pub gain: f64,
    /// k1, k2 (1/s), k3 (1/(px²·m²)).
    pub k: [f64; 3],
    /// h, rad/s.
    pub h: f64,
    /// Patch side (m) and points per side.
    pub patch: (f64, usize),
    /// `false` = classical IBVS (constant depth, no compensation).
    pub proposed: bool,
}

impl FusedConfig {
    /// Scenario R1 with the default gains.
    pub fn r1() -> Self {
        FusedConfig {
            focal_px: 800.0,
            dt: 0.01,
            ticks: 3000,
            depth_guess: 1.226,
            trajectory: Trajectory::Sinusoid {
                offset: Vector3::new(0.0, 0.0, 1.476),
                amplitude: Vector3::new(0.3, 0.2, -0.25),
                omega: Vector3::new(0.4, 0.6, 0.3),
                phase: Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
            },
            gain: 1.0,
            k: [10.0, 10.0, 2e-4],
            h: 5.0,
            patch: (0.05, 5),
            proposed: true,
        }
    }
}

/// Per-tick outputs of a fused run (allocated once, before the loop).
#[derive(Clone, Debug, Default)]
pub struct FusedTrace {
    /// ‖e_k‖, px.
    pub error_norm: Vec<f64>,
    /// Ẑ_k, m.
    pub depth_estimate: Vec<f64>,
    /// ν_k.
    pub twist: Vec<[f64; 6]>,
}

/// The patch and FOE buffers of a fused run (sized once, before the loop).
struct Scratch {
    /// Patch point offsets in the target frame (m).
    offsets: Vec<Vector3<f64>>,
    /// Patch projections of the previous and the current tick (px).
    prev: Vec<[f64; 2]>,
    cur: Vec<[f64; 2]>,
    /// Low-passed de-rotated flows d̄ (px per tick), mid-points, squared norms.
    dbar: Vec<[f64; 2]>,
    pts: Vec<[f64; 2]>,
    norms: Vec<f64>,
}

impl Scratch {
    fn new(cfg: &FusedConfig) -> Self {
        let n_side = cfg.patch.1;
        let offsets: Vec<Vector3<f64>> = (0..n_side * n_side)
            .map(|i| {
                let s = |k: usize| {
                    if n_side > 1 {
                        cfg.patch.0 * (k as f64 / (n_side - 1) as f64 - 0.5)
                    } else {
                        0.0
                    }
                };
                Vector3::new(s(i % n_side), s(i / n_side), 0.0)
            })
            .collect();
        let np = offsets.len();
        Scratch {
            offsets,
            prev: vec![[0.0f64; 2]; np],
            cur: vec![[0.0f64; 2]; np],
            dbar: vec![[0.0f64; 2]; np],
            pts: vec![[0.0f64; 2]; np],
            norms: vec![0.0f64; np],
        }
    }
}

/// What the loop carries from tick to tick.
struct LoopState {
    camera: Pose,
    /// Depth observer state (f, 1/Z), DOB state w, filtered camera velocity v̄_c.
    x: Vector3<f64>,
    w: Vector2<f64>,
    vbar: Vector3<f64>,
    /// ω of the previous tick (de-rotation), μ held from the last valid FOE.
    w_prev: Vector3<f64>,
    mu: f64,
}

/// The rapier world with the two kinematic bodies, poses pushed each tick (as `physics = "pose_update"`).
struct Plant {
    world: PhysicsWorld,
    cam: rapier3d::prelude::RigidBodyHandle,
    tgt: rapier3d::prelude::RigidBodyHandle,
}

impl Plant {
    fn new() -> Self {
        let mut world = PhysicsWorld::new();
        let (cam, _) = world.insert(
            RigidBodyBuilder::kinematic_position_based(),
            ColliderBuilder::ball(0.03).sensor(true),
        );
        let (tgt, _) = world.insert(
            RigidBodyBuilder::kinematic_position_based(),
            ColliderBuilder::cuboid(0.1, 0.1, 0.002).sensor(true),
        );
        Plant { world, cam, tgt }
    }
}

/// Step 1: the feature f_k and the patch projections (into `sc.cur`) at time `t`.
#[inline(always)]
fn measure(cfg: &FusedConfig, camera: &Pose, t: f64, sc: &mut Scratch) -> Vector2<f64> {
    let l = cfg.focal_px;
    let (p_world, _) = cfg.trajectory.at(t);
    let (rt, pcam) = camera.inverse_matrix();
    let pc = rt * (p_world - pcam);
    let f = Vector2::new(l * pc.x / pc.z, l * pc.y / pc.z);
    let cur = &mut sc.cur[..sc.offsets.len()];
    for (i, o) in sc.offsets.iter().enumerate() {
        let q = rt * (p_world + o - pcam);
        cur[i] = [l * q.x / q.z, l * q.y / q.z];
    }
    f
}

/// Step 4: de-rotate and low-pass the patch flows, fit the FOE and update the held μ.
#[inline(always)]
fn foe_step(
    cfg: &FusedConfig,
    st: &mut LoopState,
    sc: &mut Scratch,
    f: &Vector2<f64>,
    (vperp, n): (&Vector3<f64>, &Vector3<f64>),
    k: usize,
) {
    let (l, dt, h) = (cfg.focal_px, cfg.dt, cfg.h);
    let np = sc.offsets.len();
    let (cur, prev, dbar) = (&sc.cur[..np], &sc.prev[..np], &mut sc.dbar[..np]);
    let (pts, norms) = (&mut sc.pts[..np], &mut sc.norms[..np]);
    for i in 0..np {
        let pbar = Vector2::new(
            0.5 * (cur[i][0] + prev[i][0]),
            0.5 * (cur[i][1] + prev[i][1]),
        );
        let rot = rotational_jacobian(&pbar, l) * st.w_prev * dt;
        let d = [
            cur[i][0] - prev[i][0] - rot.x,
            cur[i][1] - prev[i][1] - rot.y,
        ];
        dbar[i] = if k == 1 {
            d
        } else {
            [
                dbar[i][0] + h * dt * (d[0] - dbar[i][0]),
                dbar[i][1] + h * dt * (d[1] - dbar[i][1]),
            ]
        };
        pts[i] = [pbar.x, pbar.y];
        norms[i] = dbar[i][0].powi(2) + dbar[i][1].powi(2);
    }
    let inside = f.x.abs() <= 290.0 && f.y.abs() <= 210.0;
    sc.norms
        .select_nth_unstable_by(np / 2, |a, b| a.total_cmp(b));
    if inside && np >= 6 && sc.norms[np / 2] >= 1e-12 {
        if let Some((q, ratio)) = homogeneous_ls(&sc.pts, &sc.dbar, l) {
            if ratio <= 0.3 {
                if let Some(m) =
                    mu_from_direction(&(vperp - st.vbar), n, &q, 2f64.to_radians().sin())
                {
                    st.mu = m.clamp(-0.5, 0.5);
                }
            }
        }
    }
}

/// Steps 2–7 of the proposed scheme: Ẑ_k, the DOB output, the FOE, the law, then the depth
/// observer, DOB and v̄_c updates; returns ν_k.
#[inline(always)]
fn proposed_tick(
    cfg: &FusedConfig,
    obs: &ObsParams,
    st: &mut LoopState,
    sc: &mut Scratch,
    f: &Vector2<f64>,
    k: usize,
) -> Vector6<f64> {
    let (l, dt, h) = (cfg.focal_px, cfg.dt, cfg.h);
    let e = -f;
    // 2. Ẑ_k; 3. DOB output.
    let z = 1.0 / st.x.z;
    let r = f - st.w;
    let vperp = -(translational_pinv(f, z, l).unwrap() * (h * r));
    // 4. FOE: de-rotate, low-pass, homogeneous LS, guards, μ.
    let n = ray(f, l);
    if k >= 1 {
        foe_step(cfg, st, sc, f, (&vperp, &n), k);
    }
    let vp = vperp + st.mu * n;
    // 5. the law.
    let nu = ibvs_command(f, &e, z, l, &Vector2::new(cfg.gain, cfg.gain), &vp).unwrap();
    // 6. depth observer; 7. DOB and v̄_c.
    let u = [
        nu[0] - vp.x,
        nu[1] - vp.y,
        nu[2] - vp.z,
        nu[3],
        nu[4],
        nu[5],
    ];
    let (mut x1, _) = observer_step(&st.x, f, &u, obs, dt);
    x1.z = x1.z.clamp(1.0 / 20.0, 1.0 / 0.05);
    st.x = x1;
    st.w += dt * (interaction_matrix(f, z, l) * nu + h * r);
    st.vbar += h * dt * (Vector3::new(nu[0], nu[1], nu[2]) - st.vbar);
    nu
}

/// Step 8: apply ν_k for dt (camera pose by the SE(3) exponential; both rapier bodies moved to
/// the poses of t + dt).
#[inline(always)]
fn apply(cfg: &FusedConfig, st: &mut LoopState, plant: &mut Plant, nu: &Vector6<f64>, t: f64) {
    let dt = cfg.dt;
    let to_r = servoflow_plant::kinematic_plant::to_rapier;
    let nu6 = Vector6::from_column_slice(nu.as_slice());
    st.camera = st.camera.compose(&exp_twist(
        &Vector3::new(nu6[0], nu6[1], nu6[2]),
        &Vector3::new(nu6[3], nu6[4], nu6[5]),
        dt,
    ));
    st.w_prev = Vector3::new(nu6[3], nu6[4], nu6[5]);
    let (target_next, _) = cfg.trajectory.at(t + dt);
    plant.world.bodies[plant.cam].set_position(to_r(&st.camera), false);
    plant.world.bodies[plant.tgt].set_position(
        to_r(&Pose {
            rotation: nalgebra::UnitQuaternion::identity(),
            translation: target_next,
        }),
        false,
    );
}

/// Runs the scheme for `cfg.ticks` ticks into `out` (which it clears and fills without reallocating
/// when its capacity suffices).
pub fn run(cfg: &FusedConfig, out: &mut FusedTrace) {
    let l = cfg.focal_px;
    let obs = ObsParams {
        focal_px: l,
        k1: cfg.k[0],
        k2: cfg.k[1],
        k3: cfg.k[2],
        z_min: 0.05,
        z_max: 20.0,
        initial_depth: cfg.depth_guess,
        mode: servoflow_ibvs::depth_observer::Mode::APriori,
        points: vec![vec![0.0; 3]],
    };
    let mut sc = Scratch::new(cfg);
    let mut plant = Plant::new();
    let mut st = LoopState {
        camera: Pose::identity(),
        x: Vector3::new(0.0, 0.0, 1.0 / cfg.depth_guess),
        w: Vector2::zeros(),
        vbar: Vector3::zeros(),
        w_prev: Vector3::zeros(),
        mu: 0.0,
    };
    out.error_norm.clear();
    out.depth_estimate.clear();
    out.twist.clear();
    for k in 0..cfg.ticks {
        let t = k as f64 * cfg.dt;
        // 1. measure f_k and the patch.
        let f = measure(cfg, &st.camera, t, &mut sc);
        if k == 0 {
            st.x.x = f.x;
            st.x.y = f.y;
            st.w = f;
        }
        let e = -f;
        let nu = if cfg.proposed {
            let z = 1.0 / st.x.z;
            let nu = proposed_tick(cfg, &obs, &mut st, &mut sc, &f, k);
            out.depth_estimate.push(z);
            nu
        } else {
            out.depth_estimate.push(cfg.depth_guess);
            ibvs_command(
                &f,
                &e,
                cfg.depth_guess,
                l,
                &Vector2::new(cfg.gain, cfg.gain),
                &Vector3::zeros(),
            )
            .unwrap()
        };
        out.error_norm.push(e.norm());
        out.twist.push([nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]]);
        // 8. apply ν_k for dt.
        apply(cfg, &mut st, &mut plant, &nu, t);
        std::mem::swap(&mut sc.prev, &mut sc.cur);
    }
}
