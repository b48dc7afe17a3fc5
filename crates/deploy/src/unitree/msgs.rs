//! Unitree SDK2's low-level messages, field for field as its IDL declares them (`unitree_go`:
//! H1-class robots, 20 motors; `unitree_hg`: G1-class robots, 35 motor slots). Written from the
//! public IDL; the tests check our bytes and CRCs against vectors made with Unitree's own Python
//! SDK.
use super::wire::{Message, Walker, each, nested};

fn f32s<W: Walker>(w: &mut W, v: &mut [f32]) {
    each(w, v, |w, x| w.f32(x));
}
fn u32s<W: Walker>(w: &mut W, v: &mut [u32]) {
    each(w, v, |w, x| w.u32(x));
}
fn u8s<W: Walker>(w: &mut W, v: &mut [u8]) {
    each(w, v, |w, x| w.u8(x));
}
fn i16s<W: Walker>(w: &mut W, v: &mut [i16]) {
    each(w, v, |w, x| w.i16(x));
}
fn u16s<W: Walker>(w: &mut W, v: &mut [u16]) {
    each(w, v, |w, x| w.u16(x));
}

/// The DDS type names of the four top-level messages.
pub const GO_LOW_CMD: &str = "unitree_go::msg::dds_::LowCmd_";
pub const GO_LOW_STATE: &str = "unitree_go::msg::dds_::LowState_";
pub const HG_LOW_CMD: &str = "unitree_hg::msg::dds_::LowCmd_";
pub const HG_LOW_STATE: &str = "unitree_hg::msg::dds_::LowState_";

/// `unitree_go` messages.
pub mod go {
    use super::*;

    /// Motor slots of a `unitree_go` message.
    pub const MOTORS: usize = 20;

    #[derive(Debug, Clone, Default, PartialEq)]
    pub struct MotorCmd {
        pub mode: u8,
        pub q: f32,
        pub dq: f32,
        pub tau: f32,
        pub kp: f32,
        pub kd: f32,
        pub reserve: [u32; 3],
    }

    impl Message for MotorCmd {
        fn walk<W: Walker>(&mut self, w: &mut W) {
            w.u8(&mut self.mode);
            for x in [
                &mut self.q,
                &mut self.dq,
                &mut self.tau,
                &mut self.kp,
                &mut self.kd,
            ] {
                w.f32(x);
            }
            u32s(w, &mut self.reserve);
        }
    }

    #[derive(Debug, Clone, Default, PartialEq)]
    pub struct MotorState {
        pub mode: u8,
        pub q: f32,
        pub dq: f32,
        pub ddq: f32,
        pub tau_est: f32,
        pub q_raw: f32,
        pub dq_raw: f32,
        pub ddq_raw: f32,
        pub temperature: u8,
        pub lost: u32,
        pub reserve: [u32; 2],
    }

    impl Message for MotorState {
        fn walk<W: Walker>(&mut self, w: &mut W) {
            w.u8(&mut self.mode);
            for x in [
                &mut self.q,
                &mut self.dq,
                &mut self.ddq,
                &mut self.tau_est,
                &mut self.q_raw,
                &mut self.dq_raw,
                &mut self.ddq_raw,
            ] {
                w.f32(x);
            }
            w.u8(&mut self.temperature);
            w.u32(&mut self.lost);
            u32s(w, &mut self.reserve);
        }
    }

    #[derive(Debug, Clone, Default, PartialEq)]
    pub struct ImuState {
        /// w, x, y, z.
        pub quaternion: [f32; 4],
        pub gyroscope: [f32; 3],
        pub accelerometer: [f32; 3],
        pub rpy: [f32; 3],
        pub temperature: u8,
    }

    impl Message for ImuState {
        fn walk<W: Walker>(&mut self, w: &mut W) {
            f32s(w, &mut self.quaternion);
            f32s(w, &mut self.gyroscope);
            f32s(w, &mut self.accelerometer);
            f32s(w, &mut self.rpy);
            w.u8(&mut self.temperature);
        }
    }

    #[derive(Debug, Clone, Default, PartialEq)]
    pub struct BmsCmd {
        pub off: u8,
        pub reserve: [u8; 3],
    }

    impl Message for BmsCmd {
        fn walk<W: Walker>(&mut self, w: &mut W) {
            w.u8(&mut self.off);
            u8s(w, &mut self.reserve);
        }
    }

    #[derive(Debug, Clone, Default, PartialEq)]
    pub struct BmsState {
        pub version_high: u8,
        pub version_low: u8,
        pub status: u8,
        pub soc: u8,
        pub current: i32,
        pub cycle: u16,
        pub bq_ntc: [u8; 2],
        pub mcu_ntc: [u8; 2],
        pub cell_vol: [u16; 15],
    }

