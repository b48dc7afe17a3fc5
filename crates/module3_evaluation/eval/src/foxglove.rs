//! The robot in 3-D for Foxglove: a `foxglove.SceneUpdate` with the model's geoms as primitives,
//! each entity locked to its body's frame, and a `foxglove.FrameTransforms` per control step with
//! every body's pose in `world`. Opened in Foxglove, a state-tracker log then shows the robot
//! moving in the 3D panel beside the plots of its `state` channel. JSON messages with
//! hand-written JSON schemas of the fields used; Foxglove recognises the schemas by name.
use anybipe_sim::RobotModel;
use mujoco_rs::prelude::*;
use serde_json::{Value, json};
use std::sync::Arc;

/// Topic of the body poses.
pub const TF_TOPIC: &str = "/tf";
/// Topic of the geometry (one message at the start).
pub const SCENE_TOPIC: &str = "/anybipe/scene";
/// The frame everything is in.
pub const WORLD_FRAME: &str = "world";

fn time(t: f64) -> Value {
    let t = t.max(0.0);
    let sec = t.floor();
    json!({"sec": sec as u64, "nsec": ((t - sec) * 1e9).round().min(999_999_999.0) as u64})
}

/// Six decimals (a micrometre, a millionth of a unit quaternion) say all a 3-D view shows and
/// write less than half the digits of a full f64 (poses are most of a twin log's bytes).
fn short(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

fn vec3(v: [f64; 3]) -> Value {
    json!({"x": short(v[0]), "y": short(v[1]), "z": short(v[2])})
}

/// MuJoCo's (w, x, y, z) as Foxglove's {x, y, z, w}.
fn quat(q: [f64; 4]) -> Value {
    json!({"x": short(q[1]), "y": short(q[2]), "z": short(q[3]), "w": short(q[0])})
}

fn pose(p: [f64; 3], q: [f64; 4]) -> Value {
    json!({"position": vec3(p), "orientation": quat(q)})
}

fn color(c: [f32; 4]) -> Value {
    json!({"r": c[0], "g": c[1], "b": c[2], "a": c[3]})
}

/// `v` rotated by the unit quaternion `q` (w, x, y, z).
fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    anybipe_sim::math::quat_rotate(q, v)
}

/// The robot's bodies, named as frames.
pub struct Bodies {
    /// Body index and its frame id.
    frames: Vec<(usize, String)>,
    /// The scene message (built once: the geometry does not change).
    scene: Value,
}

impl Bodies {
    /// The bodies of `robot` (the base and everything below it) in `model` (the world the log
    /// is written from, ground included).
    pub fn new(model: &MjModel, robot: &RobotModel) -> Self {
        let nbody = model.ffi().nbody as usize;
        let parents = model.body_parentid();
        let below_base = |mut b: usize| loop {
            if b == robot.base_body {
                return true;
            }
            if b == 0 {
                return false;
            }
            b = parents[b] as usize;
        };
        let frames: Vec<(usize, String)> = (1..nbody)
            .filter(|&b| below_base(b))
            .map(|b| {
                let name = model
                    .id_to_name(MjtObjBase::mjOBJ_BODY, b)
                    .filter(|n| !n.is_empty())
                    .map_or(format!("body_{b}"), str::to_string);
                (b, name)
            })
            .collect();
        let scene = scene(model, robot, &frames);
        Self { frames, scene }
    }

    /// The `foxglove.SceneUpdate` of the geometry (time 0, entities that never expire).
    pub fn scene(&self) -> &Value {
        &self.scene
    }

    /// The `foxglove.FrameTransforms` of every body at time `t` from `data`'s forward kinematics,
    /// each body shifted by `shift` (m; zero when `data` holds the world's poses).
    pub fn transforms(&self, t: f64, data: &MjData<Arc<MjModel>>, shift: [f64; 3]) -> Value {
        let (xpos, xquat) = (data.xpos(), data.xquat());
        let stamp = time(t);
        let list: Vec<Value> = self
            .frames
            .iter()
            .map(|(b, name)| {
                json!({
                    "timestamp": stamp,
                    "parent_frame_id": WORLD_FRAME,
                    "child_frame_id": name,
                    "translation": vec3([0, 1, 2].map(|k| xpos[*b][k] + shift[k])),
                    "rotation": quat(xquat[*b]),
                })
            })
            .collect();
        json!({ "transforms": list })
    }

