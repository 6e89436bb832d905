//! Joint stepping as vpSimulatorViper850's articular update (arm.md §1): whole-vector joint-speed
//! scaling, explicit Euler, joint position limits with a policy.

use crate::chain::DOF;
use crate::description::JointLimits;
use crate::Joints;

/// What happens when an Euler step would take a joint past a position limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LimitPolicy {
    /// `"stop"`, ViSP 3.5's behaviour (`vpSimulatorViper850`'s code order, README of
    /// `tests/data/visp`): the limit test runs on the joints *before* the step, so a joint
    /// overshoots its limit for one sample and the next step brings every joint back along that
    /// step's q̇ until it sits on the limit; the robot then stays frozen (q̇ = 0) while
    /// `q_j + dt q̇_j` would be at or past that limit; the joint furthest past a limit wins (lower
    /// limits first); speed scaling is skipped while frozen.
    Stop,
    /// `"stop_at_limit"`, arm.md §1 read literally: if the step would take joint `j` past a limit,
    /// every joint is moved back along q̇ until `j` sits exactly on it (no overshoot), then the robot
    /// stays frozen while `q_j + dt q̇_j` would be at or past that limit (`≤ min`, `≥ max`).
    StopAtLimit,
    /// `"clamp"`, per joint: a joint that would cross sits on its limit, the others move their
    /// full step.
    Clamp,
}

impl LimitPolicy {
    /// Every policy name a pipeline may give, in the order of [`LimitPolicy::from_name`].
    pub const NAMES: [&'static str; 3] = ["stop", "stop_at_limit", "clamp"];

    /// The policy named in a pipeline: `"stop"`, `"stop_at_limit"` or `"clamp"`; `None` otherwise.
    pub fn from_name(name: &str) -> Option<LimitPolicy> {
        match name {
            "stop" => Some(LimitPolicy::Stop),
            "stop_at_limit" => Some(LimitPolicy::StopAtLimit),
            "clamp" => Some(LimitPolicy::Clamp),
            _ => None,
        }
    }
}

/// The limit event of one step (at most one is reported; `LimitReached` wins).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepEvent {
    /// Joint `joint` (0-based) reached a limit during this step (`upper`: its max).
    LimitReached {
        /// Joint index, 0-based.
        joint: usize,
        /// True for the upper limit, false for the lower.
        upper: bool,
    },
    /// A stop policy: the robot stays frozen on joint `joint`'s limit (no motion this step).
    Frozen {
        /// Joint index, 0-based.
        joint: usize,
    },
}

/// What one [`JointStepper::step`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    /// The joint rates applied (rad/s): after scaling, zero when frozen, and shortened for a
    /// limit so that the new joints are always `q + dt · applied_qdot`.
    pub applied_qdot: Joints,
    /// The whole-vector speed scale `min(1, min_i q̇_max,i / |q̇_i|)`; < 1 means saturated.
    pub speed_scale: f64,
    /// The limit event, if any.
    pub event: Option<StepEvent>,
}

/// The joint integrator of an arm plant: state of the stop policies' freeze, built once.
#[derive(Debug, Clone)]
pub struct JointStepper {
    /// Joint position limits (rad).
    pub limits: JointLimits,
    /// Joint-speed limits q̇_max (rad/s), per joint.
    pub qdot_max: Joints,
    /// The limit policy.
    pub policy: LimitPolicy,
    frozen_on: Option<usize>,
}

impl JointStepper {
    /// A stepper with the given limits, speed limits (rad/s) and policy.
    pub fn new(limits: JointLimits, qdot_max: Joints, policy: LimitPolicy) -> Self {
        JointStepper {
            limits,
            qdot_max,
            policy,
            frozen_on: None,
        }
    }

    /// The joint a stop policy is frozen on, if any (0-based).
    pub fn frozen_on(&self) -> Option<usize> {
        self.frozen_on
    }

    /// Whole-vector speed scaling (arm.md §1): `q̇ · min(1, min_i q̇_max,i / |q̇_i|)`.
    pub fn scale_speed(&self, qdot: &Joints) -> (Joints, f64) {
        let mut s: f64 = 1.0;
        for i in 0..DOF {
            let a = qdot[i].abs();
            if a > self.qdot_max[i] {
                s = s.min(self.qdot_max[i] / a);
            }
        }
        (qdot * s, s)
    }

