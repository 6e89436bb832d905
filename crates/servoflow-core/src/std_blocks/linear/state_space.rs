//! `state_space`: discrete linear state space x_{k+1} = A·x_k + B·u_k, y_k = C·x_k + D·u_k.

use crate::block::{Block, Events, In, Inputs, Out, Outputs, Port, Ports, Setup, Tick};
use crate::registry::{BlockType, BuildError};

/// Most states, inputs or outputs a `state_space` block may have.
pub const MAX_DIMENSION: usize = 1024;

crate::params! {
    /// Parameters of [`StateSpace`]; matrices are arrays of rows.
    pub struct StateSpaceParams {
        /// state matrix A (n × n)
        a: Vec<Vec<f64>> = vec![vec![0.0]], unit = "", max_len = MAX_DIMENSION;
        /// input matrix B (n × m)
        b: Vec<Vec<f64>> = vec![vec![1.0]], unit = "", max_len = MAX_DIMENSION;
        /// output matrix C (p × n)
        c: Vec<Vec<f64>> = vec![vec![1.0]], unit = "", max_len = MAX_DIMENSION;
        /// feedthrough matrix D (p × m; absent: zero)
        d: Option<Vec<Vec<f64>>> = None, unit = "", max_len = MAX_DIMENSION;
        /// initial state x_0 (n numbers; absent: zero)
        initial: Option<Vec<f64>> = None, unit = "", max_len = MAX_DIMENSION;
    }
}

/// Discrete LTI system: out_k = C·x_k + D·in_k, x_{k+1} = A·x_k + B·in_k, x_0 = initial. The
/// input has length m (columns of B), the output p (rows of C). Direct feedthrough iff D has a
/// non-zero entry; the default (A = 0, B = C = 1, no D) is a unit delay.
pub struct StateSpace {
    a: Vec<Vec<f64>>,
    b: Vec<Vec<f64>>,
    c: Vec<Vec<f64>>,
    d: Vec<Vec<f64>>,
    x: Vec<f64>,
    x0: Vec<f64>,
    next: Vec<f64>,
    ports: Ports,
    u: In,
    y: Out,
}

/// Checks that `m` is rows × cols (an empty matrix has 0 rows).
fn shape(name: &str, m: &[Vec<f64>], rows: usize, cols: usize) -> Result<(), BuildError> {
    if m.len() != rows {
        return Err(BuildError::param(
            name,
            format!("has {} rows, expected {rows}", m.len()),
        ));
    }
    if let Some((i, r)) = m.iter().enumerate().find(|(_, r)| r.len() != cols) {
        return Err(BuildError::param(
            name,
            format!("row {i} has {} columns, expected {cols}", r.len()),
        ));
    }
    Ok(())
}

impl StateSpace {
    /// The system (A, B, C, D) with initial state `x0` (None: zeros); dimensions are checked.
    pub fn new(p: StateSpaceParams) -> Result<Self, BuildError> {
        let n = p.a.len();
        if n == 0 {
            return Err(BuildError::param("a", "needs at least one state"));
        }
        shape("a", &p.a, n, n)?;
        let m = p.b.first().map_or(0, Vec::len);
        if m == 0 || m > MAX_DIMENSION {
            return Err(BuildError::param(
                "b",
                format!("needs 1 to {MAX_DIMENSION} columns (one per input)"),
            ));
        }
        shape("b", &p.b, n, m)?;
        let rows = p.c.len();
        if rows == 0 {
            return Err(BuildError::param(
                "c",
                "needs at least one row (one per output)",
            ));
        }
        shape("c", &p.c, rows, n)?;
        let d = p.d.unwrap_or_else(|| vec![vec![0.0; m]; rows]);
        shape("d", &d, rows, m)?;
        let x0 = p.initial.unwrap_or_else(|| vec![0.0; n]);
        if x0.len() != n {
            return Err(BuildError::param(
                "initial",
                format!("has {} elements, expected {n} (one per state)", x0.len()),
            ));
        }
        let mut ports = Ports::new();
        let u = ports.input(Port::vector("in", m, "input u (m = columns of b)"));
        let out = Port::vector("out", rows, "output y = C·x + D·u");
        let y = if d.iter().flatten().any(|v| *v != 0.0) {
            ports.output(out, &[&u])
        } else {
            ports.output(out, &[])
        };
        Ok(StateSpace {
            a: p.a,
            b: p.b,
            c: p.c,
            d,
            x: x0.clone(),
            x0,
            next: vec![0.0; n],
            ports,
            u,
            y,
        })
    }
}

fn dot(r: &[f64], v: &[f64]) -> f64 {
    r.iter().zip(v).map(|(a, b)| a * b).sum()
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "state_space",
        "Discrete state space: out = C·x + D·in, x_{k+1} = A·x + B·in; feedthrough iff D ≠ 0.",
        StateSpace::new,
    )
}

impl Block for StateSpace {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn allocate(&mut self, _: &Setup) -> Result<(), String> {
        self.x.copy_from_slice(&self.x0);
        Ok(())
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        let u = inp.vector(self.u);
        for ((o, c), d) in out.vector(self.y).iter_mut().zip(&self.c).zip(&self.d) {
            *o = dot(c, &self.x) + dot(d, u);
        }
    }
    fn update(&mut self, _: &Tick, inp: &Inputs, _: &mut Events) {
        let u = inp.vector(self.u);
        for ((nx, a), b) in self.next.iter_mut().zip(&self.a).zip(&self.b) {
            *nx = dot(a, &self.x) + dot(b, u);
        }
        std::mem::swap(&mut self.x, &mut self.next);
    }
}

#[cfg(test)]
mod tests {
    use crate::std_blocks::util::test_util::{build, harness, run};

    #[test]
    fn double_integrator_steps_as_its_matrices_say() {
        // x = [pos, vel], dt = 0.5: x+ = [[1, .5], [0, 1]] x + [[0], [.5]] u, y = pos + 0·u.
        let p =
            "a = [[1, 0.5], [0, 1]]\nb = [[0], [0.5]]\nc = [[1, 0]]\nd = [[0]]\ninitial = [1, 0]";
        let mut h = harness(&super::block_type(), p, 0.5, 1);
        let ys = run(&mut h, &vec![vec![vec![2.0]]; 4]).concat();
        // vel: 0, 1, 2, 3; pos: 1, 1, 1.5, 2.5.
        assert_eq!(ys, [1.0, 1.0, 1.5, 2.5]);
        assert!(!h.block.feedthrough(0, 0));
    }

    #[test]
    fn nonzero_d_is_feedthrough() {
        let b = build(&super::block_type(), "d = [[0.5]]").unwrap();
        assert!(b.feedthrough(0, 0));
    }

    #[test]
    fn wrong_dimensions_are_errors_at_the_matrix() {
        let e = build(&super::block_type(), "a = [[1, 0], [0, 1]]")
            .err()
            .unwrap();
        assert_eq!(e.param.as_deref(), Some("b"));
        let e = build(&super::block_type(), "c = [[1, 2]]").err().unwrap();
        assert_eq!(e.param.as_deref(), Some("c"));
        assert!(
            e.message.contains("row 0 has 2 columns, expected 1"),
            "{}",
            e.message
        );
    }
}
