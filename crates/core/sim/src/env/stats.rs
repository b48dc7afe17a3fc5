//! What is recorded about each finished episode.

/// Why an episode ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Termination {
    /// Reached the episode length: not a failure (PPO bootstraps on it).
    TimeOut,
    /// A body listed in `terminate_contacts` touched something.
    Contact(String),
    /// The base tilted past `terminations.max_tilt`.
    Orientation,
    /// The base dropped below `terminations.min_base_height`.
    BaseHeight,
    /// The simulation became unstable (NaN, infinity or a huge value that MuJoCo rejected).
    NonFinite,
}

impl Termination {
    /// Short label for logs and tables.
    pub fn label(&self) -> String {
        match self {
            Termination::TimeOut => "time_out".into(),
            Termination::Contact(b) => format!("contact:{b}"),
            Termination::Orientation => "orientation".into(),
            Termination::BaseHeight => "base_height".into(),
            Termination::NonFinite => "non_finite".into(),
        }
    }

    /// Whether the episode ended by failure rather than time-out.
    pub fn is_failure(&self) -> bool {
        *self != Termination::TimeOut
    }
}

/// Statistics of one finished episode of one env.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeStats {
    /// Index of the env.
    pub env: usize,
    /// Policy steps survived.
    pub steps: u32,
    /// Seconds survived.
    pub survival_s: f32,
    /// Sum of the reward (terms times dt) over the episode.
    pub total_reward: f32,
    /// Sum of each reward term times dt, in the reward's term order.
    pub term_sums: Vec<f32>,
    /// Sum of each monitor term times dt (terms measured but never optimised), in the monitor's order.
    pub monitor_sums: Vec<f32>,
    /// Terrain level the episode was played on.
    pub terrain_level: usize,
    /// Number of pushes received.
    pub pushes: u32,
    /// Why it ended.
    pub cause: Termination,
}
