//! The multilayer perceptron: one flat parameter vector, matrix products by `gemm`, bias and
//! activation fused into one pass, and a backward pass that adds into a flat gradient vector.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The nonlinearity applied after every hidden layer (the last layer stays linear).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// ELU with alpha = 1: `x` for `x > 0`, else `exp(x) - 1`.
    Elu,
    /// Hyperbolic tangent.
    Tanh,
    /// `max(x, 0)`; its derivative at 0 is taken as 0 (as PyTorch does).
    Relu,
}

impl Activation {
    /// Applies the activation to one number (the same arithmetic as the batched kernels).
    #[inline(always)]
    pub fn apply(self, x: f32) -> f32 {
        match self {
            Activation::Elu => elu(x),
            Activation::Tanh => tanh(x),
            Activation::Relu => relu(x),
        }
    }
}

/// How many threads the matrix products (and the large element-wise passes) may use.
///
/// `Par::Seq` runs on the calling thread and is bit-for-bit reproducible. `Par::Threads(n)` runs
/// `gemm` with `gemm::Parallelism::Rayon(n)` on the *current* rayon pool (the global one unless the
/// call is made inside `ThreadPool::install`); `Threads(0)` means "as many as that pool has" and
/// `Threads(1)` is the same as `Seq`. The element-wise passes give identical results either way;
/// only the matrix products may round differently between `Seq` and `Threads`.
///
/// PPO does not thread inside a network: its loss runs the actor and the critic side by side on
/// `Seq` (faster on small networks, and a run then trains the same at any thread count).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Par {
    Seq,
    Threads(usize),
}

impl Par {
    /// The matching `gemm` setting.
    pub fn to_gemm(self) -> gemm::Parallelism {
        match self {
            Par::Seq | Par::Threads(1) => gemm::Parallelism::None,
            Par::Threads(n) => gemm::Parallelism::Rayon(n),
        }
    }

    /// Runs `a` and `b` side by side when this stands for two or more threads, else one after
    /// the other: how PPO runs its actor and critic (each on `Seq`).
    pub fn join<RA: Send, RB: Send>(
        self,
        a: impl FnOnce() -> RA + Send,
        b: impl FnOnce() -> RB + Send,
    ) -> (RA, RB) {
        if self.threads() > 1 {
            rayon::join(a, b)
        } else {
            (a(), b())
        }
    }

    /// The number of threads this stands for (at least 1).
    pub fn threads(self) -> usize {
        match self {
            Par::Seq => 1,
            Par::Threads(0) => rayon::current_num_threads().max(1),
            Par::Threads(n) => n,
        }
    }
}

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
    batch: usize,
    /// Sizes of the network of the last `forward`.
    dims: Vec<usize>,
    /// Copy of the last input, `[batch x sizes[0]]`.
    input: Vec<f32>,
    /// Output of each layer (after the activation for hidden layers), `[batch x sizes[l+1]]`.
    acts: Vec<Vec<f32>>,
    /// Two ping-pong buffers for the back-propagated gradients.
    grad_a: Vec<f32>,
    grad_b: Vec<f32>,
    /// Per-row-chunk partial sums of the bias gradients.
    partials: Vec<f32>,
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
fn grow(v: &mut Vec<f32>, n: usize) {
    if v.len() < n {
        v.resize(n, 0.0);
    }
}

/// Rows per chunk of the element-wise passes. Bias gradients are summed per chunk and then
/// over the chunks in order, so the result does not depend on the number of threads.
const CHUNK_ROWS: usize = 64;
/// Element-wise passes smaller than this many numbers run on one thread.
const PAR_MIN_ELEMS: usize = 1 << 15;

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
    fn layer(&self, l: usize) -> (usize, usize, usize, usize) {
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

// ---------------------------------------------------------------------------------------------
// Matrix products (all row-major, f32).

/// `y [m x n] = x [m x k] * w [k x n]`.
fn matmul(y: &mut [f32], x: &[f32], w: &[f32], m: usize, k: usize, n: usize, par: Par) {
    assert!(y.len() >= m * n && x.len() >= m * k && w.len() >= k * n);
    if m == 0 || n == 0 {
        return;
    }
    // SAFETY: the strides describe row-major matrices that lie inside the three slices (checked
    // above); `y` is borrowed mutably, so it does not overlap `x` or `w`.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            y.as_mut_ptr(),
            1,
            n as isize,
            false,
            x.as_ptr(),
            1,
            k as isize,
            w.as_ptr(),
            1,
            n as isize,
            0.0f32,
            1.0f32,
            false,
            false,
            false,
            par.to_gemm(),
        );
    }
}