    impl Message for BmsState {
        fn walk<W: Walker>(&mut self, w: &mut W) {
            for x in [
                &mut self.version_high,
                &mut self.version_low,
                &mut self.status,
                &mut self.soc,
            ] {
                w.u8(x);
            }
            w.i32(&mut self.current);
            w.u16(&mut self.cycle);
            u8s(w, &mut self.bq_ntc);
            u8s(w, &mut self.mcu_ntc);
            u16s(w, &mut self.cell_vol);
        }
    }

    #[derive(Debug, Clone, PartialEq)]
    pub struct LowCmd {
        pub head: [u8; 2],
        pub level_flag: u8,
        pub frame_reserve: u8,
        pub sn: [u32; 2],
        pub version: [u32; 2],
        pub bandwidth: u16,
        pub motor_cmd: Vec<MotorCmd>,
        pub bms_cmd: BmsCmd,
        pub wireless_remote: [u8; 40],
        pub led: [u8; 12],
        pub fan: [u8; 2],
        pub gpio: u8,
        pub reserve: u32,
        pub crc: u32,
    }

    impl Default for LowCmd {
        fn default() -> Self {
            Self {
                head: [0; 2],
                level_flag: 0,
                frame_reserve: 0,
                sn: [0; 2],
                version: [0; 2],
                bandwidth: 0,
                motor_cmd: vec![MotorCmd::default(); MOTORS],
                bms_cmd: BmsCmd::default(),
                wireless_remote: [0; 40],
                led: [0; 12],
                fan: [0; 2],
                gpio: 0,
                reserve: 0,
                crc: 0,
            }
        }
    }

    impl Message for LowCmd {
        fn walk<W: Walker>(&mut self, w: &mut W) {
            u8s(w, &mut self.head);
            w.u8(&mut self.level_flag);
            w.u8(&mut self.frame_reserve);
            u32s(w, &mut self.sn);
            u32s(w, &mut self.version);
            w.u16(&mut self.bandwidth);
            each(w, &mut self.motor_cmd, |w, m| nested(w, m));
            nested(w, &mut self.bms_cmd);
            u8s(w, &mut self.wireless_remote);
            u8s(w, &mut self.led);
            u8s(w, &mut self.fan);
            w.u8(&mut self.gpio);
            w.u32(&mut self.reserve);
            w.u32(&mut self.crc);
        }
    }

    #[derive(Debug, Clone, PartialEq)]
    pub struct LowState {
        pub head: [u8; 2],
        pub level_flag: u8,
        pub frame_reserve: u8,
        pub sn: [u32; 2],
        pub version: [u32; 2],
        pub bandwidth: u16,
        pub imu_state: ImuState,
        pub motor_state: Vec<MotorState>,
        pub bms_state: BmsState,
        pub foot_force: [i16; 4],
        pub foot_force_est: [i16; 4],
        pub tick: u32,
        pub wireless_remote: [u8; 40],
        pub bit_flag: u8,
        pub adc_reel: f32,
        pub temperature_ntc1: u8,
        pub temperature_ntc2: u8,
        pub power_v: f32,
        pub power_a: f32,
        pub fan_frequency: [u16; 4],
        pub reserve: u32,
        pub crc: u32,
    }

    impl Default for LowState {
        fn default() -> Self {
            Self {
                head: [0; 2],
                level_flag: 0,
                frame_reserve: 0,
                sn: [0; 2],
                version: [0; 2],
                bandwidth: 0,
                imu_state: ImuState::default(),
                motor_state: vec![MotorState::default(); MOTORS],
                bms_state: BmsState::default(),
                foot_force: [0; 4],
                foot_force_est: [0; 4],
                tick: 0,
                wireless_remote: [0; 40],
                bit_flag: 0,
                adc_reel: 0.0,
                temperature_ntc1: 0,
                temperature_ntc2: 0,
                power_v: 0.0,
                power_a: 0.0,
                fan_frequency: [0; 4],
                reserve: 0,
                crc: 0,
            }
        }
    }

    impl Message for LowState {
        fn walk<W: Walker>(&mut self, w: &mut W) {
            u8s(w, &mut self.head);
            w.u8(&mut self.level_flag);
            w.u8(&mut self.frame_reserve);
            u32s(w, &mut self.sn);
            u32s(w, &mut self.version);
            w.u16(&mut self.bandwidth);
            nested(w, &mut self.imu_state);
            each(w, &mut self.motor_state, |w, m| nested(w, m));
            nested(w, &mut self.bms_state);
            i16s(w, &mut self.foot_force);
            i16s(w, &mut self.foot_force_est);
            w.u32(&mut self.tick);
            u8s(w, &mut self.wireless_remote);
            w.u8(&mut self.bit_flag);
            w.f32(&mut self.adc_reel);
            w.u8(&mut self.temperature_ntc1);
            w.u8(&mut self.temperature_ntc2);
            w.f32(&mut self.power_v);
            w.f32(&mut self.power_a);
            u16s(w, &mut self.fan_frequency);
            w.u32(&mut self.reserve);
            w.u32(&mut self.crc);
        }
    }
}

