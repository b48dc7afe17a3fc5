//! What the deployment tests share: a policy whose output is NaN.
use anybipe_policy::{ActorExport, OnnxActivation, OnnxPolicy, export_actor};
use anybipe_sim::{RobotModel, TaskConfig};
use std::path::Path;

/// A policy of the task's layout whose normaliser divides by the smallest f32: gravity's z and
/// the forward command become -inf and +inf, and their sum NaN (the exporter refuses NaN
/// parameters, so a NaN must come from the inputs).
pub fn nan_policy(task: &TaskConfig, model: &RobotModel, dir: &Path) -> OnnxPolicy {
    let layout = anybipe_sim::ObsLayout::new(task, model);
    let (n_in, n) = (layout.policy.len(), model.joints.len());
    let mut params = vec![1.0f32; n_in * n];
    params.extend(vec![0.0f32; n]);
    let path = dir.join("nan.onnx");
    export_actor(
        &path,
        &ActorExport {
            sizes: &[n_in, n],
            activation: OnnxActivation::Elu,
            params: &params,
            obs_mean: &vec![0.0; n_in],
            obs_std: &vec![f32::from_bits(1); n_in],
            eps: 0.0,
            obs_clip: None,
            input_names_doc: &layout.policy,
        },
    )
    .unwrap();
    OnnxPolicy::load(&path).unwrap()
}
