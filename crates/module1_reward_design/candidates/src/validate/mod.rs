//! Static checks on a candidate's text before it reaches `rustc`: the candidate may only compute
//! with numbers, arrays, slices, iterators and the state catalog. Everything is an allow-list, so a
//! construct nobody thought of is rejected rather than let through.
//!
//! `allow.rs` holds the allow-lists, `alias.rs` resolves what `use` and `type` bind, `checker.rs`
//! is the visitor that applies both, and `terms.rs` extracts and checks the terms.
mod alias;
mod allow;
mod checker;
mod terms;

use crate::feedback::Located;
use anybipe_runfiles::round::Category;
use checker::Checker;
use proc_macro2::Span;
use syn::visit::Visit;

/// Largest candidate accepted (bytes); LLM rewards are a few KiB.
pub const MAX_SOURCE_BYTES: usize = 64 * 1024;
/// Most terms a candidate may define.
pub const MAX_TERMS: usize = 64;

/// A candidate that passed the checks.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Validated {
    /// The reward terms (`pub fn`s), in file order.
    pub terms: Vec<String>,
}

/// Why a candidate was rejected: its category and every problem found, in file order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rejected {
    /// The most severe category among the problems.
    pub category: Category,
    /// The problems, located in the candidate's file.
    pub problems: Vec<Located>,
}

impl Rejected {
    /// The feedback text for the next prompt.
    pub fn feedback(&self) -> String {
        let mut text = format!(
            "The candidate was rejected before compilation ({}):\n",
            self.category.label()
        );
        for p in &self.problems {
            text.push_str(&format!("  {p}\n"));
        }
        text
    }
}

/// Checks a candidate's source; `reserved` says which term names belong to the monitor.
pub fn validate(source: &str, reserved: &dyn Fn(&str) -> bool) -> Result<Validated, Rejected> {
    if source.len() > MAX_SOURCE_BYTES {
        return Err(Rejected {
            category: Category::Forbidden,
            problems: vec![Located {
                line: 1,
                column: 1,
                message: format!(
                    "the file has {} bytes; a reward may have at most {MAX_SOURCE_BYTES}",
                    source.len()
                ),
            }],
        });
    }
    let file = syn::parse_file(source).map_err(|e| {
        let mut at = locate(e.span(), format!("syntax error: {e}"));
        if e.to_string() == "cannot parse string into token stream" {
            // The lexer failed and its span says nothing: point at the first backtick or the
            // delimiter that does not balance.
            at.message = "syntax error: unbalanced delimiters or an invalid token (was the answer cut off, or Markdown left in the code?)".into();
            if let Some((line, column)) = first_unbalanced(source) {
                (at.line, at.column) = (line, column);
            }
        }
        Rejected {
            category: Category::Syntax,
            problems: vec![at],
        }
    })?;
    let mut checker = Checker::new(&file);
    checker.visit_file(&file);
    let terms = checker.terms(&file, reserved);
    let mut problems = checker.problems;
    problems.sort_by_key(|(c, p)| (p.line, p.column, *c as u8));
    if let Some(category) = problems.iter().map(|(c, _)| *c).min_by_key(|c| *c as u8) {
        return Err(Rejected {
            category,
            problems: problems.into_iter().map(|(_, p)| p).collect(),
        });
    }
    Ok(Validated { terms })
}

/// The terms of a candidate that parses, without any check (the test hook of
/// `BatchOptions::skip_validation`).
#[cfg(feature = "test-hooks")]
pub fn terms_unchecked(source: &str) -> Result<Validated, Rejected> {
    let file = syn::parse_file(source).map_err(|e| Rejected {
        category: Category::Syntax,
        problems: vec![locate(e.span(), format!("syntax error: {e}"))],
    })?;
    let terms = file
        .items
        .iter()
        .filter_map(|i| match i {
            syn::Item::Fn(f) if matches!(f.vis, syn::Visibility::Public(_)) => {
                Some(f.sig.ident.to_string())
            }
            _ => None,
        })
        .collect();
    Ok(Validated { terms })
}

/// Where a lexer failure most likely is: the first backtick, or the first unclosed or unmatched
/// delimiter (strings and comments are skipped roughly). `None` when delimiters balance.
fn first_unbalanced(source: &str) -> Option<(usize, usize)> {
    let mut stack: Vec<(char, usize, usize)> = Vec::new();
    let (mut in_str, mut prev) = (false, ' ');
    for (l, text) in source.lines().enumerate() {
        let mut in_line_comment = false;
        for (c, ch) in text.chars().enumerate() {
            let at = (l + 1, c + 1);
            if in_line_comment {
                continue;
            }
            if in_str {
                if ch == '"' && prev != '\\' {
                    in_str = false;
                }
                prev = ch;
                continue;
            }
            match ch {
                '/' if prev == '/' => in_line_comment = true,
                '"' => in_str = true,
                '`' => return Some(at),
                '(' | '[' | '{' => stack.push((ch, at.0, at.1)),
                ')' | ']' | '}' => {
                    let open = match ch {
                        ')' => '(',
                        ']' => '[',
                        _ => '{',
                    };
                    match stack.pop() {
                        Some((o, ..)) if o == open => {}
                        _ => return Some(at),
                    }
                }
                _ => {}
            }
            prev = ch;
        }
        prev = ' ';
    }
    stack.last().map(|&(_, l, c)| (l, c))
}

pub(super) fn locate(span: Span, message: String) -> Located {
    let start = span.start();
    Located {
        line: start.line.max(1),
        column: start.column + 1,
        message,
    }
}
