//! The run's storage and the per-block calls of the hot loop (see the module doc of
//! [`engine`](super) for the storage layout).

use crate::block::{Block, Events, Inputs, Outputs, Tick};
use crate::graph::FixedPointLoop;
use crate::signal::Signal;

use super::{LoopStats, RunError};

/// A delayed wire: a ring of `len` signals at `signals[base..base + len]`. Tick k reads slot
/// k mod len (what was written `len` ticks earlier) and then writes this tick's source value there.
pub(super) struct DelayLine {
    /// The source output, an index into `signals`.
    pub src: usize,
    /// First ring slot, an index into `signals`.
    pub base: usize,
    /// Ring length (the wire's delay in ticks).
    pub len: u64,
    /// The (block, input) that reads this ring.
    pub reader: (usize, usize),
}

/// A same-block wire (an output read back as an input of its own block within the tick): the
/// value, at `signals[dst]`, is copied from the output `signals[src]` after each `output` call.
#[derive(Clone, Copy)]
pub(super) struct Latch {
    pub src: usize,
    pub dst: usize,
}

/// What the hot loop needs of one block, in one place (one bounds check per call).
pub(super) struct Slot {
    pub block: Box<dyn Block>,
    /// Per input, the index into `signals` it reads.
    pub srcs: Box<[usize]>,
    /// Per input, whether it is wired.
    pub connected: Box<[bool]>,
    /// The same-block wires its outputs feed.
    pub latches: Box<[Latch]>,
    /// Its outputs are `signals[start..end]`.
    pub start: usize,
    pub end: usize,
    /// Its event flags are `event_flags[e0..e1]` (the last one is the framework's non-finite event).
    pub e0: usize,
    pub e1: usize,
    /// Sample period in base ticks, and in seconds.
    pub period: u64,
    pub dt: f64,
}

/// Per-block wall time of `output` + `update`, per active tick (ns), preallocated for the run.
pub(super) struct Profile {
    pub this_tick: Vec<u64>,
    pub samples: Vec<Vec<u32>>,
}

/// Everything that changes during a run (kept apart from the plan so the tick can borrow both).
pub(super) struct State {
    /// The blocks, in file order.
    pub slots: Vec<Slot>,
    pub periods: Vec<u64>,
    /// Time of the current tick, t_k = k·dt (s).
    pub t: f64,
    /// The tick as a block of the base period sees it (shared by every period-1 block).
    pub tick: Tick,
    /// Blocks with a non-trivial `update`, in file order.
    pub updating: Vec<usize>,
    pub dt: f64,
    /// Outputs (block after block, `offsets`), then zeros, latched values and delay rings.
    pub signals: Vec<Signal>,
    pub offsets: Vec<usize>,
    pub delays: Vec<DelayLine>,
    pub event_flags: Vec<bool>,
    pub event_counts: Vec<u64>,
    pub loop_scratch: Vec<Vec<Signal>>,
    pub k: u64,
    /// Optional per-block timing (see [`Simulation::enable_profiling`](super::Simulation::enable_profiling)).
    pub profile: Option<Profile>,
}

/// Whether every element of every vector signal in `sigs` is finite. A plain early-exit loop (one
/// mask, one compare and one predicted branch per element): for the 1- to 7-vectors of most
/// blocks it costs less than a branch-free sum, whose unrolled prologue dominates at that length.
#[inline]
fn all_finite(sigs: &[Signal]) -> bool {
    sigs.iter().all(|s| match s {
        Signal::Vector(v) => v.iter().all(|x| x.is_finite()),
        _ => true,
    })
}

impl State {
    /// Points each delayed wire's reader at this tick's ring slot; sets t_k.
    pub fn begin_tick(&mut self) {
        self.t = self.k as f64 * self.dt;
        self.tick = Tick {
            k: self.k,
            t: self.t,
            dt: self.dt,
        };
        for d in &self.delays {
            let (b, i) = d.reader;
            self.slots[b].srcs[i] = d.base + (self.k % d.len) as usize;
        }
    }

    fn active(&self, b: usize) -> bool {
        // Most blocks run every tick: skip the 64-bit division (it dominated the tick's overhead).
        let p = self.slots[b].period;
        p == 1 || self.k.is_multiple_of(p)
    }

