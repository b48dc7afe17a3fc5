//! Net contact forces per body from MuJoCo's contacts, shared by the training env and the twin so
//! both see contacts the same way.
use mujoco_rs::prelude::*;
use std::sync::Arc;

/// Writes the net contact force on every body (N, world frame) of the last physics step into
/// `out` (one entry per body); returns how many contacts touched no geom in `ground` on either side
/// (robot-robot contacts, i.e. self-collisions when the world holds one robot and its ground).
pub fn net_body_forces(
    model: &MjModel,
    data: &MjData<Arc<MjModel>>,
    ground: usize,
    out: &mut [[f64; 3]],
) -> u32 {
    for f in out.iter_mut() {
        *f = [0.0; 3];
    }
    let geom_body = model.geom_bodyid();
    let mut self_contacts = 0;
    for (c, con) in data.contact().iter().enumerate() {
        if con.efc_address < 0 {
            continue;
        }
        let (g1, g2) = (con.geom1 as usize, con.geom2 as usize);
        if g1 != ground && g2 != ground {
            self_contacts += 1;
        }
        let local = data.contact_force(c);
        let fr = &con.frame;
        let mut world = [0.0; 3];
        for k in 0..3 {
            world[k] = fr[k] * local[0] + fr[3 + k] * local[1] + fr[6 + k] * local[2];
        }
        // The contact force acts from geom1 on geom2 along the frame's normal.
        let (b1, b2) = (geom_body[g1] as usize, geom_body[g2] as usize);
        for k in 0..3 {
            out[b2][k] += world[k];
            out[b1][k] -= world[k];
        }
    }
    self_contacts
}

/// Keeps foot `i`'s contact timing in `st` as legged_gym does, one policy step of `dt` at a time:
/// contacts filtered over two steps (MuJoCo contacts flicker on impacts too), first contact, air
/// and stance time, and the highest foot height of the last swing. `last_contact` and `swing_peak`
/// are the caller's per-foot memory. The training env and the evaluation's rebuilt state both keep
/// their timing through here, so the two agree by construction.
pub fn update_foot_timing(
    st: &mut anybipe_state::State,
    i: usize,
    contact: bool,
    last_contact: &mut bool,
    swing_peak: &mut f32,
    dt: f32,
) {
    let filtered = contact || *last_contact;
    *last_contact = contact;
    st.feet_contact[i] = contact;
    st.feet_first_contact[i] = filtered && st.feet_air_time[i] > 0.0;
    if st.feet_first_contact[i] {
        st.feet_last_air_time[i] = st.feet_air_time[i] + dt;
        st.feet_last_swing_height[i] = *swing_peak;
    }
    if filtered {
        *swing_peak = 0.0;
        st.feet_air_time[i] = 0.0;
        st.feet_contact_time[i] += dt;
    } else {
        *swing_peak = swing_peak.max(st.feet_height[i]);
        st.feet_air_time[i] += dt;
        st.feet_contact_time[i] = 0.0;
    }
}
