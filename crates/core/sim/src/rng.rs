//! A small, fast, seedable generator (xoshiro256++ seeded by SplitMix64). Our own so that results
//! do not change when a dependency changes its algorithm, and each env can own one stream.

/// Deterministic pseudo-random generator.
#[derive(Debug, Clone)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    /// A generator for `seed` and stream `stream` (e.g. the env index); distinct streams are independent.
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut x = seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(17);
        let mut next = || {
            x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = x;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        Self {
            s: [next(), next(), next(), next()],
        }
    }

    /// The generator's internal state, for snapshots.
    pub fn to_state(&self) -> [u64; 4] {
        self.s
    }

    /// A generator continuing from a saved state.
    pub fn from_state(s: [u64; 4]) -> Self {
        Self { s }
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }

    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform in [-1, 1).
    pub fn symmetric(&mut self) -> f32 {
        2.0 * self.unit() - 1.0
    }

    /// Standard normal (Box-Muller, one of the pair; two draws).
    pub fn normal(&mut self) -> f32 {
        let u = 1.0 - self.unit(); // in (0, 1]: the log stays finite
        let v = self.unit();
        (-2.0 * u.ln()).sqrt() * (std::f32::consts::TAU * v).cos()
    }

    /// `n` draws uniform in [lo, hi).
    pub fn uniform_vec(&mut self, n: usize, lo: f32, hi: f32) -> Vec<f32> {
        (0..n).map(|_| self.uniform(lo, hi)).collect()
    }

    /// Uniform integer in [0, n); n must be positive.
    pub fn below(&mut self, n: usize) -> usize {
        (((self.next_u64() >> 32) * n as u64) >> 32) as usize
    }
}

#[cfg(test)]
mod tests {
    use super::Rng;
    use proptest::prelude::{any, prop_assert, proptest};

    proptest! {
        #[test]
        fn uniform_stays_in_range(seed in any::<u64>(), lo in -100.0f32..100.0, width in 0.001f32..50.0) {
            let mut r = Rng::new(seed, 3);
            for _ in 0..64 {
                let v = r.uniform(lo, lo + width);
                prop_assert!(v >= lo && v <= lo + width);
            }
        }

        #[test]
        fn normal_draws_are_finite_with_unit_moments(seed in any::<u64>()) {
            let mut r = Rng::new(seed, 5);
            let x: Vec<f64> = (0..4000).map(|_| r.normal() as f64).collect();
            prop_assert!(x.iter().all(|v| v.is_finite()));
            let mean = x.iter().sum::<f64>() / 4000.0;
            let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 3999.0;
            // Five standard errors: 5 / sqrt(4000) for the mean, about 5 sqrt(2 / 4000) for the variance.
            prop_assert!(mean.abs() < 0.08 && (var - 1.0).abs() < 0.12, "mean {mean} var {var}");
        }

        #[test]
        fn below_stays_below(seed in any::<u64>(), n in 1usize..1000) {
            let mut r = Rng::new(seed, 0);
            for _ in 0..64 { prop_assert!(r.below(n) < n); }
        }
    }

    #[test]
    fn streams_differ_and_repeat() {
        let a: Vec<u64> = (0..4)
            .map({
                let mut r = Rng::new(7, 0);
                move |_| r.next_u64()
            })
            .collect();
        let b: Vec<u64> = (0..4)
            .map({
                let mut r = Rng::new(7, 1);
                move |_| r.next_u64()
            })
            .collect();
        let a2: Vec<u64> = (0..4)
            .map({
                let mut r = Rng::new(7, 0);
                move |_| r.next_u64()
            })
            .collect();
        assert_ne!(a, b);
        assert_eq!(a, a2);
        let mean: f32 = {
            let mut r = Rng::new(1, 0);
            (0..20000).map(|_| r.unit()).sum::<f32>() / 20000.0
        };
        assert!((mean - 0.5).abs() < 0.01, "mean {mean}");
    }
}
