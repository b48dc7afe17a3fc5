// expect: syntax
// why: The Markdown fence was left in the code.
```rust
use anybipe_state::State;

pub fn tracking(s: &State) -> f32 {
    s.base_lin_vel[0]
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
```
