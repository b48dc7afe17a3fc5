//! Module 3 (evaluation and safety). So far: the state tracker's log format ([`tracker`]), written
//! as MCAP with JSON-schema channels and read back, so that the sim-to-sim twin and a real robot
//! produce logs the same evaluation reads. The twin, the homomorphic estimator F and the safety
//! criterion SA build on it.
pub mod tracker;

pub use tracker::{
    Event, EventKind, Imu, Log, LogError, Meta, SCHEMA_VERSION, StepRecord, TrackerWriter,
};
