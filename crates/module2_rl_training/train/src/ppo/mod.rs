//! PPO as rsl_rl runs it, with the paper's teacher term.
mod actor_critic;
mod loss;
pub(crate) use loss::LN_SQRT_2PI;
mod storage;
mod update;

pub use actor_critic::{ActorCritic, normal};
pub use loss::{LossCoefs, LossParts, LossWorkspace, Minibatch, minibatch_loss};
pub use storage::Rollout;
pub use update::{Ppo, UpdateStats};
