//! Reads a compiled model's kinematic tree: which body floats, which joints are driven and how
//! hard, which bodies are feet, which joints belong to the legs and which to the upper body, and
//! what the model does that a robot file cannot say (passive joints, closed loops).
use super::OnboardError;
use super::feet::{foot_shape_of, lowest_point};
use anybipe_sim::config::FootShape;
use mujoco_rs::mujoco_c::{mjtBias, mjtJoint, mjtTrn};
use mujoco_rs::prelude::*;
use std::path::Path;

/// Where a joint's torque limit came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TorqueSource {
    /// The joint's `actuatorfrcrange`.
    JointForceRange,
    /// The actuator's `forcerange` times its gear.
    ActuatorForceRange,
    /// The actuator's `ctrlrange` times its gear.
    CtrlRangeTimesGear,
    /// Nothing in the model limits it: a placeholder the user must set.
    Unlimited,
}

impl TorqueSource {
    /// Short label for the table.
    pub fn label(self) -> &'static str {
        match self {
            TorqueSource::JointForceRange => "joint actuatorfrcrange",
            TorqueSource::ActuatorForceRange => "forcerange x gear",
            TorqueSource::CtrlRangeTimesGear => "ctrlrange x gear",
            TorqueSource::Unlimited => "none in model: placeholder",
        }
    }
}

/// One actuated joint as the model has it.
#[derive(Debug, Clone)]
pub struct JointGuess {
    pub name: String,
    /// Position limits (rad or m); `None` when unlimited.
    pub range: Option<[f64; 2]>,
    pub torque_limit: f64,
    pub torque_source: TorqueSource,
    /// Position at the default pose.
    pub default: f64,
    /// Velocity limit: the URDF's `<limit velocity>` is not kept by MuJoCo, so a placeholder.
    pub velocity_limit: f64,
}

/// Everything `init` inferred from the model, before the settling run.
#[derive(Debug, Clone)]
pub struct Guess {
    pub base_body: String,
    /// Whether the model has its own free joint (MJCF) or the loader adds one (URDF root link).
    pub base_has_free_joint: bool,
    /// Actuated leg joints in model order: the policy's joints.
    pub joints: Vec<JointGuess>,
    /// Actuated joints off the legs, proposed as `locked_joints`.
    pub locked: Vec<String>,
    /// Joints without an actuator (passive springs, loop joints), left to MuJoCo.
    pub passive: Vec<String>,
    /// Equality constraints of the model (closed loops), as `type body1-body2`.
    pub loops: Vec<String>,
    pub feet: Vec<String>,
    pub foot_shape: FootShape,
    /// Collision bodies on the legs other than the feet (`penalize_contacts`).
    pub leg_bodies: Vec<String>,
    /// Collision bodies off the legs, the base first (`terminate_contacts`).
    pub upper_bodies: Vec<String>,
    /// Where the default pose came from (`keyframe home`, `qpos0`, ...).
    pub pose_source: String,
    /// The keyframe the pose came from, when it came from a named one.
    pub pose_keyframe: Option<String>,
    /// Base height above the lowest collision point at the default pose (m), before settling.
    pub geometric_height: f64,
    /// The model's own physics step (s).
    pub timestep: f64,
    /// The physics step the starter task trains at, when not the model's own (`init` proposes
    /// [`super::COARSE_DT`] where settling at it agrees with the model's step).
    pub sim_dt: Option<f64>,
    pub total_mass: f64,
    /// Things the user should know or confirm.
    pub notes: Vec<String>,
}

fn name_of(m: &MjModel, kind: MjtObjBase, i: usize) -> String {
    m.id_to_name(kind, i)
        .filter(|n| !n.is_empty())
        .map(str::to_string)
        .unwrap_or_else(|| format!("#{i}"))
}

/// Compiles `path` (MJCF or URDF) as written.
pub fn compile(path: &Path) -> Result<MjModel, OnboardError> {
    let not_model = |reason: String| OnboardError::NotAModel {
        path: path.into(),
        reason,
    };
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    if ext != "xml" && ext != "urdf" && ext != "mjcf" {
        return Err(not_model("give an MJCF (.xml) or URDF (.urdf) file".into()));
    }
    if !path.is_file() {
        return Err(not_model("the file does not exist".into()));
    }
    MjSpec::from_xml(path)
        .map_err(|e| not_model(e.to_string()))?
        .compile()
        .map_err(|e| not_model(e.to_string()))
}

