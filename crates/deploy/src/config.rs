//! `[deploy]` of the task file: the safety supervisor's thresholds. Every default is the safe
//! side; a key the runtime does not know is an error naming it.
use crate::error::DeployError;
use serde::Deserialize;
use std::path::Path;

/// The supervisor's settings.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DeployConfig {
    /// State older than this (s) is stale: damping (the watchdog). A few control periods.
    pub watchdog_s: f64,
    /// How long to wait for the first state before giving up (s); nothing is sent meanwhile.
    pub wait_s: f64,
    /// Damping before the ramp starts (s).
    pub damping_s: f64,
    /// Derivative gain of damping mode, as a share of each joint's kd (kp is 0).
    pub damping_kd_scale: f64,
    /// Duration of the ramp from the measured pose to the default pose (s).
    pub ramp_s: f64,
    /// The most a joint target may move in one control step during the ramp (rad).
    pub ramp_max_step: f64,
    /// Soft joint limits: this share of each joint's range (the robot file's), about its middle.
    /// A measured joint past them is a fault.
    pub soft_limit: f64,
    /// Joint targets are clamped inside this share of each joint's range.
    pub target_limit: f64,
    /// Tilt (rad) past which the robot counts as falling (0: the task's `max_tilt`).
    pub max_tilt: f64,
    /// `--commands keyboard`: how much one key press changes the command (m/s, rad/s).
    pub keyboard_step: f64,
    /// `--commands gamepad`: the device and its sticks.
    pub gamepad: GamepadConfig,
}

/// `[deploy.gamepad]`: which sticks give the command (Linux joystick numbering; the defaults are
/// an XInput pad's: left stick forward and sideways, right stick turning).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GamepadConfig {
    /// The joystick device.
    pub device: std::path::PathBuf,
    /// Axis numbers of the forward, lateral and yaw-rate commands.
    pub axis_vx: u8,
    pub axis_vy: u8,
    pub axis_yaw: u8,
    /// Share of a stick's travel about its centre that counts as zero.
    pub deadzone: f64,
    /// Buttons that stop the robot (damping).
    pub stop_buttons: Vec<u8>,
    /// The operator's "start" (damping -> the ramp to the default pose) and "go" (the held
    /// default pose -> the policy) of a confirmed sequence.
    pub start_button: u8,
    pub go_button: u8,
}

impl Default for GamepadConfig {
    fn default() -> Self {
        Self {
            device: "/dev/input/js0".into(),
            axis_vx: 1,
            axis_vy: 0,
            axis_yaw: 3,
            deadzone: 0.1,
            // B of an XInput pad (Unitree's own remote damps on B too).
            stop_buttons: vec![1],
            // Start and A of an XInput pad, as unitree_rl_gym's deploy_real confirms.
            start_button: 7,
            go_button: 0,
        }
    }
}

impl Default for DeployConfig {
    fn default() -> Self {
        Self {
            watchdog_s: 0.1,
            wait_s: 10.0,
            damping_s: 0.5,
            damping_kd_scale: 1.0,
            ramp_s: 3.0,
            ramp_max_step: 0.01,
            soft_limit: 1.0,
            target_limit: 0.95,
            max_tilt: 0.0,
            keyboard_step: 0.1,
            gamepad: GamepadConfig::default(),
        }
    }
}

impl DeployConfig {
    /// Reads and checks `[deploy]` of the task file at `path` (absent: the defaults).
    pub fn from_task(path: &Path, table: Option<&toml::Table>) -> Result<Self, DeployError> {
        let bad = |message: String| DeployError::Config {
            path: path.to_path_buf(),
            message,
        };
        let cfg: Self = anybipe_sim::config::parse_section(table).map_err(bad)?;
        let positive = [
            ("watchdog_s", cfg.watchdog_s),
            ("wait_s", cfg.wait_s),
            ("ramp_s", cfg.ramp_s),
            ("ramp_max_step", cfg.ramp_max_step),
            ("keyboard_step", cfg.keyboard_step),
        ];
        if let Some((k, v)) = positive.iter().find(|(_, v)| !(*v > 0.0 && v.is_finite())) {
            return Err(bad(format!("`{k}` must be positive, got {v}")));
        }
        for (k, v) in [
            ("soft_limit", cfg.soft_limit),
            ("target_limit", cfg.target_limit),
        ] {
            if !(v > 0.0 && v <= 1.0) {
                return Err(bad(format!("`{k}` must be in (0, 1], got {v}")));
            }
        }
        if !(cfg.damping_s >= 0.0 && cfg.damping_kd_scale >= 0.0 && cfg.max_tilt >= 0.0) {
            return Err(bad(
                "`damping_s`, `damping_kd_scale` and `max_tilt` must not be negative".into(),
            ));
        }
        if !(cfg.gamepad.deadzone >= 0.0 && cfg.gamepad.deadzone < 1.0) {
            return Err(bad(format!(
                "`gamepad.deadzone` must be in [0, 1), got {}",
                cfg.gamepad.deadzone
            )));
        }
        let g = &cfg.gamepad;
        if g.stop_buttons.contains(&g.start_button)
            || g.stop_buttons.contains(&g.go_button)
            || g.start_button == g.go_button
        {
            return Err(bad(format!(
                "`gamepad.start_button` ({}), `go_button` ({}) and `stop_buttons` ({:?}) must be different buttons",
                g.start_button, g.go_button, g.stop_buttons
            )));
        }
        if cfg.gamepad.stop_buttons.is_empty() {
            return Err(bad(
                "`gamepad.stop_buttons` is empty: a gamepad needs a button that stops the robot"
                    .into(),
            ));
        }
        Ok(cfg)
    }
}
