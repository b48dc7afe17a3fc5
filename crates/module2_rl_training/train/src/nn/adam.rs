//! Adam over one flat parameter vector, with global gradient-norm clipping fused into the update.

use serde::{Deserialize, Serialize};

/// Adam with PyTorch's semantics (`torch.optim.Adam`, no weight decay, no amsgrad): bias-corrected
/// moments and `eps` added to `sqrt(v_hat)`. `lr` may be changed between steps (e.g. by an
/// adaptive learning-rate schedule); `t` counts the steps taken.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Adam {
    pub lr: f32,
    pub beta1: f32,
    pub beta2: f32,
    pub eps: f32,
    pub t: u64,
    /// First moment (running mean of the gradient).
    pub m: Vec<f32>,
    /// Second moment (running mean of the squared gradient).
    pub v: Vec<f32>,
}

/// Numbers per block of the norm sums (lane-wise f32 sums per block, blocks summed in f64).
const NORM_BLOCK: usize = 1024;
const LANES: usize = 8;

/// Sum of squares of a block, in `LANES` independent f32 lanes (so the loop vectorises).
#[inline(always)]
fn block_sum_sq(x: &[f32]) -> f64 {
    let mut acc = [0.0f32; LANES];
    let mut it = x.chunks_exact(LANES);
    for c in &mut it {
        for k in 0..LANES {
            acc[k] += c[k] * c[k];
        }
    }
    let mut s: f64 = acc.iter().map(|&a| a as f64).sum();
    for &r in it.remainder() {
        s += (r as f64) * (r as f64);
    }
    s
}

/// The global L2 norm of a flat gradient (as `torch.nn.utils.clip_grad_norm_` computes it over
/// all parameters), accumulated in f64 across blocks.
pub fn grad_norm(grad: &[f32]) -> f32 {
    grad.chunks(NORM_BLOCK)
        .map(block_sum_sq)
        .sum::<f64>()
        .sqrt() as f32
}

/// The factor `torch.nn.utils.clip_grad_norm_` multiplies the gradients by:
/// `min(max_norm / (norm + 1e-6), 1)`.
pub fn clip_coefficient(norm: f32, max_norm: f32) -> f32 {
    let coef = max_norm as f64 / (norm as f64 + 1e-6);
    coef.min(1.0) as f32
}

/// Scales `grad` in place so that its global L2 norm is at most `max_norm` (torch semantics,
/// see [`clip_coefficient`]); returns the norm before clipping. A non-finite norm makes the
/// gradient non-finite too (as in torch without `error_if_nonfinite`).
pub fn clip_grad_norm(grad: &mut [f32], max_norm: f32) -> f32 {
    let norm = grad_norm(grad);
    let c = clip_coefficient(norm, max_norm);
    for g in grad.iter_mut() {
        *g *= c;
    }
    norm
}

impl Adam {
    /// Betas 0.9 / 0.999, eps 1e-8 (PyTorch's defaults), zero moments, `t = 0`.
    pub fn new(num_params: usize, lr: f32) -> Self {
        Adam {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            t: 0,
            m: vec![0.0; num_params],
            v: vec![0.0; num_params],
        }
    }

    /// Number of parameters this optimiser is for.
    pub fn len(&self) -> usize {
        self.m.len()
    }

    pub fn is_empty(&self) -> bool {
        self.m.is_empty()
    }

    /// Forgets the moments and the step count (keeps the hyper-parameters).
    pub fn reset(&mut self) {
        self.t = 0;
        self.m.fill(0.0);
        self.v.fill(0.0);
    }

    /// One step; if `max_grad_norm` is Some, first scales `grad` so its global L2 norm is at most
    /// that (`torch.nn.utils.clip_grad_norm_` semantics), fused into the same pass. Returns the
    /// pre-clip norm. `grad` itself is not modified.
    ///
    /// Without clipping this is a single pass over the vectors (the norm is summed while
    /// updating); with clipping it is one read of `grad` for the norm, then the fused pass.
    ///
    /// # Panics
    /// If `params`, `grad` and the moments differ in length.
    pub fn step(&mut self, params: &mut [f32], grad: &[f32], max_grad_norm: Option<f32>) -> f32 {
        assert_eq!(
            params.len(),
            self.m.len(),
            "Adam: params and moments differ in length"
        );
        assert_eq!(
            grad.len(),
            self.m.len(),
            "Adam: grad and moments differ in length"
        );
        assert_eq!(self.v.len(), self.m.len(), "Adam: m and v differ in length");
        self.t += 1;
        // torch: bias_correction1 = 1 - beta1^t, step_size = lr / bias_correction1,
        // denom = sqrt(v) / sqrt(bias_correction2) + eps, param -= step_size * m / denom.
        let t = self.t as f64;
        let bc1 = 1.0 - (self.beta1 as f64).powf(t);
        let bc2 = 1.0 - (self.beta2 as f64).powf(t);
        let k = Consts {
            step_size: (self.lr as f64 / bc1) as f32,
            inv_bc2_sqrt: (1.0 / bc2.sqrt()) as f32,
            eps: self.eps,
            // 1 - beta computed in f64, so it is the f32 nearest to 1 - beta (f32 arithmetic
            // would give 0.00099998713 for beta2 = 0.999).
            one_m_b1: (1.0 - self.beta1 as f64) as f32,
            beta2: self.beta2,
            one_m_b2: (1.0 - self.beta2 as f64) as f32,
        };
        match max_grad_norm {
            Some(max) => {
                let norm = grad_norm(grad);
                let scale = clip_coefficient(norm, max);
                self.update(params, grad, scale, &k, false);
                norm
            }
            None => self.update(params, grad, 1.0, &k, true).sqrt() as f32,
        }
    }

