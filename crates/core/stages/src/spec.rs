//! The two closed sets that the command line and the task's `[loop]` section spell as words:
//! which reward a training or an evaluation uses ([`RewardSpec`]) and which reference policy
//! pulls a training ([`ReferenceSpec`]). Each has one parser and one printer, so `--reward`,
//! `--reference` and `[loop] reference` cannot drift apart, and whether a process loads
//! candidate code is a match on a variant, never a test on a file name's suffix.
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// A reward or reference spec that is neither of its forms.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SpecError {
    /// The spec as given.
    pub given: String,
    /// Its forms, in words.
    pub expected: &'static str,
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "`{}`: expected {}", self.given, self.expected)
    }
}

impl std::error::Error for SpecError {}

/// The reward of a training or an evaluation.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RewardSpec {
    /// The robot's human-engineered reward, built in (`rewards/<robot>.rs`): no code is loaded.
    Reference,
    /// A reward source file (`*.rs`): validated, compiled and loaded only inside the sandbox.
    File(PathBuf),
}

impl RewardSpec {
    /// The word for [`RewardSpec::Reference`].
    pub const REFERENCE: &'static str = "reference";
    const EXPECTED: &'static str = "`reference` or a reward source file (*.rs)";

    /// Whether a process given this reward loads candidate code (and so must sandbox itself).
    pub fn loads_candidate_code(&self) -> bool {
        matches!(self, RewardSpec::File(_))
    }

    /// The source file, if the reward is one.
    pub fn file(&self) -> Option<&Path> {
        match self {
            RewardSpec::Reference => None,
            RewardSpec::File(p) => Some(p),
        }
    }
}

impl FromStr for RewardSpec {
    type Err = SpecError;

    fn from_str(s: &str) -> Result<Self, SpecError> {
        if s == Self::REFERENCE {
            return Ok(RewardSpec::Reference);
        }
        let path = Path::new(s);
        if path.extension().is_some_and(|e| e == "rs") && path.file_stem().is_some() {
            return Ok(RewardSpec::File(path.to_path_buf()));
        }
        Err(SpecError {
            given: s.to_string(),
            expected: Self::EXPECTED,
        })
    }
}

impl fmt::Display for RewardSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RewardSpec::Reference => f.write_str(Self::REFERENCE),
            RewardSpec::File(p) => write!(f, "{}", p.display()),
        }
    }
}

/// A reference policy pi_ref for the teacher term of a training.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ReferenceSpec {
    /// `onnx:<file>`: an exported policy (of this robot, or with `[train.reference] obs_names`).
    Onnx(PathBuf),
    /// `checkpoint:<file>`: an `anybipe train` checkpoint of this task.
    Checkpoint(PathBuf),
    /// `sine`: the sine-wave stepping gait.
    Sine,
    /// `pd`: the classic balance controller.
    Pd,
}

impl ReferenceSpec {
    const EXPECTED: &'static str = "onnx:<file>, checkpoint:<file>, sine or pd";

    /// The file it names, if any (what a sandboxed run must still be able to read).
    pub fn file(&self) -> Option<&Path> {
        match self {
            ReferenceSpec::Onnx(p) | ReferenceSpec::Checkpoint(p) => Some(p),
            ReferenceSpec::Sine | ReferenceSpec::Pd => None,
        }
    }

    /// The same spec with its file, if any, resolved against `base` (a task file's folder).
    pub fn relative_to(&self, base: &Path) -> Self {
        match self {
            ReferenceSpec::Onnx(p) => ReferenceSpec::Onnx(base.join(p)),
            ReferenceSpec::Checkpoint(p) => ReferenceSpec::Checkpoint(base.join(p)),
            other => other.clone(),
        }
    }

    /// Its kind, as the spec spells it.
    pub fn kind(&self) -> &'static str {
        match self {
            ReferenceSpec::Onnx(_) => "onnx",
            ReferenceSpec::Checkpoint(_) => "checkpoint",
            ReferenceSpec::Sine => "sine",
            ReferenceSpec::Pd => "pd",
        }
    }
}

