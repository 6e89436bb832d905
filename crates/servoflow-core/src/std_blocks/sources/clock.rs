//! `clock`: out = t = k·dt.

use crate::block::{Block, Events, Inputs, Out, Outputs, Port, Ports, Tick};
use crate::registry::BlockType;

/// The simulation time as a signal: out_k = t_k = k·dt (s).
pub struct Clock {
    ports: Ports,
    y: Out,
}

impl Clock {
    /// A clock source.
    pub fn new() -> Self {
        let mut ports = Ports::new();
        let y = ports.output(Port::scalar("out", "time t (s)"), &[]);
        Clock { ports, y }
    }
}

impl Default for Clock {
    fn default() -> Self {
        Clock::new()
    }
}

pub(crate) fn block_type() -> BlockType {
    BlockType::with_schema("clock", "Clock: out = t = k·dt (s).", Vec::new(), |_| {
        Ok(Box::new(Clock::new()))
    })
}

impl Block for Clock {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, t: &Tick, _: &Inputs, out: &mut Outputs, _: &mut Events) {
        out.set_scalar(self.y, t.t);
    }
}

#[cfg(test)]
mod tests {
    use crate::std_blocks::util::test_util::{harness, run};

    #[test]
    fn outputs_the_time() {
        let mut h = harness(&super::block_type(), "", 0.25, 1);
        let ys = run(&mut h, &vec![vec![]; 5]);
        assert_eq!(ys.concat(), [0.0, 0.25, 0.5, 0.75, 1.0]);
    }
}
