//! Empirical observation normaliser (rsl_rl `EmpiricalNormalization`): running mean and variance,
//! `(x - mean) / (std + eps)`, updated with every batch collected while training.
use anybipe_sim::codec::{Codec, CodecError, Reader, Writer};

/// Running statistics of one observation vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Normalizer {
    pub mean: Vec<f64>,
    pub var: Vec<f64>,
    pub count: f64,
    pub eps: f32,
    /// When false the normaliser is the identity (the config switched it off).
    pub enabled: bool,
}

impl Normalizer {
    pub fn new(n: usize, enabled: bool) -> Self {
        Self {
            mean: vec![0.0; n],
            var: vec![1.0; n],
            count: 0.0,
            eps: 1e-2,
            enabled,
        }
    }

    /// Folds a batch [batch x n] into the statistics (parallel-variance formula).
    pub fn update(&mut self, x: &[f32], batch: usize) {
        if !self.enabled || batch == 0 {
            return;
        }
        let n = self.mean.len();
        let b = batch as f64;
        let total = self.count + b;
        for j in 0..n {
            let (mut s, mut s2) = (0.0f64, 0.0f64);
            for i in 0..batch {
                let v = x[i * n + j] as f64;
                s += v;
                s2 += v * v;
            }
            let bm = s / b;
            let bv = (s2 / b - bm * bm).max(0.0);
            let delta = bm - self.mean[j];
            let m2 = self.var[j] * self.count + bv * b + delta * delta * self.count * b / total;
            self.mean[j] += delta * b / total;
            self.var[j] = m2 / total;
        }
        self.count = total;
    }

    /// Normalises a batch into `out`.
    pub fn apply(&self, x: &[f32], out: &mut Vec<f32>) {
        out.clear();
        if !self.enabled {
            out.extend_from_slice(x);
            return;
        }
        let n = self.mean.len();
        let (mean, inv) = self.mean_and_inv_std();
        out.extend(
            x.iter()
                .enumerate()
                .map(|(k, v)| (v - mean[k % n]) * inv[k % n]),
        );
    }

    /// Mean and 1/(std + eps) as f32.
    pub fn mean_and_inv_std(&self) -> (Vec<f32>, Vec<f32>) {
        (
            self.mean.iter().map(|m| *m as f32).collect(),
            self.var
                .iter()
                .map(|v| 1.0 / (v.sqrt() as f32 + self.eps))
                .collect(),
        )
    }

    /// Mean and std as f32 (for the ONNX export, which divides by std + eps).
    pub fn mean_and_std(&self) -> (Vec<f32>, Vec<f32>) {
        if !self.enabled {
            return (
                vec![0.0; self.mean.len()],
                vec![1.0 - self.eps; self.mean.len()],
            );
        }
        (
            self.mean.iter().map(|m| *m as f32).collect(),
            self.var.iter().map(|v| v.sqrt() as f32).collect(),
        )
    }
}

impl Codec for Normalizer {
    fn put(&self, w: &mut Writer) {
        w.put(&self.mean)
            .put(&self.var)
            .put(&self.count)
            .put(&self.eps)
            .put(&self.enabled);
    }
    fn get(r: &mut Reader) -> Result<Self, CodecError> {
        Ok(Self {
            mean: r.get()?,
            var: r.get()?,
            count: r.get()?,
            eps: r.get()?,
            enabled: r.get()?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::{prop, prop_assert, proptest};

    proptest! {
        #[test]
        fn batched_updates_match_the_statistics_of_all_data(data in prop::collection::vec(-50.0f32..50.0, 6..120)) {
            let n = 3;
            let rows = data.len() / n;
            let data = &data[..rows * n];
            let mut norm = Normalizer::new(n, true);
            let half = rows / 2;
            norm.update(&data[..half * n], half);
            norm.update(&data[half * n..], rows - half);
            for j in 0..n {
                let col: Vec<f64> = (0..rows).map(|i| data[i * n + j] as f64).collect();
                let mean = col.iter().sum::<f64>() / rows as f64;
                let var = col.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / rows as f64;
                prop_assert!((norm.mean[j] - mean).abs() < 1e-6 * (1.0 + mean.abs()));
                prop_assert!((norm.var[j] - var).abs() < 1e-5 * (1.0 + var));
            }
        }
    }

    #[test]
    fn disabled_is_the_identity() {
        let mut n = Normalizer::new(2, false);
        n.update(&[5.0, 6.0], 1);
        let mut out = Vec::new();
        n.apply(&[1.0, 2.0], &mut out);
        assert_eq!(out, vec![1.0, 2.0]);
    }
}