    /// Number of body frames.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether there is none.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }
}

/// One entity per body with its visible geoms (MuJoCo's default visible groups 0-2), and the
/// ground as a flat tile in `world` when it is a plane.
fn scene(model: &MjModel, robot: &RobotModel, frames: &[(usize, String)]) -> Value {
    let ngeom = model.ffi().ngeom as usize;
    let (types, sizes, pos, q) = (
        model.geom_type(),
        model.geom_size(),
        model.geom_pos(),
        model.geom_quat(),
    );
    let (bodies, groups, rgba, matid, aabb) = (
        model.geom_bodyid(),
        model.geom_group(),
        model.geom_rgba(),
        model.geom_matid(),
        model.geom_aabb(),
    );
    let mat_rgba = model.mat_rgba();
    let stamp = time(0.0);
    let mut entities = Vec::new();
    for (b, name) in frames {
        let (mut cubes, mut spheres, mut cylinders) = (vec![], vec![], vec![]);
        for g in (0..ngeom).filter(|&g| bodies[g] as usize == *b && groups[g] < 3) {
            let c = if matid[g] >= 0 {
                mat_rgba[matid[g] as usize]
            } else {
                rgba[g]
            };
            if c[3] <= 0.0 {
                continue;
            }
            let (s, p, r) = (sizes[g], pos[g], q[g]);
            match types[g] {
                MjtGeomBase::mjGEOM_SPHERE => spheres.push(json!({
                    "pose": pose(p, r), "size": vec3([2.0 * s[0]; 3]), "color": color(c)
                })),
                MjtGeomBase::mjGEOM_ELLIPSOID => spheres.push(json!({
                    "pose": pose(p, r), "size": vec3(s.map(|x| 2.0 * x)), "color": color(c)
                })),
                MjtGeomBase::mjGEOM_BOX => cubes.push(json!({
                    "pose": pose(p, r), "size": vec3(s.map(|x| 2.0 * x)), "color": color(c)
                })),
                MjtGeomBase::mjGEOM_CYLINDER | MjtGeomBase::mjGEOM_CAPSULE => {
                    cylinders.push(json!({
                        "pose": pose(p, r),
                        "size": vec3([2.0 * s[0], 2.0 * s[0], 2.0 * s[1]]),
                        "bottom_scale": 1.0, "top_scale": 1.0, "color": color(c)
                    }));
                    if types[g] == MjtGeomBase::mjGEOM_CAPSULE {
                        for end in [-1.0, 1.0] {
                            let off = rotate(r, [0.0, 0.0, end * s[1]]);
                            let at = [p[0] + off[0], p[1] + off[1], p[2] + off[2]];
                            spheres.push(json!({
                                "pose": pose(at, r), "size": vec3([2.0 * s[0]; 3]), "color": color(c)
                            }));
                        }
                    }
                }
                // A mesh as its bounding box (centre and half sizes in the geom's frame).
                MjtGeomBase::mjGEOM_MESH => {
                    let a = aabb[g];
                    let off = rotate(r, [a[0], a[1], a[2]]);
                    cubes.push(json!({
                        "pose": pose([p[0] + off[0], p[1] + off[1], p[2] + off[2]], r),
                        "size": vec3([2.0 * a[3], 2.0 * a[4], 2.0 * a[5]]),
                        "color": color(c)
                    }));
                }
                _ => {}
            }
        }
        entities.push(entity(name, &stamp, cubes, spheres, cylinders));
    }
    if types[robot.ground_geom] == MjtGeomBase::mjGEOM_PLANE {
        let ground = json!({
            "pose": pose([0.0, 0.0, -0.005], [1.0, 0.0, 0.0, 0.0]),
            "size": vec3([40.0, 40.0, 0.01]),
            "color": color([0.75, 0.77, 0.8, 1.0])
        });
        entities.push(entity(WORLD_FRAME, &stamp, vec![ground], vec![], vec![]));
    }
    json!({ "deletions": [], "entities": entities })
}

