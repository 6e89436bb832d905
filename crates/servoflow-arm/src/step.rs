//! Joint stepping as vpSimulatorViper850's articular update (arm.md §1): whole-vector joint-speed
//! scaling, explicit Euler, joint position limits with a policy.

use crate::chain::DOF;
use crate::description::JointLimits;
use crate::Joints;

/// What happens when an Euler step would take a joint past a position limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LimitPolicy {
    /// ViSP's policy (arm.md §1): every joint is moved back along q̇ until the first offending
    /// joint `j` sits exactly on its limit, then the whole robot stays frozen (q̇ = 0) while
    /// `q_j + dt q̇_j` would be at or past that limit (ViSP compares with `≤ min`, `≥ max`).
    Stop,
    /// Per joint: a joint that would cross sits on its limit, the others move their full step.
    Clamp,
}

impl LimitPolicy {
    /// The policy named in a pipeline: `"stop"` or `"clamp"`; `None` for anything else.
    pub fn from_name(name: &str) -> Option<LimitPolicy> {
        match name {
            "stop" => Some(LimitPolicy::Stop),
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
    /// `Stop` policy: the robot stays frozen on joint `joint`'s limit (no motion this step).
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

/// The joint integrator of an arm plant: state of the `Stop` policy's freeze, built once.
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

    /// The joint the `Stop` policy is frozen on, if any (0-based).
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
            LimitPolicy::Stop => {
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
}
