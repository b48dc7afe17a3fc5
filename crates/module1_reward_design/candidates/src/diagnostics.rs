//! rustc's JSON diagnostics turned into short feedback located in the candidate's own file.
//! The wrapper includes the candidate as `candidate.rs`, so its spans carry the candidate's line
//! numbers; spans in the wrapper or the state crate are left out, help texts ("did you mean")
//! and their suggested replacements are kept.
use serde::Deserialize;

/// The file name rustc reports for the candidate's own code.
pub const CANDIDATE_FILE: &str = "candidate.rs";
/// At most this many diagnostics go into the feedback (errors first).
const MAX_SHOWN: usize = 8;

#[derive(Debug, Deserialize)]
struct Diagnostic {
    message: String,
    code: Option<Code>,
    level: String,
    #[serde(default)]
    spans: Vec<Span>,
    #[serde(default)]
    children: Vec<Diagnostic>,
}

#[derive(Debug, Deserialize)]
struct Code {
    code: String,
}

#[derive(Debug, Deserialize)]
struct Span {
    file_name: String,
    line_start: usize,
    column_start: usize,
    is_primary: bool,
    label: Option<String>,
    suggested_replacement: Option<String>,
    #[serde(default)]
    text: Vec<SpanText>,
}

#[derive(Debug, Deserialize)]
struct SpanText {
    text: String,
}

/// What rustc said, in counts and feedback text.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Summary {
    /// Number of errors.
    pub errors: usize,
    /// Number of warnings.
    pub warnings: usize,
    /// Feedback text, one block per diagnostic, errors first.
    pub text: String,
}

/// Summarises rustc's `--error-format=json` stderr; lines that are not JSON diagnostics are ignored.
pub fn summarise(stderr: &str) -> Summary {
    let diags: Vec<Diagnostic> = stderr
        .lines()
        .filter(|l| l.starts_with('{'))
        .filter_map(|l| serde_json::from_str(l).ok())
        .filter(|d: &Diagnostic| d.level == "error" || d.level == "warning")
        .filter(|d| !is_boilerplate(&d.message))
        .collect();
    let errors = diags.iter().filter(|d| d.level == "error").count();
    let warnings = diags.len() - errors;
    let mut blocks: Vec<String> = diags
        .iter()
        .filter(|d| d.level == "error")
        .chain(diags.iter().filter(|d| d.level == "warning"))
        .take(MAX_SHOWN)
        .map(block)
        .collect();
    if diags.len() > MAX_SHOWN {
        blocks.push(format!("... and {} more", diags.len() - MAX_SHOWN));
    }
    Summary {
        errors,
        warnings,
        text: blocks.join("\n"),
    }
}

fn is_boilerplate(message: &str) -> bool {
    message.starts_with("aborting due to")
        || message.starts_with("For more information")
        || message.contains("warning emitted")
        || message.contains("warnings emitted")
}

fn block(d: &Diagnostic) -> String {
    let code = d
        .code
        .as_ref()
        .map(|c| format!("[{}]", c.code))
        .unwrap_or_default();
    let primary = d
        .spans
        .iter()
        .find(|s| s.is_primary && s.file_name.ends_with(CANDIDATE_FILE))
        .or_else(|| {
            d.spans
                .iter()
                .find(|s| s.file_name.ends_with(CANDIDATE_FILE))
        });
    let mut out = match primary {
        Some(s) => format!(
            "{}{code} at line {}, column {}: {}\n",
            d.level, s.line_start, s.column_start, d.message
        ),
        None if d.spans.is_empty() => format!("{}{code}: {}\n", d.level, d.message),
        None => format!(
            "{}{code} (in the generated wrapper, which calls every term as `fn(&State) -> f32`): {}\n",
            d.level, d.message
        ),
    };
    if let Some(s) = primary {
        if let Some(line) = s.text.first() {
            out.push_str(&format!(
                "  {:>4} | {}\n",
                s.line_start,
                line.text.trim_end()
            ));
        }
        if let Some(label) = s.label.as_deref().filter(|l| !l.is_empty()) {
            out.push_str(&format!("       = {label}\n"));
        }
    }
    for child in &d.children {
        let fixes: Vec<String> = child
            .spans
            .iter()
            .filter(|s| s.file_name.ends_with(CANDIDATE_FILE))
            .filter_map(|s| {
                s.suggested_replacement
                    .as_ref()
                    .map(|r| format!("`{}` (line {})", r.trim(), s.line_start))
            })
            .collect();
        if fixes.is_empty() {
            out.push_str(&format!("  {}: {}\n", child.level, child.message));
        } else {
            out.push_str(&format!(
                "  {}: {}: {}\n",
                child.level,
                child.message,
                fixes.join(", ")
            ));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_help_suggestions_and_drops_other_files() {
        let stderr = concat!(
            r#"{"$message_type":"diagnostic","message":"no field `base_vel` on type `&State`","code":{"code":"E0609"},"level":"error","spans":[{"file_name":"candidate.rs","line_start":7,"column_start":7,"is_primary":true,"label":"unknown field","suggested_replacement":null,"text":[{"text":"    s.base_vel[0]"}]}],"children":[{"message":"a field with a similar name exists","code":null,"level":"help","spans":[{"file_name":"candidate.rs","line_start":7,"column_start":7,"is_primary":true,"label":null,"suggested_replacement":"base_lin_vel","text":[]}],"children":[]}]}"#,
            "\n",
            r#"{"$message_type":"diagnostic","message":"aborting due to 1 previous error","code":null,"level":"error","spans":[],"children":[]}"#,
            "\nnot json\n"
        );
        let s = summarise(stderr);
        assert_eq!((s.errors, s.warnings), (1, 0));
        assert!(
            s.text.contains("error[E0609] at line 7, column 7"),
            "{}",
            s.text
        );
        assert!(s.text.contains("`base_lin_vel` (line 7)"), "{}", s.text);
        assert!(!s.text.contains("aborting"), "{}", s.text);
    }
}