impl FromStr for ReferenceSpec {
    type Err = SpecError;

    fn from_str(s: &str) -> Result<Self, SpecError> {
        let file = |f: &str| (!f.is_empty()).then(|| PathBuf::from(f));
        let spec = match s.split_once(':') {
            Some(("onnx", f)) => file(f).map(ReferenceSpec::Onnx),
            Some(("checkpoint", f)) => file(f).map(ReferenceSpec::Checkpoint),
            None if s == "sine" => Some(ReferenceSpec::Sine),
            None if s == "pd" => Some(ReferenceSpec::Pd),
            _ => None,
        };
        spec.ok_or_else(|| SpecError {
            given: s.to_string(),
            expected: Self::EXPECTED,
        })
    }
}

impl fmt::Display for ReferenceSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.file() {
            Some(p) => write!(f, "{}:{}", self.kind(), p.display()),
            None => f.write_str(self.kind()),
        }
    }
}

/// Serde as the spec's words (the loop's `config.toml`, `[loop] reference`).
macro_rules! serde_as_words {
    ($t:ty) => {
        impl serde::Serialize for $t {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.collect_str(self)
            }
        }
        impl<'de> serde::Deserialize<'de> for $t {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let s = <String as serde::Deserialize>::deserialize(d)?;
                s.parse().map_err(serde::de::Error::custom)
            }
        }
    };
}
serde_as_words!(RewardSpec);
serde_as_words!(ReferenceSpec);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_form_parses_and_prints_back() {
        for s in ["reference", "rewards/h1.rs", "/abs/x y.rs"] {
            assert_eq!(s.parse::<RewardSpec>().unwrap().to_string(), s);
        }
        for s in [
            "onnx:/a/p.onnx",
            "checkpoint:runs/t/model_100.ckpt",
            "sine",
            "pd",
            "onnx:a:b.onnx",
        ] {
            assert_eq!(s.parse::<ReferenceSpec>().unwrap().to_string(), s);
        }
    }

    #[test]
    fn only_a_source_file_loads_code() {
        assert!(!RewardSpec::Reference.loads_candidate_code());
        assert!("r.rs".parse::<RewardSpec>().unwrap().loads_candidate_code());
    }

    #[test]
    fn what_is_neither_form_is_refused_with_the_forms() {
        for s in ["", "Reference", "reward.txt", "rs", ".rs", "rewards/"] {
            let e = s.parse::<RewardSpec>().unwrap_err();
            assert!(e.to_string().contains("reward source file"), "{s}: {e}");
        }
        // `controller` was an undocumented alias of `pd`; it is refused now.
        for s in [
            "",
            "controller",
            "onnx:",
            "checkpoint:",
            "onnx",
            "sine:x",
            "pd:",
            "ONNX:p",
        ] {
            let e = s.parse::<ReferenceSpec>().unwrap_err();
            assert!(e.to_string().contains("sine or pd"), "{s}: {e}");
        }
    }

    #[test]
    fn a_file_is_resolved_against_the_task_folder_and_the_rest_is_kept() {
        let base = Path::new("/tasks");
        assert_eq!(
            ReferenceSpec::Onnx("t.onnx".into()).relative_to(base),
            ReferenceSpec::Onnx("/tasks/t.onnx".into())
        );
        assert_eq!(ReferenceSpec::Sine.relative_to(base), ReferenceSpec::Sine);
    }

    proptest::proptest! {
        /// Any parseable text prints back to itself, and a reward's parse never panics.
        #[test]
        fn parse_print_round_trips(s in "\\PC{0,40}") {
            if let Ok(r) = s.parse::<RewardSpec>() {
                proptest::prop_assert_eq!(r.to_string(), s.clone());
            }
            if let Ok(r) = s.parse::<ReferenceSpec>() {
                proptest::prop_assert_eq!(r.to_string(), s);
            }
        }
    }
}
