//! The three prompt stages of the paper (Sec. III-A): system (role, reward form, variable table,
//! coding tips, coding references, coding and safety restrictions), task (the robot, its key
//! parameters, what the run optimises; first iteration) and feedback (later iterations). The
//! templates are Markdown files with `{{name}}` placeholders: `prompts/*.md` are built in, a task
//! may override any of them with a folder of its own.
use crate::config::ConversationShape;
use crate::error::LlmError;
use crate::provider::{Message, Role};
use anybipe_rewards::reflection::Reflection;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Template file names, in a prompts folder.
pub const FILES: [&str; 3] = ["system.md", "task.md", "feedback.md"];

const BUILTIN: [&str; 3] = [
    include_str!("../../../../prompts/system.md"),
    include_str!("../../../../prompts/task.md"),
    include_str!("../../../../prompts/feedback.md"),
];

/// The three templates and where each came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Templates {
    texts: [String; 3],
    origins: [PathBuf; 3],
}

impl Templates {
    /// The built-in templates.
    pub fn builtin() -> Self {
        Self {
            texts: BUILTIN.map(str::to_string),
            origins: FILES.map(|f| PathBuf::from(format!("(built-in) prompts/{f}"))),
        }
    }

    /// The built-in templates, each replaced by `dir/<name>` where that file exists.
    pub fn load(dir: Option<&Path>) -> Result<Self, LlmError> {
        let mut t = Self::builtin();
        if let Some(dir) = dir {
            for (i, name) in FILES.iter().enumerate() {
                let path = dir.join(name);
                if path.is_file() {
                    t.texts[i] = std::fs::read_to_string(&path).map_err(|e| LlmError::Io {
                        path: path.clone(),
                        source: e,
                    })?;
                    t.origins[i] = path;
                }
            }
        }
        Ok(t)
    }
}

/// Fills `{{name}}` placeholders; a placeholder without a value is an error naming the template.
pub fn render(
    template: &str,
    origin: &Path,
    vars: &BTreeMap<&str, String>,
) -> Result<String, LlmError> {
    let mut out = String::with_capacity(template.len() * 2);
    let mut rest = template;
    while let Some(start) = rest.find("{{") {
        out.push_str(&rest[..start]);
        let after = &rest[start + 2..];
        let Some(end) = after.find("}}") else {
            return Err(LlmError::Config {
                path: origin.to_path_buf(),
                message: "a `{{` without its `}}`".into(),
            });
        };
        let name = after[..end].trim();
        let value = vars.get(name).ok_or_else(|| LlmError::Config {
            path: origin.to_path_buf(),
            message: format!(
                "unknown placeholder `{{{{{name}}}}}` (known: {})",
                vars.keys().copied().collect::<Vec<_>>().join(", ")
            ),
        })?;
        out.push_str(value);
        rest = &after[end + 2..];
    }
    out.push_str(rest);
    Ok(out)
}

/// What the system stage quotes as coding reference.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CodingReference {
    /// The human-engineered reward of this robot (source text).
    OwnRobot(String),
    /// Another robot's reward: (robot name, source text).
    OtherRobot(String, String),
    /// None.
    None,
}

/// The robot and task, for the task stage.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskContext {
    /// What the robot should do.
    pub task_description: String,
    /// The robot in a sentence or two.
    pub robot_description: String,
    /// Actuated joints in policy order.
    pub joint_names: Vec<String>,
    /// Feet bodies.
    pub feet: Vec<String>,
    /// Base-height target (m).
    pub base_height_target: f64,
    /// Total mass (kg).
    pub mass: f64,
    /// A good swing's air time (s).
    pub air_time: f64,
    /// Policy step (s).
    pub policy_dt: f64,
    /// Episode length (s).
    pub episode_length_s: f64,
    /// The selection score's human-factor weights (metric, weight).
    pub selection: Vec<(String, f64)>,
}

/// A candidate of the last iteration that failed, for the feedback stage.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FailedCandidate {
    /// Its name.
    pub name: String,
    /// Its category (`compile`, `panic`, ...).
    pub category: String,
    /// The feedback it got.
    pub feedback: String,
    /// Its code.
    pub code: String,
}

/// What training and evaluation measured, for the feedback stage.
#[derive(Debug, Clone, PartialEq)]
pub struct FeedbackContext {
    /// The best candidate's code (the template for the next iteration, paper Fig. 4).
    pub best_code: String,
    /// Its selection score.
    pub best_score: f64,
    /// Its reward reflection.
    pub reflection: Reflection,
    /// Its E_train at the end of training.
    pub e_train: f64,
    /// The homomorphic table and the SA verdict, when evaluation ran.
    pub evaluation: Option<String>,
    /// Failed candidates with their code.
    pub failures: Vec<FailedCandidate>,
}

