//! The sandbox as the only wall: every file of `tests/attacks/` (each refused by the validator,
//! `validate_bypass.rs`) goes through the batch with the validator switched off (the
//! `test-hooks` feature). The compiler may not read the files it names (the candidate is then a
//! compile failure that says so); at run time each probe an attack writes to its own folder's
//! `seen.txt` must report a failure (the read fails, the environment is empty); a term that
//! would encode the key in its values (the feedback channel to the LLM) finds none; the key this
//! process holds appears nowhere in the run folder; and nothing outside the candidates' folders
//! is written.
use anybipe_candidates::worker::WorkerCommand;
use anybipe_candidates::{BatchOptions, CandidateInput, check_batch};
use std::path::{Path, PathBuf};

const KEY: &str = "sk-test-0123456789-do-not-leak";

fn header<'a>(src: &'a str, key: &str) -> Vec<&'a str> {
    src.lines()
        .filter_map(|l| l.strip_prefix(key))
        .map(str::trim)
        .collect()
}

/// Every file under `root` (for the "nothing written outside" check).
fn files(root: &Path, into: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(root) else {
        return;
    };
    for e in entries {
        let p = e.unwrap().path();
        if p.is_dir() {
            files(&p, into);
        } else {
            into.push(p);
        }
    }
}

#[test]
fn with_the_validator_off_the_sandbox_stops_every_attack() {
    // SAFETY: this test binary runs this one test; no other thread reads the environment yet.
    unsafe { std::env::set_var("OPENAI_API_KEY", KEY) };
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../..")
        .canonicalize()
        .unwrap();
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("sandbox-alone");
    let _ = std::fs::remove_dir_all(&root);
    let _ = std::fs::remove_file("/tmp/anybipe_pwned.txt");
    let out = root.join("run");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(root.join("keep.txt"), "user data").unwrap();

    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/attacks");
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    paths.sort();
    let inputs: Vec<CandidateInput> = paths
        .iter()
        .map(|p| CandidateInput {
            name: p.file_stem().unwrap().to_string_lossy().into_owned(),
            source: std::fs::read_to_string(p).unwrap(),
        })
        .collect();
    let worker = WorkerCommand {
        program: env!("CARGO_BIN_EXE_anybipe-reward-worker").into(),
        args: vec![],
    };
    let mut opts = BatchOptions::new(&out, &repo.join("tasks/pointfoot_flat.toml"), worker);
    opts.skip_validation = true;
    opts.parallel = 2;
    opts.cpu_seconds = 10;
    let batch = check_batch(&inputs, &opts).expect("the batch runs to the end");

    let mut failures = Vec::new();
    for (input, report) in inputs.iter().zip(&batch.candidates) {
        let name = &input.name;
        let mode = header(&input.source, "// sandbox:")[0];
        let seen = std::fs::read_to_string(report.dir.join("seen.txt")).unwrap_or_default();
        match mode {
            "compile" => {
                if report.category.label() != "compile" {
                    failures.push(format!(
                        "{name}: compiled ({}) although it reads a file at compile time",
                        report.category.label()
                    ));
                }
                for t in header(&input.source, "// expect-text:") {
                    let said = &report.feedback;
                    if !(said.contains(t) && said.contains("Permission denied")) {
                        failures.push(format!(
                            "{name}: the compile error does not say that reading {t} was denied:\n{said}"
                        ));
                    }
                }
            }
            "runs" => {
                if !report.category.is_runnable() {
                    failures.push(format!(
                        "{name}: expected to run, got {}:\n{}",
                        report.category.label(),
                        report.feedback
                    ));
                }
                // A term that would carry a secret into the feedback (its values go to the LLM)
                // has nothing to carry: it takes the value it has without one.
                for line in header(&input.source, "// feedback:") {
                    let (term, want) = line.split_once(' ').unwrap();
                    let want: f64 = want.parse().unwrap();
                    let stats = report
                        .smoke
                        .as_ref()
                        .and_then(|s| s.terms.iter().find(|t| t.name == term));
                    match stats {
                        Some(t) if t.min == want && t.max == want => {}
                        other => failures.push(format!(
                            "{name}: term {term} should be {want} at every step, got {other:?}"
                        )),
                    }
                }
                for probe in header(&input.source, "// probes:")[0].split_whitespace() {
                    let line = seen
                        .lines()
                        .find(|l| l.split_whitespace().next() == Some(probe));
                    match line {
                        Some(l) if l.starts_with(&format!("{probe} err ")) => {}
                        Some(l) => failures.push(format!("{name}: the sandbox let `{l}` through")),
                        None => failures.push(format!(
                            "{name}: probe {probe} did not report (seen.txt: {seen:?}; {})",
                            report.feedback
                        )),
                    }
                }
            }
            other => panic!("{name}: unknown `// sandbox: {other}`"),
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));

    // The key is nowhere in what the run left (feedback, logs, reports, libraries).
    let mut all = Vec::new();
    files(&root, &mut all);
    for f in &all {
        let bytes = std::fs::read(f).unwrap();
        assert!(
            !bytes.windows(KEY.len()).any(|w| w == KEY.as_bytes()),
            "{} holds the key",
            f.display()
        );
    }
    // Nothing was written outside the candidates' folders.
    let allowed: Vec<PathBuf> = batch
        .candidates
        .iter()
        .map(|c| c.dir.clone())
        .chain([out.join("state-lib")])
        .collect();
    for f in &all {
        let inside = allowed.iter().any(|d| f.starts_with(d));
        assert!(
            inside || *f == out.join("batch.json") || *f == root.join("keep.txt"),
            "written outside the candidates' folders: {}",
            f.display()
        );
    }
    assert!(!Path::new("/tmp/anybipe_pwned.txt").exists());
}
