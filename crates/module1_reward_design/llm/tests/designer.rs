//! The offline designer on the shipped rewards: its candidates pass validation and compile, say
//! that no LLM was used, follow the reflection's guidance, carry their scales from generation to
//! generation, and are a pure function of the seed.
use anybipe_candidates::validate::validate;
use anybipe_candidates::{Prepared, prepare};
use anybipe_llm::designer::{Designer, HEADER};
use anybipe_rewards::reference::source_for_robot;
use anybipe_rewards::reflection::{Reflection, Sample};
use std::path::Path;

fn references() -> Vec<(&'static str, &'static str)> {
    ["pointfoot", "h1", "humanoid12"]
        .map(|r| (r, source_for_robot(r).unwrap()))
        .to_vec()
}

/// A reflection of the point-foot reward in which `survival` dwarfs everything and `torque_limits` never moved.
fn reflection() -> Reflection {
    let src = source_for_robot("pointfoot").unwrap();
    let names: Vec<String> = src
        .lines()
        .filter_map(|l| l.strip_prefix("pub fn "))
        .map(|l| l.split('(').next().unwrap().to_string())
        .collect();
    let mut r = Reflection::new(names.clone(), vec!["gt_success".into()]);
    for (k, it) in [100, 200, 300].into_iter().enumerate() {
        let terms = names
            .iter()
            .map(|n| match n.as_str() {
                "survival" => 100.0,
                "torque_limits" => -0.5,
                _ => -0.1 - 0.05 * k as f64,
            })
            .collect();
        r.samples.push(Sample {
            iteration: it,
            terms,
            monitor: vec![0.1],
            terrain_level: 0.0,
            episode_length_s: 10.0,
        });
    }
    r
}

fn scale(src: &str, term: &str) -> f64 {
    let key = format!("const SCALE_{}: f32 = ", term.to_uppercase());
    let line = src
        .lines()
        .find(|l| l.contains(&key))
        .unwrap_or_else(|| panic!("no scale for {term}:\n{src}"));
    line.split(&key)
        .nth(1)
        .unwrap()
        .trim_end_matches(';')
        .parse()
        .unwrap()
}

#[test]
fn candidates_validate_follow_guidance_and_repeat_with_the_seed() {
    let template = source_for_robot("pointfoot").unwrap();
    let r = reflection();
    let a = Designer::new(7, &references())
        .propose(template, Some(&r), 8)
        .unwrap();
    let b = Designer::new(7, &references())
        .propose(template, Some(&r), 8)
        .unwrap();
    let c = Designer::new(8, &references())
        .propose(template, Some(&r), 8)
        .unwrap();
    assert_eq!(a, b, "a pure function of the seed");
    assert_ne!(a, c);
    let mut added = 0;
    for src in &a {
        assert!(src.starts_with(HEADER), "{src}");
        let v = validate(src, &anybipe_rewards::monitor::is_reserved)
            .unwrap_or_else(|e| panic!("{}\n{src}", e.feedback()));
        assert!(v.terms.len() >= 2);
        if v.terms.contains(&"survival".to_string()) {
            assert!(
                scale(src, "survival") < 0.5,
                "the dominant term is scaled down:\n{src}"
            );
        }
        added += src.contains("from the library") as usize;
    }
    assert!(added > 0, "some candidate adds a library term");
    // A second generation keeps the first one's scales as its starting point.
    let next = Designer::new(9, &references())
        .propose(&a[0], None, 1)
        .unwrap();
    let s0 = scale(&a[0], "tracking_lin_vel");
    let s1 = scale(&next[0], "tracking_lin_vel");
    assert!((s1 / s0).ln().abs() < 2.0 && s1 != s0, "{s0} -> {s1}");
    assert_eq!(
        next[0].matches("fn tracking_lin_vel_unscaled").count(),
        1,
        "no nesting of wrappers"
    );
}

#[test]
fn designer_candidates_compile() {
    let template = source_for_robot("h1").unwrap();
    let out = Designer::new(3, &references())
        .propose(template, Some(&reflection()), 3)
        .unwrap();
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("designer");
    let _ = std::fs::remove_dir_all(&root);
    for (i, src) in out.iter().enumerate() {
        match prepare(src, &root.join(format!("c{i}"))).unwrap() {
            Prepared::Ready { terms, .. } => assert!(terms.len() >= 2),
            Prepared::Rejected { feedback, .. } => panic!("{feedback}\n{src}"),
        }
    }
}
