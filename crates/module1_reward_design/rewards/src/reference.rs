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
        dof_pos_limits,
        torques,
        dof_acc,
        action_rate,
        lin_vel_z,
        ang_vel_xy,
        feet_contact_forces,
    ]
);

reward_file!(
    h1,
    "../../../../rewards/h1.rs",
    [
        tracking_lin_vel,
        tracking_ang_vel,
        lin_vel_z,
        ang_vel_xy,
        orientation,
        base_height,
        dof_acc,
        dof_vel,
        action_rate,
        dof_pos_limits,
        alive,
        hip_pos,
        contact_no_vel,
        feet_swing_height,
        contact,
        collision,
    ]
);

reward_file!(
    humanoid12,
    "../../../../rewards/humanoid12.rs",
    [
        tracking_lin_vel,
        tracking_ang_vel,
        lin_vel_z,
        ang_vel_xy,
        orientation,
        base_height,
        dof_acc,
        dof_vel,
        action_rate,
        dof_pos_limits,
        alive,
        hip_pos,
        contact_no_vel,
        feet_swing_height,
        contact,
        collision,
        single_stance,
    ]
);

reward_file!(
    generic_flat,
    "../../../../rewards/generic_flat.rs",
    [
        tracking_lin_vel,
        tracking_ang_vel,
        lin_vel_z,
        ang_vel_xy,
        orientation,
        base_height,
        torques,
        dof_acc,
        action_rate,
        feet_air_time,
        feet_slip,
        stand_still,
        dof_pos_limits,
        torque_limits,
        collision,
        alive,
        contact,
        single_stance,
    ]
);

reward_file!(
    generic_point,
    "../../../../rewards/generic_point.rs",
    [
        tracking_lin_vel,
        tracking_ang_vel,
        lin_vel_z,
        ang_vel_xy,
        orientation,
        base_height,
        torques,
        dof_acc,
        action_rate,
        feet_air_time,
        feet_slip,
        single_stance,
        dof_pos_limits,
        torque_limits,
        collision,
    ]
);

/// Which generic reference reward a robot without its own gets (by its feet).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Generic {
    /// `rewards/generic_point.rs`: keep stepping, one foot down.
    Point,
    /// `rewards/generic_flat.rs`: may stand still on the default pose.
    Flat,
}

/// The generic reference reward of any robot (`rewards/generic_<variant>.rs`), its source and file.
pub fn generic(variant: Generic) -> (FnTerms, &'static str, &'static str) {
    match variant {
        Generic::Point => {
            let (r, src, _) = Reference::generic_point();
            (r, src, "rewards/generic_point.rs")
        }
        Generic::Flat => {
            let (r, src, _) = Reference::generic_flat();
            (r, src, "rewards/generic_flat.rs")
        }
    }
}

/// The reference reward of a shipped robot, by robot name; `None` for robots without one.
pub fn for_robot(robot: &str) -> Option<FnTerms> {
    match robot {
        "pointfoot" => Some(Reference::pointfoot().0),
        "h1" => Some(Reference::h1().0),
        "humanoid12" => Some(Reference::humanoid12().0),
        _ => None,
    }
}

