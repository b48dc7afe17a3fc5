//! The offline designer: the embedded default when no LLM is configured. It proposes K
//! candidates per iteration by mutating the best candidate so far: every term's scale moves in
//! log space, guided by the reward reflection (a term that dominates the others is scaled down, a
//! term that stayed flat over training is rescaled or dropped), and terms are added from a library
//! (the shipped reference rewards and penalties built from the state catalog) or dropped. It writes
//! Rust reward files in the candidate form, which go through the same validation as an LLM's.
//! Every file it writes says that no LLM was involved.
use anybipe_rewards::reflection::Reflection;
use anybipe_rng::SplitMix64;
use quote::format_ident;
use std::collections::{BTreeMap, BTreeSet};
use syn::visit::Visit;
use syn::visit_mut::VisitMut;

/// First line of every file the designer writes.
pub const HEADER: &str = "//! Written by anybipe's offline designer (no LLM was used): a mutation of the best reward so far.";
/// Prefix of the scale constants the designer puts in front of every term.
const SCALE_PREFIX: &str = "SCALE_";
/// Suffix of a term's unscaled body.
const BODY_SUFFIX: &str = "_unscaled";
/// Standard deviation of a scale's log-space step.
const LOG_STEP: f64 = 0.4;
/// A term whose mean magnitude exceeds the median of the others by this is scaled down.
const DOMINANT: f64 = 30.0;
/// A term whose sampled range stays within this share of its mean magnitude counts as flat.
const FLAT: f64 = 0.02;

/// Why a template cannot be mutated.
#[derive(Debug, thiserror::Error)]
#[error("the designer's template does not parse: {0}")]
pub struct DesignError(String);

/// A term of the library: its name and the items it needs (already renamed apart).
#[derive(Debug, Clone)]
struct LibraryTerm {
    name: String,
    items: Vec<syn::Item>,
}

/// The offline designer.
pub struct Designer {
    rng: SplitMix64,
    library: Vec<LibraryTerm>,
}

fn is_term(f: &syn::ItemFn) -> bool {
    matches!(f.vis, syn::Visibility::Public(_))
}

/// Idents used anywhere in an item.
fn idents(item: &syn::Item) -> BTreeSet<String> {
    struct Collect(BTreeSet<String>);
    impl<'a> Visit<'a> for Collect {
        fn visit_ident(&mut self, i: &'a proc_macro2::Ident) {
            self.0.insert(i.to_string());
        }
    }
    let mut c = Collect(BTreeSet::new());
    c.visit_item(item);
    c.0
}

fn item_name(item: &syn::Item) -> Option<String> {
    match item {
        syn::Item::Fn(f) => Some(f.sig.ident.to_string()),
        syn::Item::Const(c) => Some(c.ident.to_string()),
        syn::Item::Struct(s) => Some(s.ident.to_string()),
        syn::Item::Enum(e) => Some(e.ident.to_string()),
        _ => None,
    }
}

struct Rename<'a>(&'a BTreeMap<String, String>);

impl VisitMut for Rename<'_> {
    fn visit_ident_mut(&mut self, i: &mut proc_macro2::Ident) {
        if let Some(new) = self.0.get(&i.to_string()) {
            *i = proc_macro2::Ident::new(new, i.span());
        }
    }
}