/// Whether body `b` lies in the subtree of `root` (itself included).
pub(super) fn under(m: &MjModel, mut b: usize, root: usize) -> bool {
    loop {
        if b == root {
            return true;
        }
        if b == 0 {
            return false;
        }
        b = m.body_parentid()[b] as usize;
    }
}

/// The floating base: the free joint's body, else (URDF) the heaviest child of the world.
fn find_base(m: &MjModel, path: &Path, urdf: bool) -> Result<(usize, bool), OnboardError> {
    let nb = m.ffi().nbody as usize;
    let free: Vec<usize> = (1..nb)
        .filter(|&b| {
            let adr = m.body_jntadr()[b];
            m.body_jntnum()[b] > 0 && m.jnt_type()[adr as usize] == mjtJoint::mjJNT_FREE
        })
        .collect();
    let heaviest = |list: Vec<usize>| {
        list.into_iter().max_by(|a, b| {
            m.body_subtreemass()[*a]
                .partial_cmp(&m.body_subtreemass()[*b])
                .unwrap_or(std::cmp::Ordering::Equal)
        })
    };
    if let Some(b) = heaviest(free) {
        if m.body_parentid()[b] != 0 {
            return Err(OnboardError::NoFreeBase {
                path: path.into(),
                reason: format!(
                    "the free joint's body `{}` is not a child of the world body",
                    name_of(m, MjtObjBase::mjOBJ_BODY, b)
                ),
            });
        }
        return Ok((b, true));
    }
    let roots: Vec<usize> = (1..nb)
        .filter(|&b| m.body_parentid()[b] == 0 && m.body_jntnum()[b] == 0)
        .collect();
    if urdf && let Some(b) = heaviest(roots) {
        return Ok((b, false));
    }
    Err(OnboardError::NoFreeBase {
        path: path.into(),
        reason: "no body has a <freejoint/>: add one to the robot's root body (a URDF's root link gets one automatically)".into(),
    })
}

/// Picks the default pose: keyframe `home`, else `stand`, else the first keyframe, else qpos0;
/// with where it came from, and the keyframe's name when it has one.
fn default_qpos(m: &MjModel) -> (Vec<f64>, String, Option<String>) {
    let nkey = m.ffi().nkey as usize;
    let names: Vec<String> = (0..nkey)
        .map(|k| {
            m.id_to_name(MjtObjBase::mjOBJ_KEY, k)
                .unwrap_or("")
                .to_string()
        })
        .collect();
    let pick = ["home", "stand"]
        .iter()
        .find_map(|want| names.iter().position(|n| n == want))
        .or(if nkey > 0 { Some(0) } else { None });
    match pick {
        Some(k) => {
            let label = if names[k].is_empty() {
                format!("keyframe #{k}")
            } else {
                format!("keyframe `{}`", names[k])
            };
            let nq = m.ffi().nq as usize;
            let name = (!names[k].is_empty()).then(|| names[k].clone());
            (m.key_qpos()[k * nq..(k + 1) * nq].to_vec(), label, name)
        }
        None => (
            m.qpos0().to_vec(),
            "qpos0 (the model has no keyframe)".into(),
            None,
        ),
    }
}

/// The actuator driving joint `j` through a joint transmission.
fn actuator_of(m: &MjModel, j: usize) -> Option<usize> {
    (0..m.ffi().nu as usize).find(|&a| {
        m.actuator_trntype()[a] == mjtTrn::mjTRN_JOINT && m.actuator_trnid()[a][0] as usize == j
    })
}

