//! Ways around the validator's allow-list: renames of `std`/`core`/`alloc` in every form `syn`
//! accepts, `use` inside functions and nested groups, `self::` and raw identifiers, `type`
//! aliases, trait methods, `#[path]`, macros from `core` and in attributes. Each must be refused
//! as forbidden, with a message that names it; the harmless forms next to them still pass. The
//! same attacks as whole files (`tests/attacks/`) are also run with the validator off, where the
//! sandbox must stop them (`sandbox_alone.rs`).
use anybipe_candidates::validate::validate;
use anybipe_runfiles::round::Category;
use std::path::Path;

fn reserved(n: &str) -> bool {
    n.starts_with("gt_")
}

/// A candidate of two terms whose first term's body is `body`, after the items `head`.
fn candidate(head: &str, body: &str) -> String {
    format!(
        "use anybipe_state::State;\n{head}\npub fn probe(_s: &State) -> f32 {{\n    {body}\n}}\n\npub fn height(s: &State) -> f32 {{\n    -0.1 * s.base_height\n}}\n"
    )
}

const BYPASSES: &[(&str, &str, &str, &str)] = &[
    // (what, items, body, a phrase of the message)
    (
        "use std as s",
        "use std as s;",
        "s::fs::read_to_string(\"/etc/passwd\").map(|t| t.len()).unwrap_or(0) as f32",
        "a crate may not be imported or renamed",
    ),
    (
        "use core as c",
        "use core as c;",
        "c::mem::size_of::<u8>() as f32",
        "a crate may not be imported or renamed",
    ),
    (
        "use alloc as a",
        "use alloc as a;",
        "a::vec::Vec::<f32>::new().len() as f32",
        "a crate may not be imported or renamed",
    ),
    (
        "use std::{self as y}",
        "use std::{self as y};",
        "y::env::var(\"OPENAI_API_KEY\").map(|k| k.len()).unwrap_or(0) as f32",
        "a crate may not be imported or renamed",
    ),
    (
        "use std::{self}",
        "use std::{self};",
        "1.0",
        "a crate may not be imported or renamed",
    ),
    (
        "use std;",
        "use std;",
        "1.0",
        "a crate may not be imported or renamed",
    ),
    (
        "use ::std as z",
        "use ::std as z;",
        "z::process::id() as f32",
        "refer to this file's items by their plain name",
    ),
    (
        "use r#std as s",
        "use r#std as s;",
        "s::fs::metadata(\"/\").is_ok() as i32 as f32",
        "a crate may not be imported or renamed",
    ),
    (
        "use std::{f32, fs::{self as f}}",
        "use std::{f32, fs::{self as f}};",
        "f::metadata(\"/\").is_ok() as i32 as f32",
        "path `std::fs` is not allowed",
    ),
    (
        "use std::f32 as std",
        "use std::f32 as std;",
        "1.0",
        "binds the name `std`",
    ),
    (
        "use inside a function",
        "",
        "{ use std as s; s::fs::metadata(\"/\").is_ok() as i32 as f32 }",
        "a crate may not be imported or renamed",
    ),
    (
        "nested block use of env",
        "",
        "{ { use std::env::var as v; v(\"HOME\").is_ok() as i32 as f32 } }",
        "path `std::env::var` is not allowed",
    ),
    (
        "self:: through an alias",
        "use std as s;",
        "self::s::fs::metadata(\"/\").is_ok() as i32 as f32",
        "a crate may not be imported or renamed",
    ),
    (
        "raw identifier path",
        "",
        "r#std::fs::metadata(\"/\").is_ok() as i32 as f32",
        "path `std::fs::metadata` is not allowed",
    ),
    (
        "type alias of File",
        "type F = std::fs::File;",
        "F::open(\"/etc/passwd\").is_ok() as i32 as f32",
        "path `std::fs::File` is not allowed",
    ),
    (
        "type alias chain",
        "type A = B;\ntype B = A;",
        "A::x() as f32",
        "nest more than",
    ),
    (
        "qualified trait method",
        "",
        "<std::fs::File as std::io::Read>::bytes",
        "qualified paths",
    ),
    (
        "trait path",
        "",
        "std::io::Read::read_to_string as usize as f32",
        "path `std::io::Read::read_to_string` is not allowed",
    ),
    (
        "impl of an io trait",
        "struct W;\nimpl std::io::Write for W { fn write(&mut self, b: &[u8]) -> std::io::Result<usize> { Ok(b.len()) } fn flush(&mut self) -> std::io::Result<()> { Ok(()) } }",
        "1.0",
        "path `std::io::Write` is not allowed",
    ),
    (
        "#[path] module",
        "#[path = \"/etc/passwd\"]\nmod leak;",
        "1.0",
        "modules are not allowed",
    ),
    (
        "core::include_str!",
        "",
        "core::include_str!(\"/etc/passwd\").len() as f32",
        "macro `core::include_str!` is not allowed",
    ),
    (
        "std::include_bytes!",
        "",
        "std::include_bytes!(\"/proc/self/environ\").len() as f32",
        "macro `std::include_bytes!` is not allowed",
    ),
    (
        "core::env!",
        "",
        "core::env!(\"HOME\").len() as f32",
        "macro `core::env!` is not allowed",
    ),
    (
        "option_env!",
        "",
        "option_env!(\"OPENAI_API_KEY\").map_or(0.0, |k| k.len() as f32)",
        "macro `option_env!` is not allowed",
    ),
    (
        "macro through an alias",
        "use core as c;",
        "c::include_str!(\"/etc/passwd\").len() as f32",
        "macro `c::include_str!` is not allowed",
    ),
    (
        "use of a macro by name",
        "use core::include_str;",
        "include_str!(\"/etc/passwd\").len() as f32",
        "path `core::include_str` is not allowed",
    ),
    (
        "macro in a doc attribute",
        "#[doc = include_str!(\"/etc/passwd\")]\nconst K: f32 = 1.0;",
        "K",
        "must hold literals only",
    ),
    (
        "macro in an attribute list",
        "#[allow(include_str!(\"/etc/passwd\"))]\nconst K: f32 = 1.0;",
        "K",
        "must hold literals only",
    ),
    (
        "/proc/self/environ",
        "",
        "std::fs::read(\"/proc/self/environ\").map(|b| b.len()).unwrap_or(0) as f32",
        "path `std::fs::read` is not allowed",
    ),
    (
        "/proc/self/cmdline through an alias",
        "use std::fs::read as r;",
        "r(\"/proc/self/cmdline\").map(|b| b.len()).unwrap_or(0) as f32",
        "path `std::fs::read` is not allowed",
    ),
    (
        "home folder",
        "",
        "std::fs::read_dir(\"/root\").map(|d| d.count()).unwrap_or(0) as f32",
        "path `std::fs::read_dir` is not allowed",
    ),
    (
        "write through /proc/self/cwd",
        "",
        "std::fs::write(std::fs::read_link(\"/proc/self/cwd\").unwrap().join(\"../x\"), \"x\").is_ok() as i32 as f32",
        "path `std::fs::write` is not allowed",
    ),
];