    /// Calls block `b`'s `output` if it runs this tick.
    #[inline]
    pub fn output_if_active(&mut self, b: usize) {
        if self.profile.is_some() {
            if self.active(b) {
                self.output_profiled(b);
            }
            return;
        }
        self.output_unprofiled(b)
    }

    /// Calls block `b`'s `output` if it runs this tick (profiling off: the caller checked).
    #[inline(always)]
    pub fn output_unprofiled(&mut self, b: usize) {
        let slot = &mut self.slots[b];
        if slot.period == 1 {
            return Self::call_output(slot, &mut self.signals, &mut self.event_flags, &self.tick);
        }
        if self.k.is_multiple_of(slot.period) {
            let tick = Tick {
                k: self.k,
                t: self.t,
                dt: slot.dt,
            };
            Self::call_output(slot, &mut self.signals, &mut self.event_flags, &tick);
        }
    }

    #[inline(never)]
    fn output_profiled(&mut self, b: usize) {
        let t0 = std::time::Instant::now();
        self.output_inner(b);
        if let Some(p) = self.profile.as_mut() {
            p.this_tick[b] += t0.elapsed().as_nanos() as u64;
        }
    }

    #[inline(always)]
    fn output_inner(&mut self, b: usize) {
        let slot = &mut self.slots[b];
        let tick = Tick {
            k: self.k,
            t: self.t,
            dt: slot.dt,
        };
        Self::call_output(slot, &mut self.signals, &mut self.event_flags, &tick);
    }

    /// One `output` call: the storage split around the block's outputs, the call, the
    /// non-finite scan and the block's same-block wires.
    #[inline(always)]
    fn call_output(slot: &mut Slot, signals: &mut [Signal], event_flags: &mut [bool], tick: &Tick) {
        let (start, end) = (slot.start, slot.end);
        let (lo, rest) = signals.split_at_mut(start);
        let (mine, hi) = rest.split_at_mut(end - start);
        // An input never reads its own block's outputs (same-block wires go through latches).
        let view = Inputs::around(lo, hi, end, &slot.srcs, &slot.connected);
        let flags = &mut event_flags[slot.e0..slot.e1];
        slot.block.output(
            tick,
            &view,
            &mut Outputs::new(mine),
            &mut Events::new(flags),
        );
        // The framework's own event, last in the block's list: a non-finite number on an output.
        if !all_finite(mine) {
            flags[flags.len() - 1] = true;
        }
        for l in slot.latches.iter() {
            hi[l.dst - end].copy_from(&mine[l.src - start]);
        }
    }

    /// Runs `update` of every block that has one and is active this tick.
    pub fn update_phase(&mut self) {
        if self.profile.is_some() {
            for i in 0..self.updating.len() {
                let b = self.updating[i];
                if self.active(b) {
                    self.update_profiled(b);
                }
            }
            return;
        }
        for &b in self.updating.iter() {
            let slot = &mut self.slots[b];
            if slot.period == 1 {
                Self::call_update(slot, &self.signals, &mut self.event_flags, &self.tick);
            } else if self.k.is_multiple_of(slot.period) {
                let tick = Tick {
                    k: self.k,
                    t: self.t,
                    dt: slot.dt,
                };
                Self::call_update(slot, &self.signals, &mut self.event_flags, &tick);
            }
        }
    }

    #[inline(never)]
    fn update_profiled(&mut self, b: usize) {
        let t0 = std::time::Instant::now();
        let slot = &mut self.slots[b];
        let tick = Tick {
            k: self.k,
            t: self.t,
            dt: slot.dt,
        };
        Self::call_update(slot, &self.signals, &mut self.event_flags, &tick);
        if let Some(p) = self.profile.as_mut() {
            p.this_tick[b] += t0.elapsed().as_nanos() as u64;
        }
    }

    /// One `update` call: the view of the storage around the block's outputs, the call.
    #[inline(always)]
    fn call_update(slot: &mut Slot, signals: &[Signal], event_flags: &mut [bool], tick: &Tick) {
        let (lo, rest) = signals.split_at(slot.start);
        let hi = &rest[slot.end - slot.start..];
        let view = Inputs::around(lo, hi, slot.end, &slot.srcs, &slot.connected);
        slot.block.update(
            tick,
            &view,
            &mut Events::new(&mut event_flags[slot.e0..slot.e1]),
        );
    }