/// `g [k x n] += x^T * d`, with `x [m x k]` and `d [m x n]` (the weight gradient; `m` = batch).
fn matmul_tn_acc(g: &mut [f32], x: &[f32], d: &[f32], m: usize, k: usize, n: usize, par: Par) {
    assert!(g.len() >= k * n && x.len() >= m * k && d.len() >= m * n);
    if k == 0 || n == 0 || m == 0 {
        return;
    }
    // SAFETY: as in `matmul`; the left operand is `x` read transposed (row stride 1, column
    // stride k), a `[k x m]` view inside `x`.
    unsafe {
        gemm::gemm(
            k,
            n,
            m,
            g.as_mut_ptr(),
            1,
            n as isize,
            true,
            x.as_ptr(),
            k as isize,
            1,
            d.as_ptr(),
            1,
            n as isize,
            1.0f32,
            1.0f32,
            false,
            false,
            false,
            par.to_gemm(),
        );
    }
}

/// `dx [m x n] = d [m x k] * w^T`, with `w [n x k]` row-major (the input gradient: `w` is the
/// layer's `[in x out]` weight, `k` = out, `n` = in).
fn matmul_nt(dx: &mut [f32], d: &[f32], w: &[f32], m: usize, k: usize, n: usize, par: Par) {
    assert!(dx.len() >= m * n && d.len() >= m * k && w.len() >= n * k);
    if m == 0 || n == 0 {
        return;
    }
    // SAFETY: as in `matmul`; the right operand is `w` read transposed (column stride k, row
    // stride 1), a `[k x n]` view inside `w`.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dx.as_mut_ptr(),
            1,
            n as isize,
            false,
            d.as_ptr(),
            1,
            k as isize,
            w.as_ptr(),
            k as isize,
            1,
            0.0f32,
            1.0f32,
            false,
            false,
            false,
            par.to_gemm(),
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Fused element-wise passes.
//
// Each pass works on blocks of whole rows; a block kernel is compiled three times, for the
// baseline target, with AVX2 and with AVX-512 enabled (the widest the CPU has is picked at run
// time). All builds do the same f32 operations in the same order (Rust never contracts a*b+c
// into an FMA), so they give identical results.

/// Threads to use for an element-wise pass over `len` numbers.
fn ew_threads(par: Par, len: usize) -> usize {
    if len < PAR_MIN_ELEMS {
        1
    } else {
        par.threads()
    }
}

/// Whether the AVX2 builds of the block kernels may run.
#[inline]
fn use_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Whether the AVX-512 builds of the block kernels may run.
#[inline]
fn use_avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Declares a block kernel `$name` that runs the AVX-512 build `$wide` or the AVX2 build `$avx`
/// of the `#[inline(always)]` body `$imp` where the CPU has them, the baseline build elsewhere.
macro_rules! dispatch {
    ($name:ident, $avx:ident, $wide:ident, $imp:ident, ($($arg:ident: $ty:ty),*)) => {
        fn $name($($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            {
                if use_avx512() {
                    // SAFETY: the CPU supports AVX-512F (checked at run time).
                    return unsafe { $wide($($arg),*) };
                }
                if use_avx2() {
                    // SAFETY: the CPU supports AVX2 (checked at run time).
                    return unsafe { $avx($($arg),*) };
                }
            }
            $imp($($arg),*)
        }
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        fn $avx($($arg: $ty),*) {
            $imp($($arg),*)
        }
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx512f")]
        fn $wide($($arg: $ty),*) {
            $imp($($arg),*)
        }
    };
}

dispatch!(bias_act_block, bias_act_block_avx2, bias_act_block_avx512, bias_act_block_impl,
    (y: &mut [f32], b: &[f32], act: Option<Activation>));
dispatch!(col_sums_block, col_sums_block_avx2, col_sums_block_avx512, col_sums_block_impl,
    (d: &[f32], pg: &mut [f32], width: usize));
dispatch!(act_grad_block, act_grad_block_avx2, act_grad_block_avx512, act_grad_block_impl,
    (d: &mut [f32], y: &[f32], pg: &mut [f32], width: usize, act: Activation));

/// `y = act(y + b)` on every row of a block (`act = None`: just the bias).
#[inline(always)]
fn bias_act_block_impl(y: &mut [f32], b: &[f32], act: Option<Activation>) {
    #[inline(always)]
    fn rows(y: &mut [f32], b: &[f32], f: impl Fn(f32) -> f32) {
        for r in y.chunks_exact_mut(b.len()) {
            for (v, &bb) in r.iter_mut().zip(b) {
                *v = f(*v + bb);
            }
        }
    }
    match act {
        None => rows(y, b, |z| z),
        Some(Activation::Elu) => rows(y, b, elu),
        Some(Activation::Tanh) => rows(y, b, tanh),
        Some(Activation::Relu) => rows(y, b, relu),
    }
}

/// Column sums of a block of rows: one `width`-long partial in `pg` per `CHUNK_ROWS` rows.
#[inline(always)]
fn col_sums_block_impl(d: &[f32], pg: &mut [f32], width: usize) {
    for (dc, pc) in d.chunks(CHUNK_ROWS * width).zip(pg.chunks_exact_mut(width)) {
        pc.fill(0.0);
        for r in dc.chunks_exact(width) {
            for (p, &v) in pc.iter_mut().zip(r) {
                *p += v;
            }
        }
    }
}

/// In place `d = d * act'(y)` on a block of rows, with the column sums of the new `d` per
/// `CHUNK_ROWS` rows in `pg`.
#[inline(always)]
fn act_grad_block_impl(d: &mut [f32], y: &[f32], pg: &mut [f32], width: usize, act: Activation) {
    #[inline(always)]
    fn go(d: &mut [f32], y: &[f32], pg: &mut [f32], width: usize, deriv: impl Fn(f32) -> f32) {
        let step = CHUNK_ROWS * width;
        for ((dc, yc), pc) in d
            .chunks_mut(step)
            .zip(y.chunks(step))
            .zip(pg.chunks_exact_mut(width))
        {
            pc.fill(0.0);
            for (dr, yr) in dc.chunks_exact_mut(width).zip(yc.chunks_exact(width)) {
                for ((dv, &yv), p) in dr.iter_mut().zip(yr).zip(pc.iter_mut()) {
                    let g = *dv * deriv(yv);
                    *dv = g;
                    *p += g;
                }
            }
        }
    }
    match act {
        Activation::Elu => go(d, y, pg, width, elu_grad),
        Activation::Tanh => go(d, y, pg, width, tanh_grad),
        Activation::Relu => go(d, y, pg, width, relu_grad),
    }
}

/// `y = act(y + b)` per row of `y [rows x width]` (`act = None`: just the bias).
fn bias_act(y: &mut [f32], b: &[f32], width: usize, act: Option<Activation>, par: Par) {
    debug_assert_eq!(b.len(), width);
    let threads = ew_threads(par, y.len());
    if threads <= 1 {
        bias_act_block(y, b, act);
    } else {
        let per = (y.len() / width).div_ceil(threads) * width;
        y.par_chunks_mut(per)
            .for_each(|blk| bias_act_block(blk, b, act));
    }
}

/// Column sums of `d [rows x width]`, added into `gb [width]`: per chunk of `CHUNK_ROWS` rows
/// into `partials`, then over the chunks in order (identical for any thread count).
fn col_sums(d: &[f32], width: usize, partials: &mut [f32], gb: &mut [f32], par: Par) {
    let chunks = (d.len() / width).div_ceil(CHUNK_ROWS);
    let partials = &mut partials[..chunks * width];
    let threads = ew_threads(par, d.len());
    if threads <= 1 {
        col_sums_block(d, partials, width);
    } else {
        let per = chunks.div_ceil(threads);
        d.par_chunks(per * CHUNK_ROWS * width)
            .zip(partials.par_chunks_mut(per * width))
            .for_each(|(dg, pg)| col_sums_block(dg, pg, width));
    }
    add_partials(partials, gb);
}

fn add_partials(partials: &[f32], gb: &mut [f32]) {
    for pc in partials.chunks_exact(gb.len()) {
        for (g, &p) in gb.iter_mut().zip(pc) {
            *g += p;
        }
    }
}

/// In place `d = d * act'(y)` over `[rows x width]` (`y`: the activation outputs), and the column
/// sums of the new `d` added into `gb` (the bias gradient), in one pass.
fn act_grad_bias(
    d: &mut [f32],
    y: &[f32],
    width: usize,
    act: Activation,
    partials: &mut [f32],
    gb: &mut [f32],
    par: Par,
) {
    debug_assert_eq!(d.len(), y.len());
    let chunks = (d.len() / width).div_ceil(CHUNK_ROWS);
    let partials = &mut partials[..chunks * width];
    let threads = ew_threads(par, d.len());
    if threads <= 1 {
        act_grad_block(d, y, partials, width, act);
    } else {
        let per = chunks.div_ceil(threads);
        let step = per * CHUNK_ROWS * width;
        d.par_chunks_mut(step)
            .zip(y.par_chunks(step))
            .zip(partials.par_chunks_mut(per * width))
            .for_each(|((dg, yg), pg)| act_grad_block(dg, yg, pg, width, act));
    }
    add_partials(partials, gb);
}

// ---------------------------------------------------------------------------------------------
// Activations. Branch-free so the loops above vectorise; NaN inputs give NaN outputs.

/// `e^x` for f32 (within about 2 ulp; inputs are clamped to [-87, 88], so very negative inputs
/// give about 1.6e-38 instead of 0). Cody-Waite reduction `x = n ln2 + r`, a degree-7 Taylor
/// polynomial for `e^r` on `|r| <= ln2/2`, and `2^n` built from its exponent bits.
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    // ln 2 split into a part with few mantissa bits (so n * LN2_HI is exact) and the rest.
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    // 1.5 * 2^23: adding it rounds to an integer, which then sits in the low mantissa bits.
    const MAGIC: f32 = 12_582_912.0;
    let x = if x < -87.0 { -87.0 } else { x };
    let x = if x > 88.0 { 88.0 } else { x };
    let t = x * LOG2E + MAGIC;
    let n = t - MAGIC;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
    let ni = (t.to_bits() as i32).wrapping_sub(MAGIC.to_bits() as i32);
    let scale = f32::from_bits((ni.wrapping_add(127) << 23) as u32);
    p * scale
}

/// `e^x - 1`, accurate also near 0 (a Taylor polynomial for `|x| < 0.35`, `exp(x) - 1` beyond).
#[inline(always)]
pub fn expm1(x: f32) -> f32 {
    let small = x
        * (1.0
            + x * (0.5
                + x * (1.0 / 6.0
                    + x * (1.0 / 24.0
                        + x * (1.0 / 120.0
                            + x * (1.0 / 720.0 + x * (1.0 / 5040.0 + x * (1.0 / 40320.0))))))));
    let big = exp(x) - 1.0;
    if x.abs() < 0.35 { small } else { big }
}

/// ELU with alpha = 1.
#[inline(always)]
pub fn elu(x: f32) -> f32 {
    let neg = expm1(if x > 0.0 { 0.0 } else { x });
    // `x <= 0` is false for NaN, so NaN passes through.
    if x <= 0.0 { neg } else { x }
}

/// ELU's derivative from its output: 1 for y > 0, else exp(x) = y + 1.
#[inline(always)]
fn elu_grad(y: f32) -> f32 {
    if y > 0.0 { 1.0 } else { y + 1.0 }
}

/// `tanh(x) = expm1(2|x|) / (expm1(2|x|) + 2)` with the sign of x (|x| clamped at 9, where
/// tanh is 1 in f32).
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    let a = x.abs();
    let a = if a > 9.0 { 9.0 } else { a };
    let e = expm1(2.0 * a);
    (e / (e + 2.0)).copysign(x)
}

