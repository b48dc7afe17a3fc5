//! Export: an actor MLP (or a linear controller) as an `onnx.ModelProto` built with tract's prost
//! types and written atomically.
use crate::error::OnnxError;
use prost::Message;
use std::path::Path;
use tract_onnx::pb;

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

/// ONNX opset the exporter targets (tract is tested against opsets 9 to 18).
pub const EXPORT_OPSET: i64 = 17;
/// ONNX IR version the exporter writes (the IR of opset 17).
pub const EXPORT_IR_VERSION: i64 = 8;
/// Metadata key of the comma-joined observation names.
pub const OBS_NAMES_KEY: &str = "obs_names";

/// ONNX's element type code of `float`.
pub(crate) const FLOAT: i32 = pb::tensor_proto::DataType::Float as i32;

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
pub(crate) fn actor_model(a: &ActorExport) -> Result<pb::ModelProto, String> {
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

pub(crate) fn node(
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