/// The library terms of one reward file: each term with the private items it reaches, the
/// private items renamed with `prefix` so that terms of several files can live in one.
fn library_of(prefix: &str, src: &str) -> Vec<LibraryTerm> {
    let Ok(file) = syn::parse_file(src) else {
        return Vec::new();
    };
    let private: BTreeMap<String, &syn::Item> = file
        .items
        .iter()
        .filter(|i| !matches!(i, syn::Item::Fn(f) if is_term(f)) && !matches!(i, syn::Item::Use(_)))
        .filter_map(|i| item_name(i).map(|n| (n, i)))
        .collect();
    let renames: BTreeMap<String, String> = private
        .keys()
        .map(|n| {
            let new = if n.chars().next().is_some_and(char::is_uppercase) {
                format!("{}_{n}", prefix.to_uppercase())
            } else {
                format!("{prefix}_{n}")
            };
            (n.clone(), new)
        })
        .collect();
    let mut out = Vec::new();
    for item in &file.items {
        let syn::Item::Fn(f) = item else { continue };
        if !is_term(f) {
            continue;
        }
        // The private items this term reaches, transitively.
        let mut needed: BTreeSet<String> = BTreeSet::new();
        let mut frontier: Vec<BTreeSet<String>> = vec![idents(item)];
        while let Some(ids) = frontier.pop() {
            for id in ids {
                if let Some(dep) = private.get(&id)
                    && needed.insert(id.clone())
                {
                    frontier.push(idents(dep));
                }
            }
        }
        let mut items: Vec<syn::Item> = private
            .iter()
            .filter(|(n, _)| needed.contains(*n))
            .map(|(_, i)| (*i).clone())
            .collect();
        items.push(item.clone());
        for i in &mut items {
            Rename(&renames).visit_item_mut(i);
        }
        out.push(LibraryTerm {
            name: f.sig.ident.to_string(),
            items,
        });
    }
    out
}