#[inline(always)]
fn tanh_grad(y: f32) -> f32 {
    1.0 - y * y
}

/// `max(x, 0)`, NaN passing through.
#[inline(always)]
pub fn relu(x: f32) -> f32 {
    if x < 0.0 { 0.0 } else { x }
}

#[inline(always)]
fn relu_grad(y: f32) -> f32 {
    if y > 0.0 { 1.0 } else { 0.0 }
}

// ---------------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;
    use anybipe_sim::rng::Rng;
    use proptest::prelude::*;

    fn act64(a: Activation, x: f64) -> f64 {
        match a {
            Activation::Elu => {
                if x > 0.0 {
                    x
                } else {
                    x.exp_m1()
                }
            }
            Activation::Tanh => x.tanh(),
            Activation::Relu => x.max(0.0),
        }
    }

    /// Naive triple-loop forward in f64; also returns the smallest |pre-activation| of the
    /// hidden layers (to keep finite differences away from kinks).
    fn ref_forward(net: &Mlp, p: &[f64], x: &[f64], batch: usize) -> (Vec<f64>, f64) {
        let mut cur = x.to_vec();
        let mut min_abs_z = f64::INFINITY;
        let last = net.num_layers() - 1;
        for (l, (wo, bo, i, o)) in net.layers().enumerate() {
            let mut next = vec![0.0; batch * o];
            for r in 0..batch {
                for c in 0..o {
                    let mut s = p[bo + c];
                    for k in 0..i {
                        s += cur[r * i + k] * p[wo + k * o + c];
                    }
                    next[r * o + c] = if l == last {
                        s
                    } else {
                        min_abs_z = min_abs_z.min(s.abs());
                        act64(net.activation, s)
                    };
                }
            }
            cur = next;
        }
        (cur, min_abs_z)
    }

    fn to64(v: &[f32]) -> Vec<f64> {
        v.iter().map(|&a| a as f64).collect()
    }

    #[test]
    fn layout_is_contiguous_and_matches_num_params() {
        let net = Mlp::new(&[5, 7, 6, 3], Activation::Elu);
        let lay = net.layout();
        assert_eq!(lay, vec![(0, 35, 5, 7), (42, 84, 7, 6), (90, 108, 6, 3)]);
        assert_eq!(net.num_params(), 111);
        assert_eq!(net.input_size(), 5);
        assert_eq!(net.output_size(), 3);
        for (l, &want) in lay.iter().enumerate() {
            assert_eq!(net.layer(l), want);
        }
        assert!(Mlp::try_new(&[3], Activation::Elu).is_err());
        assert!(Mlp::try_new(&[3, 0, 2], Activation::Elu).is_err());
        assert!(net.check_params(&[0.0; 110]).is_err());
    }

    #[test]
    fn activation_math_is_accurate() {
        let mut worst = [0.0f64; 4];
        let mut x = -30.0f32;
        while x < 30.0 {
            let xd = x as f64;
            let rel = |a: f32, b: f64| ((a as f64 - b) / b.abs().max(1e-30)).abs();
            if x > -80.0 && x < 80.0 {
                worst[0] = worst[0].max(rel(exp(x), xd.exp()));
            }
            worst[1] = worst[1].max(rel(expm1(x), xd.exp_m1()));
            worst[2] = worst[2].max(rel(tanh(x), xd.tanh()));
            worst[3] = worst[3].max(rel(elu(x), act64(Activation::Elu, xd)));
            x += 0.000_731;
        }
        // Tiny inputs, where expm1 and tanh must not lose relative precision.
        for &x in &[
            1e-7f32, -1e-7, 3e-5, -3e-5, 1e-3, -1e-3, 0.0499, -0.0499, 0.1749, -0.1749,
        ] {
            let xd = x as f64;
            worst[1] = worst[1].max(((expm1(x) as f64 - xd.exp_m1()) / xd.exp_m1()).abs());
            worst[2] = worst[2].max(((tanh(x) as f64 - xd.tanh()) / xd.tanh()).abs());
        }
        assert!(
            worst.iter().all(|&w| w < 5e-7),
            "worst relative errors exp/expm1/tanh/elu: {worst:?}"
        );
        assert!(exp(-200.0) < 1e-37 && exp(-200.0) >= 0.0);
        assert!(exp(200.0).is_finite());
        assert_eq!(tanh(50.0), 1.0);
        assert_eq!(tanh(-50.0), -1.0);
        assert_eq!(elu(-50.0), -1.0);
        assert_eq!(relu(-2.0), 0.0);
        assert_eq!(relu(2.5), 2.5);
        for a in [Activation::Elu, Activation::Tanh, Activation::Relu] {
            assert!(a.apply(f32::NAN).is_nan(), "{a:?} must pass NaN through");
        }
    }

    /// Finite differences (f64, central) of loss = sum(output * r) against `backward`.
    fn gradient_check(act: Activation) {
        let net = Mlp::new(&[5, 7, 6, 3], act);
        let batch = 4;
        let mut rng = Rng::new(
            match act {
                Activation::Elu => 1,
                Activation::Tanh => 2,
                Activation::Relu => 3,
            },
            0,
        );
        // Draw until all hidden pre-activations are away from 0 (ReLU's kink, ELU's second
        // derivative jump).
        let (params, input) = loop {
            let params = net.init_params(&mut || rng.unit());
            let input = rng.uniform_vec(batch * 5, -(1.5), 1.5);
            let (_, min_z) = ref_forward(&net, &to64(&params), &to64(&input), batch);
            if min_z > 2e-2 {
                break (params, input);
            }
        };
        let weights = rng.uniform_vec(batch * 3, -(1.0), 1.0);

        let mut ws = Workspace::new();
        let out = net
            .forward(&params, &input, batch, &mut ws, Par::Seq)
            .to_vec();
        let mut grad = vec![0.0f32; net.num_params()];
        net.backward(&params, &mut ws, &weights, &mut grad, Par::Seq);

        // The f32 forward agrees with the f64 reference.
        let (ref_out, _) = ref_forward(&net, &to64(&params), &to64(&input), batch);
        for (a, b) in out.iter().zip(&ref_out) {
            assert!(
                (*a as f64 - b).abs() <= 1e-5 * b.abs().max(1.0),
                "{a} vs {b}"
            );
        }

        let p64 = to64(&params);
        let x64 = to64(&input);
        let w64 = to64(&weights);
        let loss = |p: &[f64]| -> f64 {
            let (o, _) = ref_forward(&net, p, &x64, batch);
            o.iter().zip(&w64).map(|(a, b)| a * b).sum()
        };
        let h = 1e-6;
        let mut worst: f64 = 0.0;
        let mut checked = 0;
        for k in 0..net.num_params() {
            let mut pp = p64.clone();
            pp[k] += h;
            let lp = loss(&pp);
            pp[k] -= 2.0 * h;
            let lm = loss(&pp);
            let num = (lp - lm) / (2.0 * h);
            let ana = grad[k] as f64;
            if act == Activation::Relu && num.abs() < 1e-12 {
                // A dead unit: both must be zero.
                assert_eq!(ana, 0.0, "param {k}: dead ReLU unit got gradient {ana}");
                continue;
            }
            assert!(
                (ana - num).abs() < 1e-5 + 1e-3 * num.abs(),
                "param {k}: backward {ana}, numeric {num}"
            );
            if num.abs() > 1e-4 {
                let rel = (ana - num).abs() / num.abs();
                worst = worst.max(rel);
                checked += 1;
                assert!(
                    rel < 1e-3,
                    "{act:?} param {k}: backward {ana}, numeric {num}, rel {rel}"
                );
            }
        }
        // ReLU leaves some units dead for some rows (zero gradients, checked above).
        assert!(
            checked > net.num_params() / 3,
            "too few parameters checked ({checked})"
        );
        eprintln!("{act:?}: {checked} gradients checked, worst relative error {worst:.2e}");
        // Tighter than the per-parameter bound: f32 backward vs f64 finite differences.
        assert!(worst < 1e-4, "{act:?}: worst relative error {worst}");

        // backward adds: a second call doubles the gradient.
        let mut grad2 = grad.clone();
        net.backward(&params, &mut ws, &weights, &mut grad2, Par::Seq);
        for (a, b) in grad.iter().zip(&grad2) {
            assert!((2.0 * a - b).abs() <= 1e-6 * a.abs().max(1e-3), "{a} {b}");
        }
    }

    #[test]
    fn gradient_check_elu() {
        gradient_check(Activation::Elu);
    }

    #[test]
    fn gradient_check_tanh() {
        gradient_check(Activation::Tanh);
    }

    #[test]
    fn gradient_check_relu() {
        gradient_check(Activation::Relu);
    }

    #[test]
    fn gradient_check_single_layer() {
        // No hidden layer: a linear map.
        let net = Mlp::new(&[3, 2], Activation::Tanh);
        let mut rng = Rng::new(9, 0);
        let params = net.init_params(&mut || rng.unit());
        let input = rng.uniform_vec(5 * 3, -(1.0), 1.0);
        let dout = rng.uniform_vec(5 * 2, -(1.0), 1.0);
        let mut ws = Workspace::new();
        net.forward(&params, &input, 5, &mut ws, Par::Seq);
        let mut grad = vec![0.0; net.num_params()];
        net.backward(&params, &mut ws, &dout, &mut grad, Par::Seq);
        for k in 0..3 {
            for c in 0..2 {
                let want: f32 = (0..5).map(|r| input[r * 3 + k] * dout[r * 2 + c]).sum();
                assert!((grad[k * 2 + c] - want).abs() < 1e-5);
            }
        }
        for c in 0..2 {
            let want: f32 = (0..5).map(|r| dout[r * 2 + c]).sum();
            assert!((grad[6 + c] - want).abs() < 1e-5);
        }
    }

    fn arb_act() -> impl Strategy<Value = Activation> {
        prop_oneof![
            Just(Activation::Elu),
            Just(Activation::Tanh),
            Just(Activation::Relu)
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        /// The gemm forward (and `infer`) equal the naive f64 triple loop; workspace reuse
        /// across shapes and batches stays correct.
        #[test]
        fn forward_matches_naive_reference(
            sizes in prop::collection::vec(1usize..40, 2..6),
            batch in 0usize..70,
            batch2 in 1usize..70,
            act in arb_act(),
            seed in any::<u64>(),
        ) {
            let net = Mlp::new(&sizes, act);
            let mut rng = Rng::new(seed, 0);
            let params = net.init_params(&mut || rng.unit());
            let mut ws = Workspace::new();
            let mut out = Vec::new();
            let mut scratch = Vec::new();
            for b in [batch, batch2] {
                let input = rng.uniform_vec(b * net.input_size(), -(2.0), 2.0);
                let got = net.forward(&params, &input, b, &mut ws, Par::Seq).to_vec();
                let (want, _) = ref_forward(&net, &to64(&params), &to64(&input), b);
                prop_assert_eq!(got.len(), want.len());
                for (a, w) in got.iter().zip(&want) {
                    prop_assert!((*a as f64 - w).abs() <= 1e-5 * w.abs().max(1.0), "{} vs {}", a, w);
                }
                net.infer(&params, &input, b, &mut out, &mut scratch, Par::Seq);
                prop_assert_eq!(&out, &got);
                prop_assert_eq!(ws.output(), &got[..]);
            }
        }
    }

    fn big_case() -> (Mlp, Vec<f32>, Vec<f32>, Vec<f32>, usize) {
        let net = Mlp::new(&[48, 256, 128, 12], Activation::Elu);
        let batch = 700; // not a multiple of CHUNK_ROWS
        let mut rng = Rng::new(42, 0);
        let params = net.init_params(&mut || rng.unit());
        let input = rng.uniform_vec(batch * 48, -(1.0), 1.0);
        let dout = rng.uniform_vec(batch * 12, -(1.0), 1.0);
        (net, params, input, dout, batch)
    }

    fn run(
        net: &Mlp,
        params: &[f32],
        input: &[f32],
        dout: &[f32],
        batch: usize,
        par: Par,
    ) -> (Vec<f32>, Vec<f32>) {
        let mut ws = Workspace::new();
        let out = net.forward(params, input, batch, &mut ws, par).to_vec();
        let mut grad = vec![0.0; net.num_params()];
        net.backward(params, &mut ws, dout, &mut grad, par);
        (out, grad)
    }

    #[test]
    fn seq_is_reproducible_and_threads_agree() {
        let (net, params, input, dout, batch) = big_case();
        let (o1, g1) = run(&net, &params, &input, &dout, batch, Par::Seq);
        let (o2, g2) = run(&net, &params, &input, &dout, batch, Par::Seq);
        assert!(o1.iter().zip(&o2).all(|(a, b)| a.to_bits() == b.to_bits()));
        assert!(g1.iter().zip(&g2).all(|(a, b)| a.to_bits() == b.to_bits()));

        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let (o3, g3) = pool.install(|| run(&net, &params, &input, &dout, batch, Par::Threads(2)));
        let close = |a: &[f32], b: &[f32]| {
            let scale = a.iter().fold(0.0f32, |m, v| m.max(v.abs()));
            a.iter()
                .zip(b)
                .all(|(x, y)| (x - y).abs() <= 1e-5 * x.abs().max(scale * 1e-2))
        };
        assert!(close(&o1, &o3), "outputs differ between Seq and Threads(2)");
        assert!(
            close(&g1, &g3),
            "gradients differ between Seq and Threads(2)"
        );

        // infer with threads equals forward with threads, bit for bit.
        let mut out = Vec::new();
        let mut scratch = Vec::new();
        pool.install(|| {
            net.infer(
                &params,
                &input,
                batch,
                &mut out,
                &mut scratch,
                Par::Threads(2),
            )
        });
        assert!(out.iter().zip(&o3).all(|(a, b)| a.to_bits() == b.to_bits()));
    }

    #[test]
    fn elementwise_passes_do_not_depend_on_threads() {
        let mut rng = Rng::new(5, 0);
        let width = 300;
        let rows = 333;
        let y: Vec<f32> = rng
            .uniform_vec(rows * width, -(2.0), 2.0)
            .into_iter()
            .map(elu)
            .collect();
        let d0 = rng.uniform_vec(rows * width, -(1.0), 1.0);
        let mut partials = vec![0.0; rows.div_ceil(CHUNK_ROWS) * width];
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let mut results = Vec::new();
        for par in [Par::Seq, Par::Threads(2), Par::Threads(3)] {
            let mut d = d0.clone();
            let mut gb = vec![0.5; width];
            pool.install(|| {
                act_grad_bias(
                    &mut d,
                    &y,
                    width,
                    Activation::Elu,
                    &mut partials,
                    &mut gb,
                    par,
                )
            });
            let mut gb2 = vec![0.0; width];
            pool.install(|| col_sums(&d, width, &mut partials, &mut gb2, par));
            results.push((d, gb, gb2));
        }
        assert_eq!(results[0], results[1]);
        assert_eq!(results[0], results[2]);
        let (d, gb, gb2) = &results[0];
        for j in 0..width {
            let want: f64 = (0..rows)
                .map(|r| {
                    let yv = y[r * width + j] as f64;
                    d0[r * width + j] as f64 * if yv > 0.0 { 1.0 } else { yv + 1.0 }
                })
                .sum();
            assert!(
                (gb[j] as f64 - 0.5 - want).abs() < 1e-4,
                "{} {}",
                gb[j],
                want
            );
            assert!((gb2[j] - (gb[j] - 0.5)).abs() < 1e-4);
        }
        assert!(d.iter().all(|v| v.is_finite()));
    }

    /// One build of the three block kernels: its name, bias+activation, activation gradient,
    /// column sums.
    type KernelBuild = (
        &'static str,
        fn(&mut [f32], &[f32], Option<Activation>),
        fn(&mut [f32], &[f32], &mut [f32], usize, Activation),
        fn(&[f32], &mut [f32], usize),
    );

    /// The kernel builds this CPU can run: the baseline and, where supported, AVX2 and AVX-512
    /// (each called directly, not through the dispatch).
    fn kernel_builds() -> Vec<KernelBuild> {
        let mut out: Vec<KernelBuild> = vec![(
            "baseline",
            |y, b, a| bias_act_block_impl(y, b, a),
            |d, y, p, w, a| act_grad_block_impl(d, y, p, w, a),
            |d, p, w| col_sums_block_impl(d, p, w),
        )];
        #[cfg(target_arch = "x86_64")]
        {
            if use_avx2() {
                // SAFETY (all three): the CPU has AVX2, checked just above.
                out.push((
                    "avx2",
                    |y, b, a| unsafe { bias_act_block_avx2(y, b, a) },
                    |d, y, p, w, a| unsafe { act_grad_block_avx2(d, y, p, w, a) },
                    |d, p, w| unsafe { col_sums_block_avx2(d, p, w) },
                ));
            }
            if use_avx512() {
                // SAFETY (all three): the CPU has AVX-512F, checked just above.
                out.push((
                    "avx512",
                    |y, b, a| unsafe { bias_act_block_avx512(y, b, a) },
                    |d, y, p, w, a| unsafe { act_grad_block_avx512(d, y, p, w, a) },
                    |d, p, w| unsafe { col_sums_block_avx512(d, p, w) },
                ));
            }
        }
        out
    }

    #[test]
    fn every_kernel_build_agrees_bit_for_bit_with_the_scalar_code() {
        let mut rng = Rng::new(6, 0);
        let width = 37;
        let rows = 150;
        let z = rng.uniform_vec(rows * width, -(6.0), 6.0);
        let b = rng.uniform_vec(width, -(1.0), 1.0);
        let d0 = rng.uniform_vec(rows * width, -(1.0), 1.0);
        let builds = kernel_builds();
        eprintln!(
            "kernel builds checked: {:?}",
            builds.iter().map(|k| k.0).collect::<Vec<_>>()
        );
        for act in [
            None,
            Some(Activation::Elu),
            Some(Activation::Tanh),
            Some(Activation::Relu),
        ] {
            // The scalar activation, element by element, is the reference.
            let want: Vec<f32> = (0..rows * width)
                .map(|k| match act {
                    None => z[k] + b[k % width],
                    Some(a) => a.apply(z[k] + b[k % width]),
                })
                .collect();
            let mut reference: Option<(Vec<f32>, Vec<f32>, Vec<f32>)> = None;
            for (name, bias_act_k, act_grad_k, col_sums_k) in &builds {
                let mut y = z.clone();
                bias_act_k(&mut y, &b, act);
                assert!(
                    y.iter().zip(&want).all(|(p, q)| p.to_bits() == q.to_bits()),
                    "{name} {act:?}"
                );
                let Some(a) = act else { continue };
                let mut d = d0.clone();
                let mut p = vec![0.0; rows.div_ceil(CHUNK_ROWS) * width];
                act_grad_k(&mut d, &y, &mut p, width, a);
                let mut sums = vec![0.0; rows.div_ceil(CHUNK_ROWS) * width];
                col_sums_k(&d, &mut sums, width);
                match &reference {
                    None => reference = Some((d, p, sums)),
                    Some((d1, p1, s1)) => {
                        assert_eq!(&d, d1, "{name} {act:?}");
                        assert_eq!(&p, p1, "{name} {act:?}");
                        assert_eq!(&sums, s1, "{name} {act:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn init_is_within_bounds_and_varied() {
        let net = Mlp::new(&[30, 64, 16, 2], Activation::Elu);
        let mut rng = Rng::new(77, 0);
        let mut params = vec![f32::NAN; net.num_params()];
        net.init(&mut params, &mut || rng.unit());
        for (wo, bo, i, o) in net.layers() {
            let bound = 1.0 / (i as f32).sqrt();
            let layer = &params[wo..bo + o];
            assert!(
                layer.iter().all(|v| v.abs() <= bound),
                "layer with in={i} exceeds {bound}"
            );
            let (lo, hi) = layer
                .iter()
                .fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
            // Spread over most of the range, and not all equal.
            assert!(hi - lo > bound, "layer with in={i}: range [{lo}, {hi}]");
            let mean = layer.iter().sum::<f32>() / layer.len() as f32;
            assert!(mean.abs() < 0.2 * bound, "mean {mean}");
            // Biases are drawn too.
            assert!(params[bo..bo + o].iter().any(|&v| v != 0.0));
        }
        // The extreme draws of uniform01 map inside the bounds.
        let mut p = vec![0.0; net.num_params()];
        net.init(&mut p, &mut || 0.0);
        assert!((p[0] + 1.0 / 30f32.sqrt()).abs() < 1e-7);
    }

    #[test]
    fn workspace_reuse_does_not_allocate_after_growth() {
        let (net, params, input, dout, batch) = big_case();
        let mut ws = Workspace::new();
        let mut grad = vec![0.0; net.num_params()];
        net.forward(&params, &input, batch, &mut ws, Par::Seq);
        net.backward(&params, &mut ws, &dout, &mut grad, Par::Seq);
        let ptrs = |ws: &Workspace| {
            let mut v = vec![
                ws.input.as_ptr() as usize,
                ws.grad_a.as_ptr() as usize,
                ws.grad_b.as_ptr() as usize,
                ws.partials.as_ptr() as usize,
            ];
            v.extend(ws.acts.iter().map(|a| a.as_ptr() as usize));
            v
        };
        let before = ptrs(&ws);
        // A smaller batch, then the same one again: the same buffers, correct results.
        let small = 100;
        let o_small = net
            .forward(&params, &input[..small * 48], small, &mut ws, Par::Seq)
            .to_vec();
        let mut g_small = vec![0.0; net.num_params()];
        net.backward(
            &params,
            &mut ws,
            &dout[..small * 12],
            &mut g_small,
            Par::Seq,
        );
        assert_eq!(ptrs(&ws), before);
        let (o_ref, g_ref) = run(
            &net,
            &params,
            &input[..small * 48],
            &dout[..small * 12],
            small,
            Par::Seq,
        );
        assert_eq!(o_small, o_ref);
        assert_eq!(g_small, g_ref);
    }

    #[test]
    #[should_panic(expected = "workspace holds a forward")]
    fn backward_rejects_a_foreign_workspace() {
        let a = Mlp::new(&[3, 4, 2], Activation::Elu);
        let b = Mlp::new(&[3, 5, 2], Activation::Elu);
        let mut ws = Workspace::new();
        a.forward(&vec![0.1; a.num_params()], &[0.0; 6], 2, &mut ws, Par::Seq);
        let mut g = vec![0.0; b.num_params()];
        b.backward(
            &vec![0.1; b.num_params()],
            &mut ws,
            &[0.0; 4],
            &mut g,
            Par::Seq,
        );
    }

    #[test]
    fn serde_names_are_lowercase() {
        // Checked through the serde data model without a format crate: the derived variant names.
        use serde::de::IntoDeserializer;
        use serde::de::value::{Error, StrDeserializer};
        let de: StrDeserializer<'_, Error> = "tanh".into_deserializer();
        assert_eq!(Activation::deserialize(de).unwrap(), Activation::Tanh);
        let de: StrDeserializer<'_, Error> = "elu".into_deserializer();
        assert_eq!(Activation::deserialize(de).unwrap(), Activation::Elu);
        let de: StrDeserializer<'_, Error> = "Elu".into_deserializer();
        assert!(Activation::deserialize(de).is_err());
    }
}
