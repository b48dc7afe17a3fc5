//! The two files `init` writes, as TOML text with comments that say what was guessed, and the
//! compact table it prints. Written by hand (not serialised) so the comments stay beside the keys.
use super::settle::Settled;
use super::tree::Guess;
use anybipe_sim::config::FootShape;
use std::fmt::Write;
use std::path::Path;

/// Proportional gain per newton-metre of torque limit: the full limit at 1.3 rad of error.
const KP_PER_TORQUE: f64 = 0.75;
/// kd = kp / this.
const KP_OVER_KD: f64 = 20.0;

fn list_str(items: &[String]) -> String {
    let quoted: Vec<String> = items.iter().map(|s| format!("\"{s}\"")).collect();
    format!("[{}]", quoted.join(", "))
}

fn list_num(items: impl Iterator<Item = f64>) -> String {
    let v: Vec<String> = items.map(|x| format!("{}", round(x, 4))).collect();
    format!("[{}]", v.join(", "))
}

fn round(x: f64, digits: i32) -> f64 {
    let f = 10f64.powi(digits);
    (x * f).round() / f
}

/// The proposed gains of joint `torque_limit`.
pub fn gains(torque_limit: f64) -> (f64, f64) {
    let kp = round(KP_PER_TORQUE * torque_limit, 1);
    (kp, round(kp / KP_OVER_KD, 2))
}

/// `robot.toml` for `guess`, naming the model by `model` (relative to the robot file).
pub fn robot_toml(name: &str, model: &Path, g: &Guess, height: f64) -> String {
    let names: Vec<String> = g.joints.iter().map(|j| j.name.clone()).collect();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Written by `anybipe init` from {}: check every guess.",
        model.display()
    );
    let _ = writeln!(s, "name = \"{name}\"");
    let _ = writeln!(
        s,
        "description = \"A biped of {:.1} kg with {} actuated leg joints and {} feet, onboarded from its vendor's model.\"",
        g.total_mass,
        g.joints.len(),
        g.foot_shape.key()
    );
    let _ = writeln!(s, "model = \"{}\"", model.display());
    let _ = writeln!(s, "base_body = \"{}\"", g.base_body);
    let _ = writeln!(
        s,
        "# Measured: base height after settling under PD at the default pose."
    );
    let _ = writeln!(s, "nominal_base_height = {}", round(height, 3));
    let _ = writeln!(s, "joints = {}", list_str(&names));
    let _ = writeln!(s, "# From {}.", g.pose_source);
    let _ = writeln!(
        s,
        "default_pose = {}",
        list_num(g.joints.iter().map(|j| j.default))
    );
    let _ = writeln!(
        s,
        "# Starting points: kp = {KP_PER_TORQUE} x torque limit, kd = kp / {KP_OVER_KD}."
    );
    let _ = writeln!(
        s,
        "kp = {}",
        list_num(g.joints.iter().map(|j| gains(j.torque_limit).0))
    );
    let _ = writeln!(
        s,
        "kd = {}",
        list_num(g.joints.iter().map(|j| gains(j.torque_limit).1))
    );
    let sources: Vec<&str> = g.joints.iter().map(|j| j.torque_source.label()).collect();
    let mut uniq = sources.clone();
    uniq.dedup();
    let _ = writeln!(s, "# From the model: {}.", uniq.join(", "));
    let _ = writeln!(
        s,
        "torque_limits = {}",
        list_num(g.joints.iter().map(|j| j.torque_limit))
    );
    let _ = writeln!(s, "# Placeholder: the model has no velocity limits.");
    let _ = writeln!(
        s,
        "velocity_limits = {}",
        list_num(g.joints.iter().map(|j| j.velocity_limit))
    );
    let _ = writeln!(s, "action_scale = 0.25");
    let _ = writeln!(s, "feet = {}", list_str(&g.feet));
    let _ = writeln!(s, "foot_shape = \"{}\"", g.foot_shape.key());
    let _ = writeln!(s, "terminate_contacts = {}", list_str(&g.upper_bodies));
    let _ = writeln!(s, "penalize_contacts = {}", list_str(&g.leg_bodies));
    let _ = writeln!(
        s,
        "# Actuated joints off the legs, held at qpos0 for a legs-only task."
    );
    let _ = writeln!(s, "locked_joints = {}", list_str(&g.locked));
    if !g.passive.is_empty() {
        let _ = writeln!(
            s,
            "# Left to MuJoCo (no actuator): {}",
            g.passive.join(", ")
        );
        if let Some(k) = &g.pose_keyframe {
            let _ = writeln!(s, "# They start every episode where the keyframe has them.");
            let _ = writeln!(s, "passive_keyframe = \"{k}\"");
        }
    }
    if !g.loops.is_empty() {
        let _ = writeln!(
            s,
            "# Closed loops kept from the model: {}",
            g.loops.join(", ")
        );
    }
    s
}

