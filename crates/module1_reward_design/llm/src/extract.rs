//! The reward's code out of a model's answer: reasoning (`<think>...</think>`) removed, the last
//! fenced Rust block taken, or the last blocks together when the answer split the reward over
//! several; missing language tags and prose around the code tolerated. An answer without code gets
//! feedback saying so.

/// What was taken out of an answer.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Extraction {
    /// The reward source.
    pub code: String,
    /// How many fenced blocks it came from (0: unfenced code).
    pub blocks: usize,
    /// Whether the answer ended inside a code block (cut off at the token limit?).
    pub unclosed: bool,
}

/// A fenced block of an answer.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Block {
    lang: String,
    code: String,
    closed: bool,
}

/// Removes `<think>...</think>` and `<thinking>...</thinking>`; an unclosed opening tag removes the
/// rest of the text (the reasoning never ended).
pub fn strip_reasoning(text: &str) -> String {
    let mut out = text.to_string();
    for (open, close) in [("<think>", "</think>"), ("<thinking>", "</thinking>")] {
        while let Some(start) = out.find(open) {
            match out[start..].find(close) {
                Some(end) => out.replace_range(start..start + end + close.len(), ""),
                None => out.truncate(start),
            }
        }
        // A closing tag without its opening one: the reasoning started before the answer did.
        if let Some(end) = out.find(close) {
            out.replace_range(..end + close.len(), "");
        }
    }
    out
}

fn blocks(text: &str) -> Vec<Block> {
    let mut out = Vec::new();
    let mut current: Option<(String, String, &str)> = None;
    for line in text.lines() {
        let trimmed = line.trim_start();
        let fence = ["```", "~~~"].into_iter().find(|f| trimmed.starts_with(f));
        match (&mut current, fence) {
            (None, Some(f)) => {
                let lang = trimmed[f.len()..].trim().to_lowercase();
                current = Some((lang, String::new(), f));
            }
            (Some((_, _, open)), Some(f)) if f == *open && trimmed[f.len()..].trim().is_empty() => {
                let (lang, code, _) = current.take().expect("inside a block");
                out.push(Block {
                    lang,
                    code,
                    closed: true,
                });
            }
            (Some((_, code, _)), _) => {
                code.push_str(line);
                code.push('\n');
            }
            (None, None) => {}
        }
    }
    if let Some((lang, code, _)) = current {
        out.push(Block {
            lang,
            code,
            closed: false,
        });
    }
    out
}

fn is_rust(b: &Block) -> bool {
    match b.lang.as_str() {
        "rust" | "rs" => true,
        "" => b.code.contains("fn "),
        _ => false,
    }
}

/// Names of the top-level functions a piece of code defines (`fn name(` at the start of a line).
fn fn_names(code: &str) -> Vec<String> {
    code.lines()
        .filter(|l| !l.starts_with(' ') && !l.starts_with('\t'))
        .filter_map(|l| {
            let l = l
                .trim_start_matches("pub ")
                .trim_start_matches("pub(crate) ");
            l.strip_prefix("fn ").map(|rest| {
                rest.split(['(', '<'])
                    .next()
                    .unwrap_or("")
                    .trim()
                    .to_string()
            })
        })
        .collect()
}

