//! Property tests of the validator: it never panics, whatever the text; every well-formed
//! candidate built from allowed pieces passes with its terms in order; any forbidden path spliced
//! into a term is rejected at the line where it stands.
use anybipe_candidates::validate::validate;
use anybipe_runfiles::round::Category;
use proptest::prelude::*;

fn reserved(n: &str) -> bool {
    n.starts_with("gt_")
}

const FIELDS: &[&str] = &[
    "base_height",
    "base_lin_vel[0]",
    "commands[2]",
    "projected_gravity[1]",
    "gait_phase",
];
const FORBIDDEN: &[&str] = &[
    "std::fs::remove_file(\"x\").is_ok() as i32 as f32",
    "std::process::id() as f32",
    "std::env::args().count() as f32",
    "std::io::stdin().lines().count() as f32",
    "std::thread::yield_now() as i32 as f32",
    "core::ptr::null::<f32>() as usize as f32",
];

fn term(name: &str, field: &str, scale: f32) -> String {
    format!(
        "/// A term.\npub fn {name}(s: &State) -> f32 {{\n    {scale:?} * s.{field}.abs().min(10.0)\n}}\n"
    )
}

proptest! {
    #[test]
    fn never_panics_on_arbitrary_text(text in "\\PC{0,400}") {
        let _ = validate(&text, &reserved);
    }

    #[test]
    fn never_panics_on_mangled_rust(cut in 0usize..600, junk in "[{}();:&*!#<>\\[\\] a-z]{0,12}") {
        let src = format!("use anybipe_state::State;\n{}{}", term("a", "base_height", 1.0), term("b", "gait_phase", -0.5));
        let cut = cut.min(src.len());
        let cut = (0..=cut).rev().find(|&i| src.is_char_boundary(i)).unwrap_or(0);
        let mangled = format!("{}{junk}{}", &src[..cut], &src[cut..]);
        let _ = validate(&mangled, &reserved);
    }

    #[test]
    fn well_formed_candidates_pass_with_their_terms(
        picks in prop::collection::vec((0usize..5, -100.0f32..100.0), 2..8)
    ) {
        let mut src = String::from("use anybipe_state::State;\nuse std::f32::consts::PI;\n\nconst K: f32 = PI;\n\n");
        let mut names = Vec::new();
        for (i, (f, scale)) in picks.iter().enumerate() {
            let name = format!("term_{i}");
            src.push_str(&term(&name, FIELDS[*f], *scale));
            names.push(name);
        }
        let v = validate(&src, &reserved).map_err(|r| TestCaseError::fail(r.feedback()))?;
        prop_assert_eq!(v.terms, names);
    }

    #[test]
    fn forbidden_paths_are_rejected_where_they_stand(which in 0usize..6, at in 0usize..3) {
        let mut src = String::from("use anybipe_state::State;\n");
        for i in 0..3 {
            if i == at {
                let line = src.lines().count() + 3;
                src.push_str(&format!("pub fn t{i}(s: &State) -> f32 {{\n    let _ = s;\n    {}\n}}\n", FORBIDDEN[which]));
                let r = validate(&src, &reserved);
                let r = r.expect_err("forbidden code must not pass");
                prop_assert_eq!(r.category, Category::Forbidden);
                prop_assert!(r.problems.iter().any(|p| p.line == line), "{:?} not at line {}", r.problems, line);
                return Ok(());
            }
            src.push_str(&term(&format!("t{i}"), "base_height", 1.0));
        }
    }
}

#[test]
fn the_shipped_reference_rewards_pass() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../rewards");
    let mut checked = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        let src = std::fs::read_to_string(&p).unwrap();
        if let Err(r) = validate(&src, &reserved) {
            panic!("{}: {}", p.display(), r.feedback());
        }
        checked.push(p.file_name().unwrap().to_string_lossy().into_owned());
    }
    // Never a pass over an empty or moved folder: every shipped reward was among them.
    for shipped in [
        "pointfoot.rs",
        "h1.rs",
        "humanoid12.rs",
        "generic_point.rs",
        "generic_flat.rs",
    ] {
        assert!(
            checked.iter().any(|c| c == shipped),
            "{shipped} not checked: {checked:?}"
        );
    }
}

#[test]
fn allowed_macros_are_checked_inside() {
    let ok = "use anybipe_state::State;\npub fn a(s: &State) -> f32 { let v = vec![s.base_height; 3]; assert!(v.len() == 3, \"len {}\", v.len()); v[0] }\npub fn b(s: &State) -> f32 { if matches!(s.feet_contact.first(), Some(true)) { 1.0 } else { 0.0 } }\n";
    assert!(validate(ok, &reserved).is_ok());
    let bad = "use anybipe_state::State;\npub fn a(s: &State) -> f32 { assert!(std::fs::metadata(\"/\").is_ok()); s.base_height }\npub fn b(s: &State) -> f32 { 0.0 }\n";
    let r = validate(bad, &reserved).unwrap_err();
    assert_eq!(r.category, Category::Forbidden);
    assert_eq!(r.problems[0].line, 2);
}
