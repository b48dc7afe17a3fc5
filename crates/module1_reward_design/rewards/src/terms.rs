use anybipe_state::RewardFn;
use anybipe_state::State;

/// A reward made of plain Rust functions, one per term.
#[derive(Clone)]
pub struct FnTerms {
    names: Vec<String>,
    fns: Vec<fn(&State) -> f32>,
}

/// A reward term in candidate form: `pub fn <term>(s: &State) -> f32`.
pub type TermFn = fn(&State) -> f32;

impl FnTerms {
    /// Terms from (name, function) pairs, in order.
    pub fn new(terms: &[(&str, TermFn)]) -> Self {
        Self {
            names: terms.iter().map(|(n, _)| n.to_string()).collect(),
            fns: terms.iter().map(|(_, f)| *f).collect(),
        }
    }
}

impl RewardFn for FnTerms {
    fn term_names(&self) -> Vec<String> {
        self.names.clone()
    }
    fn evaluate(&self, state: &State, out: &mut [f32]) {
        for (o, f) in out.iter_mut().zip(&self.fns) {
            *o = f(state);
        }
    }
}
