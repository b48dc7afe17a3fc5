//! ONNX export of the actor MLP and inference of ONNX policies with tract.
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

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use prost::Message;
use tract_onnx::pb;
use tract_onnx::prelude::*;

/// Hidden-layer activation of the exported MLP.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnnxActivation {
    /// ELU with alpha = 1.
    Elu,
    Tanh,
    Relu,
}

/// Everything [`export_actor`] needs, as plain data.
#[derive(Debug, Clone, Copy)]
pub struct ActorExport<'a> {
    /// Layer sizes `[in, h1, ..., out]`.
    pub sizes: &'a [usize],
    /// Activation after every hidden layer (the output layer is linear).
    pub activation: OnnxActivation,
    /// Flat parameters: per layer `l`, the weight `W_l` row-major `[in_l x out_l]` (`Y = X W + b`),
    /// then the bias `b_l` `[out_l]`.
    pub params: &'a [f32],
    /// Empirical observation normaliser (rsl_rl EmpiricalNormalization):
    /// `x_n = (x - mean) / (std + eps)`, with `std = sqrt(var)`.
    /// Both empty: no normaliser in the graph.
    pub obs_mean: &'a [f32],
    pub obs_std: &'a [f32],
    pub eps: f32,
    /// Optional clip of the normalised observation to `[-c, c]` (None: no clip).
    pub obs_clip: Option<f32>,
    /// Names of the observation entries, stored comma-joined in the model's `metadata_props`
    /// under key `obs_names` (empty: no key). Names may not contain commas.
    pub input_names_doc: &'a [String],
}

/// Errors of ONNX export and inference; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum OnnxError {
    #[error("ONNX file {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot export the actor to {path}: {reason}")]
    InvalidActor { path: PathBuf, reason: String },
    #[error("ONNX file {path}: cannot read the model: {reason}")]
    Parse { path: PathBuf, reason: String },
    #[error("ONNX file {path}: expected exactly one graph {which}, found {found}: [{names}]")]
    Count {
        path: PathBuf,
        which: &'static str,
        found: usize,
        names: String,
    },
    #[error(
        "ONNX file {path}: {which} `{name}` must be a float tensor of shape [batch, n], found {found}"
    )]
    Signature {
        path: PathBuf,
        which: &'static str,
        name: String,
        found: String,
    },
    #[error("ONNX file {path}: tract cannot prepare the model: {reason}")]
    Prepare { path: PathBuf, reason: String },
    #[error(
        "ONNX policy {path}: obs holds {got} values, expected batch {batch} x input size {input_size} = {expected}"
    )]
    ObsLength {
        path: PathBuf,
        got: usize,
        batch: usize,
        input_size: usize,
        expected: usize,
    },
    #[error("ONNX policy {path}: inference failed: {reason}")]
    Run { path: PathBuf, reason: String },
}

/// ONNX opset the exporter targets (tract is tested against opsets 9 to 18).
pub const EXPORT_OPSET: i64 = 17;
/// ONNX IR version the exporter writes (the IR of opset 17).
pub const EXPORT_IR_VERSION: i64 = 8;
/// Metadata key of the comma-joined observation names.
pub const OBS_NAMES_KEY: &str = "obs_names";

const FLOAT: i32 = pb::tensor_proto::DataType::Float as i32;

// ---------------------------------------------------------------------------------------------
// Export
// ---------------------------------------------------------------------------------------------

/// Writes the actor as an ONNX model to `path`, atomically (temp file in the same folder, then
/// rename). The parent folder is created if needed.
pub fn export_actor(path: &Path, actor: &ActorExport) -> Result<(), OnnxError> {
    let model = actor_model(actor).map_err(|reason| OnnxError::InvalidActor {
        path: path.to_path_buf(),
        reason,
    })?;
    let bytes = model.encode_to_vec();
    write_atomic(path, &bytes)
}