    /// The fused pass: scale the gradient, update both moments and the parameters; with
    /// `sum_sq` also returns the sum of squares of the (unscaled) gradient.
    fn update(
        &mut self,
        params: &mut [f32],
        grad: &[f32],
        scale: f32,
        k: &Consts,
        sum_sq: bool,
    ) -> f64 {
        let mut total = 0.0f64;
        let blocks = params
            .chunks_mut(NORM_BLOCK)
            .zip(grad.chunks(NORM_BLOCK))
            .zip(self.m.chunks_mut(NORM_BLOCK))
            .zip(self.v.chunks_mut(NORM_BLOCK));
        for (((p, g), m), v) in blocks {
            if sum_sq {
                total += block_sum_sq(g);
            }
            for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
                let g = g * scale;
                // exp_avg.lerp_(grad, 1 - beta1)
                *m += k.one_m_b1 * (g - *m);
                // exp_avg_sq.mul_(beta2).addcmul_(grad, grad, 1 - beta2)
                *v = *v * k.beta2 + k.one_m_b2 * g * g;
                let denom = v.sqrt() * k.inv_bc2_sqrt + k.eps;
                *p -= k.step_size * (*m / denom);
            }
        }
        total
    }
}

struct Consts {
    step_size: f32,
    inv_bc2_sqrt: f32,
    eps: f32,
    one_m_b1: f32,
    beta2: f32,
    one_m_b2: f32,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn norm64(x: &[f32]) -> f64 {
        x.iter()
            .map(|&a| (a as f64) * (a as f64))
            .sum::<f64>()
            .sqrt()
    }

    #[test]
    fn one_step_matches_pytorch_formula() {
        let p0 = [0.5f32, -1.0, 2.0, 0.0, 3.0];
        let g = [0.1f32, -0.2, 0.0, 4.0, -1e-3];
        let lr = 3e-4f32;
        let mut adam = Adam::new(5, lr);
        let mut p = p0;
        let norm = adam.step(&mut p, &g, None);
        assert!((norm as f64 - norm64(&g)).abs() < 1e-6);
        assert_eq!(adam.t, 1);
        for i in 0..5 {
            // By hand, in f64 (with the f32 betas): m = (1 - b1) g, v = (1 - b2) g^2,
            // m_hat = m / (1 - b1), v_hat = v / (1 - b2), p1 = p0 - lr * m_hat / (sqrt(v_hat) + eps).
            let (b1, b2) = (0.9f32 as f64, 0.999f32 as f64);
            let gi = g[i] as f64;
            let m = (1.0 - b1) * gi;
            let v = (1.0 - b2) * gi * gi;
            let m_hat = m / (1.0 - b1);
            let v_hat = v / (1.0 - b2);
            let want = p0[i] as f64 - lr as f64 * m_hat / (v_hat.sqrt() + 1e-8);
            assert!(
                (p[i] as f64 - want).abs() < 1e-7,
                "param {i}: {} vs {want}",
                p[i]
            );
            assert!((adam.m[i] as f64 - m).abs() <= 1e-6 * m.abs());
            assert!((adam.v[i] as f64 - v).abs() <= 1e-6 * v.abs());
        }
        // The first step moves every parameter with a nonzero gradient by about lr.
        assert!((p0[0] - p[0] - lr).abs() < 1e-6);
        assert_eq!(p[2], p0[2]);

        // A second step with another gradient and a changed lr, against the recurrences.
        let g2 = [-0.3f32, 0.1, 0.5, 1.0, 0.0];
        let lr2 = 1e-3f32;
        adam.lr = lr2;
        let p1 = p;
        adam.step(&mut p, &g2, None);
        for i in 0..5 {
            let (b1, b2) = (0.9f32 as f64, 0.999f32 as f64);
            let (a, b) = (g[i] as f64, g2[i] as f64);
            let m = b1 * ((1.0 - b1) * a) + (1.0 - b1) * b;
            let v = b2 * ((1.0 - b2) * a * a) + (1.0 - b2) * b * b;
            let m_hat = m / (1.0 - b1.powi(2));
            let v_hat = v / (1.0 - b2.powi(2));
            let want = p1[i] as f64 - lr2 as f64 * m_hat / (v_hat.sqrt() + 1e-8);
            assert!(
                (p[i] as f64 - want).abs() < 2e-7,
                "step 2 param {i}: {} vs {want}",
                p[i]
            );
        }
    }

