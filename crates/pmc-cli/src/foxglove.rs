//! The channels of Foxglove's well-known schemas, so that Foxglove's 3D panel draws the robot:
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/tf` | `foxglove.FrameTransforms` | every frame of [`FRAMES`], at most [`FRAME_RATE`] messages per second (on the instants of the other reference channels; Foxglove interpolates between them) |
//! | `/scene` | `foxglove.SceneUpdate` | the robot drawn from its parameters (at t = 0), then the four screws coloured by `|tau|` / peak torque at instants of `/tf`, at most [`SCENE_RATE`] per second |
//! | `/reference/gripper_pose` | `foxglove.PoseInFrame` | the reference gripper pose in `world` |
//! | `/sim/tf` | `foxglove.FrameTransforms` | with `[controller]`: the frames of the simulated robot (forward kinematics of the plant's motor angles), named with [`SIM_PREFIX`] (`sim/base` in `world`, `sim/nut_1` in `sim/base`, ..), at most [`FRAME_RATE`] per second, on instants of `/sim/*` |
//! | `/sim/scene` | `foxglove.SceneUpdate` | with `[controller]`: the simulated robot's bodies, translucent, in the `sim/` frames (at t = 0; they follow their frames), then its screws coloured by the applied torque over the peak, at most [`SCENE_RATE`] per second |
//! | `/sim/gripper_pose` | `foxglove.PoseInFrame` | the simulated gripper pose (forward kinematics of the plant's motor angles), with `[controller]` |
//! | `/log` | `foxglove.Log` | the limit violations of the summary, at their times |
//!
//! Messages are Protocol Buffers (`message_encoding = "protobuf"`), Foxglove's native encoding,
//! written by the small encoder of [`crate::protobuf`] with the field numbers of Foxglove's
//! `.proto` files; each channel's schema is Foxglove's own `FileDescriptorSet`
//! ([`crate::protobuf::FRAME_TRANSFORMS`], ..). This keeps the `foxglove` SDK crate (prost, a
//! WebSocket server, TLS by default) out of the build.
//!
//! The screws are drawn over the span their nuts travel in the trace plus a margin
//! ([`screw_spans`]), each robot's (reference, simulated) over its own nuts' travel.
//!
//! Quaternions: from `phi` about +Z for the poses, from each body's rotation matrix
//! ([`pmc_dyn::bodies::BodyPose::rotation`]) for the frames. Every frame transform is the pose of
//! the child in its parent, so composing `world -> base -> nut_1 -> arm_1 -> forearm_1 -> collar_1
//! -> peppermill -> gripper` gives the gripper pose.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use rayon::prelude::*;

use pmc_dyn::BodySet;
use pmc_kin::{Configuration, Kinematics, PmcParams, TrajectoryError};

use crate::channels::{repeated, repeated_cycles, timeline, Repeat};
use crate::error::CliError;
use crate::mcap_out::{nanoseconds, CyclicChannels, Encoded, Messages, Timestamp};
use crate::pipeline::Report;
use crate::protobuf as pb;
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

/// Drawing sizes that the robot's parameters do not give (m): the screws over their nuts'
/// travel ([`screw_spans`]), the two screws of a drive either side of its axis.
pub mod drawing {
    /// How far a screw reaches beyond its nut's travel, either side (as `pmc.animate`'s
    /// `SCREW_MARGIN`).
    pub const SCREW_MARGIN: f64 = 0.05;
    /// Length of a screw when no nut travel is known (a trace without samples).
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
//
// Each type writes itself in protobuf with the field numbers of Foxglove's `.proto` file of the
// same name (`foxglove/Vector3.proto`, ..), proto3 defaults left out.

#[derive(Clone, Copy)]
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

impl V3 {
    const ZERO: V3 = V3 {
        x: 0.0,
        y: 0.0,
        z: 0.0,
    };
    /// `foxglove.Vector3` or `foxglove.Point3`: x = 1, y = 2, z = 3.
    fn encode(&self, b: &mut Vec<u8>) {
        pb::double(b, 1, self.x);
        pb::double(b, 2, self.y);
        pb::double(b, 3, self.z);
    }
}

#[derive(Clone, Copy)]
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
    /// `foxglove.Quaternion`: x = 1, y = 2, z = 3, w = 4.
    fn encode(&self, b: &mut Vec<u8>) {
        pb::double(b, 1, self.x);
        pb::double(b, 2, self.y);
        pb::double(b, 3, self.z);
        pb::double(b, 4, self.w);
    }
}

#[derive(Clone, Copy)]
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
    /// `foxglove.Pose`: position = 1, orientation = 2.
    fn encode(&self, b: &mut Vec<u8>) {
        pb::message(b, 1, |b| self.position.encode(b));
        pb::message(b, 2, |b| self.orientation.encode(b));
    }
}

#[derive(Clone, Copy)]
struct Color {
    r: f64,
    g: f64,
    b: f64,
    a: f64,
}

impl Color {
    /// `foxglove.Color`: r = 1, g = 2, b = 3, a = 4.
    fn encode(&self, b: &mut Vec<u8>) {
        pb::double(b, 1, self.r);
        pb::double(b, 2, self.g);
        pb::double(b, 3, self.b);
        pb::double(b, 4, self.a);
    }
}

/// `google.protobuf.Timestamp` (seconds = 1, nanos = 2) as field `field`.
fn timestamp(b: &mut Vec<u8>, field: u32, ts: Timestamp) {
    pb::timestamp(b, field, ts.sec, ts.nsec);
}

/// One `foxglove.FrameTransform` (timestamp = 1, parent_frame_id = 2, child_frame_id = 3,
/// translation = 4, rotation = 5) as field `field`.
fn frame_transform(
    b: &mut Vec<u8>,
    field: u32,
    ts: Timestamp,
    parent: &str,
    child: &str,
    f: &Frame,
) {
    pb::message(b, field, |b| {
        timestamp(b, 1, ts);
        pb::string(b, 2, parent);
        pb::string(b, 3, child);
        pb::message(b, 4, |b| V3::from(f.origin).encode(b));
        pb::message(b, 5, |b| Quat::from_matrix(&f.rotation).encode(b));
    });
}

/// A `foxglove.PoseInFrame` (timestamp = 1, frame_id = 2, pose = 3).
fn pose_in_frame(b: &mut Vec<u8>, ts: Timestamp, frame_id: &str, pose: &PoseMsg) {
    timestamp(b, 1, ts);
    pb::string(b, 2, frame_id);
    pb::message(b, 3, |b| pose.encode(b));
}

/// A `foxglove.Log` (timestamp = 1, level = 2, message = 3, name = 4, file = 5, line = 6).
fn log(b: &mut Vec<u8>, ts: Timestamp, level: u64, message: &str, name: &str) {
    timestamp(b, 1, ts);
    pb::uint(b, 2, level);
    pb::string(b, 3, message);
    pb::string(b, 4, name);
}

/// Log level WARNING of `foxglove.Log.Level`.
const WARNING: u64 = 3;

/// `foxglove.CubePrimitive` or `foxglove.SpherePrimitive`.
struct Cube {
    pose: PoseMsg,
    size: V3,
    color: Color,
}

impl Cube {
    /// pose = 1, size = 2, color = 3.
    fn encode(&self, b: &mut Vec<u8>) {
        pb::message(b, 1, |b| self.pose.encode(b));
        pb::message(b, 2, |b| self.size.encode(b));
        pb::message(b, 3, |b| self.color.encode(b));
    }
}

/// `foxglove.CylinderPrimitive`.
struct Cylinder {
    pose: PoseMsg,
    size: V3,
    bottom_scale: f64,
    top_scale: f64,
    color: Color,
}

impl Cylinder {
    /// pose = 1, size = 2, bottom_scale = 3, top_scale = 4, color = 5.
    fn encode(&self, b: &mut Vec<u8>) {
        pb::message(b, 1, |b| self.pose.encode(b));
        pb::message(b, 2, |b| self.size.encode(b));
        pb::double(b, 3, self.bottom_scale);
        pb::double(b, 4, self.top_scale);
        pb::message(b, 5, |b| self.color.encode(b));
    }
}

/// `foxglove.LinePrimitive` with one colour and no indices.
struct Line {
    /// 0 strip, 1 loop, 2 list.
    kind: u64,
    pose: PoseMsg,
    thickness: f64,
    scale_invariant: bool,
    points: Vec<V3>,
    color: Color,
}

impl Line {
    /// type = 1, pose = 2, thickness = 3, scale_invariant = 4, points = 5, color = 6.
    fn encode(&self, b: &mut Vec<u8>) {
        pb::uint(b, 1, self.kind);
        pb::message(b, 2, |b| self.pose.encode(b));
        pb::double(b, 3, self.thickness);
        pb::boolean(b, 4, self.scale_invariant);
        for p in &self.points {
            pb::message(b, 5, |b| p.encode(b));
        }
        pb::message(b, 6, |b| self.color.encode(b));
    }
}

/// A `foxglove.SceneEntity` with the primitives pmc draws; its lifetime is left at zero (shown
/// until replaced).
struct Entity {
    timestamp: Timestamp,
    frame_id: String,
    id: String,
    frame_locked: bool,
    /// `(key, value)`.
    metadata: Vec<(String, String)>,
    cubes: Vec<Cube>,
    spheres: Vec<Cube>,
    cylinders: Vec<Cylinder>,
    lines: Vec<Line>,
}

impl Entity {
    fn new(timestamp: Timestamp, frame_id: &str, id: &str, what: &str) -> Self {
        Entity {
            timestamp,
            frame_id: frame_id.into(),
            id: id.into(),
            frame_locked: true,
            metadata: vec![("what".into(), what.into())],
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
        }
    }

    /// timestamp = 1, frame_id = 2, id = 3, frame_locked = 5, metadata = 6
    /// (`foxglove.KeyValuePair`: key = 1, value = 2), cubes = 8, spheres = 9, cylinders = 10,
    /// lines = 11.
    fn encode(&self, b: &mut Vec<u8>) {
        timestamp(b, 1, self.timestamp);
        pb::string(b, 2, &self.frame_id);
        pb::string(b, 3, &self.id);
        pb::boolean(b, 5, self.frame_locked);
        for (k, v) in &self.metadata {
            pb::message(b, 6, |b| {
                pb::string(b, 1, k);
                pb::string(b, 2, v);
            });
        }
        for c in &self.cubes {
            pb::message(b, 8, |b| c.encode(b));
        }
        for c in &self.spheres {
            pb::message(b, 9, |b| c.encode(b));
        }
        for c in &self.cylinders {
            pb::message(b, 10, |b| c.encode(b));
        }
        for l in &self.lines {
            pb::message(b, 11, |b| l.encode(b));
        }
    }
}

/// A `foxglove.SceneUpdate` adding or replacing `entities` (entities = 2; no deletions).
fn scene_update(b: &mut Vec<u8>, entities: &[Entity]) {
    for e in entities {
        pb::message(b, 2, |b| e.encode(b));
    }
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

/// Extent of each screw along its drive axis `e_i`, from the screw frame's origin (m): `[lo, hi]`
/// for the screws `1L, 1R, 2L, 2R`.
pub type ScrewSpans = [[f64; 2]; 4];

/// The span each screw is drawn over: the travel of its nut along the drive axis over `frames`
/// (relative frames, [`relative_frames`]: screws and nuts are children of `base`), plus
/// [`drawing::SCREW_MARGIN`] either side; [`drawing::SCREW_LENGTH`] centred on the screw
/// frame's origin without frames.
pub fn screw_spans<'a>(frames: impl IntoIterator<Item = &'a [Frame; 15]>) -> ScrewSpans {
    let mut span = [[f64::INFINITY, f64::NEG_INFINITY]; 4];
    for f in frames {
        for (b, s) in span.iter_mut().enumerate() {
            let (e, _, _) = pmc_dyn::bodies::limb_axes(b / 2);
            let along = (f[5 + b / 2].origin - f[1 + b].origin).dot(&e);
            s[0] = s[0].min(along);
            s[1] = s[1].max(along);
        }
    }
    span.map(|[lo, hi]| {
        if lo <= hi {
            [lo - drawing::SCREW_MARGIN, hi + drawing::SCREW_MARGIN]
        } else {
            [-0.5 * drawing::SCREW_LENGTH, 0.5 * drawing::SCREW_LENGTH]
        }
    })
}

/// The screw entity of motor `m` with its torque ratio, drawn over `span` along its axis.
fn screw_entity(ts: Timestamp, m: usize, ratio: f64, span: [f64; 2]) -> Entity {
    let (e, _, _) = pmc_dyn::bodies::limb_axes(m / 2);
    let name = pmc_dyn::BODY_NAMES[m];
    let mut ent = Entity::new(
        ts,
        name,
        name,
        &format!(
            "screw {} with its motor, coloured by |tau| / peak torque, drawn over its nut's travel",
            MOTOR_IDS[m]
        ),
    );
    // The screw frame turns about e, so e is also its axis in the screw frame.
    let centre = e * (0.5 * (span[0] + span[1]));
    ent.cylinders.push(Cylinder {
        pose: PoseMsg {
            position: centre.into(),
            orientation: cylinder_along(&e),
        },
        size: V3 {
            x: drawing::SCREW_DIAMETER,
            y: drawing::SCREW_DIAMETER,
            z: span[1] - span[0],
        },
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: color(torque_color(ratio)),
    });
    ent
}

/// Largest distance (m) of a reference position from the drawn path's line strip: 0.1 mm, a
/// tenth of a pixel of the robot drawn 600 pixels wide.
pub const PATH_TOLERANCE: f64 = 1e-4;

/// Distance (m) of `p` from the segment `a`-`b`.
fn segment_distance(p: &[f64; 3], a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let ab = Vector3::from(*b) - Vector3::from(*a);
    let ap = Vector3::from(*p) - Vector3::from(*a);
    let len2 = ab.norm_squared();
    let u = if len2 > 0.0 {
        (ap.dot(&ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (ap - ab * u).norm()
}

/// The indices of the points of `path` that draw it within `tolerance` (m): the
/// Ramer-Douglas-Peucker simplification (keep the farthest point from the chord while it is
/// farther than `tolerance`), the first and the last point always, in order.
pub fn simplified(path: &[[f64; 3]], tolerance: f64) -> Vec<usize> {
    if path.len() < 3 {
        return (0..path.len()).collect();
    }
    let mut keep = vec![false; path.len()];
    let (first, last) = (0, path.len() - 1);
    keep[first] = true;
    keep[last] = true;
    let mut spans = vec![(first, last)];
    while let Some((a, b)) = spans.pop() {
        let far = (a + 1..b)
            .map(|k| (k, segment_distance(&path[k], &path[a], &path[b])))
            .max_by(|x, y| x.1.total_cmp(&y.1));
        if let Some((k, _)) = far.filter(|&(_, d)| d > tolerance) {
            keep[k] = true;
            spans.push((a, k));
            spans.push((k, b));
        }
    }
    (0..path.len()).filter(|&k| keep[k]).collect()
}

/// The whole robot at t = 0: one entity per body (named as [`pmc_dyn::BODY_NAMES`], in the
/// body's frame), the base, the collars, the gripper, the path (a line strip of the reference
/// positions within [`PATH_TOLERANCE`], world frame) and the workspace (the path's bounding box, a line list); the
/// screws and the drive axes over `spans`.
fn scene(
    robot: &PmcParams,
    path: &[[f64; 3]],
    ratios: &[f64; 4],
    spans: &ScrewSpans,
    ts: Timestamp,
) -> Vec<Entity> {
    let g = &robot.geometry;
    let origin = V3::ZERO;
    let mut out: Vec<Entity> = (0..4)
        .map(|m| screw_entity(ts, m, ratios[m], spans[m]))
        .collect();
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
            // The drive axis, over both screws' spans.
            points: vec![
                (e * spans[2 * i][0].min(spans[2 * i + 1][0]) + Vector3::z() * h).into(),
                (e * spans[2 * i][1].max(spans[2 * i + 1][1]) + Vector3::z() * h).into(),
            ],
            color: GREY,
        });
    }
    out.push(base);
    let mut strip = Entity::new(ts, "world", "path", "reference path of the gripper");
    strip.lines.push(Line {
        kind: 0,
        pose: PoseMsg::at(0.0, 0.0, 0.0, Quat::IDENTITY),
        thickness: 0.003,
        scale_invariant: false,
        // Every reference position within PATH_TOLERANCE of the strip, by the fewest points that
        // keep it so (Ramer-Douglas-Peucker), not one point per sample.
        points: simplified(path, PATH_TOLERANCE)
            .into_iter()
            .map(|k| V3 {
                x: path[k][0],
                y: path[k][1],
                z: path[k][2],
            })
            .collect(),
        color: Color {
            r: 0.9,
            g: 0.9,
            b: 0.2,
            a: 1.0,
        },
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
    });
    out.push(ws);
    out
}

// ---------------------------------------------------------------- the channels

/// Most colour updates of the screws on `/scene` per second of trace time, unless `[output]
/// full_rate`: 12 a cycle at 4 Hz, where a motor's torque takes tens of milliseconds to cross
/// from low to peak. Each update re-sends the four screws' entities (1 kB).
pub const SCENE_RATE: f64 = 50.0;

/// Most `/tf` and `/sim/tf` messages per second of trace time, unless `[output] full_rate`.
/// Foxglove's 3D panel interpolates between a frame's transforms (translation linearly, rotation
/// by slerp: `CoordinateFrame.Interpolate` of its transform tree), so the robot moves smoothly at
/// any playback speed; between frames `h` = 1/200 s apart a point moving with acceleration `a`
/// is drawn within about `a h^2 / 8` of where it is (0.2 mm at 60 m/s^2), and
/// `tests/test_foxglove_trace.py::test_frames_interpolate_to_the_gripper_pose_between_samples`
/// checks the interpolated gripper against `/reference/gripper_pose`, written five times as
/// often for it (`[output] rate = 1000`), to 1 mm (0.71 mm at most on `examples/simulate.toml`'s
/// 4 Hz cycle: about a pixel of the robot drawn 600 pixels wide).
/// The numeric channels, and the gripper poses, keep `[output] rate`.
pub const FRAME_RATE: f64 = 200.0;

/// Every how many written samples (stride `stride` over samples whose
/// [`crate::channels::rate_stride`] at [`FRAME_RATE`] is `at_frame_rate`) a frame-transforms
/// message goes out: at most [`FRAME_RATE`] per second, every one with `[output] full_rate`.
fn frame_every(report: &Report, at_frame_rate: usize, stride: usize) -> usize {
    if report.scenario.output.full_rate {
        1
    } else {
        at_frame_rate.div_ceil(stride.max(1)).max(1)
    }
}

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

/// One `foxglove.FrameTransforms` (transforms = 1): the transform of every frame `names[k]`
/// (child, parent) is `relative[k]`.
fn transforms_message<'a>(
    b: &mut Vec<u8>,
    names: impl Iterator<Item = (&'a str, &'a str)>,
    relative: &[Frame; 15],
    ts: Timestamp,
) {
    for ((child, parent), f) in names.zip(relative) {
        frame_transform(b, 1, ts, parent, child, f);
    }
}

/// The simulated robot's bodies: the scene's entities in body frames (not the path and the
/// workspace, drawn in `world`), in the `sim/` frames, with ids prefixed likewise, translucent.
/// `screws_only`: the four screws alone (a recolouring).
fn sim_scene(
    robot: &PmcParams,
    ratios: &[f64; 4],
    spans: &ScrewSpans,
    ts: Timestamp,
    screws_only: bool,
) -> Vec<Entity> {
    let entities = if screws_only {
        (0..4)
            .map(|m| screw_entity(ts, m, ratios[m], spans[m]))
            .collect()
    } else {
        scene(robot, &[], ratios, spans, ts)
    };
    entities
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

/// Bytes of one `/tf` message, to size the buffers (15 transforms of about 100 bytes).
const TF_BYTES: usize = 1600;

/// `Err(Interrupted)` once Ctrl-C asked for a stop: polled per frame of the encoding's
/// kinematics, so that a large trace stops within a fraction of a second.
fn stop_if_interrupted() -> Result<(), CliError> {
    if pmc_kin::interrupt::requested() {
        Err(CliError::Interrupted)
    } else {
        Ok(())
    }
}

/// The reference robot's channels, `/tf`, `/scene` and `/reference/gripper_pose`, over the
/// trace's timeline ([`timeline`]: every simulated cycle), generated a cycle at a time
/// ([`ReferenceChannels::encode`]): what a cycle needs (the frames at the samples of `/tf`, the
/// screws' spans) is computed once.
pub struct ReferenceChannels<'a> {
    report: &'a Report,
    repeat: Repeat,
    stride: usize,
    tf_every: usize,
    recolour: usize,
    /// The frames at the samples of /tf only (every `stride * tf_every`-th), indexed by
    /// `k / (stride * tf_every)`.
    relative: Vec<[Frame; 15]>,
    spans: ScrewSpans,
}

impl<'a> ReferenceChannels<'a> {
    /// The frames and spans of `report`'s reference.
    pub fn new(report: &'a Report, kin: &Kinematics, bodies: &BodySet) -> Result<Self, CliError> {
        let trace = &report.trace;
        let cart = &trace.cartesian;
        let t = cart.t();
        let stride = trace.stride.max(1);
        let tf_every = frame_every(
            report,
            crate::channels::rate_stride(t, Some(FRAME_RATE)),
            stride,
        );
        let written: Vec<usize> = (0..cart.x().len()).step_by(stride * tf_every).collect();
        let relative = written
            .par_iter()
            .map(|&k| {
                stop_if_interrupted()?;
                kin.configuration(&cart.x()[k])
                    .map(|c| relative_frames(&world_frames(bodies, &c)))
                    .map_err(|source| {
                        CliError::from(TrajectoryError::Kinematics {
                            index: k,
                            t: t[k],
                            source,
                        })
                    })
            })
            .collect::<Result<Vec<[Frame; 15]>, CliError>>()?;
        let spans = screw_spans(&relative);
        // The screws' colours every `recolour`-th frame: at most SCENE_RATE per second (all
        // with full_rate).
        let recolour = if report.scenario.output.full_rate {
            1
        } else {
            crate::channels::rate_stride(t, Some(SCENE_RATE)).div_ceil(stride)
        };
        Ok(ReferenceChannels {
            report,
            repeat: timeline(trace),
            stride,
            tf_every,
            recolour,
            relative,
            spans,
        })
    }

    /// Cycles of the timeline.
    pub fn cycles(&self) -> usize {
        self.repeat.cycles.max(1)
    }

    /// The three channels' messages over the cycles `cycles` of the timeline.
    pub fn encode(&self, cycles: std::ops::Range<usize>) -> Result<[Encoded; 3], CliError> {
        let trace = &self.report.trace;
        let robot = &trace.robot;
        let cart = &trace.cartesian;
        let t = cart.t();
        let peak = robot.motor.peak_torque;
        let (stride, tf_every, recolour) = (self.stride, self.tf_every, self.recolour);
        let (relative, spans) = (&self.relative, &self.spans);
        let ratio = |k: usize| -> [f64; 4] {
            std::array::from_fn(|m| trace.torques[k].total[m].abs() / peak)
        };
        let samples: Vec<(u64, crate::channels::Sample)> =
            repeated_cycles(t, trace.stride, self.repeat, cycles)
                .map(|s| nanoseconds(s.time).map(|ns| (ns, s)))
                .collect::<Result<_, _>>()?;
        let n = samples.len();
        let (tf, (scene_msgs, poses)) = rayon::join(
            || {
                let mut tf =
                    Messages::with_capacity(n / tf_every + 1, (n / tf_every + 1) * TF_BYTES);
                for (ns, s) in samples
                    .iter()
                    .filter(|(_, s)| (s.k / stride).is_multiple_of(tf_every))
                {
                    tf.push(*ns, |b| {
                        transforms_message(
                            b,
                            FRAMES.iter().copied(),
                            &relative[s.k / (stride * tf_every)],
                            Timestamp::from_ns(*ns),
                        )
                    });
                }
                tf
            },
            || {
                let mut scene_msgs = Messages::default();
                let mut poses = Messages::with_capacity(n, n * 100);
                for (ns, s) in &samples {
                    let ts = Timestamp::from_ns(*ns);
                    let x = &cart.x()[s.k];
                    poses.push(*ns, |b| {
                        pose_in_frame(
                            b,
                            ts,
                            "world",
                            &PoseMsg::at(x[0], x[1], x[2], Quat::about_z(x[3])),
                        )
                    });
                    let entities = if s.sequence == 0 {
                        let path: Vec<[f64; 3]> =
                            cart.x().iter().map(|x| [x[0], x[1], x[2]]).collect();
                        scene(robot, &path, &ratio(s.k), spans, ts)
                    } else if (s.k / stride).is_multiple_of(recolour) {
                        let r = ratio(s.k);
                        (0..4)
                            .map(|m| screw_entity(ts, m, r[m], spans[m]))
                            .collect()
                    } else {
                        continue;
                    };
                    scene_msgs.push(*ns, |b| scene_update(b, &entities));
                }
                (scene_msgs, poses)
            },
        );
        Ok([
            Encoded {
                topic: "/tf",
                schema: pb::FRAME_TRANSFORMS,
                messages: tf,
            },
            Encoded {
                topic: "/scene",
                schema: pb::SCENE_UPDATE,
                messages: scene_msgs,
            },
            Encoded {
                topic: "/reference/gripper_pose",
                schema: pb::POSE_IN_FRAME,
                messages: poses,
            },
        ])
    }
}

impl CyclicChannels for ReferenceChannels<'_> {
    fn channels(&self) -> Vec<Encoded> {
        [
            ("/tf", pb::FRAME_TRANSFORMS),
            ("/scene", pb::SCENE_UPDATE),
            ("/reference/gripper_pose", pb::POSE_IN_FRAME),
        ]
        .into_iter()
        .map(|(topic, schema)| Encoded {
            topic,
            schema,
            messages: Messages::default(),
        })
        .collect()
    }

    fn cycles(&self) -> usize {
        ReferenceChannels::cycles(self)
    }

    fn cycle(&self, cycle: usize) -> Result<Vec<Messages>, CliError> {
        Ok(self
            .encode(cycle..cycle + 1)?
            .into_iter()
            .map(|e| e.messages)
            .collect())
    }
}

/// The simulated robot's channels: `/sim/tf`, `/sim/scene` and `/sim/gripper_pose`.
fn sim_channels(
    report: &Report,
    sim: &crate::pipeline::SimulationTrace,
    kin: &Kinematics,
    bodies: &BodySet,
) -> Result<[Encoded; 3], CliError> {
    let robot = &report.trace.robot;
    let peak = robot.motor.peak_torque;
    let h = &sim.history;
    // The histories hold the written control periods only (every `sim.stride`-th): each
    // entry is a sample.
    let samples: Vec<(u64, crate::channels::Sample)> = repeated(&h.t, 1, Repeat::ONCE)
        .map(|s| nanoseconds(s.time).map(|ns| (ns, s)))
        .collect::<Result<_, _>>()?;
    // The frames at the samples of /sim/tf only: every `tf_every`-th written sample.
    let tf_every = frame_every(report, sim.rate_stride(FRAME_RATE), sim.stride.max(1));
    let tf_samples: Vec<(u64, crate::channels::Sample)> =
        samples.iter().step_by(tf_every).copied().collect();
    let relative = tf_samples
        .par_iter()
        .map(|(_, s)| {
            stop_if_interrupted()?;
            kin.forward(&h.psi[s.k])
                .map(|cfg| relative_frames(&world_frames(bodies, &cfg)))
                .map_err(|source| {
                    CliError::from(TrajectoryError::Kinematics {
                        index: s.k,
                        t: s.time,
                        source,
                    })
                })
        })
        .collect::<Result<Vec<[Frame; 15]>, CliError>>()?;
    stop_if_interrupted()?;
    let spans = screw_spans(&relative);
    let n = samples.len();
    // The simulated bodies at t = 0, then their screws recoloured by the applied torque, at
    // most SCENE_RATE per second, like /scene.
    let recolour = if report.scenario.output.full_rate {
        1
    } else {
        sim.rate_stride(SCENE_RATE).div_ceil(sim.stride.max(1))
    };
    let (sim_tf, (scene_msgs, poses)) = rayon::join(
        || {
            let names = sim_frames();
            let m = tf_samples.len();
            let mut sim_tf = Messages::with_capacity(m, m * TF_BYTES);
            for ((ns, _), rel) in tf_samples.iter().zip(&relative) {
                let pairs = names.iter().map(|(c, p)| (c.as_str(), p.as_str()));
                sim_tf.push(*ns, |b| {
                    transforms_message(b, pairs, rel, Timestamp::from_ns(*ns))
                });
            }
            sim_tf
        },
        || {
            let mut scene_msgs = Messages::default();
            let mut poses = Messages::with_capacity(n, n * 100);
            for (i, (ns, s)) in samples.iter().enumerate() {
                let ts = Timestamp::from_ns(*ns);
                let x = &h.pose[s.k];
                poses.push(*ns, |b| {
                    pose_in_frame(
                        b,
                        ts,
                        "world",
                        &PoseMsg::at(x[0], x[1], x[2], Quat::about_z(x[3])),
                    )
                });
                if !i.is_multiple_of(recolour) {
                    continue;
                }
                let ratios: [f64; 4] = std::array::from_fn(|m| h.tau[s.k][m].abs() / peak);
                let entities = sim_scene(robot, &ratios, &spans, ts, i > 0);
                scene_msgs.push(*ns, |b| scene_update(b, &entities));
            }
            (scene_msgs, poses)
        },
    );
    Ok([
        Encoded {
            topic: "/sim/tf",
            schema: pb::FRAME_TRANSFORMS,
            messages: sim_tf,
        },
        Encoded {
            topic: "/sim/scene",
            schema: pb::SCENE_UPDATE,
            messages: scene_msgs,
        },
        Encoded {
            topic: "/sim/gripper_pose",
            schema: pb::POSE_IN_FRAME,
            messages: poses,
        },
    ])
}

/// The Foxglove channels of a report (see the module documentation), on the trace's timeline
/// ([`crate::channels::timeline`]), all in memory; the reference's and the simulation's built in
/// parallel.
pub fn encoded(report: &Report) -> Result<Vec<Encoded>, CliError> {
    let (reference, rest) = streamed(report)?;
    let mut out: Vec<Encoded> = reference
        .encode(0..reference.cycles())?
        .into_iter()
        .collect();
    out.extend(rest);
    Ok(out)
}

/// The Foxglove channels of a report as [`encoded`] gives them, the reference's to be generated
/// a cycle at a time ([`ReferenceChannels`]), then the others (the simulation's, `/log`) in
/// memory: the simulation's are bounded by its decimation, `/log` by the violations.
pub fn streamed(report: &Report) -> Result<(ReferenceChannels<'_>, Vec<Encoded>), CliError> {
    let trace = &report.trace;
    let kin = Kinematics::new(&trace.robot);
    let bodies = BodySet::new(&trace.robot);
    let (reference, sim) = rayon::join(
        || ReferenceChannels::new(report, &kin, &bodies),
        || {
            trace
                .simulation
                .as_ref()
                .map(|sim| sim_channels(report, sim, &kin, &bodies))
                .transpose()
        },
    );
    let mut out: Vec<Encoded> = sim?.into_iter().flatten().collect();
    let mut violations = Vec::new();
    for (section, v) in report.summary.violations() {
        violations.push((nanoseconds(v.t.max(0.0))?, format!("{section}: {v}")));
    }
    violations.sort_by_key(|(ns, _)| *ns);
    let mut logs = Messages::default();
    for (ns, message) in &violations {
        logs.push(*ns, |b| {
            log(b, Timestamp::from_ns(*ns), WARNING, message, "pmc")
        });
    }
    out.push(Encoded {
        topic: "/log",
        schema: pb::LOG,
        messages: logs,
    });
    Ok((reference?, out))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The drawn path keeps every sample of the 4 Hz Adept cycle at 10 kHz within
    /// PATH_TOLERANCE, with a small fraction of its points, and every sample of a straight line
    /// with two points.
    #[test]
    fn the_simplified_path_is_within_its_tolerance() {
        let cycle = pmc_kin::adept::AdeptCycle::at_frequency(4.0)
            .sample(2501)
            .unwrap();
        let path: Vec<[f64; 3]> = cycle.x().iter().map(|x| [x[0], x[1], x[2]]).collect();
        let kept = simplified(&path, PATH_TOLERANCE);
        assert_eq!((kept[0], *kept.last().unwrap()), (0, path.len() - 1));
        assert!(kept.windows(2).all(|w| w[0] < w[1]));
        assert!(
            kept.len() < path.len() / 10,
            "{} of {}",
            kept.len(),
            path.len()
        );
        // Every sample against the whole strip, not only against its own segment.
        let worst = path
            .iter()
            .map(|p| {
                kept.windows(2)
                    .map(|w| segment_distance(p, &path[w[0]], &path[w[1]]))
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(0.0, f64::max);
        assert!(worst <= PATH_TOLERANCE, "{worst}");
        let line: Vec<[f64; 3]> = (0..50).map(|k| [k as f64 * 1e-3, 0.0, -0.4]).collect();
        assert_eq!(simplified(&line, PATH_TOLERANCE), vec![0, 49]);
        assert_eq!(simplified(&line[..2], PATH_TOLERANCE), vec![0, 1]);
    }

    /// The frames from the base to the gripper through limb 1, parent first.
    const LIMB_1_CHAIN: [&str; 7] = [
        "base",
        "nut_1",
        "arm_1",
        "forearm_1",
        "collar_1",
        "peppermill",
        "gripper",
    ];

    #[test]
    fn the_chain_composes_to_the_gripper_pose() {
        let robot = PmcParams::default();
        let kin = Kinematics::new(&robot);
        let bodies = BodySet::new(&robot);
        let chain = LIMB_1_CHAIN;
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

    /// A decoded `foxglove.FrameTransform`: parent, child, translation, rotation.
    struct Transform {
        parent: String,
        child: String,
        translation: Vector3<f64>,
        rotation: UnitQuaternion<f64>,
        stamp: u64,
    }

    fn nanos(b: &[u8]) -> u64 {
        let f = pb::fields(b).unwrap();
        pb::get_uint(&f, 1) * 1_000_000_000 + pb::get_uint(&f, 2)
    }

    fn text(b: &[u8]) -> String {
        String::from_utf8(b.to_vec()).unwrap()
    }

    fn vector(b: &[u8]) -> Vector3<f64> {
        let f = pb::fields(b).unwrap();
        Vector3::new(pb::get_f64(&f, 1), pb::get_f64(&f, 2), pb::get_f64(&f, 3))
    }

    /// The transforms of a `foxglove.FrameTransforms` message.
    fn transforms(message: &[u8]) -> Vec<Transform> {
        let top = pb::fields(message).unwrap();
        pb::repeated(&top, 1)
            .into_iter()
            .map(|tr| {
                let f = pb::fields(tr).unwrap();
                let q = pb::fields(pb::get_bytes(&f, 5)).unwrap();
                Transform {
                    stamp: nanos(pb::get_bytes(&f, 1)),
                    parent: text(pb::get_bytes(&f, 2)),
                    child: text(pb::get_bytes(&f, 3)),
                    translation: vector(pb::get_bytes(&f, 4)),
                    rotation: UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                        pb::get_f64(&q, 4),
                        pb::get_f64(&q, 1),
                        pb::get_f64(&q, 2),
                        pb::get_f64(&q, 3),
                    )),
                }
            })
            .collect()
    }

    /// Compose the transforms of a `/tf` message along `chain` (child names, from the root's
    /// child down), checking each parent.
    fn compose(message: &[u8], chain: &[String], root: &str) -> Frame {
        let all = transforms(message);
        let mut acc = Frame {
            origin: Vector3::zeros(),
            rotation: Matrix3::identity(),
        };
        let mut parent = root.to_string();
        for name in chain {
            let tr = all.iter().find(|t| &t.child == name).unwrap();
            assert_eq!(tr.parent, parent);
            acc = Frame {
                origin: acc.origin + acc.rotation * tr.translation,
                rotation: acc.rotation * *tr.rotation.to_rotation_matrix().matrix(),
            };
            parent = name.clone();
        }
        acc
    }

    /// A decoded `foxglove.SceneEntity`: frame, id, and its cylinders as (centre, axis of the
    /// cylinder (its local z), length).
    struct Drawn {
        frame: String,
        id: String,
        cylinders: Vec<(Vector3<f64>, Vector3<f64>, f64)>,
    }

    fn entities(message: &[u8]) -> Vec<Drawn> {
        let top = pb::fields(message).unwrap();
        pb::repeated(&top, 2)
            .into_iter()
            .map(|e| {
                let f = pb::fields(e).unwrap();
                let cylinders = pb::repeated(&f, 10)
                    .into_iter()
                    .map(|c| {
                        let c = pb::fields(c).unwrap();
                        let pose = pb::fields(pb::get_bytes(&c, 1)).unwrap();
                        let q = pb::fields(pb::get_bytes(&pose, 2)).unwrap();
                        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                            pb::get_f64(&q, 4),
                            pb::get_f64(&q, 1),
                            pb::get_f64(&q, 2),
                            pb::get_f64(&q, 3),
                        ));
                        let size = vector(pb::get_bytes(&c, 2));
                        (vector(pb::get_bytes(&pose, 1)), q * Vector3::z(), size.z)
                    })
                    .collect();
                Drawn {
                    frame: text(pb::get_bytes(&f, 2)),
                    id: text(pb::get_bytes(&f, 3)),
                    cylinders,
                }
            })
            .collect()
    }

    /// Every nut position of a `/tf` (or `/sim/tf`) channel lies on its screws as drawn by the
    /// first message of the scene channel; returns the smallest clearance to a screw's end (m).
    fn nuts_on_drawn_screws(tf: &Messages, scene: &Messages, prefix: &str) -> f64 {
        let first = entities(scene.get(0).unwrap().1);
        let mut clearance = f64::INFINITY;
        for b in 0..4 {
            let name = format!("{prefix}{}", pmc_dyn::BODY_NAMES[b]);
            let screw = first.iter().find(|e| e.id == name).unwrap();
            assert_eq!(screw.frame, name);
            let (centre, axis, length) = screw.cylinders[0];
            let (e, _, _) = pmc_dyn::bodies::limb_axes(b / 2);
            assert!((axis - e).norm() < 1e-12 || (axis + e).norm() < 1e-12);
            let nut = format!("{prefix}nut_{}", b / 2 + 1);
            for (_, m) in tf.iter() {
                let all = transforms(m);
                let find = |c: &str| all.iter().find(|t| t.child == c).unwrap();
                let (s, n) = (find(&name), find(&nut));
                assert_eq!(s.parent, n.parent, "both in the base");
                // The nut's origin in the screw frame, along the screw's drawn axis.
                let local = s.rotation.inverse() * (n.translation - s.translation);
                let along = (local - centre).dot(&axis);
                clearance = clearance.min(0.5 * length - along.abs());
            }
        }
        clearance
    }

    /// A short PID simulation of the 2 Hz cycle with an initial error, so that the simulated
    /// robot is not the reference one.
    fn simulation_with_an_initial_error() -> crate::Scenario {
        let mut s = crate::Scenario::adept_cycle(2.0, 201);
        s.dynamics.frequency_limit = false;
        s.controller = Some(pmc_ctrl::sim::ControllerSettings {
            kind: pmc_ctrl::sim::ControllerKind::Pid,
            sample_rate: 2000.0,
            ..Default::default()
        });
        s.simulation = Some(pmc_ctrl::sim::SimulationSettings {
            cycles: 1,
            initial_error: [0.05, -0.04, 0.03, -0.02],
            ..Default::default()
        });
        s
    }

    #[test]
    fn sim_frames_compose_to_the_forward_kinematics_of_the_simulated_angles() {
        let mut s = simulation_with_an_initial_error();
        s.output.rate = 500.0;
        let report = crate::compute(&s, &crate::pipeline::NoProgress).unwrap();
        let sim = report.trace.simulation.as_ref().unwrap();
        assert_eq!(sim.stride, 4, "2 kHz written at 500 Hz");
        let channels = encoded(&report).unwrap();
        let by_topic = |t: &str| channels.iter().find(|e| e.topic == t).unwrap();
        let sim_tf = by_topic("/sim/tf");
        let h = &sim.history;
        // /sim/tf at most FRAME_RATE (200/s): every 3rd of the messages written at 500/s.
        // The histories hold the periods written at 500/s: every 4th of 2 kHz.
        assert_eq!(h.t.len(), sim.periods.div_ceil(4));
        assert_eq!(sim_tf.messages.len(), h.t.len().div_ceil(3));
        assert_eq!(sim_tf.schema, pb::FRAME_TRANSFORMS);
        let kin = Kinematics::new(&report.trace.robot);
        let chain: Vec<String> = LIMB_1_CHAIN
            .iter()
            .map(|c| format!("{SIM_PREFIX}{c}"))
            .collect();
        let mut worst: f64 = 0.0;
        let mut off_reference: f64 = 0.0;
        for (i, (ns, msg)) in sim_tf.messages.iter().enumerate() {
            let k = 3 * i;
            assert_eq!(ns, nanoseconds(h.t[k]).unwrap());
            assert!(transforms(msg).iter().all(|t| t.stamp == ns));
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
        // The reference at 500 Hz at most: 201 samples over 0.5 s (400 Hz), all written; its
        // /tf at most FRAME_RATE (200/s): every other sample.
        assert_eq!(report.trace.stride, 1);
        assert_eq!(by_topic("/reference/gripper_pose").messages.len(), 201);
        assert_eq!(by_topic("/tf").messages.len(), 101);
        // The screws recoloured at most 50 times a second: every 8th frame of 400 Hz.
        assert_eq!(by_topic("/scene").messages.len(), 26);
        // The simulated bodies: one entity per body and the gripper, in sim/ frames, at t = 0;
        // then the screws at most 50 times a second (every 10th of 500 messages a second).
        let scene = &by_topic("/sim/scene").messages;
        assert_eq!(scene.len(), h.t.len().div_ceil(10));
        let first = entities(scene.get(0).unwrap().1);
        let mut got: Vec<String> = first.iter().map(|e| e.frame.clone()).collect();
        let mut want: Vec<String> = FRAMES
            .iter()
            .map(|(c, _)| format!("{SIM_PREFIX}{c}"))
            .collect();
        want.sort();
        got.sort();
        assert_eq!(got, want);
        // Later updates recolour the four screws alone.
        let (_, second) = scene.get(1).unwrap();
        let ids: Vec<String> = entities(second).into_iter().map(|e| e.id).collect();
        assert_eq!(
            ids,
            [
                "sim/screw_1L",
                "sim/screw_1R",
                "sim/screw_2L",
                "sim/screw_2R"
            ]
        );
    }

    /// The screws are drawn over the span their nuts travel, so that every nut of the trace
    /// lies on its screw as drawn.
    #[test]
    fn every_nut_lies_on_its_screw_as_drawn() {
        let s = simulation_with_an_initial_error();
        let report = crate::compute(&s, &crate::pipeline::NoProgress).unwrap();
        let channels = encoded(&report).unwrap();
        let by_topic = |t: &str| &channels.iter().find(|e| e.topic == t).unwrap().messages;
        for (tf, scene, prefix) in [("/tf", "/scene", ""), ("/sim/tf", "/sim/scene", SIM_PREFIX)] {
            let clearance = nuts_on_drawn_screws(by_topic(tf), by_topic(scene), prefix);
            // Within the span, and by the margin: the span is the travel plus the margin.
            assert!(
                (clearance - drawing::SCREW_MARGIN).abs() < 1e-9,
                "{tf}: {clearance}"
            );
        }
        // Every recolouring draws the same screws.
        let scene = by_topic("/scene");
        let first = entities(scene.get(0).unwrap().1);
        for (_, m) in scene.iter().skip(1) {
            for e in entities(m) {
                let f = first.iter().find(|f| f.id == e.id).unwrap();
                assert_eq!(f.cylinders, e.cylinders, "{}", e.id);
            }
        }
    }

    #[test]
    fn screw_spans_without_frames_are_centred() {
        let l = drawing::SCREW_LENGTH;
        assert_eq!(screw_spans(&[]), [[-0.5 * l, 0.5 * l]; 4]);
    }

    #[test]
    fn colours() {
        assert_eq!(torque_color(0.0), [0.0, 1.0, 0.1, 1.0]);
        assert_eq!(torque_color(0.5), [1.0, 1.0, 0.1, 1.0]);
        assert_eq!(torque_color(1.0), [1.0, 0.0, 0.1, 1.0]);
        assert_eq!(torque_color(1.5), [1.0, 0.0, 1.0, 1.0]);
    }
}