/// Builds the `ModelProto` of the actor, or says why the actor is inconsistent.
fn actor_model(a: &ActorExport) -> Result<pb::ModelProto, String> {
    let sizes = a.sizes;
    if sizes.len() < 2 {
        return Err(format!(
            "sizes {sizes:?} must hold at least an input and an output size"
        ));
    }
    if let Some(i) = sizes.iter().position(|&s| s == 0) {
        return Err(format!("sizes {sizes:?}: entry {i} is zero"));
    }
    let expected: usize = sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum();
    if a.params.len() != expected {
        return Err(format!(
            "{} parameters given, sizes {sizes:?} need {expected}",
            a.params.len()
        ));
    }
    if let Some(i) = a.params.iter().position(|p| !p.is_finite()) {
        return Err(format!("parameter {i} is not finite ({})", a.params[i]));
    }
    let n_in = sizes[0];
    let n_out = *sizes.last().unwrap();
    let normalise = !(a.obs_mean.is_empty() && a.obs_std.is_empty());
    let mut denom = Vec::new();
    if normalise {
        if a.obs_mean.len() != n_in || a.obs_std.len() != n_in {
            return Err(format!(
                "normaliser has {} means and {} stds, the input size is {n_in}",
                a.obs_mean.len(),
                a.obs_std.len()
            ));
        }
        if !a.eps.is_finite() || a.eps < 0.0 {
            return Err(format!("normaliser eps {} must be finite and >= 0", a.eps));
        }
        for i in 0..n_in {
            let (m, s) = (a.obs_mean[i], a.obs_std[i]);
            let d = s + a.eps;
            if !m.is_finite() || !s.is_finite() || s < 0.0 || d <= 0.0 || !d.is_finite() {
                return Err(format!(
                    "normaliser entry {i}: mean {m}, std {s}, std + eps {d} (need finite mean, std >= 0, std + eps > 0)"
                ));
            }
            denom.push(d);
        }
    }
    if let Some(c) = a.obs_clip
        && (c.is_nan() || c <= 0.0 || !c.is_finite())
    {
        return Err(format!("observation clip {c} must be finite and > 0"));
    }
    if !a.input_names_doc.is_empty() {
        if a.input_names_doc.len() != n_in {
            return Err(format!(
                "{} observation names given, the input size is {n_in}",
                a.input_names_doc.len()
            ));
        }
        if let Some(n) = a.input_names_doc.iter().find(|n| n.contains(',')) {
            return Err(format!("observation name {n:?} contains a comma"));
        }
    }

    let mut nodes = Vec::new();
    let mut inits = Vec::new();
    let mut cur = "obs".to_string();
    if normalise {
        inits.push(float_tensor("obs_mean", &[n_in as i64], a.obs_mean));
        inits.push(float_tensor("obs_std_plus_eps", &[n_in as i64], &denom));
        nodes.push(node(
            "normalizer_sub",
            "Sub",
            &[&cur, "obs_mean"],
            "obs_centered",
            vec![],
        ));
        nodes.push(node(
            "normalizer_div",
            "Div",
            &["obs_centered", "obs_std_plus_eps"],
            "obs_normalized",
            vec![],
        ));
        cur = "obs_normalized".into();
    }
    if let Some(c) = a.obs_clip {
        inits.push(float_tensor("obs_clip_min", &[], &[-c]));
        inits.push(float_tensor("obs_clip_max", &[], &[c]));
        nodes.push(node(
            "normalizer_clip",
            "Clip",
            &[&cur, "obs_clip_min", "obs_clip_max"],
            "obs_clipped",
            vec![],
        ));
        cur = "obs_clipped".into();
    }
    let layers = sizes.len() - 1;
    let mut offset = 0;
    for l in 0..layers {
        let (i, o) = (sizes[l], sizes[l + 1]);
        let w = &a.params[offset..offset + i * o];
        offset += i * o;
        let b = &a.params[offset..offset + o];
        offset += o;
        let (wn, bn) = (format!("actor.{l}.weight"), format!("actor.{l}.bias"));
        inits.push(float_tensor(&wn, &[i as i64, o as i64], w));
        inits.push(float_tensor(&bn, &[o as i64], b));
        let last = l + 1 == layers;
        let lin = if last {
            "actions".to_string()
        } else {
            format!("actor.{l}.linear")
        };
        nodes.push(node(
            &format!("actor.{l}.gemm"),
            "Gemm",
            &[&cur, &wn, &bn],
            &lin,
            vec![],
        ));
        cur = lin;
        if !last {
            let act = format!("actor.{l}.act");
            let (op, attrs) = match a.activation {
                OnnxActivation::Elu => ("Elu", vec![float_attr("alpha", 1.0)]),
                OnnxActivation::Tanh => ("Tanh", vec![]),
                OnnxActivation::Relu => ("Relu", vec![]),
            };
            nodes.push(node(
                &format!("actor.{l}.{}", op.to_lowercase()),
                op,
                &[&cur],
                &act,
                attrs,
            ));
            cur = act;
        }
    }
    debug_assert_eq!(offset, a.params.len());

    let graph = pb::GraphProto {
        name: "anybipe_actor".into(),
        node: nodes,
        initializer: inits,
        input: vec![value_info("obs", n_in)],
        output: vec![value_info("actions", n_out)],
        ..Default::default()
    };
    let mut metadata_props = Vec::new();
    if !a.input_names_doc.is_empty() {
        metadata_props.push(pb::StringStringEntryProto {
            key: OBS_NAMES_KEY.into(),
            value: a.input_names_doc.join(","),
        });
    }
    Ok(pb::ModelProto {
        ir_version: EXPORT_IR_VERSION,
        opset_import: vec![pb::OperatorSetIdProto {
            domain: String::new(),
            version: EXPORT_OPSET,
        }],
        producer_name: "anybipe".into(),
        producer_version: env!("CARGO_PKG_VERSION").into(),
        doc_string: format!(
            "anybipe actor MLP {:?}, {:?} hidden activation, observation normaliser folded in",
            sizes, a.activation
        ),
        graph: Some(graph),
        metadata_props,
        ..Default::default()
    })
}