/// `unitree_hg` messages.
pub mod hg {
    use super::*;

    /// Motor slots of a `unitree_hg` message.
    pub const MOTORS: usize = 35;

    #[derive(Debug, Clone, Default, PartialEq)]
    pub struct MotorCmd {
        pub mode: u8,
        pub q: f32,
        pub dq: f32,
        pub tau: f32,
        pub kp: f32,
        pub kd: f32,
        pub reserve: u32,
    }

    impl Message for MotorCmd {
        fn walk<W: Walker>(&mut self, w: &mut W) {
            w.u8(&mut self.mode);
            for x in [
                &mut self.q,
                &mut self.dq,
                &mut self.tau,
                &mut self.kp,
                &mut self.kd,
            ] {
                w.f32(x);
            }
            w.u32(&mut self.reserve);
        }
    }

    #[derive(Debug, Clone, Default, PartialEq)]
    pub struct MotorState {
        pub mode: u8,
        pub q: f32,
        pub dq: f32,
        pub ddq: f32,
        pub tau_est: f32,
        pub temperature: [i16; 2],
        pub vol: f32,
        pub sensor: [u32; 2],
        pub motorstate: u32,
        pub reserve: [u32; 4],
    }

    impl Message for MotorState {
        fn walk<W: Walker>(&mut self, w: &mut W) {
            w.u8(&mut self.mode);
            for x in [&mut self.q, &mut self.dq, &mut self.ddq, &mut self.tau_est] {
                w.f32(x);
            }
            i16s(w, &mut self.temperature);
            w.f32(&mut self.vol);
            u32s(w, &mut self.sensor);
            w.u32(&mut self.motorstate);
            u32s(w, &mut self.reserve);
        }
    }

    #[derive(Debug, Clone, Default, PartialEq)]
    pub struct ImuState {
        /// w, x, y, z.
        pub quaternion: [f32; 4],
        pub gyroscope: [f32; 3],
        pub accelerometer: [f32; 3],
        pub rpy: [f32; 3],
        pub temperature: i16,
    }

    impl Message for ImuState {
        fn walk<W: Walker>(&mut self, w: &mut W) {
            f32s(w, &mut self.quaternion);
            f32s(w, &mut self.gyroscope);
            f32s(w, &mut self.accelerometer);
            f32s(w, &mut self.rpy);
            w.i16(&mut self.temperature);
        }
    }

    #[derive(Debug, Clone, PartialEq)]
    pub struct LowCmd {
        pub mode_pr: u8,
        pub mode_machine: u8,
        pub motor_cmd: Vec<MotorCmd>,
        pub reserve: [u32; 4],
        pub crc: u32,
    }

    impl Default for LowCmd {
        fn default() -> Self {
            Self {
                mode_pr: 0,
                mode_machine: 0,
                motor_cmd: vec![MotorCmd::default(); MOTORS],
                reserve: [0; 4],
                crc: 0,
            }
        }
    }

    impl Message for LowCmd {
        fn walk<W: Walker>(&mut self, w: &mut W) {
            w.u8(&mut self.mode_pr);
            w.u8(&mut self.mode_machine);
            each(w, &mut self.motor_cmd, |w, m| nested(w, m));
            u32s(w, &mut self.reserve);
            w.u32(&mut self.crc);
        }
    }

    #[derive(Debug, Clone, PartialEq)]
    pub struct LowState {
        pub version: [u32; 2],
        pub mode_pr: u8,
        pub mode_machine: u8,
        pub tick: u32,
        pub imu_state: ImuState,
        pub motor_state: Vec<MotorState>,
        pub wireless_remote: [u8; 40],
        pub reserve: [u32; 4],
        pub crc: u32,
    }

    impl Default for LowState {
        fn default() -> Self {
            Self {
                version: [0; 2],
                mode_pr: 0,
                mode_machine: 0,
                tick: 0,
                imu_state: ImuState::default(),
                motor_state: vec![MotorState::default(); MOTORS],
                wireless_remote: [0; 40],
                reserve: [0; 4],
                crc: 0,
            }
        }
    }

    impl Message for LowState {
        fn walk<W: Walker>(&mut self, w: &mut W) {
            u32s(w, &mut self.version);
            w.u8(&mut self.mode_pr);
            w.u8(&mut self.mode_machine);
            w.u32(&mut self.tick);
            nested(w, &mut self.imu_state);
            each(w, &mut self.motor_state, |w, m| nested(w, m));
            u8s(w, &mut self.wireless_remote);
            u32s(w, &mut self.reserve);
            w.u32(&mut self.crc);
        }
    }
}