/// Takes the reward's code out of `answer`; `Err` holds the feedback for an answer without code.
pub fn extract(answer: &str) -> Result<Extraction, String> {
    let text = strip_reasoning(answer);
    let rust: Vec<Block> = blocks(&text).into_iter().filter(is_rust).collect();
    if rust.is_empty() {
        return unfenced(&text).ok_or_else(|| {
            "The answer contained no Rust code. Reply with your reasoning, then the complete reward in one fenced ```rust block at the end.".to_string()
        });
    }
    // Walk back from the last block; an earlier block that redefines a function already taken is
    // an earlier draft, and stops the walk.
    let mut taken: Vec<&Block> = Vec::new();
    let mut names: Vec<String> = Vec::new();
    for b in rust.iter().rev() {
        let these = fn_names(&b.code);
        if !taken.is_empty() && (these.is_empty() || these.iter().any(|n| names.contains(n))) {
            break;
        }
        names.extend(these);
        taken.push(b);
    }
    taken.reverse();
    let mut uses: Vec<&str> = Vec::new();
    let mut body = String::new();
    for b in &taken {
        for line in b.code.lines() {
            if line.starts_with("use ") {
                if !uses.contains(&line) {
                    uses.push(line);
                }
            } else {
                body.push_str(line);
                body.push('\n');
            }
        }
        body.push('\n');
    }
    let mut code = uses.join("\n");
    if !code.is_empty() {
        code.push_str("\n\n");
    }
    code.push_str(body.trim_matches('\n'));
    code.push('\n');
    Ok(Extraction {
        code,
        blocks: taken.len(),
        unclosed: taken.last().is_some_and(|b| !b.closed),
    })
}

/// Code given without fences: from the first line that starts Rust to the last closing brace.
fn unfenced(text: &str) -> Option<Extraction> {
    if !text.contains("fn ") {
        return None;
    }
    let lines: Vec<&str> = text.lines().collect();
    let starts = ["use ", "pub fn ", "fn ", "const ", "///", "//", "#["];
    let first = lines
        .iter()
        .position(|l| starts.iter().any(|s| l.starts_with(s)))?;
    let last = lines.iter().rposition(|l| l.starts_with('}'))?;
    (last >= first).then(|| Extraction {
        code: lines[first..=last].join("\n") + "\n",
        blocks: 0,
        unclosed: false,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const TERM_A: &str =
        "use anybipe_state::State;\n\npub fn a(s: &State) -> f32 {\n    s.base_height\n}\n";
    const TERM_B: &str =
        "use anybipe_state::State;\n\npub fn b(s: &State) -> f32 {\n    -s.gait_phase\n}\n";

    #[test]
    fn think_blocks_go_and_the_last_rust_block_is_taken() {
        let answer = format!(
            "<think>Maybe ```rust\nfn wrong() {{}}\n``` no.</think>\nHere is a draft:\n```rust\npub fn a(s: &State) -> f32 {{ 0.0 }}\n```\nAnd the final reward:\n```rust\n{TERM_A}```\nDone."
        );
        let e = extract(&answer).unwrap();
        assert_eq!(e.code, TERM_A);
        assert_eq!(e.blocks, 1);
    }

    #[test]
    fn split_blocks_are_joined_with_one_use_line() {
        let answer = format!("First term:\n```rust\n{TERM_A}```\nSecond term:\n```\n{TERM_B}```\n");
        let e = extract(&answer).unwrap();
        assert_eq!(e.blocks, 2);
        assert_eq!(e.code.matches("use anybipe_state::State;").count(), 1);
        assert!(
            e.code.contains("pub fn a(") && e.code.contains("pub fn b("),
            "{}",
            e.code
        );
    }

    #[test]
    fn other_languages_prose_only_and_unclosed_blocks() {
        assert!(extract("I would weigh tracking higher and drop the air-time term.").is_err());
        let e = extract(&format!(
            "```toml\n[a]\n```\n```python\ndef f(): pass\n```\n```rust\n{TERM_A}"
        ))
        .unwrap();
        assert!(e.unclosed && e.code.contains("pub fn a("));
        let e = extract(&format!("Sure:\n\n{TERM_A}\nThat is all.")).unwrap();
        assert_eq!((e.blocks, e.code.as_str()), (0, TERM_A));
        assert!(extract("<think>let me think about pub fn a(s: &State) and").is_err());
    }

    proptest::proptest! {
        #[test]
        fn never_panics(text in "\\PC{0,300}") {
            let _ = extract(&text);
        }

        #[test]
        fn the_code_survives_any_prose_around_it(before in "[a-zA-Z ,.\n]{0,80}", after in "[a-zA-Z ,.\n]{0,80}") {
            let e = extract(&format!("{before}\n```rust\n{TERM_A}```\n{after}")).unwrap();
            proptest::prop_assert_eq!(e.code, TERM_A);
        }
    }
}