fn entity(
    frame: &str,
    stamp: &Value,
    cubes: Vec<Value>,
    spheres: Vec<Value>,
    cylinders: Vec<Value>,
) -> Value {
    json!({
        "timestamp": stamp,
        "frame_id": frame,
        "id": format!("anybipe/{frame}"),
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": true,
        "metadata": [],
        "arrows": [], "cubes": cubes, "spheres": spheres, "cylinders": cylinders,
        "lines": [], "triangles": [], "texts": [], "models": []
    })
}

/// JSON schemas of the two topics: (topic, schema name, schema), the fields this module writes.
pub fn schemas() -> [(&'static str, &'static str, Value); 2] {
    let num = json!({"type": "number"});
    let time = json!({"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}});
    let v3 = json!({"type": "object", "properties": {"x": num, "y": num, "z": num}});
    let q = json!({"type": "object", "properties": {"x": num, "y": num, "z": num, "w": num}});
    let pose = json!({"type": "object", "properties": {"position": v3, "orientation": q}});
    let rgba = json!({"type": "object", "properties": {"r": num, "g": num, "b": num, "a": num}});
    let shape = json!({"type": "array", "items": {"type": "object", "properties": {
        "pose": pose, "size": v3, "color": rgba, "bottom_scale": num, "top_scale": num
    }}});
    let any_list = json!({"type": "array"});
    [
        (
            TF_TOPIC,
            "foxglove.FrameTransforms",
            json!({"type": "object", "properties": {"transforms": {"type": "array", "items": {
                "type": "object", "properties": {
                    "timestamp": time, "parent_frame_id": {"type": "string"},
                    "child_frame_id": {"type": "string"}, "translation": v3, "rotation": q
                }
            }}}}),
        ),
        (
            SCENE_TOPIC,
            "foxglove.SceneUpdate",
            json!({"type": "object", "properties": {
                "deletions": any_list,
                "entities": {"type": "array", "items": {"type": "object", "properties": {
                    "timestamp": time, "frame_id": {"type": "string"}, "id": {"type": "string"},
                    "lifetime": time, "frame_locked": {"type": "boolean"}, "metadata": any_list,
                    "arrows": any_list, "cubes": shape, "spheres": shape, "cylinders": shape,
                    "lines": any_list, "triangles": any_list, "texts": any_list, "models": any_list
                }}}
            }}),
        ),
    ]
}

/// The robot's pose from what it measures (IMU orientation, encoders, the accelerometer where it
/// has one): the base placed by the leg odometry of [`crate::estimator`], the same estimate F
/// reads. For logs written without a simulator's state (a deployment, a replay of a robot's log).
pub struct Measured {
    bodies: Bodies,
    kinematics: crate::estimator::Kinematics,
    estimator: crate::estimator::VelocityEstimator,
}

impl Measured {
    /// For `robot` at control period `dt` (s).
    pub fn new(robot: &RobotModel, dt: f64) -> Self {
        let kinematics = crate::estimator::Kinematics::new(robot);
        let estimator =
            crate::estimator::VelocityEstimator::new(0.2, dt, kinematics.foot_stand_height);
        Self {
            bodies: Bodies::new(&robot.model, robot),
            kinematics,
            estimator,
        }
    }

    /// The scene message of the robot's geometry.
    pub fn scene(&self) -> &Value {
        self.bodies.scene()
    }

    /// One control step: the estimated base position (m, world) for `quat`, `acc` and the joint
    /// angles `joints` (policy order).
    pub fn base_pos(&mut self, quat: [f64; 4], acc: Option<[f64; 3]>, joints: &[f64]) -> [f64; 3] {
        let offsets = self.kinematics.feet_offsets(quat, joints).to_vec();
        self.estimator.update(quat, acc, &offsets, None).base_pos
    }

    /// One control step as a `foxglove.FrameTransforms` at time `t`.
    pub fn transforms(
        &mut self,
        t: f64,
        quat: [f64; 4],
        acc: Option<[f64; 3]>,
        joints: &[f64],
    ) -> Value {
        // The estimate ran the robot's kinematics with the base at the origin: the world's poses
        // are those shifted by the estimated base position.
        let pos = self.base_pos(quat, acc, joints);
        self.bodies.transforms(t, self.kinematics.data(), pos)
    }
}