/// Penalties built from the state catalog's joint and base fields.
const CATALOG_TERMS: &str = r#"
use anybipe_state::State;
/// Small joint velocities.
pub fn dof_vel_l2(s: &State) -> f32 {
    -1e-3 * s.dof_vel.iter().map(|v| v * v).sum::<f32>()
}
/// Small joint accelerations.
pub fn dof_acc_l2(s: &State) -> f32 {
    -2.5e-7 * s.dof_acc.iter().map(|v| v * v).sum::<f32>()
}
/// Small torques.
pub fn torques_l2(s: &State) -> f32 {
    -1e-5 * s.torques.iter().map(|v| v * v).sum::<f32>()
}
/// Smooth actions.
pub fn action_rate_l2(s: &State) -> f32 {
    -0.01 * s.actions.iter().zip(&s.last_actions).map(|(a, b)| (a - b) * (a - b)).sum::<f32>()
}
/// No bouncing.
pub fn base_lin_vel_z_l2(s: &State) -> f32 {
    -2.0 * s.base_lin_vel[2] * s.base_lin_vel[2]
}
/// No rolling or pitching.
pub fn base_ang_vel_xy_l2(s: &State) -> f32 {
    -0.05 * (s.base_ang_vel[0] * s.base_ang_vel[0] + s.base_ang_vel[1] * s.base_ang_vel[1])
}
/// A level base.
pub fn projected_gravity_xy_l2(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0] * s.projected_gravity[0] + s.projected_gravity[1] * s.projected_gravity[1])
}
/// Joints inside their soft limits (legged_gym's: 90 % of each range, around its middle).
pub fn dof_pos_limits(s: &State) -> f32 {
    let mut out = 0.0;
    for i in 0..s.dof_pos.len() {
        let lo = s.dof_pos_limits_lower[i];
        let hi = s.dof_pos_limits_upper[i];
        let mid = 0.5 * (lo + hi);
        let half = 0.45 * (hi - lo);
        out += (mid - half - s.dof_pos[i]).max(0.0) + (s.dof_pos[i] - mid - half).max(0.0);
    }
    -10.0 * out
}
/// Motor torques past 90 % of their limits (legged_gym's `torque_limits`).
pub fn torque_limits(s: &State) -> f32 {
    let over: f32 = s
        .torques
        .iter()
        .zip(&s.torque_limits)
        .map(|(t, l)| (t.abs() - 0.9 * l).max(0.0))
        .sum();
    -0.1 * over
}
/// A constant bonus for every step the robot stays up.
pub fn alive(_s: &State) -> f32 {
    0.15
}
/// Feet at least 0.1 m apart in the ground plane (legs that cross collide).
pub fn feet_distance(s: &State) -> f32 {
    if s.feet_pos.len() < 2 {
        return 0.0;
    }
    let (a, b) = (s.feet_pos[0], s.feet_pos[1]);
    let d = (a[0] - b[0]).hypot(a[1] - b[1]);
    -100.0 * (0.1 - d).clamp(0.0, 1.0)
}
/// Foot impacts beyond 1.5 body weights (SA warns at 3).
pub fn feet_contact_forces(s: &State) -> f32 {
    let weight = 1.5 * 9.81 * s.total_mass;
    let excess: f32 = s
        .feet_contact_forces
        .iter()
        .map(|f| ((f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt() - weight).max(0.0))
        .sum();
    -0.01 * excess
}
"#;

/// What a failed SA check asks of the reward, read from the evaluation feedback as an LLM would:
/// (check name, the terms that answer it, the library term to add when the reward has none).
const SA_STEERING: &[(&str, &[&str], &str)] = &[
    // A fall ends the episode: a larger alive bonus makes every second standing worth more.
    ("fall", &["alive", "survival"], "alive"),
    // Legs that touch cross under the body: keep the feet apart.
    (
        "self_collision",
        &["feet_distance", "collision"],
        "feet_distance",
    ),
    ("dof_limits", &["dof_pos_limits"], "dof_pos_limits"),
    (
        "action_rate",
        &["action_rate", "action_rate_l2"],
        "action_rate_l2",
    ),
    // A motor at its limit: penalise torque past the soft limit (a squared-torque term barely
    // moved the H1's saturated 40 N m ankle in the loop, docs/results/humanoids.md).
    (
        "torque_limits",
        &["torque_limits", "torques", "torques_l2"],
        "torque_limits",
    ),
    ("total_torque", &["torques", "torques_l2"], "torques_l2"),
    (
        "gravity_deviation",
        &["orientation", "projected_gravity_xy_l2"],
        "projected_gravity_xy_l2",
    ),
    (
        "feet_contact_forces",
        &["feet_contact_forces"],
        "feet_contact_forces",
    ),
];
/// Factor a term that answers a failed check is scaled by (instead of a random step). It
/// compounds while the check keeps failing, with CAPS on too: humanoid12's `action_rate` reached
/// 81 times its weight in four rounds, and at CAPS 0.2 the 81 times did as well as 3 times or
/// better, on smoothness and tracking, two seeds (docs/results/humanoids.md, "Does the
/// compounded action_rate cost anything").
const SA_FACTOR: f64 = 3.0;
/// Terms that reward forward tracking, scaled up when the twin's tracking falls short.
const TRACKING_TERMS: &[&str] = &["tracking_lin_vel"];
/// Below this share of the commanded forward velocity (the bar of a walking policy) the tracking
/// terms are scaled up.
const TRACKING_BAR: f64 = anybipe_runfiles::evaluation::WALKING_TRACKING;
/// Factor of the tracking terms then.
const TRACKING_FACTOR: f64 = 1.5;

/// CAPS smoothness a round's trainings get when SA's action-rate check failed: the point-foot
/// robot's value, which turned its yellow policies green at no cost in time to walk
/// (`docs/results/smoothness.md`).
pub const SMOOTHNESS_ANSWER: f32 = 0.05;
/// The most CAPS an answer escalates to. A check that still fails with CAPS on gets twice the
/// last round's weight, up to this: on humanoid12 (`docs/results/humanoids.md`) 0.05 left the
/// loop's policies yellow on the action rate, and 0.1 and 0.2 turned the same training green with
/// tracking and E_train unchanged (one seed). In the loop a round at 0.1, under a yellow teacher,
/// lowered the best's share but left it yellow; the next, at 0.2, turned both its policies green.
pub const SMOOTHNESS_MAX: f32 = 0.2;
/// How a carried answer's reason starts.
const KEPT: &str = "kept from an earlier round";

/// The smoothness a design round asks of its trainings: when the evaluation it reads failed SA's
/// action-rate check, CAPS of [`SMOOTHNESS_ANSWER`], or twice the last round's weight (up to
/// [`SMOOTHNESS_MAX`]) when that round already had CAPS and the check still failed; once asked,
/// every later round keeps it (`previous`: the last round's answer), so a lineage does not lose
/// what made it smooth.
pub fn smoothness_answer(
    steering: Option<&Steering>,
    previous: Option<&anybipe_runfiles::round::SmoothnessAnswer>,
) -> Option<anybipe_runfiles::round::SmoothnessAnswer> {
    let failed = steering.is_some_and(|s| s.failed_checks.iter().any(|c| c == "action_rate"));
    let last = previous.map_or(0.0, |p| p.coef);
    if failed {
        let (coef, reason) = if (SMOOTHNESS_ANSWER..SMOOTHNESS_MAX).contains(&last) {
            let coef = (2.0 * last).min(SMOOTHNESS_MAX);
            (
                coef,
                format!(
                    "SA's action_rate check still failed with CAPS {last} in the evaluation this round reads (CAPS temporal and spatial weights doubled to {coef})"
                ),
            )
        } else {
            let coef = last.max(SMOOTHNESS_ANSWER);
            (
                coef,
                format!(
                    "SA's action_rate check failed in the evaluation this round reads (CAPS temporal and spatial weights at least {coef})"
                ),
            )
        };
        Some(anybipe_runfiles::round::SmoothnessAnswer { coef, reason })
    } else {
        previous.map(|p| anybipe_runfiles::round::SmoothnessAnswer {
            coef: p.coef,
            reason: if p.reason.starts_with(KEPT) {
                p.reason.clone()
            } else {
                format!("{KEPT}: {}", p.reason)
            },
        })
    }
}

/// What the feedback prompt says of SA's failed checks, in words: per check, SA's own line (what
/// failed, by how much) and the terms that answer it, the answers the offline designer makes.
/// Empty when no check failed.
pub fn safety_hints(evaluation: &str) -> String {
    let mut seen: Vec<&str> = Vec::new();
    let mut out = String::new();
    for (name, level, detail) in failed_check_lines(evaluation) {
        if seen.contains(&name) {
            continue;
        }
        seen.push(name);
        let answer = match SA_STEERING.iter().find(|(c, ..)| *c == name) {
            Some((_, terms, add)) => format!(
                "Answer it with {} (scale it up, or add `{add}` if the reward has none)",
                terms
                    .iter()
                    .map(|t| format!("`{t}`"))
                    .collect::<Vec<_>>()
                    .join(" or ")
            ),
            None => "No term is known to answer it: change what makes it fail".into(),
        };
        let smooth = if name == "action_rate" {
            "; the trainings also get CAPS smoothness in the loss"
        } else {
            ""
        };
        out.push_str(&format!(
            "- `{name}` ({level}) failed: {}. {answer}{smooth}.\n",
            detail.trim_end_matches('.')
        ));
    }
    if out.is_empty() {
        return out;
    }
    format!(
        "## What SA asks of the reward\nA policy must pass SA's base level before it may run on the robot.\n{out}"
    )
}

/// SA's failed checks in an evaluation feedback, its lines `  - <check> (<level>): <detail>`, as
/// (check, level, detail), in order and per world (a check that failed in two worlds comes twice).
fn failed_check_lines(text: &str) -> impl Iterator<Item = (&str, &str, &str)> {
    text.lines().filter_map(|line| {
        let rest = line.trim_start().strip_prefix("- ")?;
        let (name, level_detail) = rest.split_once(" (")?;
        let (level, detail) = level_detail.split_once("): ")?;
        matches!(level, "base level" | "warning level").then_some((name, level, detail))
    })
}

/// What the evaluation feedback (`feedback.md` of `anybipe eval`) says the next reward must fix.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Steering {
    /// SA checks that failed in some world (`dof_limits`, `action_rate`, ...), in order.
    pub failed_checks: Vec<String>,
    /// The lowest tracked / commanded forward velocity over the worlds, when measured.
    pub forward_tracking: Option<f64>,
}

