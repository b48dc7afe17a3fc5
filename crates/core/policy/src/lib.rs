//! The policy file: ONNX export of the actor MLP and inference of ONNX policies with tract, below
//! both training (which exports) and evaluation (which runs), so neither needs the other.
//!
//! Export builds an `onnx.ModelProto` with tract's prost types (`tract_onnx::pb`) and encodes it
//! with `prost::Message::encode_to_vec`. The graph is
//!
//! ```text
//! obs [batch, in] -> Sub(mean) -> Div(std + eps) -> [Clip(-c, c)]
//!                 -> Gemm -> act -> ... -> Gemm -> actions [batch, out]
//! ```
//!
//! (opset 17, IR version 8, producer `anybipe`), the same interface as rsl_rl's exporter: input
//! `obs`, output `actions`, observation normaliser folded into the graph.
//!
//! [`OnnxPolicy`] loads any ONNX file with one float input `[batch, n]` and one float output
//! `[batch, m]`. The model is optimised once with a symbolic batch dimension, so one plan serves
//! every batch size. A model tract cannot optimise with a symbolic batch (one that hard-codes its
//! batch size in a reshape, say) is optimised at its declared batch size instead, and larger
//! batches are run chunk by chunk (the last chunk zero-padded).
mod error;
mod export;
mod inference;
#[cfg(test)]
mod tests;

pub use error::OnnxError;
pub use export::{
    ActorExport, EXPORT_IR_VERSION, EXPORT_OPSET, OBS_NAMES_KEY, OnnxActivation, export_actor,
    export_linear,
};
pub use inference::OnnxPolicy;