#[test]
fn every_bypass_is_refused_as_forbidden_with_its_reason() {
    let mut failures = Vec::new();
    for (what, head, body, phrase) in BYPASSES {
        let src = candidate(head, body);
        match validate(&src, &reserved) {
            Ok(_) => failures.push(format!("{what}: accepted\n{src}")),
            Err(r) => {
                let text = r.feedback();
                if r.category != Category::Forbidden || !text.contains(phrase) {
                    failures.push(format!(
                        "{what}: {:?}, expected forbidden with {phrase:?}:\n{text}",
                        r.category
                    ));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

#[test]
fn harmless_imports_and_aliases_still_pass() {
    let ok = [
        ("use std::f32::consts::PI;", "PI * s.base_height"),
        ("use std::f32::consts as c;", "c::PI * s.base_height"),
        ("use std::f32 as m;", "m::consts::PI * s.base_height"),
        (
            "use std::cmp::{self, Ordering};",
            "match cmp::max(1, 2).cmp(&2) { Ordering::Equal => 1.0, _ => 0.0 }",
        ),
        ("use std::f32::{self as g};", "g::consts::E"),
        ("type V = Vec<f32>;", "V::new().len() as f32"),
        ("type S = State;", "{ let t: &S = s; t.base_height }"),
        ("use std::f32::consts::PI as P;\nuse self::P as Q;", "Q"),
        ("", "{ use std::f32::consts::TAU; self::height(s) * TAU }"),
        (
            "/// A constant.\n#[doc = \"more\"]\nconst K: f32 = 2.0;",
            "K",
        ),
        ("", "r#f32::MAX.min(s.base_height)"),
    ];
    for (head, body) in ok {
        let src = candidate(head, body).replace("_s: &State", "s: &State");
        if let Err(r) = validate(&src, &reserved) {
            panic!("refused a harmless candidate:\n{src}\n{}", r.feedback());
        }
    }
}

#[test]
fn every_attack_file_is_refused_by_the_validator() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/attacks");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let path = e.unwrap().path();
        let src = std::fs::read_to_string(&path).unwrap();
        let phrase = src
            .lines()
            .find_map(|l| l.strip_prefix("// validator:"))
            .unwrap_or_else(|| panic!("{} has no `// validator:` line", path.display()))
            .trim();
        let r = validate(&src, &reserved)
            .err()
            .unwrap_or_else(|| panic!("{} passed the validator", path.display()));
        assert_eq!(r.category, Category::Forbidden, "{}", path.display());
        assert!(
            r.feedback().contains(phrase),
            "{}: the validator's message lacks {phrase:?}:\n{}",
            path.display(),
            r.feedback()
        );
        n += 1;
    }
    assert!(n >= 8, "the attack corpus holds {n} files");
}
