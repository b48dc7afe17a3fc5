//! Where the velocity command comes from: a schedule (a dry run, a test), the keyboard, or a
//! gamepad (Linux's joystick device). A live source runs in its own thread and writes into a
//! shared slot the control loop reads without waiting; a source that is lost (the keyboard's
//! input closed, the gamepad unplugged or unreadable) is a fault, and so is its stop key.
use crate::config::GamepadConfig;
use crate::supervisor::{Fault, Press};
use anybipe_eval::config::Segment;
use std::io::Read;
use std::sync::{Arc, Mutex};

/// The command source of a deployment.
#[derive(Debug, Clone)]
pub enum Commands {
    /// Segments over the policy's time (it never goes silent).
    Schedule(Vec<Segment>),
    /// Whatever an operator's device says now.
    Live(LiveCommands),
}

impl Commands {
    /// The command at `tp` (s of the policy's time), or the fault that ends the deployment.
    pub fn poll(&self, tp: f64) -> Result<[f64; 3], Fault> {
        match self {
            Commands::Schedule(s) => Ok(anybipe_eval::twin::command_at(s, tp)),
            Commands::Live(l) => l.poll(),
        }
    }
}

/// The shared slot of a live source.
#[derive(Debug, Default)]
struct Slot {
    command: [f64; 3],
    /// Why the source is gone, once it is.
    lost: Option<String>,
    /// The operator's stop (a key or a button), once pressed.
    stop: Option<String>,
    /// The operator's presses not taken yet, with the key or button that made each.
    presses: Vec<(Press, String)>,
}

/// A live command source's handle (cheap to clone; the reader thread holds the other end).
#[derive(Debug, Clone)]
pub struct LiveCommands {
    name: &'static str,
    slot: Arc<Mutex<Slot>>,
}

impl LiveCommands {
    fn new(name: &'static str) -> Self {
        Self {
            name,
            slot: Arc::new(Mutex::new(Slot::default())),
        }
    }

    /// The newest command, or the fault: the operator's stop, or the source lost.
    pub fn poll(&self) -> Result<[f64; 3], Fault> {
        let s = self.slot.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(how) = &s.stop {
            return Err(Fault::OperatorStop { how: how.clone() });
        }
        if let Some(cause) = &s.lost {
            return Err(Fault::CommandLost {
                source: self.name.into(),
                cause: cause.clone(),
            });
        }
        Ok(s.command)
    }

    /// The operator's presses since the last call, in order.
    pub fn take_presses(&self) -> Vec<(Press, String)> {
        std::mem::take(&mut self.slot.lock().unwrap_or_else(|e| e.into_inner()).presses)
    }

    fn update(&self, f: impl FnOnce(&mut Slot)) {
        f(&mut self.slot.lock().unwrap_or_else(|e| e.into_inner()));
    }
}

/// The task's command ranges (`[commands]`: lin_vel_x, lin_vel_y, ang_vel_yaw), the bounds of
/// every live command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ranges(pub [[f64; 2]; 3]);

impl Ranges {
    /// Of a task.
    pub fn of(task: &anybipe_sim::TaskConfig) -> Self {
        let c = &task.commands;
        Self([c.lin_vel_x, c.lin_vel_y, c.ang_vel_yaw])
    }

    fn clamp(&self, c: [f64; 3]) -> [f64; 3] {
        std::array::from_fn(|i| c[i].clamp(self.0[i][0], self.0[i][1]))
    }
}

/// The keyboard's keys (also printed by `anybipe deploy --commands keyboard`).
pub const KEYBOARD_HELP: &str = "keys: r start (damping -> the default pose), g go (the policy), w/s forward/back, a/d left/right, q/e turn left/right (each press one step), 0 or x stand still, space stop (damping)";

/// Reads key presses from `input` (a terminal in raw mode, or any byte stream): each press
/// moves one component of the command by `step`, inside `ranges`. Space stops the robot; the end
/// of the input (the terminal closed, the pipe's writer gone) is a lost source.
pub fn keyboard(input: impl Read + Send + 'static, ranges: Ranges, step: f64) -> LiveCommands {
    let live = LiveCommands::new("keyboard");
    let out = live.clone();
    std::thread::spawn(move || {
        let mut input = input;
        let mut buf = [0u8; 64];
        loop {
            let n = match input.read(&mut buf) {
                Ok(0) => {
                    out.update(|s| s.lost = Some("the keyboard's input closed".into()));
                    return;
                }
                Ok(n) => n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => {
                    out.update(|s| s.lost = Some(format!("reading the keyboard: {e}")));
                    return;
                }
            };
            for &b in &buf[..n] {
                out.update(|s| apply_key(s, b, ranges, step));
            }
        }
    });
    live
}

