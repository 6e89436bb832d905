//! `white_noise`: out_k ~ N(mean, sigma²), independent per element and tick.

use rand_chacha::rand_core::{Rng as _, SeedableRng as _};
use rand_chacha::ChaCha8Rng;

use crate::block::{Block, Events, Inputs, Out, Outputs, Port, Ports, Setup, Tick};
use crate::registry::BlockType;

crate::params! {
    /// Parameters of [`WhiteNoise`].
    pub struct WhiteNoiseParams {
        /// standard deviation σ of each sample
        sigma: f64 = 1.0, unit = "any", min = 0.0;
        /// mean of each sample
        mean: f64 = 0.0, unit = "any";
        /// vector length of the output
        size: usize = 1, unit = "", min = 1.0, max = crate::limits::MAX_VECTOR_LEN as f64;
    }
}

/// Gaussian white noise: out_k,i = mean + σ·n_k,i with n_k,i independent standard normal draws
/// (Box–Muller from a ChaCha8 stream seeded with `Setup::seed`, the run seed mixed with the
/// instance name, so removing another block reseeds nothing and equal seeds give equal streams).
/// One draw per element per active tick; the output shows the draw of the current tick.
pub struct WhiteNoise {
    sigma: f64,
    mean: f64,
    rng: ChaCha8Rng,
    sample: Vec<f64>,
    ports: Ports,
    y: Out,
}

/// A uniform draw in [0, 1) from 53 random bits.
fn unit(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

impl WhiteNoise {
    /// Fills `sample` with fresh draws, two per Box–Muller pair.
    fn draw(&mut self) {
        let (m, s) = (self.mean, self.sigma);
        for pair in self.sample.chunks_mut(2) {
            let r = (-2.0 * (1.0 - unit(&mut self.rng)).ln()).sqrt();
            let a = std::f64::consts::TAU * unit(&mut self.rng);
            pair[0] = m + s * r * a.cos();
            if let Some(x) = pair.get_mut(1) {
                *x = m + s * r * a.sin();
            }
        }
    }
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "white_noise",
        "Gaussian white noise: out ~ N(mean, sigma²) per element and tick, seeded from the run seed and the block's name.",
        |p: WhiteNoiseParams| {
            let mut ports = Ports::new();
            let y = ports.output(
                Port::vector("out", p.size, "mean + sigma·N(0, 1) draws"),
                &[],
            );
            Ok(WhiteNoise {
                sigma: p.sigma,
                mean: p.mean,
                rng: ChaCha8Rng::seed_from_u64(0),
                sample: vec![0.0; p.size],
                ports,
                y,
            })
        },
    )
}

impl Block for WhiteNoise {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        self.rng = ChaCha8Rng::seed_from_u64(setup.seed);
        self.draw();
        Ok(())
    }
    fn output(&mut self, _: &Tick, _: &Inputs, out: &mut Outputs, _: &mut Events) {
        out.set(self.y, &self.sample);
    }
    fn update(&mut self, _: &Tick, _: &Inputs, _: &mut Events) {
        self.draw();
    }
}

#[cfg(test)]
mod tests {
    use crate::std_blocks::util::test_util::build;
    use crate::testkit::Harness;

    fn draws(seed: u64, params: &str, ticks: usize) -> Vec<f64> {
        let b = build(&super::block_type(), params).unwrap();
        let mut h = Harness::new(b, 0.01, seed).unwrap();
        let mut v = Vec::new();
        for _ in 0..ticks {
            h.step();
            v.extend_from_slice(h.outputs[0].as_vector());
        }
        v
    }

    #[test]
    fn same_seed_same_stream_other_seed_other_stream() {
        let a = draws(3, "size = 3", 20);
        assert_eq!(a.len(), 60);
        assert_eq!(a, draws(3, "size = 3", 20));
        assert_ne!(a, draws(4, "size = 3", 20));
    }

    #[test]
    fn zero_sigma_gives_the_mean() {
        assert!(draws(1, "sigma = 0\nmean = 2.5", 10)
            .iter()
            .all(|x| *x == 2.5));
    }
}
