//! Unitree SDK2's low-level protocol: the messages of both families ([`msgs`]), their two byte
//! layouts and the CRC the robot checks ([`wire`]). The DDS transport and the `Robot` backend on
//! top of them are the next step (docs/deploy.md says what is measured so far).
pub mod dds;
pub mod msgs;
pub mod robot;
pub mod wire;