    /// Iterates the blocks of fixed-point loop `li` until no output moves by more than its
    /// tolerance (or `max_iterations`); an error when it does not converge and the loop does not
    /// record non-convergence.
    pub fn fixed_point(
        &mut self,
        li: usize,
        lp: &FixedPointLoop,
        stats: &mut LoopStats,
    ) -> Result<(), RunError> {
        let mut converged = false;
        let mut iterations = 0;
        while iterations < lp.max_iterations {
            iterations += 1;
            let mut j = 0;
            for &b in &lp.blocks {
                for g in self.offsets[b]..self.offsets[b + 1] {
                    self.loop_scratch[li][j].copy_from(&self.signals[g]);
                    j += 1;
                }
            }
            for &b in &lp.blocks {
                self.output_if_active(b);
            }
            let mut change = 0.0f64;
            let mut j = 0;
            for &b in &lp.blocks {
                for g in self.offsets[b]..self.offsets[b + 1] {
                    change = change.max(self.loop_scratch[li][j].max_abs_diff(&self.signals[g]));
                    j += 1;
                }
            }
            if change <= lp.tolerance {
                converged = true;
                break;
            }
        }
        stats.total_iterations += iterations as u64;
        stats.max_iterations = stats.max_iterations.max(iterations);
        stats.last_iterations = iterations;
        if !converged {
            stats.nonconverged_ticks += 1;
            if !lp.record {
                return Err(RunError {
                    tick: self.k,
                    t: self.t,
                    message: format!(
                        "loop `{}` did not converge: its outputs still moved by more than the tolerance {:e} after {} iterations \
                         (the loop gain may be ≥ 1); raise max_iterations, change the gains, or set on_nonconvergence = \"record\"",
                        lp.name, lp.tolerance, lp.max_iterations
                    ),
                });
            }
        }
        Ok(())
    }

    /// Latches the delayed wires, closes the profile's tick and counts this tick's events.
    pub fn end_tick(&mut self) {
        for d in &self.delays {
            let (src, ring) = self.signals.split_at_mut(d.base);
            ring[(self.k % d.len) as usize].copy_from(&src[d.src]);
        }
        if let Some(p) = self.profile.as_mut() {
            for b in 0..p.this_tick.len() {
                if self.k.is_multiple_of(self.periods[b])
                    && p.samples[b].len() < p.samples[b].capacity()
                {
                    p.samples[b].push(p.this_tick[b].min(u32::MAX as u64) as u32);
                }
                p.this_tick[b] = 0;
            }
        }
        // Branch-free (and vectorisable): a count goes up by 1 in each tick its flag was raised.
        for (f, c) in self
            .event_flags
            .iter_mut()
            .zip(self.event_counts.iter_mut())
        {
            *c += *f as u64;
            *f = false;
        }
    }

    /// Allocates the per-block timing buffers for a run of `ticks` ticks.
    pub fn enable_profiling(&mut self, ticks: u64) {
        let n = self.slots.len();
        let ticks = ticks as usize;
        self.profile = Some(Profile {
            this_tick: vec![0; n],
            samples: (0..n)
                .map(|b| Vec::with_capacity(ticks / self.periods[b] as usize + 1))
                .collect(),
        });
    }
}

#[cfg(test)]
mod tests {
    use super::all_finite;
    use crate::signal::Signal;

    #[test]
    fn the_scan_flags_exactly_the_non_finite_values() {
        let v = |x: &[f64]| Signal::Vector(x.to_vec());
        let extremes = [f64::MAX, f64::MIN, f64::MIN_POSITIVE, 5e-324, -0.0, 0.0];
        assert!(all_finite(&[v(&extremes), v(&[]), v(&[1.0, -2.0])]));
        for bad in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN, -f64::NAN] {
            assert!(!all_finite(&[v(&[1.0]), v(&[0.0, bad, 3.0])]), "{bad}");
        }
        // Non-vector signals are not scanned.
        assert!(all_finite(&[Signal::default()]));
    }
}
