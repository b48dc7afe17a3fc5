//! A random actor MLP and a plain-Rust forward of it (f64 accumulation): what the exporter is
//! given and what its ONNX must compute. One fixture for the crate's unit tests and its Python
//! cross-checks; both include this file with `#[path]` and import `ActorExport`,
//! `OnnxActivation` and `Rng` (anybipe-rng's) beside it.
use super::{ActorExport, OnnxActivation, Rng};

/// An actor's parameters in the exporter's layout, its observation normaliser and names.
pub struct Actor {
    pub sizes: Vec<usize>,
    pub activation: OnnxActivation,
    pub params: Vec<f32>,
    pub mean: Vec<f32>,
    pub std: Vec<f32>,
    pub eps: f32,
    pub clip: Option<f32>,
    pub names: Vec<String>,
}

impl Actor {
    pub fn random(
        sizes: &[usize],
        activation: OnnxActivation,
        clip: Option<f32>,
        seed: u64,
    ) -> Self {
        let mut rng = Rng::new(seed, 0);
        let mut params = Vec::new();
        for w in sizes.windows(2) {
            let s = 1.7 / (w[0] as f32).sqrt();
            params.extend(rng.uniform_vec(w[0] * w[1], -s, s));
            params.extend(rng.uniform_vec(w[1], -0.3, 0.3));
        }
        let n = sizes[0];
        Actor {
            sizes: sizes.to_vec(),
            activation,
            params,
            mean: rng.uniform_vec(n, -1.0, 1.0),
            std: rng.uniform_vec(n, 0.2, 2.0),
            eps: 1e-2,
            clip,
            names: (0..n).map(|i| format!("obs_{i}")).collect(),
        }
    }

    pub fn export(&self) -> ActorExport<'_> {
        ActorExport {
            sizes: &self.sizes,
            activation: self.activation,
            params: &self.params,
            obs_mean: &self.mean,
            obs_std: &self.std,
            eps: self.eps,
            obs_clip: self.clip,
            input_names_doc: &self.names,
        }
    }

    /// Plain-Rust reference forward (f64 accumulation) of `batch` rows.
    pub fn forward(&self, obs: &[f32]) -> Vec<f32> {
        let n = self.sizes[0];
        let mut out = Vec::new();
        for x in obs.chunks(n) {
            let mut h: Vec<f64> = (0..n)
                .map(|i| {
                    let v = (x[i] as f64 - self.mean[i] as f64) / (self.std[i] + self.eps) as f64;
                    self.clip.map_or(v, |c| v.clamp(-c as f64, c as f64))
                })
                .collect();
            let mut off = 0;
            let layers = self.sizes.len() - 1;
            for l in 0..layers {
                let (ni, no) = (self.sizes[l], self.sizes[l + 1]);
                let w = &self.params[off..off + ni * no];
                let b = &self.params[off + ni * no..off + ni * no + no];
                off += ni * no + no;
                let mut y: Vec<f64> = b.iter().map(|&v| v as f64).collect();
                for i in 0..ni {
                    for j in 0..no {
                        y[j] += h[i] * w[i * no + j] as f64;
                    }
                }
                if l + 1 < layers {
                    for v in &mut y {
                        *v = match self.activation {
                            OnnxActivation::Elu if *v <= 0.0 => v.exp() - 1.0,
                            OnnxActivation::Elu => *v,
                            OnnxActivation::Tanh => v.tanh(),
                            OnnxActivation::Relu => v.max(0.0),
                        };
                    }
                }
                h = y;
            }
            out.extend(h.into_iter().map(|v| v as f32));
        }
        out
    }
}
