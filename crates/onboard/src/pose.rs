//! A standing pose for a model that brings none: vendors' MJCF often has no keyframe, and its
//! qpos0 has straight legs, a singular, stiff stance from which a policy can neither lower its
//! body nor push off. Locomotion codebases start humanoids on bent knees (unitree_rl_gym's H1:
//! hip pitch -0.1..-0.4, knee 0.3..0.8, ankle -0.2..-0.4); this bends each knee the way its range
//! allows and gives the hip and ankle joints about parallel axes half of it back, so the feet stay
//! flat and the thigh and shin lean symmetrically (the foot stays under the hip).
use mujoco_rs::prelude::*;

/// Knee bend of the proposed pose (rad); hip and ankle get half of it back each.
pub const KNEE_BEND: f64 = 0.3;
/// Two joint axes count as parallel above this |cos| of their angle.
const PARALLEL: f64 = 0.9;

/// A joint of the robot as the bend sees it: model index, name, and its limits if any.
pub struct LegJoint<'a> {
    pub id: usize,
    pub name: &'a str,
    pub range: Option<[f64; 2]>,
}

/// The joint positions to set (model joint index, value), or `None` when no knee is found or
/// a leg has no parallel hip or ankle joint to keep its foot flat. `data` holds the straight pose
/// (after `kinematics`).
pub fn bend_knees(
    m: &MjModel,
    data: &MjData<&MjModel>,
    legs: &[LegJoint],
) -> Option<Vec<(usize, f64)>> {
    let axis = |j: usize| data.xaxis()[j];
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let body = |j: usize| m.jnt_bodyid()[j] as usize;
    // Whether body `a` is body `of` or one of its ancestors.
    let ancestor = |a: usize, of: usize| super::tree::under(m, of, a);
    let knees: Vec<&LegJoint> = legs
        .iter()
        .filter(|j| j.name.to_lowercase().contains("knee"))
        .collect();
    if knees.is_empty() {
        return None;
    }
    let mut out = Vec::new();
    for k in knees {
        let dir = match k.range {
            Some([lo, hi]) if -lo > hi => -1.0,
            _ => 1.0,
        };
        out.push((k.id, dir * KNEE_BEND));
        let ka = axis(k.id);
        let parallel = |j: &&LegJoint| j.id != k.id && dot(axis(j.id), ka).abs() > PARALLEL;
        // The nearest parallel joint above the knee (hip pitch) and below it (ankle pitch).
        let above = legs
            .iter()
            .filter(parallel)
            .filter(|j| ancestor(body(j.id), body(k.id)) && body(j.id) != body(k.id))
            .max_by_key(|j| depth(m, body(j.id)));
        let below = legs
            .iter()
            .filter(parallel)
            .filter(|j| ancestor(body(k.id), body(j.id)) && body(j.id) != body(k.id))
            .min_by_key(|j| depth(m, body(j.id)));
        let (Some(h), Some(a)) = (above, below) else {
            return None;
        };
        for j in [h, a] {
            let sign = dot(axis(j.id), ka).signum();
            out.push((j.id, -0.5 * dir * KNEE_BEND * sign));
        }
    }
    Some(out)
}

/// Bodies between `b` and the world.
fn depth(m: &MjModel, mut b: usize) -> usize {
    let mut d = 0;
    while b != 0 {
        b = m.body_parentid()[b] as usize;
        d += 1;
    }
    d
}