/// The source text of a shipped robot's reference reward (a coding reference for prompts).
pub fn source_for_robot(robot: &str) -> Option<&'static str> {
    match robot {
        "pointfoot" => Some(Reference::pointfoot().1),
        "h1" => Some(Reference::h1().1),
        "humanoid12" => Some(Reference::humanoid12().1),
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
        for (robot, (_, src, names)) in [
            ("pointfoot", Reference::pointfoot()),
            ("h1", Reference::h1()),
            ("humanoid12", Reference::humanoid12()),
        ] {
            assert_eq!(
                pub_fns(src),
                names.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
                "{robot}"
            );
            assert_eq!(source_for_robot(robot), Some(src), "{robot}");
            assert!(for_robot(robot).is_some(), "{robot}");
        }
        for (variant, (_, src, names)) in [
            (Generic::Point, Reference::generic_point()),
            (Generic::Flat, Reference::generic_flat()),
        ] {
            assert_eq!(
                pub_fns(src),
                names.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
                "{variant:?}"
            );
            assert_eq!(generic(variant).1, src);
        }
    }

    #[test]
    fn generic_rewards_fit_any_joint_count_and_reward_a_good_stand() {
        for (variant, dof, feet) in [(Generic::Point, 6, 2), (Generic::Flat, 13, 2)] {
            use anybipe_state::RewardFn;
            let r = generic(variant).0;
            let mut s = anybipe_state::State::sized(dof, feet, 3);
            s.base_height = 0.9;
            s.base_height_target = 0.9;
            s.dof_pos_limits_lower = vec![-1.0; dof];
            s.dof_pos_limits_upper = vec![1.0; dof];
            s.feet_contact = vec![true, false];
            let mut out = vec![0.0; r.term_names().len()];
            r.evaluate(&s, &mut out);
            let names = r.term_names();
            let get = |out: &[f32], n: &str| out[names.iter().position(|x| x == n).unwrap()];
            assert_eq!(get(&out, "tracking_lin_vel"), 1.0, "{variant:?}");
            assert_eq!(get(&out, "base_height"), 0.0, "{variant:?}");
            assert_eq!(get(&out, "dof_pos_limits"), 0.0, "{variant:?}");
            // 10 cm low, a joint 0.1 rad past its soft limit, a knee on the ground.
            s.base_height = 0.8;
            s.dof_pos[0] = 1.0;
            s.body_contact[1] = true;
            r.evaluate(&s, &mut out);
            assert!((get(&out, "base_height") + 0.1).abs() < 1e-5, "{variant:?}");
            assert!(
                (get(&out, "dof_pos_limits") + 1.0).abs() < 1e-4,
                "{variant:?}"
            );
            assert_eq!(get(&out, "collision"), -1.0, "{variant:?}");
        }
    }

    #[test]
    fn pointfoot_reference_rewards_a_good_standing_state() {
        use anybipe_state::RewardFn;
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
        // A hip abduction inside 90 % of its range costs nothing; held 0.05 rad past its stop
        // (-0.4 of [-0.4, 0.8]) it costs 50 per rad past the soft limit at -0.34.
        s.dof_pos_limits_lower = vec![-0.4; 6];
        s.dof_pos_limits_upper = vec![0.8; 6];
        s.dof_pos = vec![0.2; 6];
        r.evaluate(&s, &mut out);
        assert_eq!(get(&out, "dof_pos_limits"), 0.0);
        s.dof_pos[0] = -0.45;
        r.evaluate(&s, &mut out);
        let want = -50.0 * (-0.34 - -0.45f32);
        assert!(
            (get(&out, "dof_pos_limits") - want).abs() < 1e-4,
            "{} against {want}",
            get(&out, "dof_pos_limits")
        );
    }

    /// Every term of `robot`'s reference reward evaluated on `s`, by name.
    fn evaluate(robot: &str, s: &anybipe_state::State) -> std::collections::HashMap<String, f32> {
        use anybipe_state::RewardFn;
        let r = for_robot(robot).expect("shipped");
        let mut out = vec![0.0; r.term_names().len()];
        r.evaluate(s, &mut out);
        r.term_names().into_iter().zip(out).collect()
    }

    /// A humanoid standing still at its nominal height on its default pose, the left foot in
    /// stance and the right one swinging at the target height, in step with the gait clock.
    fn humanoid_in_step(num_dof: usize, default_pose: &[f32]) -> anybipe_state::State {
        let mut s = anybipe_state::State::sized(num_dof, 2, 8);
        s.base_height = 1.0;
        s.base_height_target = 1.0;
        s.dof_pos = default_pose.to_vec();
        s.default_dof_pos = default_pose.to_vec();
        s.dof_pos_limits_lower = vec![-3.0; num_dof];
        s.dof_pos_limits_upper = vec![3.0; num_dof];
        s.gait_period = 0.8;
        s.gait_phase = 0.2; // left leg at 0.2 (stance), right leg at 0.7 (swing)
        s.feet_contact = vec![true, false];
        s.feet_height = vec![0.07, 0.08];
        s
    }

    #[test]
    fn h1_reference_rewards_a_good_step_and_penalises_sliding() {
        let pose = [0.0, 0.0, -0.1, 0.3, -0.2, 0.0, 0.0, -0.1, 0.3, -0.2];
        let mut s = humanoid_in_step(10, &pose);
        let v = evaluate("h1", &s);
        assert_eq!(v["tracking_lin_vel"], 1.0);
        assert_eq!(v["tracking_ang_vel"], 0.5);
        assert_eq!(v["alive"], 0.15);
        assert_eq!(v["base_height"], 0.0);
        assert_eq!(v["hip_pos"], 0.0);
        assert_eq!(v["dof_pos_limits"], 0.0);
        assert_eq!(v["feet_swing_height"], 0.0);
        assert_eq!(v["contact_no_vel"], 0.0);
        assert!((v["contact"] - 0.36).abs() < 1e-6, "{}", v["contact"]);
        // The stance foot slides at 0.5 m/s; the hips roll (index 1) and yaw (index 5) by 0.1 rad.
        s.feet_vel[0] = [0.5, 0.0, 0.0];
        s.dof_pos[1] = 0.1;
        s.dof_pos[5] = -0.1;
        let v = evaluate("h1", &s);
        assert!(
            (v["contact_no_vel"] + 0.05).abs() < 1e-6,
            "{}",
            v["contact_no_vel"]
        );
        assert!((v["hip_pos"] + 0.02).abs() < 1e-6, "{}", v["hip_pos"]);
        // Half a cycle later the legs have swapped roles: both feet are out of step.
        s.gait_phase = 0.7;
        assert_eq!(evaluate("h1", &s)["contact"], 0.0);
    }

    #[test]
    fn humanoid12_reference_rewards_a_good_step_and_penalises_sliding() {
        let pose = [
            -0.2, 0.0, 0.0, 0.4, -0.2, 0.0, -0.2, 0.0, 0.0, 0.4, -0.2, 0.0,
        ];
        let mut s = humanoid_in_step(12, &pose);
        let v = evaluate("humanoid12", &s);
        assert_eq!(v["tracking_lin_vel"], 1.0);
        assert_eq!(v["alive"], 0.15);
        assert_eq!(v["base_height"], 0.0);
        assert_eq!(v["hip_pos"], 0.0);
        assert_eq!(v["contact_no_vel"], 0.0);
        assert!((v["contact"] - 0.36).abs() < 1e-6, "{}", v["contact"]);
        // The stance foot slides; hip roll (7) and yaw (2) are penalised, the ankle roll (5) is not.
        s.feet_vel[0] = [0.0, 0.3, 0.4];
        s.dof_pos[2] = 0.1;
        s.dof_pos[7] = 0.1;
        s.dof_pos[5] = 0.2;
        let v = evaluate("humanoid12", &s);
        assert!(
            (v["contact_no_vel"] + 0.05).abs() < 1e-6,
            "{}",
            v["contact_no_vel"]
        );
        assert!((v["hip_pos"] + 0.02).abs() < 1e-6, "{}", v["hip_pos"]);
        // A foot swinging 3 cm low and a knee bumping the ground.
        s.feet_height[1] = 0.05;
        s.body_contact[3] = true;
        let v = evaluate("humanoid12", &s);
        assert!(
            (v["feet_swing_height"] + 0.018).abs() < 1e-6,
            "{}",
            v["feet_swing_height"]
        );
        assert_eq!(v["collision"], -1.0);
    }

    #[test]
    fn single_stance_pays_one_foot_down_while_moving_not_a_hop_or_a_stand() {
        let pose = [
            -0.2, 0.0, 0.0, 0.4, -0.2, 0.0, -0.2, 0.0, 0.0, 0.4, -0.2, 0.0,
        ];
        let mut s = humanoid_in_step(12, &pose);
        let generic_single = |s: &anybipe_state::State| {
            use anybipe_state::RewardFn;
            let (r, ..) = generic(Generic::Flat);
            let mut out = vec![0.0; r.term_names().len()];
            r.evaluate(s, &mut out);
            let i = r
                .term_names()
                .iter()
                .position(|n| n == "single_stance")
                .unwrap();
            out[i]
        };
        // Commanded to walk, one foot down: paid, by both rewards.
        s.commands = [0.8, 0.0, 0.0, 0.0];
        assert_eq!(evaluate("humanoid12", &s)["single_stance"], 0.5);
        assert_eq!(generic_single(&s), 0.5);
        // Both feet down (a hop's landing, a shuffle) or neither (its flight): nothing.
        for contacts in [[true, true], [false, false]] {
            s.feet_contact = contacts.to_vec();
            assert_eq!(evaluate("humanoid12", &s)["single_stance"], 0.0);
            assert_eq!(generic_single(&s), 0.0);
        }
        // Commanded to stand, one foot down: nothing (standing on two feet is not penalised).
        s.feet_contact = vec![true, false];
        s.commands = [0.0; 4];
        assert_eq!(evaluate("humanoid12", &s)["single_stance"], 0.0);
        assert_eq!(generic_single(&s), 0.0);
    }
}