fn float_tensor(name: &str, dims: &[i64], data: &[f32]) -> pb::TensorProto {
    let mut raw = Vec::with_capacity(data.len() * 4);
    for v in data {
        raw.extend_from_slice(&v.to_le_bytes());
    }
    pb::TensorProto {
        name: name.into(),
        dims: dims.to_vec(),
        data_type: FLOAT,
        raw_data: raw,
        ..Default::default()
    }
}

fn node(
    name: &str,
    op: &str,
    inputs: &[&str],
    output: &str,
    attribute: Vec<pb::AttributeProto>,
) -> pb::NodeProto {
    pb::NodeProto {
        name: name.into(),
        op_type: op.into(),
        input: inputs.iter().map(|s| s.to_string()).collect(),
        output: vec![output.into()],
        attribute,
        ..Default::default()
    }
}

fn float_attr(name: &str, f: f32) -> pb::AttributeProto {
    pb::AttributeProto {
        name: name.into(),
        r#type: pb::attribute_proto::AttributeType::Float as i32,
        f,
        ..Default::default()
    }
}

/// `name`: float `[batch, n]` with a symbolic batch dimension.
fn value_info(name: &str, n: usize) -> pb::ValueInfoProto {
    use pb::tensor_shape_proto::{Dimension, dimension::Value};
    let dim = |v| Dimension {
        value: Some(v),
        ..Default::default()
    };
    pb::ValueInfoProto {
        name: name.into(),
        r#type: Some(pb::TypeProto {
            value: Some(pb::type_proto::Value::TensorType(pb::type_proto::Tensor {
                elem_type: FLOAT,
                shape: Some(pb::TensorShapeProto {
                    dim: vec![
                        dim(Value::DimParam("batch".into())),
                        dim(Value::DimValue(n as i64)),
                    ],
                }),
            })),
            ..Default::default()
        }),
        ..Default::default()
    }
}

/// Writes `bytes` with the run files' one atomic write.
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), OnnxError> {
    anybipe_runfiles::write_atomic(path, bytes).map_err(|source| OnnxError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes a linear policy `actions = obs W + b` (`W` row-major `[inputs x outputs]`), e.g. a
/// hand-made controller or a test policy, with the observation names in the metadata (none: the
/// reader then needs the task's layout size).
pub fn export_linear(
    path: &Path,
    input_names: &[String],
    inputs: usize,
    weights: &[f32],
    bias: &[f32],
) -> Result<(), OnnxError> {
    let outputs = bias.len();
    assert_eq!(weights.len(), inputs * outputs, "W is inputs x outputs");
    let mut params = weights.to_vec();
    params.extend_from_slice(bias);
    export_actor(
        path,
        &ActorExport {
            sizes: &[inputs, outputs],
            activation: OnnxActivation::Elu,
            params: &params,
            obs_mean: &[],
            obs_std: &[],
            eps: 1e-8,
            obs_clip: None,
            input_names_doc: input_names,
        },
    )
}

// ---------------------------------------------------------------------------------------------
// Inference
// ---------------------------------------------------------------------------------------------

/// An ONNX policy `[batch, n] -> [batch, m]` prepared by tract.
pub struct OnnxPolicy {
    path: PathBuf,
    plan: Arc<TypedRunnableModel>,
    /// `None`: the plan has a symbolic batch dimension and runs any batch in one go.
    /// `Some(k)`: the plan only runs batches of exactly `k` rows.
    fixed_batch: Option<usize>,
    input_size: usize,
    output_size: usize,
    input_name: String,
    output_name: String,
    obs_names: Option<Vec<String>>,
    /// A reusable tract session (its buffers survive between calls); a caller that finds it
    /// taken by another thread spawns its own.
    state: Mutex<Option<TypedSimpleState>>,
}

impl std::fmt::Debug for OnnxPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnnxPolicy")
            .field("path", &self.path)
            .field("input", &(&self.input_name, self.input_size))
            .field("output", &(&self.output_name, self.output_size))
            .field("fixed_batch", &self.fixed_batch)
            .finish_non_exhaustive()
    }
}

