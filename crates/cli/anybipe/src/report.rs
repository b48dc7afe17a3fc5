//! `anybipe report`: the HTML page and the terminal summary of a run folder.
use anybipe_orchestrator::report::{REPORT_FILE, ReportData, render_html, render_text};
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// Arguments of `anybipe report`.
#[derive(clap::Args)]
pub struct ReportArgs {
    /// Run folder written by `anybipe run` (finished or not).
    dir: PathBuf,
    /// Where to write the page (default: <dir>/report.html).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Another run of the same task to set beside it, e.g. the same preset with
    /// `--supervisor fixed`: the report then shows the supervisor's measured saving (training
    /// time for the best E_train of each). May be repeated.
    #[arg(long)]
    compare: Vec<PathBuf>,
}

/// Writes the page and returns the summary text.
pub fn write(dir: &Path, out: Option<&Path>, compare: &[PathBuf]) -> Result<(PathBuf, String)> {
    let mut data = ReportData::load(dir)?;
    for other in compare {
        data.compare_with(other)?;
    }
    let page = out.map_or_else(|| dir.join(REPORT_FILE), Path::to_path_buf);
    anybipe_runfiles::write_atomic(&page, render_html(&data).as_bytes())
        .with_context(|| format!("writing {}", page.display()))?;
    Ok((page, render_text(&data)))
}

/// Runs `anybipe report`.
pub fn run(args: ReportArgs) -> Result<()> {
    let (page, text) = write(&args.dir, args.out.as_deref(), &args.compare)?;
    print!("{text}");
    println!("report: {}", page.display());
    Ok(())
}