impl Steering {
    /// Reads the feedback text: SA's failed checks ([`failed_check_lines`]) and the mapped figure
    /// `tracked forward velocity <v> (<target>) m/s`.
    pub fn from_feedback(text: &str) -> Self {
        let mut out = Steering::default();
        for (name, ..) in failed_check_lines(text) {
            if !out.failed_checks.iter().any(|c| c == name) {
                out.failed_checks.push(name.to_string());
            }
        }
        for line in text.lines() {
            for part in line.split(';') {
                let Some(fig) = part.split("tracked forward velocity ").nth(1) else {
                    continue;
                };
                let mut nums = fig
                    .split([' ', '(', ')'])
                    .filter_map(|t| t.parse::<f64>().ok());
                if let (Some(v), Some(target)) = (nums.next(), nums.next())
                    && target.abs() > 1e-9
                {
                    let ratio = v / target;
                    out.forward_tracking =
                        Some(out.forward_tracking.map_or(ratio, |r: f64| r.min(ratio)));
                }
            }
        }
        out
    }
}

/// A candidate in the designer's normal form: per term a scale and an unscaled body.
struct Form {
    /// Items that are neither terms, scales nor bodies (helpers, consts, uses).
    support: Vec<syn::Item>,
    /// (term name, scale, unscaled body as an item named `<term>_unscaled`).
    terms: Vec<(String, f64, syn::Item)>,
}