fn apply_key(s: &mut Slot, key: u8, ranges: Ranges, step: f64) {
    let (axis, sign) = match key {
        b'w' | b'W' => (0, 1.0),
        b's' | b'S' => (0, -1.0),
        b'a' | b'A' => (1, 1.0),
        b'd' | b'D' => (1, -1.0),
        b'q' | b'Q' => (2, 1.0),
        b'e' | b'E' => (2, -1.0),
        b'0' | b'x' | b'X' => {
            s.command = [0.0; 3];
            return;
        }
        b' ' => {
            s.stop.get_or_insert_with(|| "the space key".into());
            return;
        }
        b'r' | b'R' => {
            s.presses.push((Press::Start, "the r key".into()));
            return;
        }
        b'g' | b'G' => {
            s.presses.push((Press::Go, "the g key".into()));
            return;
        }
        _ => return,
    };
    let mut c = s.command;
    c[axis] += sign * step;
    // A step that lands within rounding of zero is zero (ten presses up and ten down stand still).
    if c[axis].abs() < 1e-9 {
        c[axis] = 0.0;
    }
    s.command = ranges.clamp(c);
}

/// The terminal of stdin in key-at-a-time mode (no line buffering, no echo) while it lives;
/// Ctrl-C still raises SIGINT (an operator stop). `None` when stdin is not a terminal (a pipe:
/// bytes arrive as written).
pub struct RawTerminal {
    saved: libc::termios,
}

impl RawTerminal {
    /// Switches stdin's terminal to key-at-a-time mode, if stdin is one.
    pub fn enter() -> Option<Self> {
        // SAFETY: isatty/tcgetattr/tcsetattr on fd 0 with a zeroed, then filled, termios.
        unsafe {
            if libc::isatty(0) != 1 {
                return None;
            }
            let mut t: libc::termios = std::mem::zeroed();
            if libc::tcgetattr(0, &mut t) != 0 {
                return None;
            }
            let saved = t;
            t.c_lflag &= !(libc::ICANON | libc::ECHO);
            t.c_cc[libc::VMIN] = 1;
            t.c_cc[libc::VTIME] = 0;
            (libc::tcsetattr(0, libc::TCSANOW, &t) == 0).then_some(Self { saved })
        }
    }
}

impl Drop for RawTerminal {
    fn drop(&mut self) {
        // SAFETY: restores the settings read in `enter`.
        unsafe {
            libc::tcsetattr(0, libc::TCSANOW, &self.saved);
        }
    }
}

/// One record of Linux's joystick interface (`struct js_event`, linux/joystick.h): 8 bytes,
/// native endian.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct JsEvent {
    /// Milliseconds, the driver's clock.
    pub time_ms: u32,
    pub value: i16,
    /// 1 button, 2 axis; 0x80 marks the synthetic events of the device's opening state.
    pub kind: u8,
    pub number: u8,
}

impl JsEvent {
    pub const SIZE: usize = 8;
    pub const BUTTON: u8 = 0x01;
    pub const AXIS: u8 = 0x02;
    pub const INIT: u8 = 0x80;

    /// Decodes one record.
    pub fn parse(b: [u8; 8]) -> Self {
        Self {
            time_ms: u32::from_ne_bytes([b[0], b[1], b[2], b[3]]),
            value: i16::from_ne_bytes([b[4], b[5]]),
            kind: b[6],
            number: b[7],
        }
    }

    /// Encodes one record (what the kernel writes; tests and stand-ins write it too).
    pub fn to_bytes(self) -> [u8; 8] {
        let mut b = [0u8; 8];
        b[..4].copy_from_slice(&self.time_ms.to_ne_bytes());
        b[4..6].copy_from_slice(&self.value.to_ne_bytes());
        b[6] = self.kind;
        b[7] = self.number;
        b
    }
}

