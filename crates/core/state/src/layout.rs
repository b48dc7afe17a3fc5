//! The byte layout of [`State`] as this copy of the crate was compiled.
//!
//! Reward candidates are compiled apart from the host (Module 1 runs `rustc` on them) and receive
//! `&State` across a C-ABI call. Both sides compute [`layout_fingerprint`] from their own copy of this
//! crate; a loader refuses a library whose fingerprint differs, so a layout mismatch is an error and
//! never a misread field.
use crate::State;
use core::mem::{align_of, offset_of, size_of};

macro_rules! offsets {
    ($($field:ident),* $(,)?) => {
        [$((stringify!($field), offset_of!(State, $field))),*]
    };
}

/// Every field of `State` with its byte offset, in declaration order.
pub fn field_offsets() -> Vec<(&'static str, usize)> {
    offsets!(
        dt,
        episode_time,
        max_episode_time,
        episode_step,
        base_pos,
        base_quat,
        base_euler,
        base_lin_vel,
        base_ang_vel,
        last_base_lin_vel,
        projected_gravity,
        base_height,
        base_height_target,
        dof_pos,
        default_dof_pos,
        dof_vel,
        last_dof_vel,
        dof_acc,
        torques,
        dof_pos_limits_lower,
        dof_pos_limits_upper,
        dof_vel_limits,
        torque_limits,
        actions,
        last_actions,
        last_last_actions,
        commands,
        feet_pos,
        feet_vel,
        feet_height,
        feet_contact,
        feet_first_contact,
        feet_contact_forces,
        feet_air_time,
        feet_last_air_time,
        feet_last_swing_height,
        feet_contact_time,
        body_contact,
        body_contact_forces,
        gait_phase,
        gait_period,
        terrain_level,
        total_mass,
    )
    .to_vec()
}

/// FNV-1a over the size and alignment of `State`, of its vector types, and every field's name and offset.
pub fn layout_fingerprint() -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for b in bytes {
            h ^= u64::from(*b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    for n in [
        size_of::<State>(),
        align_of::<State>(),
        size_of::<Vec<f32>>(),
        size_of::<Vec<[f32; 3]>>(),
        size_of::<Vec<bool>>(),
    ] {
        eat(&n.to_le_bytes());
    }
    for (name, off) in field_offsets() {
        eat(name.as_bytes());
        eat(&off.to_le_bytes());
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_cover_every_catalog_field_in_order() {
        let catalog: Vec<String> = crate::catalog_fields()
            .into_iter()
            .map(|f| f.name)
            .collect();
        let offsets: Vec<String> = field_offsets().iter().map(|(n, _)| n.to_string()).collect();
        assert_eq!(offsets, catalog);
    }

    #[test]
    fn repr_c_keeps_declaration_order() {
        let offs = field_offsets();
        assert!(offs.windows(2).all(|w| w[0].1 < w[1].1), "{offs:?}");
    }
}