    #[test]
    fn clipping_scales_to_max_norm_and_returns_pre_clip_norm() {
        // A gradient of norm 10 (3-4-0 scaled, plus zeros), spread over several norm blocks.
        let n = 3000;
        let mut g = vec![0.0f32; n];
        g[0] = 6.0;
        g[1500] = 8.0;
        assert!((norm64(&g) - 10.0).abs() < 1e-9);

        let mut gc = g.clone();
        let pre = clip_grad_norm(&mut gc, 1.0);
        assert!((pre - 10.0).abs() < 1e-5, "pre-clip norm {pre}");
        assert!(
            (norm64(&gc) - 1.0).abs() < 1e-6,
            "clipped norm {}",
            norm64(&gc)
        );
        // torch's coefficient: max / (norm + 1e-6).
        assert!((gc[0] as f64 - 6.0 / (10.0 + 1e-6)).abs() < 1e-7);

        // Below the limit nothing changes (the coefficient is clamped at 1).
        let mut gs = g.clone();
        assert!((clip_grad_norm(&mut gs, 100.0) - 10.0).abs() < 1e-5);
        assert_eq!(gs, g);

        // Fused into Adam: after one step m = (1 - beta1) * clipped grad, so |m| = 0.1.
        let mut adam = Adam::new(n, 1e-3);
        let mut p = vec![1.0f32; n];
        let ret = adam.step(&mut p, &g, Some(1.0));
        assert!((ret - 10.0).abs() < 1e-5, "returned {ret}");
        assert!(
            (norm64(&adam.m) - 0.1).abs() < 1e-7,
            "|m| = {}",
            norm64(&adam.m)
        );
        let want_m = 0.1 * 8.0 / (10.0 + 1e-6);
        assert!((adam.m[1500] as f64 - want_m).abs() < 1e-6 * want_m);
        // And it equals an unclipped step on the pre-clipped gradient.
        let mut adam2 = Adam::new(n, 1e-3);
        let mut p2 = vec![1.0f32; n];
        adam2.step(&mut p2, &gc, None);
        assert_eq!(p, p2);
        assert_eq!(adam.m, adam2.m);
        assert_eq!(adam.v, adam2.v);
        // The caller's gradient is untouched.
        assert_eq!(g[1500], 8.0);
    }

    #[test]
    fn grad_norm_is_accurate_over_many_blocks() {
        let g: Vec<f32> = (0..100_003)
            .map(|i| ((i * 7919) % 1000) as f32 * 1e-3 - 0.5)
            .collect();
        let got = grad_norm(&g) as f64;
        let want = norm64(&g);
        assert!((got - want).abs() < 1e-6 * want, "{got} vs {want}");
        assert_eq!(grad_norm(&[]), 0.0);
    }

    #[test]
    fn minimises_a_quadratic() {
        // L(p) = 0.5 * sum_i a_i (p_i - c_i)^2, gradient a_i (p_i - c_i).
        let n = 50;
        let a: Vec<f32> = (0..n).map(|i| 0.5 + (i % 7) as f32).collect();
        let c: Vec<f32> = (0..n).map(|i| (i as f32 * 0.37).sin() * 3.0).collect();
        let loss = |p: &[f32]| -> f32 { (0..n).map(|i| 0.5 * a[i] * (p[i] - c[i]).powi(2)).sum() };
        let mut p = vec![0.0f32; n];
        let mut adam = Adam::new(n, 0.05);
        let l0 = loss(&p);
        let mut grad = vec![0.0f32; n];
        for step in 0..2000 {
            for i in 0..n {
                grad[i] = a[i] * (p[i] - c[i]);
            }
            adam.step(&mut p, &grad, Some(5.0));
            if step == 1000 {
                adam.lr = 0.005;
            }
        }
        let l1 = loss(&p);
        assert!(l1 < 1e-6 * l0, "loss {l0} -> {l1}");
        for i in 0..n {
            assert!((p[i] - c[i]).abs() < 1e-2, "p[{i}] = {} vs {}", p[i], c[i]);
        }
    }

    #[test]
    fn reset_and_lengths() {
        let mut adam = Adam::new(3, 0.1);
        let mut p = [1.0f32; 3];
        adam.step(&mut p, &[1.0, 1.0, 1.0], None);
        assert!(adam.m.iter().all(|&m| m != 0.0));
        adam.reset();
        assert_eq!(adam, Adam::new(3, 0.1));
        assert_eq!(adam.len(), 3);
    }
}
