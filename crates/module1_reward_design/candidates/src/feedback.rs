//! What a candidate gets back: one category per outcome, a short text for the next prompt.
use serde::{Deserialize, Serialize};

/// The outcome of a candidate's path from text to a smoke-checked reward. The first categories
/// stop the candidate; `Runnable` may still carry warnings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Category {
    /// The model's answer held no code at all.
    NoCode,
    /// The text is not Rust (syn could not parse it).
    Syntax,
    /// A construct outside what a reward may use (unsafe, extern, macros, paths, attributes...).
    Forbidden,
    /// A `pub fn` that is not `pub fn <term>(s: &State) -> f32`.
    Signature,
    /// Term names: duplicates, monitor names, or not one function per term.
    Form,
    /// rustc rejected the code (unknown fields, wrong types...).
    Compile,
    /// A term panicked during the smoke check (integer overflow and index errors included).
    Panic,
    /// A term returned NaN or infinity.
    NonFinite,
    /// The worker used up its CPU time or wall time (an endless loop).
    Timeout,
    /// The worker ran out of stack (recursion without end).
    StackOverflow,
    /// The worker ran out of its address-space limit (a huge allocation).
    Memory,
    /// The worker died some other way.
    Crash,
    /// Compiled and smoke-checked; see the warnings.
    Runnable,
}

impl Category {
    /// Whether a candidate in this category can be trained.
    pub fn is_runnable(self) -> bool {
        self == Category::Runnable
    }

    /// Short lower-case label for tables and logs.
    pub fn label(self) -> &'static str {
        match self {
            Category::NoCode => "no_code",
            Category::Syntax => "syntax",
            Category::Forbidden => "forbidden",
            Category::Signature => "signature",
            Category::Form => "form",
            Category::Compile => "compile",
            Category::Panic => "panic",
            Category::NonFinite => "non_finite",
            Category::Timeout => "timeout",
            Category::StackOverflow => "stack_overflow",
            Category::Memory => "memory",
            Category::Crash => "crash",
            Category::Runnable => "runnable",
        }
    }
}

/// A warning about a runnable candidate's terms (from the smoke check).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Warning {
    /// The term concerned.
    pub term: String,
    /// `constant` or `dominant`.
    pub kind: String,
    /// What was measured, in words.
    pub message: String,
}

/// A problem located in the candidate's own file.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Located {
    /// 1-based line in the candidate file.
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// What is wrong there.
    pub message: String,
}

impl std::fmt::Display for Located {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "line {}, column {}: {}",
            self.line, self.column, self.message
        )
    }
}
