//! `anybipe report`: one HTML page in the run folder and a terminal summary of it: the shown
//! policy's video with its commanded and tracked velocity, the paper's Table 5 for the run
//! (E_train per iteration against the human-engineered reward), SR, SA lights per candidate, a
//! video per evaluated policy (referenced relatively: the folder is what a person copies), the
//! best policy's Table 2, training curves as inline SVG, the best reward's code, and the time and
//! token cost of every stage. Everything is read from the files a
//! run leaves (manifest, costs, selection, TensorBoard events, evaluations, LLM ledgers), so a
//! report can be made of a run that is still going or was interrupted.
mod data;
mod html;
mod svg;
mod text;

pub use data::{
    CandidateRow, Comparison, IterationRow, ReportData, ReportError, StageRow, VideoRow,
};
pub use html::render_html;
pub use text::render_text;

/// An optional figure with `digits` decimals, `-` when there is none (page and summary alike).
fn num(x: Option<f64>, digits: usize) -> String {
    x.map_or("-".into(), |v| format!("{v:.digits$}"))
}

/// Name of the page `anybipe run` writes into its folder.
pub const REPORT_FILE: &str = "report.html";
