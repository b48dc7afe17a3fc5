//! Inference: any ONNX file with one float input `[batch, n]` and one float output `[batch, m]`,
//! prepared once by tract and run from any thread.
use crate::error::OnnxError;
use crate::export::{FLOAT, OBS_NAMES_KEY};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use tract_onnx::pb;
use tract_onnx::prelude::*;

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
