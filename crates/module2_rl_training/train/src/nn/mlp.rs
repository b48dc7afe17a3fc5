//! The multilayer perceptron: one flat parameter vector, matrix products by `gemm`, bias and
//! activation fused into one pass, and a backward pass that adds into a flat gradient vector.
//! The kernels are in [`super::kernels`], the activations in [`super::activation`].
use super::activation::Activation;
use super::kernels::{
    CHUNK_ROWS, act_grad_bias, bias_act, col_sums, matmul, matmul_nt, matmul_tn_acc,
};
use super::par::Par;
use serde::{Deserialize, Serialize};

/// Errors of [`Mlp::try_new`] and [`Mlp::validate`] (e.g. for a network read from a checkpoint).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NnError {
    #[error("an MLP needs at least an input and an output size, got {0} sizes")]
    TooFewSizes(usize),
    #[error("size {index} of the MLP is zero (sizes {sizes:?})")]
    ZeroSize { index: usize, sizes: Vec<usize> },
    #[error("the parameter vector has {got} numbers, the network needs {expected}")]
    ParamLen { expected: usize, got: usize },
}

/// A fully connected network: Linear -> act -> Linear -> act -> ... -> Linear (last layer linear).
///
/// The struct only describes the shape; the parameters live in one flat `&[f32]` owned by the
/// caller, laid out as [`Mlp::layout`] says.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Mlp {
    /// `[input, hidden..., output]`.
    pub sizes: Vec<usize>,
    pub activation: Activation,
}

/// Scratch buffers for one forward/backward at a given batch size.
///
/// Reused between calls: buffers grow to the largest batch seen and are never shrunk, so after
/// the first call at the largest batch, `forward`/`backward` do not allocate. One workspace
/// belongs to one network at a time (using it for another network is allowed but re-sizes it).
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    /// Batch of the last `forward`.
    pub(super) batch: usize,
    /// Sizes of the network of the last `forward`.
    pub(super) dims: Vec<usize>,
    /// Copy of the last input, `[batch x sizes[0]]`.
    pub(super) input: Vec<f32>,
    /// Output of each layer (after the activation for hidden layers), `[batch x sizes[l+1]]`.
    pub(super) acts: Vec<Vec<f32>>,
    /// Two ping-pong buffers for the back-propagated gradients.
    pub(super) grad_a: Vec<f32>,
    pub(super) grad_b: Vec<f32>,
    /// Per-row-chunk partial sums of the bias gradients.
    pub(super) partials: Vec<f32>,
}

impl Workspace {
    pub fn new() -> Self {
        Self::default()
    }

    /// Batch size of the last `forward` (0 before any).
    pub fn batch(&self) -> usize {
        self.batch
    }

    /// The output of the last `forward`, `[batch x out]` (empty before any).
    pub fn output(&self) -> &[f32] {
        match (self.acts.len(), self.dims.last()) {
            (0, _) | (_, None) => &[],
            (n, Some(&out)) => &self.acts[n - 1][..self.batch * out],
        }
    }

    /// The input saved by the last `forward`, `[batch x in]`.
    pub fn input(&self) -> &[f32] {
        match self.dims.first() {
            Some(&inp) => &self.input[..self.batch * inp],
            None => &[],
        }
    }

    fn prepare(&mut self, sizes: &[usize], batch: usize) {
        if self.dims != sizes {
            self.dims.clear();
            self.dims.extend_from_slice(sizes);
        }
        self.batch = batch;
        grow(&mut self.input, batch * sizes[0]);
        let layers = sizes.len() - 1;
        if self.acts.len() != layers {
            self.acts.resize_with(layers, Vec::new);
        }
        for (buf, &w) in self.acts.iter_mut().zip(&sizes[1..]) {
            grow(buf, batch * w);
        }
    }
}

/// Makes `v` at least `n` long (never shrinks, so the capacity is kept).
#[inline]
pub(super) fn grow(v: &mut Vec<f32>, n: usize) {
    if v.len() < n {
        v.resize(n, 0.0);
    }
}

impl Mlp {
    /// A network with the given `[input, hidden..., output]` sizes.
    ///
    /// # Panics
    /// If there are fewer than two sizes or one of them is zero (see [`Mlp::try_new`]).
    pub fn new(sizes: &[usize], activation: Activation) -> Self {
        match Self::try_new(sizes, activation) {
            Ok(m) => m,
            Err(e) => panic!("{e}"),
        }
    }

    /// Like [`Mlp::new`], with an error instead of a panic.
    pub fn try_new(sizes: &[usize], activation: Activation) -> Result<Self, NnError> {
        let m = Mlp {
            sizes: sizes.to_vec(),
            activation,
        };
        m.validate()?;
        Ok(m)
    }

