//! Our Unitree message bytes and CRCs against vectors made with Unitree's own Python SDK
//! (`unitree-sdk2py-dimos` 1.0.3 with cyclonedds 11.0.1: `msg.serialize()` and `CRC().Crc(msg)`;
//! `tests/fixtures/unitree_sdk_vectors.json`), and the CRCs of all-zero messages it gives.
use anybipe_deploy::unitree::msgs::{go, hg};
use anybipe_deploy::unitree::wire::{Message, crc32, from_cdr, to_cdr};
use std::collections::BTreeMap;

fn vectors() -> BTreeMap<String, (u32, Vec<u8>)> {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/unitree_sdk_vectors.json"
    ))
    .unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v.as_object()
        .unwrap()
        .iter()
        .map(|(k, e)| {
            let hex = e["cdr"].as_str().unwrap();
            let bytes = (0..hex.len() / 2)
                .map(|i| u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).unwrap())
                .collect();
            (k.clone(), (e["crc"].as_u64().unwrap() as u32, bytes))
        })
        .collect()
}

/// The SDK's value of `x * i` computed in f64 and stored as f32.
fn f(x: f64, i: usize) -> f32 {
    (x * i as f64) as f32
}

fn go_cmd() -> go::LowCmd {
    let mut m = go::LowCmd {
        head: [0xFE, 0xEF],
        level_flag: 0xFF,
        ..Default::default()
    };
    for (i, c) in m.motor_cmd.iter_mut().enumerate() {
        *c = go::MotorCmd {
            mode: 1,
            q: f(0.1, i),
            kp: 60.0,
            kd: 1.5,
            ..Default::default()
        };
    }
    m
}

fn hg_cmd() -> hg::LowCmd {
    let mut m = hg::LowCmd {
        mode_machine: 5,
        ..Default::default()
    };
    for (i, c) in m.motor_cmd.iter_mut().enumerate() {
        *c = hg::MotorCmd {
            mode: 1,
            q: f(0.1, i),
            kp: 40.0,
            kd: 1.0,
            ..Default::default()
        };
    }
    m
}

fn go_state() -> go::LowState {
    let mut m = go::LowState {
        head: [0xFE, 0xEF],
        level_flag: 0xFF,
        tick: 123_456,
        ..Default::default()
    };
    m.imu_state.quaternion = [1.0, 0.0, 0.0, 0.0];
    m.imu_state.temperature = 40;
    for (i, s) in m.motor_state.iter_mut().enumerate() {
        s.q = f(0.01, i);
        s.temperature = 30;
    }
    m
}

fn hg_state() -> hg::LowState {
    let mut m = hg::LowState {
        mode_machine: 5,
        tick: 123_456,
        ..Default::default()
    };
    m.imu_state.quaternion = [1.0, 0.0, 0.0, 0.0];
    m.imu_state.temperature = 40;
    for (i, s) in m.motor_state.iter_mut().enumerate() {
        s.q = f(0.01, i);
        s.temperature = [30, 31];
    }
    m
}

/// Checks one vector: our CRC, our bytes (after the SDK's 4-byte CDR_LE header), and reading
/// the SDK's bytes back.
fn check<M>(name: &str, mut m: M, set_crc: impl Fn(&mut M, u32))
where
    M: Message + Clone + Default + PartialEq + std::fmt::Debug,
{
    let v = vectors();
    let (crc, sdk) = &v[name];
    assert_eq!(&sdk[..4], &[0, 1, 0, 0], "{name}: CDR_LE header");
    assert_eq!(crc32(&m), *crc, "{name}: CRC");
    set_crc(&mut m, *crc);
    assert_eq!(to_cdr(&m), sdk[4..].to_vec(), "{name}: bytes");
    let back: M = from_cdr(&sdk[4..], "vector").unwrap();
    assert_eq!(back, m, "{name}: read back");
    // A short payload names what it is and how short.
    let e = from_cdr::<M>(&sdk[4..sdk.len() - 8], "LowX").unwrap_err();
    assert_eq!((e.got, e.need), (sdk.len() - 12, sdk.len() - 4));
}

#[test]
fn unitree_go_messages_match_the_sdk_byte_for_byte() {
    check("go LowCmd", go_cmd(), |m, c| m.crc = c);
    check("go LowState", go_state(), |m, c| m.crc = c);
}

#[test]
fn unitree_hg_messages_match_the_sdk_byte_for_byte() {
    check("hg LowCmd", hg_cmd(), |m, c| m.crc = c);
    check("hg LowState", hg_state(), |m, c| m.crc = c);
}

#[test]
fn the_crc_of_zero_messages_is_the_sdks_and_ignores_the_crc_field() {
    assert_eq!(crc32(&go::LowCmd::default()), 0x4b5a_4880);
    assert_eq!(crc32(&go::LowState::default()), 0x85f1_1ea6);
    assert_eq!(crc32(&hg::LowCmd::default()), 0xfe17_2f9f);
    assert_eq!(crc32(&hg::LowState::default()), 0xd64b_b04a);
    let mut m = go_cmd();
    let a = crc32(&m);
    m.crc = 0xDEAD_BEEF;
    assert_eq!(crc32(&m), a);
    m.motor_cmd[3].kp += 1.0;
    assert_ne!(crc32(&m), a, "a changed field changes the CRC");
}
