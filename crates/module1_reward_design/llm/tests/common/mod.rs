//! The scripted loopback server lives in `anybipe-testserver`, shared with the CLI's tests.
#![allow(unused_imports)]
pub use anybipe_testserver::*;
