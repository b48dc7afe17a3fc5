//! The human-engineered reference rewards (the paper's R_ref), compiled from `rewards/<robot>.rs`.
use crate::FnTerms;

/// Includes a reward source file as a module and lists its terms; the list is checked against the
/// file's `pub fn`s by a test, so the two cannot drift apart.
macro_rules! reward_file {
    ($module:ident, $file:literal, [$($term:ident),* $(,)?]) => {
        #[allow(clippy::all)]
        #[path = $file]
        mod $module;
        impl Reference {
            #[allow(dead_code)]
            fn $module() -> (FnTerms, &'static str, &'static [&'static str]) {
                (
                    FnTerms::new(&[$((stringify!($term), $module::$term as fn(&anybipe_state::State) -> f32)),*]),
                    include_str!($file),
                    &[$(stringify!($term)),*],
                )
            }
        }
    };
}

/// Namespace of the built-in reference rewards.
pub struct Reference;

reward_file!(
    pointfoot,
    "../../../../rewards/pointfoot.rs",
    [
        tracking_lin_vel,
        tracking_ang_vel,
        survival,
        feet_air_time,
        no_fly,
        unbalance_feet_air_time,
        unbalance_feet_height,
        feet_distance,
        collision,
        base_height,
        orientation,
        stand_still,
        torque_limits,
        torques,
        dof_acc,
        action_rate,
        lin_vel_z,
        ang_vel_xy,
        feet_contact_forces,
    ]
);

/// The reference reward of a shipped robot, by robot name; `None` for robots without one.
pub fn for_robot(robot: &str) -> Option<FnTerms> {
    match robot {
        "pointfoot" => Some(Reference::pointfoot().0),
        _ => None,
    }
}

/// The source text of a shipped robot's reference reward (a coding reference for prompts).
pub fn source_for_robot(robot: &str) -> Option<&'static str> {
    match robot {
        "pointfoot" => Some(Reference::pointfoot().1),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pub_fns(src: &str) -> Vec<String> {
        src.lines()
            .filter_map(|l| l.trim_start().strip_prefix("pub fn "))
            .map(|rest| rest.split('(').next().unwrap_or("").trim().to_string())
            .collect()
    }

    #[test]
    fn term_lists_match_the_reward_files() {
        let (_, src, names) = Reference::pointfoot();
        assert_eq!(
            pub_fns(src),
            names.iter().map(|s| s.to_string()).collect::<Vec<_>>()
        );
    }

    #[test]
    fn pointfoot_reference_rewards_a_good_standing_state() {
        use anybipe_sim::RewardFn;
        let r = for_robot("pointfoot").expect("shipped");
        let mut s = anybipe_state::State::sized(6, 2, 6);
        s.base_height = 0.62;
        s.base_height_target = 0.62;
        s.feet_pos = vec![[0.0, 0.1, 0.0], [0.0, -0.1, 0.0]];
        let mut out = vec![0.0; r.term_names().len()];
        r.evaluate(&s, &mut out);
        let names = r.term_names();
        let get = |out: &[f32], n: &str| out[names.iter().position(|x| x == n).unwrap()];
        assert_eq!(get(&out, "tracking_lin_vel"), 10.0);
        assert_eq!(get(&out, "survival"), 100.0);
        assert_eq!(get(&out, "base_height"), 0.0);
        // Feet 2 cm apart are penalised.
        s.feet_pos = vec![[0.0, 0.01, 0.0], [0.0, -0.01, 0.0]];
        r.evaluate(&s, &mut out);
        assert!(
            (get(&out, "feet_distance") + 8.0).abs() < 1e-4,
            "{}",
            get(&out, "feet_distance")
        );
    }
}
