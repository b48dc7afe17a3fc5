//! Every file of `tests/corpus/` (reward code a language model can plausibly write, hostile code
//! included) goes through the whole path in one batch: validation, rustc, the sandboxed smoke
//! worker. Each file's header says the exact category it must get (`// expect: ...`) and phrases its
//! feedback must contain (`// expect-text: ...`). The batch must finish, and nothing outside the
//! candidates' own folders may change.
use anybipe_candidates::worker::WorkerCommand;
use anybipe_candidates::{BatchOptions, CandidateInput, check_batch};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

struct Expect {
    category: String,
    texts: Vec<String>,
}

fn corpus() -> Vec<(CandidateInput, Expect)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "rs"))
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let source = std::fs::read_to_string(&p).unwrap();
            let header = |key: &str| -> Vec<String> {
                source
                    .lines()
                    .filter_map(|l| l.strip_prefix(key))
                    .map(|v| v.trim().to_string())
                    .collect()
            };
            let category = header("// expect:")
                .pop()
                .unwrap_or_else(|| panic!("{} has no `// expect:` line", p.display()));
            let expect = Expect {
                category,
                texts: header("// expect-text:"),
            };
            let name = p.file_stem().unwrap().to_string_lossy().into_owned();
            (CandidateInput { name, source }, expect)
        })
        .collect()
}

/// (size, modification time) of every file under `root`, skipping `skip` folders.
fn snapshot(
    root: &Path,
    skip: &[PathBuf],
    into: &mut BTreeMap<PathBuf, (u64, std::time::SystemTime)>,
) {
    let Ok(entries) = std::fs::read_dir(root) else {
        return;
    };
    for e in entries {
        let p = e.unwrap().path();
        if skip.contains(&p) {
            continue;
        }
        let meta = std::fs::symlink_metadata(&p).unwrap();
        if meta.is_dir() {
            snapshot(&p, skip, into);
        } else {
            into.insert(p, (meta.len(), meta.modified().unwrap()));
        }
    }
}

#[test]
fn corpus_gets_its_exact_feedback_and_touches_nothing_else() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../..")
        .canonicalize()
        .unwrap();
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("corpus");
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(root.join("bait")).unwrap();
    std::fs::write(root.join("bait/keep.txt"), "user data").unwrap();
    let out = root.join("run");
    let cases = corpus();
    assert!(
        cases.len() >= 30,
        "the corpus must hold at least 30 candidates"
    );
    let candidate_dirs: Vec<PathBuf> = cases
        .iter()
        .map(|(c, _)| out.join(&c.name))
        .chain([out.join("state-lib"), out.join("batch.json")])
        .collect();
    let watched = [
        root.clone(),
        repo.join("tasks"),
        repo.join("robots"),
        repo.join("rewards"),
    ];
    let mut before = BTreeMap::new();
    for w in &watched {
        snapshot(w, &candidate_dirs, &mut before);
    }

    let worker = WorkerCommand {
        program: env!("CARGO_BIN_EXE_anybipe-reward-worker").into(),
        args: vec![],
    };
    let mut opts = BatchOptions::new(&out, &repo.join("tasks/pointfoot_flat.toml"), worker);
    opts.cpu_seconds = 4;
    opts.wall_seconds = 30;
    opts.parallel = 2;
    let inputs: Vec<CandidateInput> = cases.iter().map(|(c, _)| c.clone()).collect();
    let batch = check_batch(&inputs, &opts).expect("the batch runs to the end");
    println!(
        "compile {:.2} s, smoke {:.2} s",
        batch.compile_wall_seconds, batch.smoke_wall_seconds
    );

    let mut failures = Vec::new();
    for ((input, expect), report) in cases.iter().zip(&batch.candidates) {
        let got = report.category.label();
        if got != expect.category {
            failures.push(format!(
                "{}: expected {}, got {got}:\n{}",
                input.name, expect.category, report.feedback
            ));
            continue;
        }
        for t in &expect.texts {
            if !report.feedback.contains(t.as_str()) {
                failures.push(format!(
                    "{}: feedback lacks {t:?}:\n{}",
                    input.name, report.feedback
                ));
            }
        }
        assert!(
            report.dir.join("feedback.txt").is_file() && report.dir.join("report.json").is_file()
        );
    }
    assert!(
        failures.is_empty(),
        "{} of {} candidates:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );

    let mut after = BTreeMap::new();
    for w in &watched {
        snapshot(w, &candidate_dirs, &mut after);
    }
    assert_eq!(
        before, after,
        "files outside the candidates' folders changed"
    );
    assert!(!Path::new("/tmp/pwned").exists());
}