/// The torque limit of joint `j` driven by actuator `a`, and where it came from: the tightest of
/// the joint's `actuatorfrcrange`, the actuator's `forcerange` x gear and `ctrlrange` x gear (a
/// motor's force is its control, clamped to forcerange, times the gear).
fn torque_limit(m: &MjModel, j: usize, a: usize) -> (f64, TorqueSource) {
    let sym = |r: [f64; 2]| r[0].abs().max(r[1].abs());
    let gear = m.actuator_gear()[a][0].abs();
    let candidates = [
        (
            m.jnt_actfrclimited()[j],
            sym(m.jnt_actfrcrange()[j]),
            TorqueSource::JointForceRange,
        ),
        (
            m.actuator_forcelimited()[a],
            sym(m.actuator_forcerange()[a]) * gear,
            TorqueSource::ActuatorForceRange,
        ),
        (
            m.actuator_ctrllimited()[a],
            sym(m.actuator_ctrlrange()[a]) * gear,
            TorqueSource::CtrlRangeTimesGear,
        ),
    ];
    candidates
        .into_iter()
        .filter(|(limited, _, _)| *limited)
        .map(|(_, limit, source)| (limit, source))
        .min_by(|x, y| x.0.total_cmp(&y.0))
        .unwrap_or((100.0, TorqueSource::Unlimited))
}

fn is_collision(m: &MjModel, g: usize) -> bool {
    m.geom_contype()[g] != 0 || m.geom_conaffinity()[g] != 0
}

