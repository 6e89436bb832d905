//! A small seeded generator (SplitMix64) with Gaussian samples: deterministic, allocation-free.

/// SplitMix64 with a cached Box–Muller pair.
#[derive(Clone, Debug)]
pub(crate) struct Rng {
    state: u64,
    spare: Option<f64>,
}

impl Rng {
    /// A generator seeded with `seed`.
    pub(crate) fn new(seed: u64) -> Self {
        Rng {
            state: seed ^ 0x853c_49e6_748f_ea9b,
            spare: None,
        }
    }
    /// The next 64 random bits.
    pub(crate) fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub(crate) fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Standard normal.
    pub(crate) fn gauss(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

#[cfg(test)]
mod tests {
    use super::Rng;

    /// SplitMix64 (state += 0x9e37…7c15; two xor-shift-multiply rounds; a final xor-shift) from
    /// the state seed ^ 0x853c…ea9b: the first outputs for seed 42, computed independently with
    /// Python's arbitrary-precision integers.
    #[test]
    fn the_stream_is_splitmix64() {
        let mut r = Rng::new(42);
        assert_eq!(r.next_u64(), 0x8af8_3d76_e8c9_bbac);
        assert_eq!(r.next_u64(), 0xa88e_81ee_4b24_5ee1);
        assert_eq!(r.next_u64(), 0x0626_fc7d_19db_5de6);
        // uniform = the top 53 bits / 2⁵³.
        let mut r = Rng::new(42);
        assert_eq!(r.uniform(), 0.5428503432565667);
        assert_eq!(r.uniform(), 0.6584244925280854);
    }

    /// Box–Muller on the first two uniforms (u1, u2): r = √(−2 ln u1), the pair r cos 2πu2 then
    /// r sin 2πu2 (the cached spare), then a new pair.
    #[test]
    fn gauss_is_box_muller_with_a_cached_spare() {
        let (u1, u2): (f64, f64) = (0.5428503432565667, 0.6584244925280854);
        let r = (-2.0 * u1.ln()).sqrt();
        let a = std::f64::consts::TAU * u2;
        let mut g = Rng::new(42);
        assert!((g.gauss() - r * a.cos()).abs() < 1e-15);
        assert!((g.gauss() - r * a.sin()).abs() < 1e-15);
        let mut u = Rng::new(42);
        for _ in 0..2 {
            u.next_u64();
        }
        let (v1, v2) = (u.uniform(), u.uniform());
        let r = (-2.0 * v1.ln()).sqrt();
        assert!((g.gauss() - r * (std::f64::consts::TAU * v2).cos()).abs() < 1e-15);
        // Moments over 200 000 samples: the standard errors are 0.0022 (mean) and 0.0032
        // (variance); 5 of them bound both.
        let mut g = Rng::new(7);
        let n = 200_000;
        let (mut s, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let x = g.gauss();
            s += x;
            s2 += x * x;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 5.0 * 0.0022, "{mean}");
        assert!((var - 1.0).abs() < 5.0 * 0.0032, "{var}");
    }
}