    /// Checks the shape (useful after deserialising).
    pub fn validate(&self) -> Result<(), NnError> {
        if self.sizes.len() < 2 {
            return Err(NnError::TooFewSizes(self.sizes.len()));
        }
        if let Some(index) = self.sizes.iter().position(|&s| s == 0) {
            return Err(NnError::ZeroSize {
                index,
                sizes: self.sizes.clone(),
            });
        }
        Ok(())
    }

    /// Checks that a parameter (or gradient) vector has the right length.
    pub fn check_params(&self, params: &[f32]) -> Result<(), NnError> {
        let expected = self.num_params();
        if params.len() != expected {
            return Err(NnError::ParamLen {
                expected,
                got: params.len(),
            });
        }
        Ok(())
    }

    /// Number of linear layers.
    pub fn num_layers(&self) -> usize {
        self.sizes.len() - 1
    }

    pub fn num_params(&self) -> usize {
        self.sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum()
    }

    pub fn input_size(&self) -> usize {
        self.sizes[0]
    }

    pub fn output_size(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// Parameter layout, layer by layer: weight `W_l` as a row-major `[in x out]` matrix (so
    /// `Y = X W + b` for row-major `X [batch x in]`), then bias `b_l [out]`.
    /// Returns `(weight offset, bias offset, in, out)` per layer.
    pub fn layout(&self) -> Vec<(usize, usize, usize, usize)> {
        self.layers().collect()
    }

    /// The same as [`Mlp::layout`], without allocating.
    pub fn layers(&self) -> impl Iterator<Item = (usize, usize, usize, usize)> + '_ {
        let mut off = 0;
        self.sizes.windows(2).map(move |w| {
            let (i, o) = (w[0], w[1]);
            let wo = off;
            let bo = wo + i * o;
            off = bo + o;
            (wo, bo, i, o)
        })
    }

    /// Largest hidden width (0 for a network without hidden layers).
    fn max_hidden(&self) -> usize {
        self.sizes[1..self.sizes.len() - 1]
            .iter()
            .copied()
            .max()
            .unwrap_or(0)
    }

    /// PyTorch `nn.Linear`'s default init: W and b ~ U(-1/sqrt(in), 1/sqrt(in)); `uniform01`
    /// yields U[0,1) numbers. Draws layer by layer, the weight (in storage order) then the bias.
    pub fn init(&self, params: &mut [f32], uniform01: &mut dyn FnMut() -> f32) {
        self.assert_params(params, "params");
        for (wo, _bo, i, o) in self.layers() {
            let bound = 1.0 / (i as f32).sqrt();
            for p in &mut params[wo..wo + i * o + o] {
                *p = (2.0 * uniform01() - 1.0) * bound;
            }
        }
    }

    /// A freshly initialised parameter vector (see [`Mlp::init`]).
    pub fn init_params(&self, uniform01: &mut dyn FnMut() -> f32) -> Vec<f32> {
        let mut p = vec![0.0; self.num_params()];
        self.init(&mut p, uniform01);
        p
    }

    fn assert_params(&self, v: &[f32], what: &str) {
        if let Err(e) = self.check_params(v) {
            panic!("{what}: {e}");
        }
    }

