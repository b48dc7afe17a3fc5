//! `anybipe init`: a robot file and a starter task from a vendor's MJCF or URDF (the inference is
//! `anybipe_onboard`; this prints what it guessed and what to confirm).
use anybipe_onboard::{self as onboard, Options};
use anyhow::{Context, Result};
use std::path::PathBuf;

/// Arguments of `anybipe init`.
#[derive(clap::Args)]
pub struct InitArgs {
    /// The vendor's model: MJCF (.xml, with a free joint on the base) or URDF (.urdf, its root link
    /// becomes the base). Its meshes stay where they are; the robot file names the model relatively.
    model: PathBuf,
    /// Folder for `robot.toml` and the starter task `<name>_flat.toml` (default: robots/<name>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Robot name (default: the model file's stem).
    #[arg(long)]
    name: Option<String>,
    /// Overwrite `robot.toml` and the starter task when they exist.
    #[arg(long)]
    force: bool,
}

/// Runs `anybipe init`.
pub fn run(args: InitArgs) -> Result<()> {
    let name = args
        .name
        .clone()
        .unwrap_or_else(|| onboard::default_name(&args.model));
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("robots").join(&name));
    let written = onboard::init(&Options {
        model: args.model.clone(),
        out,
        name: name.clone(),
        force: args.force,
    })
    .with_context(|| format!("anybipe init {}", args.model.display()))?;
    print!("{}", onboard::summary(&written.guess, &written.settle));
    println!("wrote {}", written.robot_file.display());
    println!("wrote {}", written.task_file.display());
    println!("confirm:");
    for note in &written.guess.notes {
        println!("  - {note}");
    }
    if anybipe_rewards::reference::for_robot(&name).is_some() {
        println!(
            "  - `{name}` is a shipped robot's name: `--reward reference` will use its reward (rewards/{name}.rs), not the generic one; pass --name to avoid that"
        );
    }
    println!(
        "next: anybipe check {0} && anybipe train --task {0} --reward reference --iterations 5",
        written.task_file.display()
    );
    Ok(())
}
