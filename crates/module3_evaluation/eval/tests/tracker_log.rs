//! State-tracker logs as MCAP: written and read back, a robot's own log in the same schema (written
//! with the bare MCAP library, as an integrator would), operator stops and falls, and bad logs
//! refused with what is wrong.
use anybipe_eval::tracker::{EVENT_TOPIC, META_TOPIC, STATE_TOPIC, schemas};
use anybipe_eval::{Event, EventKind, Imu, Log, Meta, SCHEMA_VERSION, StepRecord, TrackerWriter};
use mcap::records::MessageHeader;
use proptest::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn file(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("tracker");
    std::fs::create_dir_all(&d).unwrap();
    let p = d.join(name);
    let _ = std::fs::remove_file(&p);
    p
}

fn meta() -> Meta {
    Meta {
        schema_version: SCHEMA_VERSION,
        robot: "pointfoot".into(),
        source: "twin".into(),
        joint_names: vec!["abad_L".into(), "hip_L".into()],
        feet: vec!["foot_L".into()],
        control_dt: 0.02,
        policy: None,
    }
}

fn step(t: f64, q: f64) -> StepRecord {
    StepRecord {
        t,
        imu: Imu {
            quat: [1.0, 0.0, 0.0, 0.0],
            gyro: [0.0, 0.1, q],
            acc: None,
        },
        joint_pos: vec![q, -q],
        joint_vel: vec![0.5, 0.25],
        joint_torque: vec![3.0, -4.0],
        command: [0.5, 0.0, 0.1],
        action: vec![0.1, -0.2],
        foot_contacts: Some(vec![t < 1.0]),
        foot_forces: None,
    }
}

/// Writes messages with the plain MCAP library: (topic, JSON text) in order.
fn raw_log(path: &Path, messages: &[(&str, String)]) {
    let mut w = mcap::Writer::new(std::io::BufWriter::new(
        std::fs::File::create(path).unwrap(),
    ))
    .unwrap();
    let mut ids = BTreeMap::new();
    for (topic, name, schema) in schemas() {
        let sid = w
            .add_schema(name, "jsonschema", schema.to_string().as_bytes())
            .unwrap();
        let meta = BTreeMap::from([("robot_sdk".to_string(), "vendor 2.1".to_string())]);
        ids.insert(topic, w.add_channel(sid, topic, "json", &meta).unwrap());
    }
    for (i, (topic, text)) in messages.iter().enumerate() {
        let h = MessageHeader {
            channel_id: ids[topic],
            sequence: i as u32,
            log_time: i as u64,
            publish_time: i as u64,
        };
        w.write_to_known_channel(&h, text.as_bytes()).unwrap();
    }
    w.finish().unwrap();
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]
    #[test]
    fn what_is_written_is_read_back(qs in prop::collection::vec(-3.0f64..3.0, 1..40), stop in any::<bool>()) {
        let path = file(&format!("roundtrip_{}_{stop}.mcap", qs.len()));
        let mut w = TrackerWriter::create(&path, &meta()).unwrap();
        w.event(&Event { t: 0.0, kind: EventKind::Start, note: String::new() }).unwrap();
        let steps: Vec<StepRecord> = qs.iter().enumerate().map(|(i, q)| step(i as f64 * 0.02, *q)).collect();
        for s in &steps {
            w.step(s).unwrap();
        }
        let kind = if stop { EventKind::OperatorStop } else { EventKind::End };
        w.event(&Event { t: 1.0, kind, note: "e-stop pressed".into() }).unwrap();
        prop_assert!(!path.exists(), "nothing under the final name before finish");
        w.finish().unwrap();
        let log = Log::read(&path).unwrap();
        prop_assert_eq!(&log.meta, &meta());
        prop_assert_eq!(&log.steps, &steps);
        prop_assert_eq!(log.operator_stopped(), stop);
        prop_assert_eq!(log.fall_time(), None);
    }
}

#[test]
fn a_robots_own_log_in_the_schema_is_read_with_its_fall() {
    let path = file("robot.mcap");
    let meta = serde_json::json!({"schema_version": 1, "robot": "pointfoot", "source": "reality", "joint_names": ["abad_L", "hip_L"], "feet": [], "control_dt": 0.02});
    let state = serde_json::json!({"t": 0.02, "imu": {"quat": [1, 0, 0, 0], "gyro": [0, 0, 0], "acc": [0, 0, 9.81]}, "joint_pos": [0, 0], "joint_vel": [0, 0], "joint_torque": [1, 1], "command": [0, 0, 0], "action": [0, 0]});
    let fall = serde_json::json!({"t": 3.5, "kind": "fall"});
    raw_log(
        &path,
        &[
            (META_TOPIC, meta.to_string()),
            (STATE_TOPIC, state.to_string()),
            (EVENT_TOPIC, fall.to_string()),
        ],
    );
    let log = Log::read(&path).unwrap();
    assert_eq!((log.meta.source.as_str(), log.steps.len()), ("reality", 1));
    assert_eq!(log.steps[0].imu.acc, Some([0.0, 0.0, 9.81]));
    assert_eq!(
        log.steps[0].foot_contacts, None,
        "a platform without foot contacts"
    );
    assert_eq!(log.fall_time(), Some(3.5));
    assert!(!log.operator_stopped());
}

#[test]
fn bad_logs_are_refused_with_what_is_wrong() {
    let m = serde_json::to_string(&meta()).unwrap();
    let s = serde_json::to_string(&step(0.0, 0.1)).unwrap();
    let err = |path: &Path| Log::read(path).unwrap_err().to_string();

    let p = file("no_state.mcap");
    raw_log(&p, &[(META_TOPIC, m.clone())]);
    let e = err(&p);
    assert!(
        e.contains("no_state.mcap") && e.contains("no `/anybipe/state` channel"),
        "{e}"
    );

    let p = file("v2.mcap");
    raw_log(
        &p,
        &[
            (
                META_TOPIC,
                m.replace(
                    "\"schema_version\":1",
                    "\"schema_version\":2,\"new_field\":true",
                ),
            ),
            (STATE_TOPIC, s.clone()),
        ],
    );
    let e = err(&p);
    assert!(
        e.contains("schema version 2") && e.contains("reads version 1"),
        "{e}"
    );

    let p = file("short.mcap");
    let bad = s.replace("\"joint_pos\":[0.1,-0.1]", "\"joint_pos\":[0.1]");
    assert_ne!(bad, s);
    raw_log(
        &p,
        &[
            (META_TOPIC, m.clone()),
            (STATE_TOPIC, s.clone()),
            (STATE_TOPIC, bad),
        ],
    );
    let e = err(&p);
    assert!(
        e.contains("message 1 of `/anybipe/state`") && e.contains("2 entries"),
        "{e}"
    );

    let p = file("typo.mcap");
    raw_log(
        &p,
        &[
            (META_TOPIC, m),
            (STATE_TOPIC, s.replace("\"command\"", "\"cmd\"")),
        ],
    );
    let e = err(&p);
    assert!(
        e.contains("message 0 of `/anybipe/state`") && e.contains("cmd"),
        "{e}"
    );

    let p = file("text.mcap");
    std::fs::write(&p, "not an mcap file").unwrap();
    assert!(err(&p).contains("not a readable MCAP file"), "{}", err(&p));
}
