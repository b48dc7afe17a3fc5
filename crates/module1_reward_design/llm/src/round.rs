//! One round of Module 1: K candidates from the LLM (or, without one, from the offline designer),
//! their code extracted, the batch validated, compiled and smoke-checked, and each failed LLM
//! candidate given up to `repairs` repair requests (its feedback goes back to the model; the
//! repaired answer replaces it). Records the paper's SR figure (runnable / all candidates) before
//! and after repair.
use crate::client::LlmClient;
use crate::designer::Designer;
use crate::extract::extract;
use crate::provider::{Message, Role};
use anybipe_candidates::{BatchOptions, CandidateError, CandidateInput, check_batch};
use anybipe_rewards::reflection::Reflection;
use std::path::Path;

/// Where the candidates come from.
pub enum Source<'a> {
    /// A language model.
    Llm(&'a LlmClient),
    /// The offline designer mutating `template` (no LLM is used).
    Offline {
        /// The designer.
        designer: &'a mut Designer,
        /// The best candidate so far.
        template: String,
        /// Its reward reflection, when it was trained.
        guidance: Option<Reflection>,
        /// What its evaluation asks of the next reward (failed SA checks, short tracking).
        steering: Option<crate::designer::Steering>,
    },
}

use anybipe_runfiles::round::{CandidateReport, Category, RoundReport};

fn no_code_report(name: &str, dir: &Path, feedback: String) -> CandidateReport {
    CandidateReport {
        name: name.to_string(),
        dir: dir.join(name),
        category: Category::NoCode,
        terms: Vec::new(),
        feedback,
        compile_seconds: None,
        library: None,
        smoke: None,
        warnings: Vec::new(),
    }
}

/// Turns answers into checked candidates named `<prefix><i>` in `opts.out`.
fn check_answers(
    answers: &[(usize, String)],
    prefix: &str,
    opts: &BatchOptions,
) -> Result<Vec<(usize, CandidateReport, Option<String>)>, CandidateError> {
    let mut inputs = Vec::new();
    let mut index = Vec::new();
    let mut out = Vec::new();
    for (i, text) in answers {
        let name = format!("{prefix}{i:02}");
        match extract(text) {
            Ok(e) => {
                index.push((*i, e.code.clone()));
                inputs.push(CandidateInput {
                    name,
                    source: e.code,
                });
            }
            Err(feedback) => out.push((*i, no_code_report(&name, &opts.out, feedback), None)),
        }
    }
    let batch = check_batch(&inputs, opts)?;
    for ((i, code), report) in index.into_iter().zip(batch.candidates) {
        out.push((i, report, Some(code)));
    }
    out.sort_by_key(|(i, ..)| *i);
    Ok(out)
}

/// Runs a round; `messages` is the conversation the LLM is asked (ignored offline).
pub fn run_round(
    source: Source<'_>,
    messages: &[Message],
    k: usize,
    repairs: usize,
    opts: &BatchOptions,
) -> Result<RoundReport, CandidateError> {
    match source {
        Source::Offline {
            designer,
            template,
            guidance,
            steering,
        } => {
            let sources = designer
                .propose(&template, guidance.as_ref(), steering.as_ref(), k)
                .map_err(|e| CandidateError::Toolchain(e.to_string()))?;
            let inputs: Vec<CandidateInput> = sources
                .into_iter()
                .enumerate()
                .map(|(i, source)| CandidateInput {
                    name: format!("offline{i:02}"),
                    source,
                })
                .collect();
            let batch = check_batch(&inputs, opts)?;
            let runnable = batch
                .candidates
                .iter()
                .filter(|c| c.category.is_runnable())
                .count();
            Ok(RoundReport {
                source: "offline designer (no LLM)".into(),
                k,
                candidates: batch.candidates,
                runnable_before: runnable,
                runnable_after: runnable,
                repairs: 0,
                ledger: None,
                errors: Vec::new(),
                smoothness: None,
                steering: None,
            })
        }
        Source::Llm(client) => {
            let samples = client.sample(messages, k);
            let answers: Vec<(usize, String)> = samples
                .answers
                .iter()
                .map(|a| (a.sample, a.text.clone()))
                .collect();
            let mut results = check_answers(&answers, "candidate", opts)?;
            let runnable_before = results
                .iter()
                .filter(|(_, r, _)| r.category.is_runnable())
                .count();
            let mut repairs_made = 0;
            let mut errors = samples.errors.clone();
            for round in 0..repairs {
                let failed: Vec<usize> = results
                    .iter()
                    .enumerate()
                    .filter(|(_, (_, r, _))| !r.category.is_runnable())
                    .map(|(j, _)| j)
                    .collect();
                if failed.is_empty() {
                    break;
                }
                let mut repaired: Vec<(usize, String)> = Vec::new();
                for &j in &failed {
                    let (i, report, _) = &results[j];
                    let answer = samples
                        .answers
                        .iter()
                        .find(|a| a.sample == *i)
                        .map(|a| a.text.clone())
                        .unwrap_or_default();
                    let mut conv = messages.to_vec();
                    conv.push(Message::new(Role::Assistant, answer));
                    conv.push(Message::new(
                        Role::User,
                        format!(
                            "Your reward could not be used ({}):\n{}\nFix it. Give the complete corrected reward in one fenced ```rust block at the end.",
                            report.category.label(),
                            report.feedback.trim_end()
                        ),
                    ));
                    repairs_made += 1;
                    let fixed = client.sample(&conv, 1);
                    errors.extend(fixed.errors);
                    if let Some(a) = fixed.answers.into_iter().next() {
                        repaired.push((*i, a.text));
                    }
                }
                let checked = check_answers(&repaired, &format!("repair{}_", round + 1), opts)?;
                for (i, report, code) in checked {
                    if let Some(slot) = results.iter_mut().find(|(j, ..)| *j == i) {
                        *slot = (i, report, code);
                    }
                }
            }
            let runnable_after = results
                .iter()
                .filter(|(_, r, _)| r.category.is_runnable())
                .count();
            Ok(RoundReport {
                source: format!("llm:{}", client.config().model),
                k,
                candidates: results.into_iter().map(|(_, r, _)| r).collect(),
                runnable_before,
                runnable_after,
                repairs: repairs_made,
                ledger: Some(client.ledger().summary()),
                errors,
                smoothness: None,
                steering: None,
            })
        }
    }
}