    /// One sample: scale `qdot` (rad/s), then `q ← q + dt q̇` (s) with the limit policy applied.
    /// Allocation-free.
    pub fn step(&mut self, q: &mut Joints, qdot: &Joints, dt: f64) -> StepReport {
        if self.policy == LimitPolicy::Stop {
            return self.step_visp(q, qdot, dt);
        }
        let (mut v, speed_scale) = self.scale_speed(qdot);
        let (lo, hi) = (self.limits.min, self.limits.max);
        if let Some(j) = self.frozen_on {
            let next = q[j] + dt * v[j];
            if next <= lo[j] || next >= hi[j] {
                return StepReport {
                    applied_qdot: Joints::zeros(),
                    speed_scale,
                    event: Some(StepEvent::Frozen { joint: j }),
                };
            }
            self.frozen_on = None;
        }
        let mut next = *q + v * dt;
        let mut event = None;
        match self.policy {
            LimitPolicy::StopAtLimit => {
                if let Some(j) = (0..DOF).find(|&i| next[i] < lo[i] || next[i] > hi[i]) {
                    let upper = next[j] > hi[j];
                    let limit = if upper { hi[j] } else { lo[j] };
                    // Move every joint back along q̇ until joint j is on its limit.
                    let back = (limit - next[j]) / v[j];
                    next += v * back;
                    next[j] = limit;
                    v = (next - *q) / dt;
                    self.frozen_on = Some(j);
                    event = Some(StepEvent::LimitReached { joint: j, upper });
                }
            }
            LimitPolicy::Stop => unreachable!("handled by step_visp"),
            LimitPolicy::Clamp => {
                for i in 0..DOF {
                    let upper = next[i] > hi[i];
                    if upper || next[i] < lo[i] {
                        next[i] = if upper { hi[i] } else { lo[i] };
                        v[i] = (next[i] - q[i]) / dt;
                        if event.is_none() {
                            event = Some(StepEvent::LimitReached { joint: i, upper });
                        }
                    }
                }
            }
        }
        *q = next;
        StepReport {
            applied_qdot: v,
            speed_scale,
            event,
        }
    }

    /// `Stop` (see [`LimitPolicy::Stop`]).
    fn step_visp(&mut self, q: &mut Joints, qdot: &Joints, dt: f64) -> StepReport {
        let (lo, hi) = (self.limits.min, self.limits.max);
        let (mut v, speed_scale) = match self.frozen_on {
            Some(_) => (*qdot, 1.0),
            None => self.scale_speed(qdot),
        };
        let mut event = None;
        if let Some(j) = self.frozen_on {
            let next = q[j] + dt * v[j];
            if next <= lo[j] || next >= hi[j] {
                v = Joints::zeros();
                event = Some(StepEvent::Frozen { joint: j });
            } else {
                self.frozen_on = None;
            }
        }
        let mut next = *q + v * dt;
        // The joint furthest past a limit, on the joints before the step (ViSP's isInJointLimit:
        // strictly past, `difft > diff` from 0, so a joint sitting on its limit is free to leave).
        let mut worst: Option<(usize, bool)> = None;
        let mut diff = 0.0;
        for (upper, i) in (0..DOF)
            .map(|i| (false, i))
            .chain((0..DOF).map(|i| (true, i)))
        {
            let past = if upper { q[i] - hi[i] } else { lo[i] - q[i] };
            if past > diff {
                diff = past;
                worst = Some((i, upper));
            }
        }
        if let (Some((j, upper)), None) = (worst, self.frozen_on) {
            let limit = if upper { hi[j] } else { lo[j] };
            if v[j] != 0.0 {
                next += v * ((limit - next[j]) / v[j]);
            }
            next[j] = limit;
            self.frozen_on = Some(j);
            event = Some(StepEvent::LimitReached { joint: j, upper });
        }
        let applied_qdot = (next - *q) / dt;
        *q = next;
        StepReport {
            applied_qdot,
            speed_scale,
            event,
        }
    }
}