fn scale_of(file: &syn::File, term: &str) -> Option<f64> {
    let want = format!("{SCALE_PREFIX}{}", term.to_uppercase());
    file.items.iter().find_map(|i| match i {
        syn::Item::Const(c) if c.ident == want => match &*c.expr {
            syn::Expr::Lit(syn::ExprLit {
                lit: syn::Lit::Float(f),
                ..
            }) => f.base10_parse().ok(),
            syn::Expr::Unary(syn::ExprUnary {
                op: syn::UnOp::Neg(_),
                expr,
                ..
            }) => match &**expr {
                syn::Expr::Lit(syn::ExprLit {
                    lit: syn::Lit::Float(f),
                    ..
                }) => f.base10_parse::<f64>().ok().map(|v| -v),
                _ => None,
            },
            _ => None,
        },
        _ => None,
    })
}

impl Form {
    /// Reads a candidate: a designer file keeps its scales, any other file gets scale 1 per term.
    fn parse(src: &str) -> Result<Self, DesignError> {
        let file = syn::parse_file(src).map_err(|e| DesignError(e.to_string()))?;
        let term_names: Vec<String> = file
            .items
            .iter()
            .filter_map(|i| match i {
                syn::Item::Fn(f) if is_term(f) => Some(f.sig.ident.to_string()),
                _ => None,
            })
            .collect();
        let mut terms = Vec::new();
        let mut support = Vec::new();
        let bodies: BTreeMap<String, syn::Item> = file
            .items
            .iter()
            .filter_map(|i| match i {
                syn::Item::Fn(f)
                    if f.sig.ident.to_string().ends_with(BODY_SUFFIX) && !is_term(f) =>
                {
                    Some((f.sig.ident.to_string(), i.clone()))
                }
                _ => None,
            })
            .collect();
        for item in &file.items {
            match item {
                syn::Item::Fn(f) if is_term(f) => {
                    let name = f.sig.ident.to_string();
                    let body_name = format!("{name}{BODY_SUFFIX}");
                    match (scale_of(&file, &name), bodies.get(&body_name)) {
                        (Some(scale), Some(body)) => terms.push((name, scale, body.clone())),
                        _ => {
                            let mut body = f.clone();
                            body.vis = syn::Visibility::Inherited;
                            body.sig.ident = format_ident!("{}", body_name);
                            terms.push((name, 1.0, syn::Item::Fn(body)));
                        }
                    }
                }
                syn::Item::Fn(f) if bodies.contains_key(&f.sig.ident.to_string()) => {}
                syn::Item::Const(c)
                    if c.ident
                        .to_string()
                        .strip_prefix(SCALE_PREFIX)
                        .is_some_and(|t| term_names.iter().any(|n| n.to_uppercase() == t)) => {}
                syn::Item::Use(_) => {}
                _ => support.push(item.clone()),
            }
        }
        Ok(Self { support, terms })
    }