    /// Forward for training: keeps what backward needs in `ws`; returns the output
    /// `[batch x out]` (row-major).
    pub fn forward<'w>(
        &self,
        params: &[f32],
        input: &[f32],
        batch: usize,
        ws: &'w mut Workspace,
        par: Par,
    ) -> &'w [f32] {
        self.assert_params(params, "params");
        assert_eq!(
            input.len(),
            batch * self.input_size(),
            "input must be [batch x input_size]"
        );
        ws.prepare(&self.sizes, batch);
        let n_in = batch * self.input_size();
        ws.input[..n_in].copy_from_slice(input);
        let last = self.num_layers() - 1;
        for (l, (wo, bo, i, o)) in self.layers().enumerate() {
            let (prev, rest) = ws.acts.split_at_mut(l);
            let x: &[f32] = if l == 0 {
                &ws.input[..n_in]
            } else {
                &prev[l - 1][..batch * i]
            };
            let y = &mut rest[0][..batch * o];
            matmul(y, x, &params[wo..bo], batch, i, o, par);
            let act = if l == last {
                None
            } else {
                Some(self.activation)
            };
            bias_act(y, &params[bo..bo + o], o, act, par);
        }
        &ws.acts[last][..batch * self.output_size()]
    }

    /// Backward of the last `forward` on `ws`: given dLoss/dOutput `[batch x out]`, ADDS
    /// dLoss/dParams into `grad`. `params` must be the ones the forward used. The saved
    /// activations are left untouched, so `backward` may be called again for the same forward.
    pub fn backward(
        &self,
        params: &[f32],
        ws: &mut Workspace,
        d_output: &[f32],
        grad: &mut [f32],
        par: Par,
    ) {
        self.assert_params(params, "params");
        self.assert_params(grad, "grad");
        assert!(
            ws.dims == self.sizes,
            "backward: the workspace holds a forward of sizes {:?}, this network is {:?}",
            ws.dims,
            self.sizes
        );
        let batch = ws.batch;
        assert_eq!(
            d_output.len(),
            batch * self.output_size(),
            "d_output must be [batch x out]"
        );
        if batch == 0 {
            return;
        }
        let hmax = self.max_hidden();
        let wmax = self.sizes[1..].iter().copied().max().unwrap_or(0);
        grow(&mut ws.grad_a, batch * hmax);
        grow(&mut ws.grad_b, batch * hmax);
        grow(&mut ws.partials, batch.div_ceil(CHUNK_ROWS) * wmax);

        let layers: usize = self.num_layers();
        let last = layers - 1;
        // The bias gradient of the last layer: a column sum of d_output.
        {
            let (_, bo, _, o) = self.layer(last);
            col_sums(d_output, o, &mut ws.partials, &mut grad[bo..bo + o], par);
        }
        // `cur_in_a`: whether the delta of the current layer (for l < last) is in grad_a.
        let mut cur_in_a = true;
        for l in (0..layers).rev() {
            let (wo, bo, i, o) = self.layer(l);
            let (cur, next): (&[f32], &mut Vec<f32>) = if l == last {
                (d_output, &mut ws.grad_a)
            } else if cur_in_a {
                (&ws.grad_a[..batch * o], &mut ws.grad_b)
            } else {
                (&ws.grad_b[..batch * o], &mut ws.grad_a)
            };
            let x: &[f32] = if l == 0 {
                &ws.input[..batch * i]
            } else {
                &ws.acts[l - 1][..batch * i]
            };
            // dW += X^T delta.
            matmul_tn_acc(&mut grad[wo..bo], x, cur, batch, i, o, par);
            if l > 0 {
                // dX = delta W^T, then delta_{l-1} = dX * act'(X), with the bias gradient of
                // layer l-1 summed in the same pass.
                let dx = &mut next[..batch * i];
                matmul_nt(dx, cur, &params[wo..bo], batch, o, i, par);
                let (_, pbo, _, _) = self.layer(l - 1);
                act_grad_bias(
                    dx,
                    x,
                    i,
                    self.activation,
                    &mut ws.partials,
                    &mut grad[pbo..pbo + i],
                    par,
                );
                // The new delta is in `next`: grad_a after the last layer, then alternating.
                cur_in_a = if l == last { true } else { !cur_in_a };
            }
        }
    }

    /// `(weight offset, bias offset, in, out)` of layer `l`.
    pub(super) fn layer(&self, l: usize) -> (usize, usize, usize, usize) {
        let wo: usize = self
            .sizes
            .windows(2)
            .take(l)
            .map(|w| w[0] * w[1] + w[1])
            .sum();
        let (i, o) = (self.sizes[l], self.sizes[l + 1]);
        (wo, wo + i * o, i, o)
    }

    /// Inference forward without keeping anything (output written to `out`, `[batch x out]`;
    /// `scratch` holds the hidden layers). Both vectors only grow, so reusing them avoids
    /// allocation. Gives bit-for-bit the output of `forward` with the same `par`.
    pub fn infer(
        &self,
        params: &[f32],
        input: &[f32],
        batch: usize,
        out: &mut Vec<f32>,
        scratch: &mut Vec<f32>,
        par: Par,
    ) {
        self.assert_params(params, "params");
        assert_eq!(
            input.len(),
            batch * self.input_size(),
            "input must be [batch x input_size]"
        );
        let n_out = batch * self.output_size();
        if out.len() != n_out {
            out.resize(n_out, 0.0);
        }
        let hmax = self.max_hidden();
        grow(scratch, 2 * batch * hmax);
        let (s0, s1) = scratch.split_at_mut(batch * hmax);
        let last = self.num_layers() - 1;
        for (l, (wo, bo, i, o)) in self.layers().enumerate() {
            // Hidden layer l writes to s0 when l is even, to s1 when odd; the last one to `out`.
            let (x, y): (&[f32], &mut [f32]) = if l == 0 {
                (
                    input,
                    if l == last {
                        &mut out[..]
                    } else {
                        &mut s0[..batch * o]
                    },
                )
            } else {
                let (src, dst) = if (l - 1) % 2 == 0 {
                    (&*s0, &mut *s1)
                } else {
                    (&*s1, &mut *s0)
                };
                (
                    &src[..batch * i],
                    if l == last {
                        &mut out[..]
                    } else {
                        &mut dst[..batch * o]
                    },
                )
            };
            matmul(y, x, &params[wo..bo], batch, i, o, par);
            let act = if l == last {
                None
            } else {
                Some(self.activation)
            };
            bias_act(y, &params[bo..bo + o], o, act, par);
        }
    }
}