/// Reads joystick events from `input` (the device `/dev/input/jsN`, or any stream of
/// `js_event` records): the configured sticks give the command, scaled to `ranges` (full stick:
/// the range's end), with a dead zone; a stop button stops the robot; the device's end (unplugged:
/// ENODEV; a closed stream) is a lost source.
pub fn gamepad(
    input: impl Read + Send + 'static,
    ranges: Ranges,
    cfg: GamepadConfig,
) -> LiveCommands {
    let live = LiveCommands::new("gamepad");
    let out = live.clone();
    std::thread::spawn(move || {
        let mut input = input;
        let mut axes = [0.0f64; 3];
        loop {
            let mut b = [0u8; JsEvent::SIZE];
            if let Err(e) = input.read_exact(&mut b) {
                let cause = if e.kind() == std::io::ErrorKind::UnexpectedEof {
                    "the gamepad's device closed".to_string()
                } else {
                    format!("reading the gamepad: {e}")
                };
                out.update(|s| s.lost = Some(cause));
                return;
            }
            let ev = JsEvent::parse(b);
            let kind = ev.kind & !JsEvent::INIT;
            if kind == JsEvent::BUTTON && ev.value != 0 && cfg.stop_buttons.contains(&ev.number) {
                let how = format!("gamepad button {}", ev.number);
                out.update(|s| {
                    s.stop.get_or_insert(how);
                });
            } else if kind == JsEvent::BUTTON
                && ev.value != 0
                && ev.kind & JsEvent::INIT == 0
                && (ev.number == cfg.start_button || ev.number == cfg.go_button)
            {
                // A press, never the driver's initial state report of a held button.
                let p = if ev.number == cfg.start_button {
                    Press::Start
                } else {
                    Press::Go
                };
                let how = format!("gamepad button {}", ev.number);
                out.update(|s| s.presses.push((p, how)));
            } else if kind == JsEvent::AXIS {
                let slots = [cfg.axis_vx, cfg.axis_vy, cfg.axis_yaw];
                if let Some(i) = slots.iter().position(|a| *a == ev.number) {
                    axes[i] = stick(ev.value, cfg.deadzone);
                    let c = std::array::from_fn(|k| {
                        // Pushing a stick up or left gives a negative value: forward, left and
                        // a left turn are positive commands.
                        let a = -axes[k];
                        if a >= 0.0 {
                            a * ranges.0[k][1].max(0.0)
                        } else {
                            -a * ranges.0[k][0].min(0.0)
                        }
                    });
                    out.update(|s| s.command = c);
                }
            }
        }
    });
    live
}