    fn render(&self, note: &str) -> String {
        let mut items: Vec<syn::Item> = vec![syn::parse_quote!(
            use anybipe_state::State;
        )];
        items.extend(self.support.iter().cloned());
        for (name, scale, body) in &self.terms {
            let scale_ident = format_ident!("{}{}", SCALE_PREFIX, name.to_uppercase());
            let body_ident = format_ident!("{}{}", name, BODY_SUFFIX);
            let term_ident = format_ident!("{}", name);
            let lit = syn::LitFloat::new(
                &format!("{:e}", *scale as f32),
                proc_macro2::Span::call_site(),
            );
            items.push(syn::parse_quote!(const #scale_ident: f32 = #lit;));
            items.push(body.clone());
            items.push(syn::parse_quote!(
                pub fn #term_ident(s: &State) -> f32 {
                    #scale_ident * #body_ident(s)
                }
            ));
        }
        let file = syn::File {
            shebang: None,
            attrs: Vec::new(),
            items,
        };
        format!("{HEADER}\n//! {note}\n{}", prettyplease::unparse(&file))
    }
}

impl Designer {
    /// A designer whose library holds the terms of the given reward sources (name, text) and the
    /// catalog penalties.
    pub fn new(seed: u64, references: &[(&str, &str)]) -> Self {
        let mut library = library_of("catalog", CATALOG_TERMS);
        for (name, src) in references {
            library.extend(library_of(name, src));
        }
        Self {
            rng: SplitMix64::new(seed),
            library,
        }
    }

    /// What [`Designer::propose`] changes in `template` in answer to `steering`, one note per
    /// change (the notes its candidates' headers carry).
    pub fn steering_notes(
        &self,
        template: &str,
        steering: &Steering,
    ) -> Result<Vec<String>, DesignError> {
        let mut form = Form::parse(template)?;
        Ok(self.steer(&mut form, steering).1)
    }