/// Infers the robot of the model file at `path`.
pub fn infer(path: &Path) -> Result<Guess, OnboardError> {
    let urdf = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("urdf"));
    let m = compile(path)?;
    let (base, has_free) = find_base(&m, path, urdf)?;
    let nb = m.ffi().nbody as usize;
    let body = |b: usize| name_of(&m, MjtObjBase::mjOBJ_BODY, b);
    let joint = |j: usize| name_of(&m, MjtObjBase::mjOBJ_JOINT, j);
    let (mut qpos, pose_source, pose_keyframe) = default_qpos(&m);
    let mut notes = Vec::new();

    // Actuated and passive joints of the robot.
    let robot_joints: Vec<usize> = (0..m.ffi().njnt as usize)
        .filter(|&j| under(&m, m.jnt_bodyid()[j] as usize, base))
        .filter(|&j| m.jnt_type()[j] != mjtJoint::mjJNT_FREE)
        .collect();
    let mut actuated = Vec::new();
    let mut passive = Vec::new();
    for &j in &robot_joints {
        let hinge_or_slide = matches!(
            m.jnt_type()[j],
            mjtJoint::mjJNT_HINGE | mjtJoint::mjJNT_SLIDE
        );
        match actuator_of(&m, j) {
            Some(a) if hinge_or_slide => {
                if m.actuator_biastype()[a] != mjtBias::mjBIAS_NONE {
                    return Err(OnboardError::NoActuators {
                        path: path.into(),
                        reason: format!(
                            "actuator `{}` on joint `{}` is a servo (position/velocity); anybipe computes PD torques itself: replace the servos with <motor> actuators (ctrlrange = the torque limit)",
                            name_of(&m, MjtObjBase::mjOBJ_ACTUATOR, a),
                            joint(j)
                        ),
                    });
                }
                actuated.push((j, a));
            }
            _ => passive.push(j),
        }
    }
    if actuated.is_empty() {
        if urdf && !passive.is_empty() {
            // A URDF carries no actuators: every movable joint is a candidate, motors get added.
            notes.push("the URDF has no actuators: every revolute/prismatic joint is proposed as actuated (anybipe adds a motor per joint); set torque_limits from the URDF's <limit effort>".into());
            actuated = passive
                .drain(..)
                .filter(|&j| {
                    matches!(
                        m.jnt_type()[j],
                        mjtJoint::mjJNT_HINGE | mjtJoint::mjJNT_SLIDE
                    )
                })
                .map(|j| (j, usize::MAX))
                .collect();
        }
        if actuated.is_empty() {
            return Err(OnboardError::NoActuators {
                path: path.into(),
                reason: "no joint of the robot has an actuator with a joint transmission".into(),
            });
        }
    }

    // Kinematics at the default pose, base where the pose puts it.
    let mut data = MjData::new(&m);
    if !has_free {
        qpos = m.qpos0().to_vec();
    }
    data.qpos_mut().copy_from_slice(&qpos);
    data.kinematics();
    let base_z = data.xpos()[base][2];
    let mut lowest = vec![f64::INFINITY; nb];
    let mut collides = vec![false; nb];
    for g in 0..m.ffi().ngeom as usize {
        let b = m.geom_bodyid()[g] as usize;
        if b != 0 && under(&m, b, base) && is_collision(&m, g) {
            collides[b] = true;
            lowest[b] = lowest[b].min(lowest_point(&m, &data, g));
        }
    }
    // End bodies: collision bodies no descendant of which collides.
    let has_colliding_descendant =
        |b: usize| (1..nb).any(|c| c != b && collides[c] && under(&m, c, b));
    let ends: Vec<usize> = (1..nb)
        .filter(|&b| collides[b] && under(&m, b, base) && !has_colliding_descendant(b))
        .collect();
    let min_z = ends
        .iter()
        .map(|&b| lowest[b])
        .fold(f64::INFINITY, f64::min);
    if !min_z.is_finite() {
        return Err(OnboardError::NoFeet {
            path: path.into(),
            reason: "no body under the base has a collision geom".into(),
        });
    }
    let height = base_z - min_z;
    let tolerance = (0.1 * height).max(0.02);
    let feet: Vec<usize> = ends
        .iter()
        .copied()
        .filter(|&b| lowest[b] - min_z <= tolerance)
        .collect();
    if feet.len() != 2 {
        notes.push(format!(
            "{} feet found (the lowest chain ends within {:.0} mm of the lowest point); a biped has two: check `feet`",
            feet.len(),
            tolerance * 1000.0
        ));
    }
    // Leg bodies: every body on a path from a foot up to the base.
    let mut on_leg = vec![false; nb];
    for &f in &feet {
        let mut b = f;
        while b != base && b != 0 {
            on_leg[b] = true;
            b = m.body_parentid()[b] as usize;
        }
    }
    let leg_joint = |j: usize| on_leg[m.jnt_bodyid()[j] as usize];
    let mut joints = Vec::new();
    let mut locked = Vec::new();
    for &(j, a) in &actuated {
        if !leg_joint(j) {
            locked.push(joint(j));
            continue;
        }
        let (torque_limit, torque_source) = if a == usize::MAX {
            (100.0, TorqueSource::Unlimited)
        } else {
            torque_limit(&m, j, a)
        };
        joints.push(JointGuess {
            name: joint(j),
            range: m.jnt_limited()[j].then(|| m.jnt_range()[j]),
            torque_limit,
            torque_source,
            default: qpos[m.jnt_qposadr()[j] as usize],
            velocity_limit: 20.0,
        });
    }
    if joints.is_empty() {
        return Err(OnboardError::NoActuators {
            path: path.into(),
            reason: "no actuated joint lies on a chain from the base to a foot".into(),
        });
    }
    // No keyframe and straight legs: propose bent knees, and measure the height there.
    let mut height = height;
    // `default_qpos` takes a keyframe whenever the model has one.
    let straight = m.ffi().nkey == 0 && joints.iter().all(|j| j.default.abs() < 1e-6);
    if straight {
        let legs: Vec<super::pose::LegJoint> = actuated
            .iter()
            .filter(|(j, _)| leg_joint(*j))
            .map(|&(j, _)| super::pose::LegJoint {
                id: j,
                name: m.id_to_name(MjtObjBase::mjOBJ_JOINT, j).unwrap_or(""),
                range: m.jnt_limited()[j].then(|| m.jnt_range()[j]),
            })
            .collect();
        if let Some(bend) = super::pose::bend_knees(&m, &data, &legs) {
            for &(j, q) in &bend {
                qpos[m.jnt_qposadr()[j] as usize] = q;
                let name = joint(j);
                if let Some(g) = joints.iter_mut().find(|g| g.name == name) {
                    g.default = q;
                }
            }
            data.qpos_mut().copy_from_slice(&qpos);
            data.kinematics();
            let lowest_foot = (0..m.ffi().ngeom as usize)
                .filter(|&g| feet.contains(&(m.geom_bodyid()[g] as usize)) && is_collision(&m, g))
                .map(|g| lowest_point(&m, &data, g))
                .fold(f64::INFINITY, f64::min);
            height = data.xpos()[base][2] - lowest_foot;
            notes.push(format!(
                "the model has no keyframe and straight legs: the default pose bends each knee {:.2} rad the way its range allows, and its hip and ankle pitch joints {:.2} rad back, so the feet stay flat (a straight-legged stance can neither lower nor push off); check it with `anybipe sim`",
                super::pose::KNEE_BEND,
                super::pose::KNEE_BEND / 2.0
            ));
        }
    }
    if joints
        .iter()
        .any(|j| j.torque_source == TorqueSource::Unlimited)
    {
        notes.push(
            "some torque limits are placeholders (100 N m): nothing in the model limits them"
                .into(),
        );
    }
    notes.push("velocity_limits are a placeholder 20 rad/s (MJCF has none; MuJoCo drops the URDF's): set the motors' real limits".into());
    notes.push("kp = 0.75 x torque limit and kd = kp / 20 are a starting point: tune them so the robot holds its default pose".into());
    if !locked.is_empty() {
        notes.push(format!(
            "{} actuated joints off the legs are locked at their qpos0 for a legs-only task; remove them from locked_joints (and add to joints) to train the upper body",
            locked.len()
        ));
    }
    let passive_names: Vec<String> = passive.iter().map(|&j| joint(j)).collect();
    if !passive_names.is_empty() {
        let springs: Vec<String> = passive
            .iter()
            .filter(|&&j| m.jnt_stiffness()[j] > 0.0)
            .map(|&j| joint(j))
            .collect();
        let start = match &pose_keyframe {
            Some(k) => format!("they start at keyframe `{k}` at every reset: passive_keyframe"),
            None => "they start at qpos0 at every reset: the model has no named keyframe".into(),
        };
        notes.push(format!(
            "{} un-actuated joints are left to MuJoCo (not in joints, not locked; {start}){}",
            passive_names.len(),
            if springs.is_empty() {
                String::new()
            } else {
                format!("; springs: {}", springs.join(", "))
            }
        ));
    }
    let loops: Vec<String> = (0..m.ffi().neq as usize)
        .map(|e| {
            let kind = format!("{:?}", m.eq_type()[e]);
            let kind = kind.trim_start_matches("mjEQ_").to_lowercase();
            let (o1, o2) = (m.eq_obj1id()[e], m.eq_obj2id()[e]);
            let obj = |id: i32| {
                if kind == "joint" {
                    joint(id.max(0) as usize)
                } else {
                    body(id.max(0) as usize)
                }
            };
            format!("{kind} {}-{}", obj(o1), obj(o2))
        })
        .collect();
    if !loops.is_empty() {
        notes.push(format!(
            "{} equality constraints (closed loops) are kept as the model has them; their solver settings and the model's own timestep ({} s) are what keep them together",
            loops.len(),
            m.opt().timestep
        ));
    }
    if (0..m.ffi().ngeom as usize)
        .any(|g| m.geom_bodyid()[g] == 0 && m.geom_type()[g] == MjtGeomBase::mjGEOM_PLANE)
    {
        notes.push("the model has its own floor plane (a scene file?): anybipe adds its ground; give the robot's own file (without the scene) if you can".into());
    }
    let foot_shape = foot_shape_of(&m, &feet);
    let leg_bodies = (1..nb)
        .filter(|&b| on_leg[b] && collides[b] && !feet.contains(&b))
        .map(body)
        .collect();
    let mut upper_bodies = vec![body(base)];
    upper_bodies.extend(
        (1..nb)
            .filter(|&b| b != base && under(&m, b, base) && !on_leg[b] && collides[b])
            .map(body),
    );
    let total_mass = m.body_subtreemass()[base];
    Ok(Guess {
        base_body: body(base),
        base_has_free_joint: has_free,
        joints,
        locked,
        passive: passive_names,
        loops,
        feet: feet.iter().map(|&b| body(b)).collect(),
        foot_shape,
        leg_bodies,
        upper_bodies,
        pose_source,
        pose_keyframe,
        geometric_height: height,
        timestep: m.opt().timestep,
        sim_dt: None,
        total_mass,
        notes,
    })
}
