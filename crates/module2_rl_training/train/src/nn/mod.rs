//! Hand-written neural networks for PPO on the CPU.
//!
//! - [`Mlp`]: a fully connected network `Linear -> act -> ... -> Linear` whose parameters live in
//!   ONE flat `Vec<f32>` owned by the caller (layout: per layer a row-major `[in x out]` weight,
//!   then the bias; see [`Mlp::layout`]). The matrix products run on `gemm` (f32); the bias and
//!   the activation are applied in one pass over each product; `backward` fuses the activation
//!   derivative with the incoming gradient and sums the bias gradient in the same pass, and it
//!   ADDS into a flat gradient vector.
//! - [`Workspace`]: the buffers a training forward keeps for its backward. Reuse one per network
//!   (per concurrent forward): it grows to the largest batch seen and then stops allocating.
//! - [`Adam`]: PyTorch's Adam over the flat vector, with `clip_grad_norm_`-style global clipping
//!   fused into the update pass.
//! - [`Par`]: how many threads the products may use; `Par::Seq` is bit-for-bit reproducible.
//!
//! A typical update of one network:
//! ```text
//! let out = net.forward(&params, &obs, batch, &mut ws, Par::Threads(2)).to_vec();
//! let d_out = loss_gradient(&out);              // dLoss/dOutput, [batch x out]
//! grad.fill(0.0);
//! net.backward(&params, &mut ws, &d_out, &mut grad, Par::Threads(2));
//! let norm = adam.step(&mut params, &grad, Some(1.0));
//! ```

mod activation;
mod adam;
mod kernels;
mod mlp;
mod par;
#[cfg(test)]
mod tests;

pub use activation::{Activation, elu, exp, expm1, relu, tanh};
pub use adam::{Adam, clip_coefficient, clip_grad_norm, grad_norm};
pub use mlp::{Mlp, NnError, Workspace};
pub use par::Par;