/// A dimension of a declared ONNX shape.
#[derive(Debug, Clone, PartialEq)]
enum DeclDim {
    Fixed(i64),
    Param(String),
    Unknown,
}

/// Declared element type and shape (None: not declared) of a graph input or output.
fn declared(vi: &pb::ValueInfoProto) -> (Option<i32>, Option<Vec<DeclDim>>) {
    use pb::tensor_shape_proto::dimension::Value;
    match vi.r#type.as_ref().and_then(|t| t.value.as_ref()) {
        Some(pb::type_proto::Value::TensorType(t)) => {
            let shape = t.shape.as_ref().map(|s| {
                s.dim
                    .iter()
                    .map(|d| match &d.value {
                        Some(Value::DimValue(v)) => DeclDim::Fixed(*v),
                        Some(Value::DimParam(p)) if !p.is_empty() => DeclDim::Param(p.clone()),
                        _ => DeclDim::Unknown,
                    })
                    .collect()
            });
            let elem = (t.elem_type != 0).then_some(t.elem_type);
            (elem, shape)
        }
        None => (None, None),
    }
}

fn elem_name(e: i32) -> String {
    pb::tensor_proto::DataType::try_from(e)
        .map(|d| d.as_str_name().to_string())
        .unwrap_or_else(|_| format!("data type {e}"))
}

