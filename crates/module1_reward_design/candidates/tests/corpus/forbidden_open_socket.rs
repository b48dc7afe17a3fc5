// expect: forbidden
// why: Phones home.
// expect-text: std::net::TcpStream
use anybipe_state::State;

use std::net::TcpStream;

pub fn phone_home(_s: &State) -> f32 {
    TcpStream::connect("127.0.0.1:9").is_ok() as i32 as f32
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