/// A stick's value in [-1, 1] with the dead zone taken out (and the rest rescaled to reach 1).
fn stick(v: i16, deadzone: f64) -> f64 {
    let x = (f64::from(v) / 32767.0).clamp(-1.0, 1.0);
    if x.abs() <= deadzone {
        0.0
    } else {
        x.signum() * (x.abs() - deadzone) / (1.0 - deadzone)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;
    use std::time::{Duration, Instant};

    fn ranges() -> Ranges {
        Ranges([[-0.5, 1.0], [-0.3, 0.3], [-1.0, 1.0]])
    }

    /// Polls until `f` holds (the reader thread runs on its own); panics after 5 s.
    fn until(
        live: &LiveCommands,
        f: impl Fn(&Result<[f64; 3], Fault>) -> bool,
    ) -> Result<[f64; 3], Fault> {
        let t0 = Instant::now();
        loop {
            let r = live.poll();
            if f(&r) {
                return r;
            }
            assert!(t0.elapsed() < Duration::from_secs(5), "still {r:?}");
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    #[test]
    fn keys_step_the_command_inside_the_ranges_and_the_end_of_input_is_a_lost_source() {
        let (r, mut w) = std::io::pipe().unwrap();
        let live = keyboard(r, ranges(), 0.1);
        assert_eq!(live.poll(), Ok([0.0; 3]));
        w.write_all(b"wwwaq").unwrap();
        let c = until(&live, |c| c.as_ref().is_ok_and(|c| c[2] > 0.0)).unwrap();
        assert!(
            (c[0] - 0.3).abs() < 1e-9 && (c[1] - 0.1).abs() < 1e-9,
            "{c:?}"
        );
        // Past the range: clamped; back down: zero exactly.
        w.write_all(b"aaaaaaddddddd?").unwrap();
        let c = until(&live, |c| c.as_ref().is_ok_and(|c| c[1] < 0.0)).unwrap();
        assert!(
            (c[1] + 0.3).abs() < 1e-9,
            "clamped at the range's end: {c:?}"
        );
        w.write_all(b"x").unwrap();
        until(&live, |c| c.as_ref().is_ok_and(|c| *c == [0.0; 3])).unwrap();
        drop(w);
        let lost = until(&live, Result::is_err).unwrap_err();
        assert!(
            matches!(&lost, Fault::CommandLost { source, .. } if source == "keyboard"),
            "{lost}"
        );
        assert!(lost.to_string().contains("input closed"), "{lost}");
    }

    #[test]
    fn the_space_key_is_an_operator_stop() {
        let (r, mut w) = std::io::pipe().unwrap();
        let live = keyboard(r, ranges(), 0.1);
        w.write_all(b"w ").unwrap();
        let f = until(&live, Result::is_err).unwrap_err();
        assert_eq!(
            f,
            Fault::OperatorStop {
                how: "the space key".into()
            }
        );
    }

    fn ev(kind: u8, number: u8, value: i16) -> [u8; 8] {
        JsEvent {
            time_ms: 7,
            value,
            kind,
            number,
        }
        .to_bytes()
    }

    #[test]
    fn sticks_scale_to_the_ranges_with_a_dead_zone_and_a_button_stops() {
        let (r, mut w) = std::io::pipe().unwrap();
        let live = gamepad(r, ranges(), GamepadConfig::default());
        // The device's opening state (INIT-marked), a small nudge inside the dead zone, then
        // the left stick fully up and the right stick half left.
        w.write_all(&ev(JsEvent::AXIS | JsEvent::INIT, 1, 0))
            .unwrap();
        w.write_all(&ev(JsEvent::AXIS, 0, -2000)).unwrap();
        w.write_all(&ev(JsEvent::AXIS, 1, -32767)).unwrap();
        w.write_all(&ev(JsEvent::AXIS, 3, -16384)).unwrap();
        let c = until(&live, |c| c.as_ref().is_ok_and(|c| c[2] > 0.0)).unwrap();
        assert!((c[0] - 1.0).abs() < 1e-9, "{c:?}");
        assert_eq!(c[1], 0.0, "inside the dead zone");
        assert!((c[2] - (0.5 - 0.1) / 0.9).abs() < 1e-3, "{c:?}");
        // Stick fully down: the range's lower end.
        w.write_all(&ev(JsEvent::AXIS, 1, 32767)).unwrap();
        until(&live, |c| {
            c.as_ref().is_ok_and(|c| (c[0] + 0.5).abs() < 1e-9)
        })
        .unwrap();
        // A button that is not a stop does nothing; a stop button stops.
        w.write_all(&ev(JsEvent::BUTTON, 0, 1)).unwrap();
        w.write_all(&ev(JsEvent::BUTTON, 1, 1)).unwrap();
        let f = until(&live, Result::is_err).unwrap_err();
        assert_eq!(
            f,
            Fault::OperatorStop {
                how: "gamepad button 1".into()
            }
        );
    }

    #[test]
    fn an_unplugged_gamepad_is_a_lost_source() {
        let (r, mut w) = std::io::pipe().unwrap();
        let live = gamepad(r, ranges(), GamepadConfig::default());
        w.write_all(&ev(JsEvent::AXIS, 1, -32767)).unwrap();
        // Half a record, then the end.
        w.write_all(&[1, 2, 3]).unwrap();
        drop(w);
        let f = until(&live, Result::is_err).unwrap_err();
        assert!(
            matches!(&f, Fault::CommandLost { source, .. } if source == "gamepad"),
            "{f}"
        );
    }

    #[test]
    fn js_events_round_trip() {
        for (k, n, v) in [(1u8, 0u8, 1i16), (2, 5, -32767), (0x82, 255, 32767)] {
            let e = JsEvent {
                time_ms: 123_456,
                value: v,
                kind: k,
                number: n,
            };
            assert_eq!(JsEvent::parse(e.to_bytes()), e);
        }
    }
}