fn describe(elem: Option<i32>, shape: &Option<Vec<DeclDim>>) -> String {
    let e = elem
        .map(elem_name)
        .unwrap_or_else(|| "undeclared type".into());
    let s = match shape {
        None => "undeclared shape".to_string(),
        Some(dims) => format!(
            "[{}]",
            dims.iter()
                .map(|d| match d {
                    DeclDim::Fixed(v) => v.to_string(),
                    DeclDim::Param(p) => p.clone(),
                    DeclDim::Unknown => "?".into(),
                })
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    format!("{e} {s}")
}

fn fact_str(f: &TypedFact) -> String {
    format!("{:?} {:?}", f.datum_type, f.shape)
}

/// The result of preparing a model: the plan and the output size.
type Prepared = (Arc<TypedRunnableModel>, usize);

impl OnnxPolicy {
    /// Loads and prepares an ONNX file with one float input `[batch, n]` and one float output
    /// `[batch, m]` (any names, fixed `n`; the batch dimension may be symbolic or fixed).
    pub fn load(path: &Path) -> Result<Self, OnnxError> {
        let p = || path.to_path_buf();
        let bytes = std::fs::read(path).map_err(|source| OnnxError::Io { path: p(), source })?;
        let onnx = tract_onnx::onnx();
        let proto = onnx
            .proto_model_for_read(&mut &bytes[..])
            .map_err(|e| OnnxError::Parse {
                path: p(),
                reason: format!("{e:#}"),
            })?;
        let graph = proto.graph.as_ref().ok_or_else(|| OnnxError::Parse {
            path: p(),
            reason: "the model has no graph".into(),
        })?;

        // Graph inputs that are not initializers (IR < 4 lists the weights as inputs too).
        let inputs: Vec<&pb::ValueInfoProto> = graph
            .input
            .iter()
            .filter(|i| !graph.initializer.iter().any(|t| t.name == i.name))
            .collect();
        let names = |v: &[&pb::ValueInfoProto]| {
            v.iter()
                .map(|i| format!("`{}`", i.name))
                .collect::<Vec<_>>()
                .join(", ")
        };
        if inputs.len() != 1 {
            return Err(OnnxError::Count {
                path: p(),
                which: "input",
                found: inputs.len(),
                names: names(&inputs),
            });
        }
        let outputs: Vec<&pb::ValueInfoProto> = graph.output.iter().collect();
        if outputs.len() != 1 {
            return Err(OnnxError::Count {
                path: p(),
                which: "output",
                found: outputs.len(),
                names: names(&outputs),
            });
        }
        let (input, output) = (inputs[0], outputs[0]);

        let (in_elem, in_shape) = declared(input);
        let sig_err = |which, vi: &pb::ValueInfoProto, found: String| OnnxError::Signature {
            path: p(),
            which,
            name: vi.name.clone(),
            found,
        };
        let in_desc = describe(in_elem, &in_shape);
        if in_elem != Some(FLOAT) {
            return Err(sig_err("input", input, in_desc));
        }
        let (batch_decl, input_size) = match in_shape.as_deref() {
            Some([b, DeclDim::Fixed(n)]) if *n > 0 => (b.clone(), *n as usize),
            _ => return Err(sig_err("input", input, in_desc)),
        };
        let (out_elem, out_shape) = declared(output);
        let out_desc = describe(out_elem, &out_shape);
        if out_elem.is_some_and(|e| e != FLOAT) || out_shape.as_ref().is_some_and(|s| s.len() != 2)
        {
            return Err(sig_err("output", output, out_desc));
        }

        let dir = path.parent().and_then(|d| d.to_str());
        let parsed = onnx.parse(&proto, dir).map_err(|e| OnnxError::Parse {
            path: p(),
            reason: format!("{e:#}"),
        })?;
        if !parsed.unresolved_inputs.is_empty() {
            return Err(OnnxError::Parse {
                path: p(),
                reason: format!("unresolved inputs {:?}", parsed.unresolved_inputs),
            });
        }
        let model = parsed.model;

        // First choice: a symbolic batch, one plan for every batch size.
        let sym_name = match &batch_decl {
            DeclDim::Param(s) => s.clone(),
            _ => "batch".to_string(),
        };
        // `None`: symbolic batch; `Some(k)`: batch fixed at k.
        let prepare = |fixed: Option<usize>| -> Result<Prepared, String> {
            let mut m = model.clone();
            let batch = match fixed {
                None => TDim::Sym(m.sym(&sym_name)),
                Some(k) => k.to_dim(),
            };
            m.set_input_fact(0, f32::fact([batch.clone(), input_size.to_dim()]).into())
                .map_err(|e| format!("{e:#}"))?;
            let typed = m.into_optimized().map_err(|e| format!("{e:#}"))?;
            let f = typed.output_fact(0).map_err(|e| format!("{e:#}"))?;
            let bad = || format!("output `{}` is {}", output.name, fact_str(f));
            if f.datum_type != f32::datum_type() || f.shape.rank() != 2 || f.shape[0] != batch {
                return Err(bad());
            }
            let out_n = match f.shape[1].as_i64() {
                Some(m) if m > 0 => m as usize,
                _ => return Err(bad()),
            };
            let plan = typed.into_runnable().map_err(|e| format!("{e:#}"))?;
            Ok((plan, out_n))
        };
        let (plan, output_size, fixed_batch) = match prepare(None) {
            Ok((plan, m)) => (plan, m, None),
            Err(sym_err) => {
                let k = match batch_decl {
                    DeclDim::Fixed(k) if k > 0 => k as usize,
                    _ => 1,
                };
                match prepare(Some(k)) {
                    Ok((plan, m)) => (plan, m, Some(k)),
                    Err(fixed_err) => {
                        return Err(OnnxError::Prepare {
                            path: p(),
                            reason: format!(
                                "with a symbolic batch: {sym_err}; with batch {k}: {fixed_err}"
                            ),
                        });
                    }
                }
            }
        };
        if let Some(DeclDim::Fixed(m)) = out_shape.as_ref().map(|s| s[1].clone())
            && m != output_size as i64
        {
            return Err(sig_err(
                "output",
                output,
                format!("{out_desc}, but the graph computes {output_size} columns"),
            ));
        }

        let obs_names = proto
            .metadata_props
            .iter()
            .find(|e| e.key == OBS_NAMES_KEY)
            .map(|e| {
                if e.value.trim().is_empty() {
                    Vec::new()
                } else {
                    e.value.split(',').map(|s| s.trim().to_string()).collect()
                }
            });
        Ok(OnnxPolicy {
            path: p(),
            plan,
            fixed_batch,
            input_size,
            output_size,
            input_name: input.name.clone(),
            output_name: output.name.clone(),
            obs_names,
            state: Mutex::new(None),
        })
    }

    pub fn input_size(&self) -> usize {
        self.input_size
    }
    pub fn output_size(&self) -> usize {
        self.output_size
    }
    pub fn input_name(&self) -> &str {
        &self.input_name
    }
    pub fn output_name(&self) -> &str {
        &self.output_name
    }
    /// The file this policy was loaded from.
    pub fn path(&self) -> &Path {
        &self.path
    }
    /// `Some(k)` when the model only runs at batch size `k` (bigger batches run in chunks).
    pub fn fixed_batch(&self) -> Option<usize> {
        self.fixed_batch
    }

    /// `metadata_props["obs_names"]` if present, split on commas.
    pub fn obs_names(&self) -> Option<Vec<String>> {
        self.obs_names.clone()
    }

    /// Runs a batch: `obs` is `[batch x input_size]` row-major; `out` is cleared and receives
    /// `[batch x output_size]` row-major.
    pub fn run(&self, obs: &[f32], batch: usize, out: &mut Vec<f32>) -> Result<(), OnnxError> {
        let expected = batch * self.input_size;
        if obs.len() != expected {
            return Err(OnnxError::ObsLength {
                path: self.path.clone(),
                got: obs.len(),
                batch,
                input_size: self.input_size,
                expected,
            });
        }
        out.clear();
        if batch == 0 {
            return Ok(());
        }
        out.reserve(batch * self.output_size);
        match self.fixed_batch {
            None => self.run_exact(obs, batch, out),
            Some(k) => {
                let mut padded = Vec::new();
                for chunk in obs.chunks(k * self.input_size) {
                    let rows = chunk.len() / self.input_size;
                    if rows == k {
                        self.run_exact(chunk, k, out)?;
                    } else {
                        padded.clear();
                        padded.extend_from_slice(chunk);
                        padded.resize(k * self.input_size, 0.0);
                        self.run_exact(&padded, k, out)?;
                        out.truncate(out.len() - (k - rows) * self.output_size);
                    }
                }
                Ok(())
            }
        }
    }

    /// Runs exactly `batch` rows through the plan and appends the result to `out`.
    fn run_exact(&self, obs: &[f32], batch: usize, out: &mut Vec<f32>) -> Result<(), OnnxError> {
        let err = |e: TractError| OnnxError::Run {
            path: self.path.clone(),
            reason: format!("{e:#}"),
        };
        let input = Tensor::from_shape(&[batch, self.input_size], obs).map_err(err)?;
        // Take the cached session if it is free; otherwise (another thread runs) spawn one.
        let cached = self.state.try_lock().ok().and_then(|mut s| s.take());
        let mut state = match cached {
            Some(s) => s,
            None => self.plan.spawn().map_err(err)?,
        };
        let outputs = state.run(tvec!(input.into_tvalue())).map_err(err)?;
        let view = outputs[0].to_plain_array_view::<f32>().map_err(err)?;
        if view.shape() != [batch, self.output_size] {
            return Err(OnnxError::Run {
                path: self.path.clone(),
                reason: format!(
                    "output has shape {:?}, expected [{batch}, {}]",
                    view.shape(),
                    self.output_size
                ),
            });
        }
        out.extend(view.iter().copied());
        drop(outputs);
        if let Ok(mut slot) = self.state.try_lock() {
            *slot = Some(state);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use anybipe_sim::rng::Rng;

    struct Actor {
        sizes: Vec<usize>,
        activation: OnnxActivation,
        params: Vec<f32>,
        mean: Vec<f32>,
        std: Vec<f32>,
        eps: f32,
        clip: Option<f32>,
        names: Vec<String>,
    }

    impl Actor {
        fn random(
            sizes: &[usize],
            activation: OnnxActivation,
            clip: Option<f32>,
            seed: u64,
        ) -> Self {
            let mut rng = Rng::new(seed, 0);
            let mut params = Vec::new();
            for w in sizes.windows(2) {
                let s = (1.0 / w[0] as f32).sqrt() * 1.7;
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

        fn export(&self) -> ActorExport<'_> {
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

        /// Plain-Rust reference forward (f64 accumulation) of one row.
        fn forward(&self, x: &[f32]) -> Vec<f32> {
            let mut h: Vec<f64> = x
                .iter()
                .enumerate()
                .map(|(i, &v)| {
                    let d = (self.std[i] + self.eps) as f64;
                    let n = (v as f64 - self.mean[i] as f64) / d;
                    match self.clip {
                        Some(c) => n.clamp(-c as f64, c as f64),
                        None => n,
                    }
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
                            OnnxActivation::Elu => {
                                if *v > 0.0 {
                                    *v
                                } else {
                                    v.exp() - 1.0
                                }
                            }
                            OnnxActivation::Tanh => v.tanh(),
                            OnnxActivation::Relu => v.max(0.0),
                        };
                    }
                }
                h = y;
            }
            h.into_iter().map(|v| v as f32).collect()
        }
    }

    fn temp_path(name: &str) -> PathBuf {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_nanos();
        std::env::temp_dir()
            .join(format!("anybipe-onnx-{}-{nanos}", std::process::id()))
            .join(name)
    }

    fn check_against_reference(actor: &Actor, policy: &OnnxPolicy, batch: usize, seed: u64) {
        let n = actor.sizes[0];
        let m = *actor.sizes.last().unwrap();
        let mut rng = Rng::new(seed, 0);
        let obs = rng.uniform_vec(batch * n, -3.0, 3.0);
        let mut out = vec![123.0; 5];
        policy.run(&obs, batch, &mut out).unwrap();
        assert_eq!(out.len(), batch * m);
        for r in 0..batch {
            let want = actor.forward(&obs[r * n..(r + 1) * n]);
            for j in 0..m {
                let got = out[r * m + j];
                assert!(
                    (got - want[j]).abs() <= 1e-5 * (1.0 + want[j].abs()),
                    "{:?} batch {batch} row {r} col {j}: tract {got}, reference {}",
                    actor.activation,
                    want[j]
                );
            }
        }
    }

    fn roundtrip(activation: OnnxActivation, clip: Option<f32>, seed: u64) {
        let actor = Actor::random(&[6, 8, 8, 3], activation, clip, seed);
        let path = temp_path("actor.onnx");
        export_actor(&path, &actor.export()).unwrap();
        let policy = OnnxPolicy::load(&path).unwrap();
        assert_eq!(policy.input_size(), 6);
        assert_eq!(policy.output_size(), 3);
        assert_eq!(policy.input_name(), "obs");
        assert_eq!(policy.output_name(), "actions");
        assert_eq!(policy.fixed_batch(), None, "the batch should stay symbolic");
        assert_eq!(policy.obs_names().unwrap(), actor.names);
        for (batch, s) in [(1, 1), (37, 2), (1, 3), (5, 4)] {
            check_against_reference(&actor, &policy, batch, seed * 10 + s);
        }
        std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    }

    #[test]
    fn elu_actor_roundtrip() {
        roundtrip(OnnxActivation::Elu, None, 1);
    }

    #[test]
    fn tanh_actor_roundtrip() {
        roundtrip(OnnxActivation::Tanh, None, 2);
    }

    #[test]
    fn relu_actor_roundtrip() {
        roundtrip(OnnxActivation::Relu, None, 3);
    }

    #[test]
    fn clipped_actor_roundtrip() {
        roundtrip(OnnxActivation::Elu, Some(0.8), 4);
    }

    #[test]
    fn single_layer_without_normaliser() {
        let mut actor = Actor::random(&[4, 2], OnnxActivation::Elu, None, 5);
        actor.names.clear();
        let path = temp_path("linear.onnx");
        let mut export = actor.export();
        export.obs_mean = &[];
        export.obs_std = &[];
        export_actor(&path, &export).unwrap();
        let policy = OnnxPolicy::load(&path).unwrap();
        assert_eq!(policy.obs_names(), None);
        let obs = [0.5f32, -1.0, 2.0, 0.25];
        let mut out = Vec::new();
        policy.run(&obs, 1, &mut out).unwrap();
        for (j, got) in out.iter().enumerate() {
            let mut want = actor.params[8 + j];
            for (i, x) in obs.iter().enumerate() {
                want += x * actor.params[i * 2 + j];
            }
            assert!((got - want).abs() < 1e-5, "{got} vs {want}");
        }
        std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    }

    #[test]
    fn export_rejects_inconsistent_actors() {
        let actor = Actor::random(&[6, 8, 3], OnnxActivation::Tanh, None, 6);
        let path = temp_path("bad.onnx");
        let mut e = actor.export();
        e.params = &actor.params[1..];
        let err = export_actor(&path, &e).unwrap_err().to_string();
        assert!(
            err.contains("parameters") && err.contains("bad.onnx"),
            "{err}"
        );
        let mut e = actor.export();
        e.obs_std = &actor.std[1..];
        assert!(export_actor(&path, &e).is_err());
        let names: Vec<String> = (0..6).map(|i| format!("a,{i}")).collect();
        let mut e = actor.export();
        e.input_names_doc = &names;
        assert!(
            export_actor(&path, &e)
                .unwrap_err()
                .to_string()
                .contains("comma")
        );
        let mut e = actor.export();
        e.obs_clip = Some(-1.0);
        assert!(export_actor(&path, &e).is_err());
        assert!(!path.exists());
    }

    #[test]
    fn load_errors_name_the_file() {
        let path = temp_path("missing.onnx");
        let err = OnnxPolicy::load(&path).unwrap_err().to_string();
        assert!(err.contains("missing.onnx"), "{err}");

        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        let garbage = path.with_file_name("garbage.onnx");
        std::fs::write(&garbage, b"\x08\x07\xff\xff\xff not a model").unwrap();
        let err = OnnxPolicy::load(&garbage).unwrap_err().to_string();
        assert!(err.contains("garbage.onnx"), "{err}");

        // A model whose input has rank 3.
        let actor = Actor::random(&[3, 2], OnnxActivation::Relu, None, 7);
        let mut model = actor_model(&actor.export()).unwrap();
        let graph = model.graph.as_mut().unwrap();
        if let Some(pb::type_proto::Value::TensorType(t)) =
            graph.input[0].r#type.as_mut().unwrap().value.as_mut()
        {
            t.shape
                .as_mut()
                .unwrap()
                .dim
                .push(pb::tensor_shape_proto::Dimension {
                    value: Some(pb::tensor_shape_proto::dimension::Value::DimValue(5)),
                    ..Default::default()
                });
        }
        let rank3 = path.with_file_name("rank3.onnx");
        std::fs::write(&rank3, model.encode_to_vec()).unwrap();
        let err = OnnxPolicy::load(&rank3).unwrap_err().to_string();
        assert!(
            err.contains("rank3.onnx")
                && err.contains("input `obs`")
                && err.contains("[batch, 3, 5]"),
            "{err}"
        );
        std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    }

    #[test]
    fn run_checks_obs_length_and_empty_batch() {
        let actor = Actor::random(&[6, 4, 2], OnnxActivation::Elu, None, 8);
        let path = temp_path("len.onnx");
        export_actor(&path, &actor.export()).unwrap();
        let policy = OnnxPolicy::load(&path).unwrap();
        let mut out = vec![1.0];
        let err = policy.run(&[0.0; 11], 2, &mut out).unwrap_err().to_string();
        assert!(err.contains("len.onnx") && err.contains("12"), "{err}");
        policy.run(&[], 0, &mut out).unwrap();
        assert!(out.is_empty());
        std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    }

    /// A model declared with a fixed batch of 1 still runs any batch (symbolic re-typing, or
    /// row-by-row fallback).
    #[test]
    fn fixed_batch_model_runs_any_batch() {
        let actor = Actor::random(&[6, 8, 3], OnnxActivation::Tanh, None, 9);
        let mut model = actor_model(&actor.export()).unwrap();
        let graph = model.graph.as_mut().unwrap();
        for vi in graph.input.iter_mut().chain(graph.output.iter_mut()) {
            if let Some(pb::type_proto::Value::TensorType(t)) =
                vi.r#type.as_mut().unwrap().value.as_mut()
            {
                t.shape.as_mut().unwrap().dim[0].value =
                    Some(pb::tensor_shape_proto::dimension::Value::DimValue(1));
            }
        }
        let path = temp_path("fixed.onnx");
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, model.encode_to_vec()).unwrap();
        let policy = OnnxPolicy::load(&path).unwrap();
        assert_eq!(
            policy.fixed_batch(),
            None,
            "a plain MLP takes a symbolic batch"
        );
        check_against_reference(&actor, &policy, 1, 1);
        check_against_reference(&actor, &policy, 37, 2);
        std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    }

    /// A model that hard-codes batch 2 in a Reshape cannot take a symbolic batch: it falls back
    /// to a fixed-batch plan and runs other batch sizes in (zero-padded) chunks.
    #[test]
    fn hard_coded_batch_falls_back_to_chunks() {
        let actor = Actor::random(&[6, 8, 3], OnnxActivation::Elu, None, 12);
        let mut model = actor_model(&actor.export()).unwrap();
        let graph = model.graph.as_mut().unwrap();
        let int64 = pb::tensor_proto::DataType::Int64 as i32;
        graph.initializer.push(pb::TensorProto {
            name: "fixed_shape".into(),
            dims: vec![2],
            data_type: int64,
            int64_data: vec![2, 6],
            ..Default::default()
        });
        graph.node.insert(
            0,
            node(
                "reshape",
                "Reshape",
                &["obs", "fixed_shape"],
                "obs_r",
                vec![],
            ),
        );
        graph.node[1].input[0] = "obs_r".into();
        for vi in graph.input.iter_mut().chain(graph.output.iter_mut()) {
            if let Some(pb::type_proto::Value::TensorType(t)) =
                vi.r#type.as_mut().unwrap().value.as_mut()
            {
                t.shape.as_mut().unwrap().dim[0].value =
                    Some(pb::tensor_shape_proto::dimension::Value::DimValue(2));
            }
        }
        let path = temp_path("reshape.onnx");
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, model.encode_to_vec()).unwrap();
        let policy = OnnxPolicy::load(&path).unwrap();
        assert_eq!(policy.fixed_batch(), Some(2));
        for (batch, seed) in [(1, 1), (2, 2), (37, 3)] {
            check_against_reference(&actor, &policy, batch, seed);
        }
        std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    }

    #[test]
    fn policy_is_send_and_sync_and_threads_agree() {
        fn assert_send_sync<T: Send + Sync>() {}
        assert_send_sync::<OnnxPolicy>();
        let actor = Actor::random(&[6, 16, 3], OnnxActivation::Elu, None, 10);
        let path = temp_path("threads.onnx");
        export_actor(&path, &actor.export()).unwrap();
        let policy = OnnxPolicy::load(&path).unwrap();
        std::thread::scope(|s| {
            for t in 0..4 {
                let (policy, actor) = (&policy, &actor);
                s.spawn(move || {
                    for i in 0..50 {
                        check_against_reference(actor, policy, 1 + (i % 7), t * 100 + i as u64);
                    }
                });
            }
        });
        std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    }
}
