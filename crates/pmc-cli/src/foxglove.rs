//! The channels of Foxglove's well-known schemas, so that Foxglove's 3D panel draws the robot:
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/tf` | `foxglove.FrameTransforms` | every frame of [`FRAMES`], one message every `Trace::stride`-th reference sample (`[output] rate`) |
//! | `/scene` | `foxglove.SceneUpdate` | the robot drawn from its parameters (at t = 0), then the four screws coloured by `|tau|` / peak torque at instants of `/tf`, at most [`SCENE_RATE`] per second |
//! | `/reference/gripper_pose` | `foxglove.PoseInFrame` | the reference gripper pose in `world` |
//! | `/sim/tf` | `foxglove.FrameTransforms` | with `[controller]`: the frames of the simulated robot (forward kinematics of the plant's motor angles), named with [`SIM_PREFIX`] (`sim/base` in `world`, `sim/nut_1` in `sim/base`, ..), at the `/sim/*` stride |
//! | `/sim/scene` | `foxglove.SceneUpdate` | with `[controller]`: the simulated robot's bodies, translucent, in the `sim/` frames (at t = 0; they follow their frames), then its screws coloured by the applied torque over the peak, at most [`SCENE_RATE`] per second |
//! | `/sim/gripper_pose` | `foxglove.PoseInFrame` | the simulated gripper pose (forward kinematics of the plant's motor angles), with `[controller]` |
//! | `/log` | `foxglove.Log` | the limit violations of the summary, at their times |
//!
//! Messages are JSON (`message_encoding = "json"`), which Foxglove accepts for its well-known
//! schemas; each channel's schema is a JSON Schema (`jsonschema`) written here for the fields pmc
//! writes, with the names and types of Foxglove's message definitions. This keeps the `foxglove`
//! SDK crate (protobuf, a WebSocket server, TLS by default) out of the build.
//!
//! Quaternions: from `phi` about +Z for the poses, from each body's rotation matrix
//! ([`pmc_dyn::bodies::BodyPose::rotation`]) for the frames. Every frame transform is the pose of
//! the child in its parent, so composing `world -> base -> nut_1 -> arm_1 -> forearm_1 -> collar_1
//! -> peppermill -> gripper` gives the gripper pose.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use serde::Serialize;
use serde_json::{json, Value};

use pmc_dyn::BodySet;
use pmc_kin::{Configuration, Kinematics, PmcParams, TrajectoryError};

use crate::channels::{repeated, timeline, Repeat};
use crate::error::CliError;
use crate::mcap_out::{nanoseconds, Encoded, Timestamp};
use crate::pipeline::Report;
use crate::MOTOR_IDS;

/// The frames, child and parent, in the order of a `/tf` message. `world` is the root.
pub const FRAMES: [(&str, &str); 15] = [
    ("base", "world"),
    ("screw_1L", "base"),
    ("screw_1R", "base"),
    ("screw_2L", "base"),
    ("screw_2R", "base"),
    ("nut_1", "base"),
    ("nut_2", "base"),
    ("arm_1", "nut_1"),
    ("arm_2", "nut_2"),
    ("forearm_1", "arm_1"),
    ("forearm_2", "arm_2"),
    ("collar_1", "forearm_1"),
    ("collar_2", "forearm_2"),
    ("peppermill", "collar_1"),
    ("gripper", "peppermill"),
];

/// Drawing sizes that the robot's parameters do not give (m): screws 0.40 m long (as in
/// `robots/pmc.toml`), the two screws of a drive either side of its axis.
pub mod drawing {
    /// Length of a screw.
    pub const SCREW_LENGTH: f64 = 0.40;
    /// Diameter of a screw.
    pub const SCREW_DIAMETER: f64 = 0.016;
    /// Distance of each screw from its drive axis, along `a_i`.
    pub const SCREW_OFFSET: f64 = 0.05;
    /// Nut assembly: a cylinder about the drive axis, diameter and length.
    pub const NUT: [f64; 2] = [0.07, 0.06];
    /// Arm cross-section (square).
    pub const ARM_WIDTH: f64 = 0.03;
    /// Forearm cross-section (square).
    pub const FOREARM_WIDTH: f64 = 0.02;
    /// Collar sphere diameter.
    pub const COLLAR: f64 = 0.04;
    /// Peppermill rod diameter.
    pub const ROD_DIAMETER: f64 = 0.025;
    /// Gripper cube edge.
    pub const GRIPPER: f64 = 0.04;
}

/// A rigid transform: a rotation and a translation (world or parent frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    /// Origin (m).
    pub origin: Vector3<f64>,
    /// Orientation.
    pub rotation: Matrix3<f64>,
}

impl Frame {
    /// `self^-1 * child`: the pose of `child` in this frame.
    pub fn relative(&self, child: &Frame) -> Frame {
        let rt = self.rotation.transpose();
        Frame {
            origin: rt * (child.origin - self.origin),
            rotation: rt * child.rotation,
        }
    }
}

/// Rotation about the drive axis `e` by `angle`.
fn about(e: Vector3<f64>, angle: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(e), angle).matrix()
}

/// The world pose of every frame of [`FRAMES`] (same order) at a configuration.
pub fn world_frames(bodies: &BodySet, cfg: &Configuration) -> [Frame; 15] {
    let poses = bodies.poses(cfg);
    let frame = |i: usize| Frame {
        origin: poses[i].origin,
        rotation: poses[i].rotation,
    };
    let l = bodies.kin.l;
    let collar = |i: usize| Frame {
        origin: poses[8 + i].origin + poses[8 + i].rotation * Vector3::new(0.0, l, 0.0),
        rotation: Matrix3::identity(),
    };
    let screw = |b: usize| {
        let drive = b / 2;
        let (e, _, a) = pmc_dyn::bodies::limb_axes(drive);
        let side = if b.is_multiple_of(2) { 1.0 } else { -1.0 };
        let height = bodies.kin.limbs[drive].axis_height;
        Frame {
            origin: a * (side * drawing::SCREW_OFFSET) + Vector3::z() * height,
            rotation: about(e, cfg.psi[b]),
        }
    };
    [
        Frame {
            origin: Vector3::zeros(),
            rotation: Matrix3::identity(),
        },
        screw(0),
        screw(1),
        screw(2),
        screw(3),
        frame(4),
        frame(5),
        frame(6),
        frame(7),
        frame(8),
        frame(9),
        collar(0),
        collar(1),
        frame(10),
        frame(10),
    ]
}

/// The transform of every frame of [`FRAMES`] in its parent.
pub fn relative_frames(world: &[Frame; 15]) -> [Frame; 15] {
    let index = |name: &str| FRAMES.iter().position(|(c, _)| *c == name);
    let identity = Frame {
        origin: Vector3::zeros(),
        rotation: Matrix3::identity(),
    };
    let mut out = *world;
    for (k, (_, parent)) in FRAMES.iter().enumerate() {
        let p = index(parent).map_or(identity, |j| world[j]);
        out[k] = p.relative(&world[k]);
    }
    out
}

// ---------------------------------------------------------------- messages

#[derive(Clone, Copy, Serialize)]
struct V3 {
    x: f64,
    y: f64,
    z: f64,
}

impl From<Vector3<f64>> for V3 {
    fn from(v: Vector3<f64>) -> Self {
        V3 {
            x: v.x,
            y: v.y,
            z: v.z,
        }
    }
}

#[derive(Clone, Copy, Serialize)]
struct Quat {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

impl Quat {
    const IDENTITY: Quat = Quat {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };
    fn from_matrix(m: &Matrix3<f64>) -> Quat {
        let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*m));
        Quat {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        }
    }
    /// Rotation by `phi` about +Z.
    fn about_z(phi: f64) -> Quat {
        let (s, c) = (0.5 * phi).sin_cos();
        Quat {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }
    }
}

#[derive(Clone, Copy, Serialize)]
struct PoseMsg {
    position: V3,
    orientation: Quat,
}

impl PoseMsg {
    fn at(x: f64, y: f64, z: f64, orientation: Quat) -> Self {
        PoseMsg {
            position: V3 { x, y, z },
            orientation,
        }
    }
}

#[derive(Clone, Copy, Serialize)]
struct Color {
    r: f64,
    g: f64,
    b: f64,
    a: f64,
}

#[derive(Serialize)]
struct FrameTransform<'a> {
    timestamp: Timestamp,
    parent_frame_id: &'a str,
    child_frame_id: &'a str,
    translation: V3,
    rotation: Quat,
}

#[derive(Serialize)]
struct FrameTransforms<'a> {
    transforms: Vec<FrameTransform<'a>>,
}

#[derive(Serialize)]
struct PoseInFrame<'a> {
    timestamp: Timestamp,
    frame_id: &'a str,
    pose: PoseMsg,
}

#[derive(Serialize)]
struct Log<'a> {
    timestamp: Timestamp,
    level: u8,
    message: String,
    name: &'a str,
    file: &'a str,
    line: u32,
}

#[derive(Serialize)]
struct Duration {
    sec: i64,
    nsec: u32,
}

#[derive(Serialize)]
struct KeyValue {
    key: String,
    value: String,
}

#[derive(Serialize)]
struct Cube {
    pose: PoseMsg,
    size: V3,
    color: Color,
}

#[derive(Serialize)]
struct Cylinder {
    pose: PoseMsg,
    size: V3,
    bottom_scale: f64,
    top_scale: f64,
    color: Color,
}

#[derive(Serialize)]
struct Line {
    #[serde(rename = "type")]
    kind: u8,
    pose: PoseMsg,
    thickness: f64,
    scale_invariant: bool,
    points: Vec<V3>,
    color: Color,
    colors: Vec<Color>,
    indices: Vec<u32>,
}

/// A scene entity; the primitive kinds pmc does not use are written as empty arrays.
#[derive(Serialize)]
struct Entity {
    timestamp: Timestamp,
    frame_id: String,
    id: String,
    lifetime: Duration,
    frame_locked: bool,
    metadata: Vec<KeyValue>,
    arrows: [(); 0],
    cubes: Vec<Cube>,
    spheres: Vec<Cube>,
    cylinders: Vec<Cylinder>,
    lines: Vec<Line>,
    triangles: [(); 0],
    texts: [(); 0],
    models: [(); 0],
}

impl Entity {
    fn new(timestamp: Timestamp, frame_id: &str, id: &str, what: &str) -> Self {
        Entity {
            timestamp,
            frame_id: frame_id.into(),
            id: id.into(),
            lifetime: Duration { sec: 0, nsec: 0 },
            frame_locked: true,
            metadata: vec![KeyValue {
                key: "what".into(),
                value: what.into(),
            }],
            arrows: [],
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: [],
            texts: [],
            models: [],
        }
    }
}

#[derive(Serialize)]
struct SceneUpdate {
    deletions: [(); 0],
    entities: Vec<Entity>,
}

// ---------------------------------------------------------------- the scene

const GREY: Color = Color {
    r: 0.6,
    g: 0.6,
    b: 0.65,
    a: 1.0,
};
const STEEL: Color = Color {
    r: 0.45,
    g: 0.5,
    b: 0.55,
    a: 1.0,
};
const ORANGE: Color = Color {
    r: 0.95,
    g: 0.55,
    b: 0.1,
    a: 1.0,
};
const BLUE: Color = Color {
    r: 0.2,
    g: 0.45,
    b: 0.9,
    a: 1.0,
};

/// Colour of a motor at `ratio = |tau| / peak torque`: green at 0, yellow at 0.5, red at 1,
/// magenta above 1 (beyond the rating).
pub fn torque_color(ratio: f64) -> [f64; 4] {
    if !(ratio <= 1.0) {
        return [1.0, 0.0, 1.0, 1.0];
    }
    let r = ratio.max(0.0);
    [(2.0 * r).min(1.0), (2.0 * (1.0 - r)).min(1.0), 0.1, 1.0]
}

fn color(c: [f64; 4]) -> Color {
    Color {
        r: c[0],
        g: c[1],
        b: c[2],
        a: c[3],
    }
}

/// Orientation that turns a cylinder's axis (+Z) onto the world axis `e` (+X or +Y).
fn cylinder_along(e: &Vector3<f64>) -> Quat {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    if e.x.abs() > 0.5 {
        Quat {
            x: 0.0,
            y: h,
            z: 0.0,
            w: h,
        }
    } else {
        Quat {
            x: -h,
            y: 0.0,
            z: 0.0,
            w: h,
        }
    }
}

/// The screw entity of motor `m` with its torque ratio.
fn screw_entity(ts: Timestamp, m: usize, ratio: f64) -> Entity {
    let (e, _, _) = pmc_dyn::bodies::limb_axes(m / 2);
    let name = pmc_dyn::BODY_NAMES[m];
    let mut ent = Entity::new(
        ts,
        name,
        name,
        &format!(
            "screw {} with its motor, coloured by |tau| / peak torque",
            MOTOR_IDS[m]
        ),
    );
    ent.cylinders.push(Cylinder {
        pose: PoseMsg {
            position: V3 {
                x: 0.0,
                y: 0.0,
                z: 0.0,
            },
            orientation: cylinder_along(&e),
        },
        size: V3 {
            x: drawing::SCREW_DIAMETER,
            y: drawing::SCREW_DIAMETER,
            z: drawing::SCREW_LENGTH,
        },
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: color(torque_color(ratio)),
    });
    ent
}

/// The whole robot at t = 0: one entity per body (named as [`pmc_dyn::BODY_NAMES`], in the
/// body's frame), the base, the collars, the gripper, the path (a line strip of the reference
/// positions, world frame) and the workspace (the path's bounding box, a line list).
fn scene(robot: &PmcParams, path: &[[f64; 3]], ratios: &[f64; 4], ts: Timestamp) -> Vec<Entity> {
    let g = &robot.geometry;
    let origin = V3 {
        x: 0.0,
        y: 0.0,
        z: 0.0,
    };
    let mut out: Vec<Entity> = (0..4).map(|m| screw_entity(ts, m, ratios[m])).collect();
    for i in 0..2 {
        let (e, _, _) = pmc_dyn::bodies::limb_axes(i);
        let name = pmc_dyn::BODY_NAMES[4 + i];
        let mut nut = Entity::new(
            ts,
            name,
            name,
            "nut assembly: both nuts, pulleys, belt and the strain-wave gear's input",
        );
        nut.cylinders.push(Cylinder {
            pose: PoseMsg {
                position: origin,
                orientation: cylinder_along(&e),
            },
            size: V3 {
                x: drawing::NUT[0],
                y: drawing::NUT[0],
                z: drawing::NUT[1],
            },
            bottom_scale: 1.0,
            top_scale: 1.0,
            color: STEEL,
        });
        out.push(nut);
    }
    // Links: a box along the frame's second axis (the link direction), of the link's length.
    for (first, length, width, what, c) in [
        (6, g.r, drawing::ARM_WIDTH, "arm", BLUE),
        (8, g.l, drawing::FOREARM_WIDTH, "forearm", ORANGE),
    ] {
        for i in 0..2 {
            let name = pmc_dyn::BODY_NAMES[first + i];
            let mut link = Entity::new(ts, name, name, &format!("{what} {}, {length} m", i + 1));
            link.cubes.push(Cube {
                pose: PoseMsg::at(0.0, 0.5 * length, 0.0, Quat::IDENTITY),
                size: V3 {
                    x: width,
                    y: length,
                    z: width,
                },
                color: c,
            });
            out.push(link);
        }
    }
    // The rod spans both collars over a full turn of phi either way: their heights are
    // z_c -+ q phi / (2 pi) plus the collar offsets.
    let reach = robot
        .limb
        .iter()
        .map(|l| l.collar_offset[1].abs())
        .fold(0.0, f64::max);
    let rod = 2.0 * (reach + 0.5 * g.q) + 0.1;
    let mut pm = Entity::new(
        ts,
        "peppermill",
        pmc_dyn::BODY_NAMES[10],
        "peppermill: the gripper rod with its two coaxial screws (+q, -q)",
    );
    pm.cylinders.push(Cylinder {
        pose: PoseMsg::at(0.0, 0.0, 0.0, Quat::IDENTITY),
        size: V3 {
            x: drawing::ROD_DIAMETER,
            y: drawing::ROD_DIAMETER,
            z: rod,
        },
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: GREY,
    });
    out.push(pm);
    for i in 0..2 {
        let name = format!("collar_{}", i + 1);
        let mut collar = Entity::new(ts, &name, &name, "collar: the forearm's joint on the rod");
        collar.spheres.push(Cube {
            pose: PoseMsg::at(0.0, 0.0, 0.0, Quat::IDENTITY),
            size: V3 {
                x: drawing::COLLAR,
                y: drawing::COLLAR,
                z: drawing::COLLAR,
            },
            color: ORANGE,
        });
        out.push(collar);
    }
    let c = robot.payload.com;
    let mut gripper = Entity::new(
        ts,
        "gripper",
        "gripper",
        "gripper and part, at the payload's centre of mass",
    );
    gripper.cubes.push(Cube {
        pose: PoseMsg::at(c[0], c[1], c[2], Quat::IDENTITY),
        size: V3 {
            x: drawing::GRIPPER,
            y: drawing::GRIPPER,
            z: drawing::GRIPPER,
        },
        color: Color {
            r: 0.2,
            g: 0.8,
            b: 0.3,
            a: 1.0,
        },
    });
    out.push(gripper);
    let mut base = Entity::new(ts, "base", "base", "base: the two drive axes");
    for i in 0..2 {
        let (e, _, _) = pmc_dyn::bodies::limb_axes(i);
        let h = robot.limb[i].axis_height;
        base.lines.push(Line {
            kind: 2,
            pose: PoseMsg::at(0.0, 0.0, 0.0, Quat::IDENTITY),
            thickness: 0.004,
            scale_invariant: false,
            points: vec![
                (e * (-0.5 * drawing::SCREW_LENGTH) + Vector3::z() * h).into(),
                (e * (0.5 * drawing::SCREW_LENGTH) + Vector3::z() * h).into(),
            ],
            color: GREY,
            colors: Vec::new(),
            indices: Vec::new(),
        });
    }
    out.push(base);
    let mut strip = Entity::new(ts, "world", "path", "reference path of the gripper");
    strip.lines.push(Line {
        kind: 0,
        pose: PoseMsg::at(0.0, 0.0, 0.0, Quat::IDENTITY),
        thickness: 0.003,
        scale_invariant: false,
        points: path
            .iter()
            .map(|p| V3 {
                x: p[0],
                y: p[1],
                z: p[2],
            })
            .collect(),
        color: Color {
            r: 0.9,
            g: 0.9,
            b: 0.2,
            a: 1.0,
        },
        colors: Vec::new(),
        indices: Vec::new(),
    });
    out.push(strip);
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in path {
        for j in 0..3 {
            lo[j] = lo[j].min(p[j]);
            hi[j] = hi[j].max(p[j]);
        }
    }
    if path.is_empty() {
        (lo, hi) = ([0.0; 3], [0.0; 3]);
    }
    let corner = |b: usize| V3 {
        x: if b & 1 == 0 { lo[0] } else { hi[0] },
        y: if b & 2 == 0 { lo[1] } else { hi[1] },
        z: if b & 4 == 0 { lo[2] } else { hi[2] },
    };
    let edges: Vec<V3> = (0..8usize)
        .flat_map(|b| [1usize, 2, 4].into_iter().map(move |bit| (b, bit)))
        .filter(|(b, bit)| b & bit == 0)
        .flat_map(|(b, bit)| [corner(b), corner(b | bit)])
        .collect();
    let mut ws = Entity::new(
        ts,
        "world",
        "workspace",
        "workspace of the cycle: the bounding box of the reference path",
    );
    ws.lines.push(Line {
        kind: 2,
        pose: PoseMsg::at(0.0, 0.0, 0.0, Quat::IDENTITY),
        thickness: 0.001,
        scale_invariant: false,
        points: edges,
        color: Color {
            r: 0.7,
            g: 0.7,
            b: 0.7,
            a: 0.6,
        },
        colors: Vec::new(),
        indices: Vec::new(),
    });
    out.push(ws);
    out
}

// ---------------------------------------------------------------- the channels

/// Most colour updates of the screws on `/scene` per second of trace time (the screen's rate;
/// a torque changes little in 10 ms), unless `[output] full_rate`.
pub const SCENE_RATE: f64 = 100.0;

/// Prefix of the simulated robot's frames on `/sim/tf` (`sim/base` .. `sim/gripper`); the
/// root, `world`, is shared with the reference robot.
pub const SIM_PREFIX: &str = "sim/";

/// The frame names of the simulated robot, child and parent, in the order of [`FRAMES`].
pub fn sim_frames() -> Vec<(String, String)> {
    let name = |f: &str| {
        if f == "world" {
            f.to_string()
        } else {
            format!("{SIM_PREFIX}{f}")
        }
    };
    FRAMES.iter().map(|(c, p)| (name(c), name(p))).collect()
}

/// One `/tf` message: the transform of every frame `names[k]` (child, parent) is `relative[k]`.
fn transforms_message<'a>(
    names: impl Iterator<Item = (&'a str, &'a str)>,
    relative: &[Frame; 15],
    ts: Timestamp,
) -> Result<Vec<u8>, CliError> {
    let transforms = names
        .zip(relative)
        .map(|((child, parent), f)| FrameTransform {
            timestamp: ts,
            parent_frame_id: parent,
            child_frame_id: child,
            translation: f.origin.into(),
            rotation: Quat::from_matrix(&f.rotation),
        })
        .collect();
    Ok(serde_json::to_vec(&FrameTransforms { transforms })?)
}

/// The simulated robot's bodies: the scene's entities in body frames (not the path and the
/// workspace, drawn in `world`), in the `sim/` frames, with ids prefixed likewise, translucent.
fn sim_scene(robot: &PmcParams, ratios: &[f64; 4], ts: Timestamp) -> Vec<Entity> {
    scene(robot, &[], ratios, ts)
        .into_iter()
        .filter(|e| e.frame_id != "world")
        .map(|mut e| {
            e.frame_id = format!("{SIM_PREFIX}{}", e.frame_id);
            e.id = format!("{SIM_PREFIX}{}", e.id);
            for c in e
                .cubes
                .iter_mut()
                .chain(e.spheres.iter_mut())
                .map(|c| &mut c.color)
                .chain(e.cylinders.iter_mut().map(|c| &mut c.color))
                .chain(e.lines.iter_mut().map(|l| &mut l.color))
            {
                c.a = SIM_ALPHA;
            }
            e
        })
        .collect()
}

/// Opacity of the simulated robot's bodies, drawn over the reference robot.
const SIM_ALPHA: f64 = 0.45;

/// The Foxglove channels of a report (see the module documentation), on the trace's timeline
/// ([`crate::channels::timeline`]).
pub fn encoded(report: &Report) -> Result<Vec<Encoded>, CliError> {
    let trace = &report.trace;
    let robot = &trace.robot;
    let kin = Kinematics::new(robot);
    let bodies = BodySet::new(robot);
    let cart = &trace.cartesian;
    let t = cart.t();
    let repeat: Repeat = timeline(trace);
    let peak = robot.motor.peak_torque;
    // The frames at the samples written only (every `stride`-th), indexed by `k / stride`.
    let stride = trace.stride.max(1);
    let relative = (0..cart.x().len())
        .step_by(stride)
        .map(|k| {
            kin.configuration(&cart.x()[k])
                .map(|c| relative_frames(&world_frames(&bodies, &c)))
                .map_err(|source| TrajectoryError::Kinematics {
                    index: k,
                    t: t[k],
                    source,
                })
        })
        .collect::<Result<Vec<[Frame; 15]>, _>>()?;
    let ratios: Vec<[f64; 4]> = trace
        .torques
        .iter()
        .map(|b| std::array::from_fn(|m| b.total[m].abs() / peak))
        .collect();

    // The screws' colours every `recolour`-th frame: at most SCENE_RATE per second (all with
    // full_rate).
    let recolour = if report.scenario.output.full_rate {
        1
    } else {
        crate::channels::rate_stride(t, Some(SCENE_RATE)).div_ceil(stride)
    };
    let (mut tf, mut scene_msgs, mut poses) = (Vec::new(), Vec::new(), Vec::new());
    for s in repeated(t, trace.stride, repeat) {
        let ns = nanoseconds(s.time)?;
        let ts = Timestamp::from_ns(ns);
        tf.push((
            ns,
            transforms_message(FRAMES.iter().copied(), &relative[s.k / stride], ts)?,
        ));
        let x = &cart.x()[s.k];
        poses.push((
            ns,
            serde_json::to_vec(&PoseInFrame {
                timestamp: ts,
                frame_id: "world",
                pose: PoseMsg::at(x[0], x[1], x[2], Quat::about_z(x[3])),
            })?,
        ));
        let entities = if s.sequence == 0 {
            let path: Vec<[f64; 3]> = cart.x().iter().map(|x| [x[0], x[1], x[2]]).collect();
            scene(robot, &path, &ratios[s.k], ts)
        } else if (s.k / stride).is_multiple_of(recolour) {
            (0..4)
                .map(|m| screw_entity(ts, m, ratios[s.k][m]))
                .collect()
        } else {
            continue;
        };
        scene_msgs.push((
            ns,
            serde_json::to_vec(&SceneUpdate {
                deletions: [],
                entities,
            })?,
        ));
    }
    let mut out = vec![
        Encoded {
            topic: "/tf",
            schema_name: "foxglove.FrameTransforms",
            schema: frame_transforms_schema(),
            messages: tf,
        },
        Encoded {
            topic: "/scene",
            schema_name: "foxglove.SceneUpdate",
            schema: scene_update_schema(),
            messages: scene_msgs,
        },
        Encoded {
            topic: "/reference/gripper_pose",
            schema_name: "foxglove.PoseInFrame",
            schema: pose_in_frame_schema(),
            messages: poses,
        },
    ];
    if let Some(sim) = &trace.simulation {
        let h = &sim.history;
        let names = sim_frames();
        let mut sim_tf = Vec::new();
        for s in repeated(&h.t, sim.stride, Repeat::ONCE) {
            let ns = nanoseconds(s.time)?;
            let cfg = kin
                .forward(&h.psi[s.k])
                .map_err(|source| TrajectoryError::Kinematics {
                    index: s.k,
                    t: s.time,
                    source,
                })?;
            let rel = relative_frames(&world_frames(&bodies, &cfg));
            let pairs = names.iter().map(|(c, p)| (c.as_str(), p.as_str()));
            sim_tf.push((ns, transforms_message(pairs, &rel, Timestamp::from_ns(ns))?));
        }
        out.push(Encoded {
            topic: "/sim/tf",
            schema_name: "foxglove.FrameTransforms",
            schema: frame_transforms_schema(),
            messages: sim_tf,
        });
        // The simulated bodies at t = 0, then their screws recoloured by the applied torque,
        // at most SCENE_RATE per second, like /scene.
        let recolour = if report.scenario.output.full_rate {
            1
        } else {
            crate::channels::rate_stride(&h.t, Some(SCENE_RATE)).div_ceil(sim.stride.max(1))
        };
        let mut sim_scene_msgs = Vec::new();
        for (i, s) in repeated(&h.t, sim.stride, Repeat::ONCE).enumerate() {
            if !i.is_multiple_of(recolour) {
                continue;
            }
            let ns = nanoseconds(s.time)?;
            let ratios: [f64; 4] = std::array::from_fn(|m| h.tau[s.k][m].abs() / peak);
            let mut entities = sim_scene(robot, &ratios, Timestamp::from_ns(ns));
            if i > 0 {
                entities.retain(|e| e.id.starts_with(&format!("{SIM_PREFIX}screw_")));
            }
            sim_scene_msgs.push((
                ns,
                serde_json::to_vec(&SceneUpdate {
                    deletions: [],
                    entities,
                })?,
            ));
        }
        out.push(Encoded {
            topic: "/sim/scene",
            schema_name: "foxglove.SceneUpdate",
            schema: scene_update_schema(),
            messages: sim_scene_msgs,
        });
        let mut msgs = Vec::new();
        for s in repeated(&h.t, sim.stride, Repeat::ONCE) {
            let ns = nanoseconds(s.time)?;
            let x = &h.pose[s.k];
            msgs.push((
                ns,
                serde_json::to_vec(&PoseInFrame {
                    timestamp: Timestamp::from_ns(ns),
                    frame_id: "world",
                    pose: PoseMsg::at(x[0], x[1], x[2], Quat::about_z(x[3])),
                })?,
            ));
        }
        out.push(Encoded {
            topic: "/sim/gripper_pose",
            schema_name: "foxglove.PoseInFrame",
            schema: pose_in_frame_schema(),
            messages: msgs,
        });
    }
    let mut logs = Vec::new();
    for (section, v) in report.summary.violations() {
        let ns = nanoseconds(v.t.max(0.0))?;
        logs.push((
            ns,
            serde_json::to_vec(&Log {
                timestamp: Timestamp::from_ns(ns),
                level: 3,
                message: format!("{section}: {v}"),
                name: "pmc",
                file: "",
                line: 0,
            })?,
        ));
    }
    logs.sort_by_key(|(ns, _)| *ns);
    out.push(Encoded {
        topic: "/log",
        schema_name: "foxglove.Log",
        schema: log_schema(),
        messages: logs,
    });
    Ok(out)
}

// ---------------------------------------------------------------- JSON Schemas

/// JSON Schema of Foxglove's `time`, `{"sec", "nsec"}`.
pub fn time_schema(description: &str) -> Value {
    json!({
        "type": "object",
        "title": "time",
        "description": description,
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
        "required": ["sec", "nsec"],
    })
}

fn object(title: &str, description: &str, properties: Value) -> Value {
    let required: Vec<String> = properties
        .as_object()
        .map(|m| m.keys().cloned().collect())
        .unwrap_or_default();
    json!({
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": required,
    })
}

fn numbers(title: &str, description: &str, keys: &[&str]) -> Value {
    let props: serde_json::Map<String, Value> = keys
        .iter()
        .map(|k| (k.to_string(), json!({"type": "number"})))
        .collect();
    object(title, description, Value::Object(props))
}

fn vector3(description: &str) -> Value {
    numbers("foxglove.Vector3", description, &["x", "y", "z"])
}

fn quaternion(description: &str) -> Value {
    numbers("foxglove.Quaternion", description, &["x", "y", "z", "w"])
}

fn color_schema() -> Value {
    numbers(
        "foxglove.Color",
        "RGBA, each between 0 and 1",
        &["r", "g", "b", "a"],
    )
}

fn pose_schema(description: &str) -> Value {
    object(
        "foxglove.Pose",
        description,
        json!({
            "position": vector3("position (m)"),
            "orientation": quaternion("orientation"),
        }),
    )
}

fn array(items: Value) -> Value {
    json!({"type": "array", "items": items})
}

fn frame_transform_schema() -> Value {
    object(
        "foxglove.FrameTransform",
        "a transform between two reference frames",
        json!({
            "timestamp": time_schema("timestamp of the transform"),
            "parent_frame_id": {"type": "string"},
            "child_frame_id": {"type": "string"},
            "translation": vector3("translation of the child frame's origin in the parent frame (m)"),
            "rotation": quaternion("rotation of the child frame in the parent frame"),
        }),
    )
}

fn schema_root(mut v: Value) -> Value {
    if let Some(m) = v.as_object_mut() {
        m.insert(
            "$schema".into(),
            json!("https://json-schema.org/draft/2020-12/schema"),
        );
    }
    v
}

/// `foxglove.FrameTransforms`.
pub fn frame_transforms_schema() -> Value {
    schema_root(object(
        "foxglove.FrameTransforms",
        "the transform of every frame of the robot in its parent, at one instant",
        json!({"transforms": array(frame_transform_schema())}),
    ))
}

/// `foxglove.PoseInFrame`.
pub fn pose_in_frame_schema() -> Value {
    schema_root(object(
        "foxglove.PoseInFrame",
        "the gripper pose (pose point x_c, y_c, z_c; phi about +Z) in a frame",
        json!({
            "timestamp": time_schema("timestamp of the pose"),
            "frame_id": {"type": "string"},
            "pose": pose_schema("the pose"),
        }),
    ))
}

/// `foxglove.Log`.
pub fn log_schema() -> Value {
    schema_root(object(
        "foxglove.Log",
        "a limit violation or a warning, at its time",
        json!({
            "timestamp": time_schema("time of the event"),
            "level": {"type": "integer", "description": "0 unknown, 1 debug, 2 info, 3 warning, 4 error, 5 fatal", "minimum": 0, "maximum": 5},
            "message": {"type": "string"},
            "name": {"type": "string"},
            "file": {"type": "string"},
            "line": {"type": "integer", "minimum": 0},
        }),
    ))
}

/// `foxglove.SceneUpdate`, for the primitives pmc writes (cubes, spheres, cylinders, lines).
pub fn scene_update_schema() -> Value {
    let empty = json!({"type": "array", "maxItems": 0});
    let cube = |title: &str| {
        object(
            title,
            "a box or an ellipsoid",
            json!({"pose": pose_schema("centre and orientation"), "size": vector3("size along each axis (m)"), "color": color_schema()}),
        )
    };
    let cylinder = object(
        "foxglove.CylinderPrimitive",
        "a cylinder along its local z axis",
        json!({
            "pose": pose_schema("centre and orientation"),
            "size": vector3("diameters along x and y, height along z (m)"),
            "bottom_scale": {"type": "number"},
            "top_scale": {"type": "number"},
            "color": color_schema(),
        }),
    );
    let line = object(
        "foxglove.LinePrimitive",
        "a line strip (0), loop (1) or list (2)",
        json!({
            "type": {"type": "integer", "minimum": 0, "maximum": 2},
            "pose": pose_schema("origin of the points"),
            "thickness": {"type": "number"},
            "scale_invariant": {"type": "boolean"},
            "points": array(vector3("a point (m)")),
            "color": color_schema(),
            "colors": array(color_schema()),
            "indices": array(json!({"type": "integer", "minimum": 0})),
        }),
    );
    let entity = object(
        "foxglove.SceneEntity",
        "one part of the robot, drawn in its frame",
        json!({
            "timestamp": time_schema("timestamp of the entity"),
            "frame_id": {"type": "string"},
            "id": {"type": "string"},
            "lifetime": object("duration", "zero: until replaced", json!({"sec": {"type": "integer"}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}})),
            "frame_locked": {"type": "boolean"},
            "metadata": array(object("foxglove.KeyValuePair", "a key and its value", json!({"key": {"type": "string"}, "value": {"type": "string"}}))),
            "arrows": empty.clone(),
            "cubes": array(cube("foxglove.CubePrimitive")),
            "spheres": array(cube("foxglove.SpherePrimitive")),
            "cylinders": array(cylinder),
            "lines": array(line),
            "triangles": empty.clone(),
            "texts": empty.clone(),
            "models": empty.clone(),
        }),
    );
    schema_root(object(
        "foxglove.SceneUpdate",
        "the robot drawn from its parameters, or an update of its motors' colours",
        json!({"deletions": empty, "entities": array(entity)}),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_chain_composes_to_the_gripper_pose() {
        let robot = PmcParams::default();
        let kin = Kinematics::new(&robot);
        let bodies = BodySet::new(&robot);
        let chain = [
            "base",
            "nut_1",
            "arm_1",
            "forearm_1",
            "collar_1",
            "peppermill",
            "gripper",
        ];
        for x in [
            pmc_kin::Pose::new(0.0, 0.0, -0.45, 0.0),
            pmc_kin::Pose::new(0.1, -0.05, -0.5, 1.2),
            pmc_kin::Pose::new(-0.12, 0.08, -0.42, -2.5),
        ] {
            let cfg = kin.configuration(&x).unwrap();
            let rel = relative_frames(&world_frames(&bodies, &cfg));
            let mut acc = Frame {
                origin: Vector3::zeros(),
                rotation: Matrix3::identity(),
            };
            let mut parent = "world";
            for name in chain {
                let k = FRAMES.iter().position(|(c, _)| *c == name).unwrap();
                assert_eq!(FRAMES[k].1, parent);
                acc = Frame {
                    origin: acc.origin + acc.rotation * rel[k].origin,
                    rotation: acc.rotation * rel[k].rotation,
                };
                parent = name;
            }
            let want = Vector3::new(x[0], x[1], x[2]);
            assert!((acc.origin - want).norm() < 1e-12, "{x}");
            let q = Quat::from_matrix(&acc.rotation);
            let phi = 2.0 * q.z.atan2(q.w);
            let d = (phi - x[3] + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
                - std::f64::consts::PI;
            assert!(d.abs() < 1e-12 && q.x.abs() < 1e-12 && q.y.abs() < 1e-12);
            // The collar is at the forearm's length from the elbow.
            assert!((rel[11].origin.norm() - robot.geometry.l).abs() < 1e-12);
        }
    }

    /// Compose the transforms of a `/tf` message along `chain` (child names, from the root's
    /// child down), checking each parent.
    fn compose(message: &[u8], chain: &[String], root: &str) -> Frame {
        let v: Value = serde_json::from_slice(message).unwrap();
        let transforms = v["transforms"].as_array().unwrap();
        let mut acc = Frame {
            origin: Vector3::zeros(),
            rotation: Matrix3::identity(),
        };
        let mut parent = root.to_string();
        for name in chain {
            let tr = transforms
                .iter()
                .find(|t| t["child_frame_id"] == name.as_str())
                .unwrap();
            assert_eq!(tr["parent_frame_id"], parent.as_str());
            let f = |o: &Value, k: &str| o[k].as_f64().unwrap();
            let (t, r) = (&tr["translation"], &tr["rotation"]);
            let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                f(r, "w"),
                f(r, "x"),
                f(r, "y"),
                f(r, "z"),
            ));
            let origin = Vector3::new(f(t, "x"), f(t, "y"), f(t, "z"));
            acc = Frame {
                origin: acc.origin + acc.rotation * origin,
                rotation: acc.rotation * *q.to_rotation_matrix().matrix(),
            };
            parent = name.clone();
        }
        acc
    }

    #[test]
    fn sim_frames_compose_to_the_forward_kinematics_of_the_simulated_angles() {
        let mut s = crate::Scenario::adept_cycle(2.0, 201);
        s.dynamics.frequency_limit = false;
        s.controller = Some(pmc_ctrl::sim::ControllerSettings {
            kind: pmc_ctrl::sim::ControllerKind::Pid,
            sample_rate: 2000.0,
            ..Default::default()
        });
        // An initial error, so that the simulated robot is not the reference one.
        s.simulation = Some(pmc_ctrl::sim::SimulationSettings {
            cycles: 1,
            initial_error: [0.05, -0.04, 0.03, -0.02],
            ..Default::default()
        });
        s.output.rate = 500.0;
        let report = crate::compute(&s, &crate::pipeline::NoProgress).unwrap();
        let sim = report.trace.simulation.as_ref().unwrap();
        assert_eq!(sim.stride, 4, "2 kHz written at 500 Hz");
        let channels = encoded(&report).unwrap();
        let by_topic = |t: &str| channels.iter().find(|e| e.topic == t).unwrap();
        let sim_tf = by_topic("/sim/tf");
        let h = &sim.history;
        assert_eq!(sim_tf.messages.len(), h.t.len().div_ceil(4));
        let kin = Kinematics::new(&report.trace.robot);
        let chain: Vec<String> = [
            "base",
            "nut_1",
            "arm_1",
            "forearm_1",
            "collar_1",
            "peppermill",
            "gripper",
        ]
        .iter()
        .map(|c| format!("{SIM_PREFIX}{c}"))
        .collect();
        let mut worst: f64 = 0.0;
        let mut off_reference: f64 = 0.0;
        for (i, (ns, msg)) in sim_tf.messages.iter().enumerate() {
            let k = 4 * i;
            assert_eq!(*ns, nanoseconds(h.t[k]).unwrap());
            let acc = compose(msg, &chain, "world");
            let x = kin.forward(&h.psi[k]).unwrap().pose;
            let q = Quat::from_matrix(&acc.rotation);
            let phi = 2.0 * q.z.atan2(q.w);
            let d = (phi - x[3] + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
                - std::f64::consts::PI;
            worst = worst
                .max((acc.origin - Vector3::new(x[0], x[1], x[2])).norm())
                .max(d.abs())
                .max(q.x.abs())
                .max(q.y.abs());
            off_reference = off_reference.max((x - h.pose_ref[k]).norm());
        }
        assert!(worst < 1e-9, "{worst}");
        // The check is not vacuous: the simulated robot starts away from the reference.
        assert!(off_reference > 1e-3, "{off_reference}");
        // The reference's /tf at 500 Hz at most: 201 samples over 0.5 s (400 Hz), all written.
        assert_eq!(report.trace.stride, 1);
        assert_eq!(by_topic("/tf").messages.len(), 201);
        // The screws recoloured at most 100 times a second: every 4th frame of 400 Hz.
        assert_eq!(by_topic("/scene").messages.len(), 51);
        // The simulated bodies: one entity per body and the gripper, in sim/ frames, at t = 0;
        // then the screws at most 100 times a second (every 5th of 500 messages a second).
        let scene = &by_topic("/sim/scene").messages;
        assert_eq!(scene.len(), h.t.len().div_ceil(4).div_ceil(5));
        let v: Value = serde_json::from_slice(&scene[0].1).unwrap();
        let frames: Vec<&str> = v["entities"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e["frame_id"].as_str().unwrap())
            .collect();
        let mut want: Vec<String> = FRAMES
            .iter()
            .map(|(c, _)| format!("{SIM_PREFIX}{c}"))
            .collect();
        let mut got: Vec<String> = frames.iter().map(|f| f.to_string()).collect();
        want.sort();
        got.sort();
        assert_eq!(got, want);
        assert!(
            frames.iter().all(|f| f.starts_with(SIM_PREFIX)),
            "{frames:?}"
        );
    }

    #[test]
    fn colours() {
        assert_eq!(torque_color(0.0), [0.0, 1.0, 0.1, 1.0]);
        assert_eq!(torque_color(0.5), [1.0, 1.0, 0.1, 1.0]);
        assert_eq!(torque_color(1.0), [1.0, 0.0, 0.1, 1.0]);
        assert_eq!(torque_color(1.5), [1.0, 0.0, 1.0, 1.0]);
    }
}