/// The starter task `<name>_flat.toml`: flat ground, legged_gym's defaults, the model's own step;
/// a flat-footed robot (a humanoid) gets the humanoid recipe of the shipped `tasks/h1_flat.toml`
/// (`docs/results/humanoids.md`): clipped rewards, forward-biased commands, a gait clock and no
/// base velocity in the policy's observation, milder pushes, small networks, a fixed learning
/// rate and mirror augmentation.
pub fn task_toml(name: &str, g: &Guess) -> String {
    let humanoid = g.foot_shape == FootShape::Flat;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Starter task written by `anybipe init`: flat ground, legged_gym defaults{}.",
        if humanoid {
            ", the humanoid recipe of tasks/h1_flat.toml (docs/results/humanoids.md)"
        } else {
            ""
        }
    );
    let _ = writeln!(s, "name = \"{name}_flat\"");
    let _ = writeln!(
        s,
        "description = \"Walk on flat ground following commanded velocities, without falling.\""
    );
    let _ = writeln!(s, "robot = \"robot.toml\"");
    let _ = writeln!(s);
    let _ = writeln!(s, "[env]");
    let _ = writeln!(s, "num_envs = 128");
    match g.sim_dt {
        Some(dt) => {
            let _ = writeln!(
                s,
                "# The model steps at {} s; training steps at {dt} s, where the robot settles as it does at its own step (init's notes). Decimation gives a 50 Hz policy.",
                g.timestep
            );
            let _ = writeln!(s, "sim_dt = {dt:?}");
        }
        None => {
            let _ = writeln!(
                s,
                "# sim_dt is left to the model's own timestep ({} s); decimation gives a 50 Hz policy.",
                g.timestep
            );
        }
    }
    if humanoid {
        let _ = writeln!(
            s,
            "# A falling humanoid's penalties outweigh its rewards: clipped at zero, ending early never pays."
        );
        let _ = writeln!(s, "only_positive_rewards = true");
    }
    let _ = writeln!(s);
    let _ = writeln!(s, "[commands]");
    if humanoid {
        let _ = writeln!(s, "heading_command = false");
        let _ = writeln!(s, "lin_vel_x = [0.0, 1.0]");
        let _ = writeln!(s, "lin_vel_y = [-0.3, 0.3]");
        let _ = writeln!(s, "ang_vel_yaw = [-1.0, 1.0]");
        let _ = writeln!(s, "standing_share = 0.1");
        let _ = writeln!(s);
        let _ = writeln!(s, "[observations]");
        let _ = writeln!(s, "base_lin_vel = false");
        let _ = writeln!(s, "gait_clock = true");
        let _ = writeln!(s, "gait_period = 0.8");
        let _ = writeln!(s, "height_samples = false");
    } else {
        let _ = writeln!(s, "lin_vel_x = [-1.0, 1.0]");
        let _ = writeln!(s, "lin_vel_y = [-0.5, 0.5]");
        let _ = writeln!(s, "ang_vel_yaw = [-1.0, 1.0]");
    }
    let _ = writeln!(s);
    let _ = writeln!(s, "[terminations]");
    let _ = writeln!(s, "max_tilt = 1.0");
    if humanoid {
        let _ = writeln!(s, "min_base_height = {:.2}", 0.5 * g.geometric_height);
        let _ = writeln!(s);
        let _ = writeln!(s, "[domain_rand]");
        let _ = writeln!(
            s,
            "push = {{ enabled = true, interval_s = 8.0, max_vel_xy = 1.0 }}"
        );
    }
    let _ = writeln!(s);
    let _ = writeln!(s, "[terrain]");
    let _ = writeln!(s, "kind = \"flat\"");
    if humanoid {
        s.push_str(humanoid_train());
    }
    s
}

/// The shipped humanoid task, whose `[train]` section (its last) is the recipe's: one copy.
const H1_TASK: &str = include_str!("../../../tasks/h1_flat.toml");

/// The `[train]` section of the humanoid recipe, as `tasks/h1_flat.toml` has it.
fn humanoid_train() -> &'static str {
    H1_TASK.find("\n[train]\n").map_or("", |i| &H1_TASK[i..])
}

/// The compact table `init` prints: every guess and where it came from.
pub fn summary(g: &Guess, settled: &Settled) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "base      {} ({}), {:.2} kg, model timestep {} s",
        g.base_body,
        if g.base_has_free_joint {
            "free joint"
        } else {
            "root link, free joint added"
        },
        g.total_mass,
        g.timestep
    );
    let _ = writeln!(s, "pose      {}", g.pose_source);
    let _ = writeln!(
        s,
        "{:<28} {:>8} {:>16} {:>8} {:>7}  torque from",
        "joint", "default", "range", "torque", "kp"
    );
    for j in &g.joints {
        let range = j
            .range
            .map(|r| format!("[{:+.2}, {:+.2}]", r[0], r[1]))
            .unwrap_or_else(|| "unlimited".into());
        let _ = writeln!(
            s,
            "{:<28} {:>+8.3} {:>16} {:>8.1} {:>7.1}  {}",
            j.name,
            j.default,
            range,
            j.torque_limit,
            gains(j.torque_limit).0,
            j.torque_source.label()
        );
    }
    let _ = writeln!(
        s,
        "feet      {} ({} feet)",
        g.feet.join(", "),
        g.foot_shape.key()
    );
    let show = |v: &[String]| {
        if v.is_empty() {
            "none".to_string()
        } else {
            v.join(", ")
        }
    };
    let _ = writeln!(s, "locked    {}", show(&g.locked));
    let _ = writeln!(s, "passive   {}", show(&g.passive));
    let _ = writeln!(s, "loops     {}", show(&g.loops));
    let _ = writeln!(
        s,
        "height    {:.3} m settled under PD at {} s steps (geometric {:.3} m); released, it {}",
        settled.height,
        settled.sim_dt,
        g.geometric_height,
        if settled.stands {
            "stands under PD alone".to_string()
        } else {
            format!(
                "tips over after {:.2} s (a policy has to balance it)",
                settled.upright_s
            )
        }
    );
    s
}
