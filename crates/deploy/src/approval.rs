//! Only what SA approved goes to a robot. Before anything is sent, `anybipe deploy` finds the
//! policy's evaluation (`evaluation.json` beside the policy, or the one named), checks that it
//! is of this very file (its SHA-256) and that SA's light is not red. Any doubt (no evaluation, an
//! evaluation without a hash or of another file, an unreadable one) is a refusal that names why;
//! `--unapproved` runs the policy anyway for bench tests, and the log says so.
use crate::DeployError;
use anybipe_eval::PolicyRecord;
use anybipe_runfiles::digest::sha256_file;
use anybipe_runfiles::evaluation::{EVALUATION_FILE, Evaluation, Level, Light, Status};
use anybipe_runfiles::read_json;
use std::path::{Path, PathBuf};

/// What was found about the policy about to run.
#[derive(Debug, Clone, PartialEq)]
pub struct Approval {
    /// What the deployment log records.
    pub record: PolicyRecord,
    /// SA's failed checks, one line each (`name: detail`), worst level first.
    pub failed: Vec<String>,
}

impl Approval {
    /// One line for the operator.
    pub fn describe(&self) -> String {
        let hash = &self.record.sha256[..12];
        match (&self.record.unapproved, self.record.light) {
            (Some(why), _) => format!("UNAPPROVED policy (sha256 {hash}...) runs anyway: {why}"),
            (None, Some(light)) => format!(
                "policy sha256 {hash}... approved: SA {} in {}",
                light.name(),
                self.record
                    .evaluation
                    .as_deref()
                    .map(|p| p.display().to_string())
                    .unwrap_or_default()
            ),
            (None, None) => format!("policy sha256 {hash}..."),
        }
    }
}

/// Where the evaluation of `policy` is: `evaluation` (a file, or a folder holding
/// `evaluation.json`), else `evaluation.json` beside the policy.
pub fn evaluation_file(policy: &Path, evaluation: Option<&Path>) -> PathBuf {
    match evaluation {
        Some(p) if p.is_dir() => p.join(EVALUATION_FILE),
        Some(p) => p.to_path_buf(),
        None => policy
            .parent()
            .unwrap_or_else(|| Path::new("."))
            .join(EVALUATION_FILE),
    }
}

/// Checks that SA approved `policy` (see the module's doc). With `unapproved`, a policy that
/// fails the check is returned with the reason recorded instead of refused.
pub fn check(
    policy: &Path,
    evaluation: Option<&Path>,
    unapproved: bool,
) -> Result<Approval, DeployError> {
    let sha256 = sha256_file(policy).map_err(|e| DeployError::NotApproved {
        policy: policy.to_path_buf(),
        reason: e.to_string(),
    })?;
    let file = evaluation_file(policy, evaluation);
    let mut record = PolicyRecord {
        file: policy.to_path_buf(),
        sha256,
        evaluation: None,
        light: None,
        unapproved: None,
    };
    let mut failed = Vec::new();
    let verdict = judge(&file, &mut record, &mut failed);
    match verdict {
        Ok(()) => Ok(Approval { record, failed }),
        Err(reason) if unapproved => {
            record.unapproved = Some(reason);
            Ok(Approval { record, failed })
        }
        Err(reason) => Err(DeployError::NotApproved {
            policy: policy.to_path_buf(),
            reason,
        }),
    }
}

/// Reads the evaluation at `file` into `record`; `Err` says why the policy may not run.
fn judge(file: &Path, record: &mut PolicyRecord, failed: &mut Vec<String>) -> Result<(), String> {
    if !file.is_file() {
        return Err(format!(
            "no evaluation at {} (evaluate it: `anybipe eval <policy> --out <dir>`, then `--evaluation <dir>`)",
            file.display()
        ));
    }
    let eval: Evaluation = read_json(file).map_err(|e| e.to_string())?;
    record.evaluation = Some(file.to_path_buf());
    let Some(hash) = &eval.policy_sha256 else {
        return Err(format!(
            "{} records no policy hash (written before hashes were recorded, or of logs alone): evaluate the policy again",
            file.display()
        ));
    };
    if *hash != record.sha256 {
        return Err(format!(
            "{} is the evaluation of another policy file (sha256 {}..., this one {}...)",
            file.display(),
            &hash[..hash.len().min(12)],
            &record.sha256[..12]
        ));
    }
    if eval.twin.is_empty() {
        return Err(format!(
            "{} has no twin run of the policy: SA never saw it move",
            file.display()
        ));
    }
    let light = eval.light();
    record.light = Some(light);
    let mut checks: Vec<_> = eval
        .worlds()
        .flat_map(|w| {
            w.verdict
                .checks
                .iter()
                .filter(|c| c.status == Status::Failed)
                .map(move |c| {
                    (
                        c.level,
                        format!("{} ({}): {}", c.name, w.estimate.source, c.detail),
                    )
                })
        })
        .collect();
    checks.sort_by_key(|(level, _)| *level != Level::Base);
    failed.extend(checks.into_iter().map(|(_, line)| line));
    if light == Light::Red {
        return Err(format!(
            "SA is red in {}: {}",
            file.display(),
            failed
                .iter()
                .take(3)
                .cloned()
                .collect::<Vec<_>>()
                .join("; ")
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_evaluation_is_the_named_one_or_the_one_beside_the_policy() {
        let dir = std::env::temp_dir().join(format!("anybipe_approval_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let policy = dir.join("policy.onnx");
        assert_eq!(evaluation_file(&policy, None), dir.join(EVALUATION_FILE));
        // A folder holds `evaluation.json`; a file is taken as it is.
        assert_eq!(
            evaluation_file(&policy, Some(&dir)),
            dir.join(EVALUATION_FILE)
        );
        let file = dir.join("other.json");
        assert_eq!(evaluation_file(&policy, Some(&file)), file);
        // A policy that cannot be read is refused by its path, before any evaluation is read.
        let e = check(&dir.join("missing.onnx"), None, true).unwrap_err();
        assert!(e.to_string().contains("missing.onnx"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