    /// Proposes `k` candidates from `template` (the best candidate so far), guided by its reward
    /// reflection and by what its evaluation said (`steering`: failed SA checks and the twin's
    /// tracking), when there are.
    pub fn propose(
        &mut self,
        template: &str,
        guidance: Option<&Reflection>,
        steering: Option<&Steering>,
        k: usize,
    ) -> Result<Vec<String>, DesignError> {
        let mut base = Form::parse(template)?;
        let hints = guidance.map(hints).unwrap_or_default();
        let (steered_terms, steer_notes) = match steering {
            Some(st) => self.steer(&mut base, st),
            None => (Vec::new(), Vec::new()),
        };
        let mut out = Vec::with_capacity(k);
        for _ in 0..k {
            let mut form = Form {
                support: base.support.clone(),
                terms: base.terms.clone(),
            };
            let mut dropped: Vec<String> = Vec::new();
            let mut notes: Vec<String> = steer_notes.clone();
            for (name, scale, _) in form.terms.iter_mut() {
                if steered_terms.contains(name) {
                    // The evaluation asked for it: scaled once in `steer`, no random step.
                    continue;
                }
                let factor = match hints.get(name.as_str()) {
                    Some(Hint::Dominant) => {
                        notes.push(format!("{name} dominated: scaled down"));
                        0.1
                    }
                    Some(Hint::Flat) if self.rng.unit_f64() < 0.5 => {
                        dropped.push(name.clone());
                        1.0
                    }
                    Some(Hint::Flat) => {
                        notes.push(format!("{name} was flat: rescaled"));
                        3.0
                    }
                    None => 1.0,
                };
                *scale *= factor * (LOG_STEP * self.rng.normal_f64()).exp();
            }
            if form.terms.len() - dropped.len() > 2 && self.rng.unit_f64() < 0.2 {
                let i = self.rng.below_mod(form.terms.len());
                if !steered_terms.contains(&form.terms[i].0) {
                    dropped.push(form.terms[i].0.clone());
                }
            }
            form.terms.retain(|(n, ..)| !dropped.contains(n));
            for d in &dropped {
                notes.push(format!("dropped {d}"));
            }
            if self.rng.unit_f64() < 0.3 && !self.library.is_empty() {
                let pick = self.library[self.rng.below_mod(self.library.len())].clone();
                if add_term(&mut form, &pick, 1.0) {
                    notes.push(format!("added {} from the library", pick.name));
                }
            }
            let note = if notes.is_empty() {
                "Scales moved in log space.".to_string()
            } else {
                format!("Scales moved in log space; {}.", notes.join("; "))
            };
            out.push(form.render(&note));
        }
        Ok(out)
    }
}

impl Designer {
    /// Applies the evaluation's steering to the template itself, so every candidate carries it:
    /// a failed SA check scales the terms that answer it by [`SA_FACTOR`] (or adds the library's
    /// term for it), short forward tracking scales the tracking terms by [`TRACKING_FACTOR`].
    /// Returns the terms it touched and a note for each change.
    fn steer(&self, form: &mut Form, st: &Steering) -> (Vec<String>, Vec<String>) {
        let (mut touched, mut notes) = (Vec::new(), Vec::new());
        for check in &st.failed_checks {
            let Some((_, answers, add)) = SA_STEERING.iter().find(|(c, ..)| c == check) else {
                continue;
            };
            let mut found = false;
            for (name, scale, _) in form.terms.iter_mut() {
                if answers.contains(&name.as_str()) && !touched.contains(name) {
                    *scale *= SA_FACTOR;
                    touched.push(name.clone());
                    notes.push(format!(
                        "SA's {check} check failed: {name} scaled up x{SA_FACTOR}"
                    ));
                    found = true;
                }
            }
            if !found
                && let Some(pick) = self.library.iter().find(|t| t.name == *add)
                && add_term(form, pick, 1.0)
            {
                touched.push(pick.name.clone());
                notes.push(format!(
                    "SA's {check} check failed: added {} from the library",
                    pick.name
                ));
            }
        }
        if let Some(r) = st.forward_tracking.filter(|r| *r < TRACKING_BAR) {
            for (name, scale, _) in form.terms.iter_mut() {
                if TRACKING_TERMS.contains(&name.as_str()) && !touched.contains(name) {
                    *scale *= TRACKING_FACTOR;
                    touched.push(name.clone());
                    notes.push(format!(
                        "the twin tracked {:.0} % of the commanded forward velocity: {name} scaled up x{TRACKING_FACTOR}",
                        100.0 * r
                    ));
                }
            }
        }
        (touched, notes)
    }
}

/// Adds a library term (with its helpers) to `form` at `scale`; false when it is there already.
fn add_term(form: &mut Form, pick: &LibraryTerm, scale: f64) -> bool {
    if form.terms.iter().any(|(n, ..)| *n == pick.name) {
        return false;
    }
    let (term, support) = pick.items.split_last().expect("a term at least");
    for s in support {
        let exists = form.support.iter().any(|i| item_name(i) == item_name(s));
        if !exists {
            form.support.push(s.clone());
        }
    }
    let syn::Item::Fn(f) = term else {
        unreachable!("the last item is the term")
    };
    let mut body = f.clone();
    body.vis = syn::Visibility::Inherited;
    body.sig.ident = format_ident!("{}{}", pick.name, BODY_SUFFIX);
    form.terms
        .push((pick.name.clone(), scale, syn::Item::Fn(body)));
    true
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Hint {
    Dominant,
    Flat,
}

/// Dominant and flat terms according to a reward reflection.
fn hints(r: &Reflection) -> BTreeMap<&str, Hint> {
    let stats: Vec<(&str, f64, f64)> = r
        .term_names
        .iter()
        .filter_map(|n| {
            let v = r.series(n)?;
            if v.is_empty() {
                return None;
            }
            let mean_abs = v.iter().map(|x| x.abs()).sum::<f64>() / v.len() as f64;
            let range = v.iter().copied().fold(f64::NEG_INFINITY, f64::max)
                - v.iter().copied().fold(f64::INFINITY, f64::min);
            Some((n.as_str(), mean_abs, range))
        })
        .collect();
    let mut out = BTreeMap::new();
    for (i, (name, mean_abs, range)) in stats.iter().enumerate() {
        let mut others: Vec<f64> = stats
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .map(|(_, s)| s.1)
            .collect();
        others.sort_by(f64::total_cmp);
        let median = others.get(others.len() / 2).copied().unwrap_or(0.0);
        if median > 0.0 && *mean_abs > DOMINANT * median {
            out.insert(*name, Hint::Dominant);
        } else if *range <= FLAT * mean_abs.max(1e-12) && r.samples.len() > 1 {
            out.insert(*name, Hint::Flat);
        }
    }
    out
}
