//! PPO as rsl_rl runs it, with the paper's teacher term.
mod actor_critic;
mod loss;
mod storage;
mod update;

pub use actor_critic::{ActorCritic, normal};
pub use loss::{LossCoefs, LossParts, LossWorkspace, Minibatch, minibatch_loss};
pub use storage::Rollout;
pub use update::{Ppo, UpdateStats};