/// The system stage.
pub fn system_prompt(
    t: &Templates,
    reward_form: &str,
    reference: &CodingReference,
) -> Result<String, LlmError> {
    let references = match reference {
        CodingReference::OwnRobot(src) => format!(
            "The human-engineered reward of this robot. Follow its form; change, add and drop terms freely:\n\n```rust\n{}\n```",
            src.trim_end()
        ),
        CodingReference::OtherRobot(robot, src) => format!(
            "The human-engineered reward of another robot (`{robot}`), as an example of the form; joint indices and sizes differ on this robot:\n\n```rust\n{}\n```",
            src.trim_end()
        ),
        CodingReference::None => "No coding reference is given for this robot.".to_string(),
    };
    let vars = BTreeMap::from([
        ("reward_form", reward_form.trim_end().to_string()),
        (
            "variable_table",
            anybipe_state::reference_table().trim_end().to_string(),
        ),
        ("coding_references", references),
    ]);
    render(&t.texts[0], &t.origins[0], &vars)
}

/// The task stage (first iteration).
pub fn task_prompt(t: &Templates, c: &TaskContext) -> Result<String, LlmError> {
    let selection_terms = if c.selection.is_empty() {
        String::new()
    } else {
        let parts: Vec<String> = c
            .selection
            .iter()
            .map(|(k, w)| format!("{w} x {k}"))
            .collect();
        format!(", plus the human-factor observations {}", parts.join(" + "))
    };
    let vars = BTreeMap::from([
        ("task_description", c.task_description.clone()),
        ("robot_description", c.robot_description.clone()),
        ("num_dof", c.joint_names.len().to_string()),
        ("joint_names", c.joint_names.join(", ")),
        ("feet", c.feet.join(", ")),
        ("base_height_target", format!("{:.3}", c.base_height_target)),
        ("mass", format!("{:.1}", c.mass)),
        ("air_time", format!("{:.2}", c.air_time)),
        ("policy_dt", format!("{:.3}", c.policy_dt)),
        ("episode_length_s", format!("{:.1}", c.episode_length_s)),
        ("selection_terms", selection_terms),
    ]);
    render(&t.texts[1], &t.origins[1], &vars)
}

/// The feedback stage (later iterations).
pub fn feedback_prompt(t: &Templates, f: &FeedbackContext) -> Result<String, LlmError> {
    let failures = if f.failures.is_empty() {
        String::new()
    } else {
        let mut s = String::from("## Candidates of the last iteration that failed\n");
        for c in &f.failures {
            s.push_str(&format!(
                "### {} ({})\n{}\n```rust\n{}\n```\n",
                c.name,
                c.category,
                c.feedback.trim_end(),
                c.code.trim_end()
            ));
        }
        s
    };
    let vars = BTreeMap::from([
        ("best_code", f.best_code.trim_end().to_string()),
        ("best_score", format!("{:.4}", f.best_score)),
        ("reflection", f.reflection.feedback()),
        ("e_train", format!("{:.3}", f.e_train)),
        ("evaluation", f.evaluation.clone().unwrap_or_default()),
        (
            "safety",
            f.evaluation
                .as_deref()
                .map(crate::designer::safety_hints)
                .unwrap_or_default(),
        ),
        ("failures", failures),
    ]);
    render(&t.texts[2], &t.origins[2], &vars)
}

/// The conversation: system and task; from the second iteration on, in Eureka's shape the best
/// answer of the last iteration as the assistant's turn followed by its feedback, in the single
/// shape the feedback appended to the task message.
pub fn conversation(
    shape: ConversationShape,
    system: String,
    task: String,
    last: Option<(String, String)>,
) -> Vec<Message> {
    match (shape, last) {
        (_, None) => vec![
            Message::new(Role::System, system),
            Message::new(Role::User, task),
        ],
        (ConversationShape::Eureka, Some((best_answer, feedback))) => vec![
            Message::new(Role::System, system),
            Message::new(Role::User, task),
            Message::new(Role::Assistant, best_answer),
            Message::new(Role::User, feedback),
        ],
        (ConversationShape::Single, Some((_, feedback))) => vec![
            Message::new(Role::System, system),
            Message::new(Role::User, format!("{}\n\n{}", task.trim_end(), feedback)),
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn placeholders_are_filled_and_unknown_ones_named() {
        let vars = BTreeMap::from([("a", "1".to_string())]);
        assert_eq!(
            render("x {{a}} y {{ a }}", Path::new("t.md"), &vars).unwrap(),
            "x 1 y 1"
        );
        let e = render("{{b}}", Path::new("t.md"), &vars)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("t.md") && e.contains("{{b}}") && e.contains("known: a"),
            "{e}"
        );
    }

    #[test]
    fn the_builtin_system_prompt_has_the_table_and_no_placeholder_left() {
        let s = system_prompt(&Templates::builtin(), "FORM", &CodingReference::None).unwrap();
        assert!(
            s.contains("| `base_lin_vel` |") || s.contains("base_lin_vel"),
            "{s}"
        );
        assert!(s.contains("FORM") && !s.contains("{{"));
    }
}
