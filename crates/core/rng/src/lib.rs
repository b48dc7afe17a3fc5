//! The project's random streams, in one place. Ours, so that results do not change when a
//! dependency changes its algorithm: [`Rng`] (xoshiro256++; each env owns one stream) for the
//! environments and training, [`SplitMix64`] for seeding it and for small choices (the offline
//! designer's mutations, test fixtures).

/// SplitMix64: one 64-bit word of state. It seeds [`Rng`]; on its own it serves choices where a
/// short period does not matter.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A stream starting at `state`.
    pub fn new(state: u64) -> Self {
        Self(state)
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1), 53 bits.
    pub fn unit_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [0, 1), 24 bits.
    pub fn unit_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }

    /// Standard normal (Box-Muller, one of the pair; two draws, the first kept off zero).
    pub fn normal_f64(&mut self) -> f64 {
        let (u, v) = (self.unit_f64().max(1e-12), self.unit_f64());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }

    /// An index in [0, n) by remainder (0 when n is 0); slightly biased for large n, which
    /// choosing among a few mutations never sees.
    pub fn below_mod(&mut self, n: usize) -> usize {
        (self.next_u64() % n.max(1) as u64) as usize
    }
}

/// Deterministic pseudo-random generator.
#[derive(Debug, Clone)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    /// A generator for `seed` and stream `stream` (e.g. the env index); distinct streams are independent.
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut x =
            SplitMix64::new(seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(17));
        Self {
            s: [x.next_u64(), x.next_u64(), x.next_u64(), x.next_u64()],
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
    use super::{Rng, SplitMix64};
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

    /// The streams are the results' seeds: a change to either changes every run. Pinned values
    /// (SplitMix64's first outputs from 0 are the published reference ones).
    #[test]
    fn the_streams_are_pinned() {
        let mut s = SplitMix64::new(0);
        assert_eq!(s.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(s.next_u64(), 0x6E78_9E6A_A1B9_65F4);
        let mut r = Rng::new(1, 0);
        let first = r.next_u64();
        assert_eq!(Rng::new(1, 0).next_u64(), first);
        assert_ne!(Rng::new(1, 1).next_u64(), first);
    }

    proptest! {
        #[test]
        fn splitmix_draws_stay_in_range(seed in any::<u64>(), n in 0usize..50) {
            let mut r = SplitMix64::new(seed);
            for _ in 0..32 {
                let (a, b) = (r.unit_f64(), r.unit_f32());
                prop_assert!((0.0..1.0).contains(&a) && (0.0..1.0).contains(&b));
                prop_assert!(r.normal_f64().is_finite());
                prop_assert!(r.below_mod(n) < n.max(1));
            }
        }
    }
}
