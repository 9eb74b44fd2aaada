//! The channels of the MCAP trace, data-driven: a [`Channel`] is a topic, a schema (a list of
//! numeric fields with their units) and the values at each of its sample times. To add a channel
//! (schedule, simulation), add its data to [`Trace`] and push one more [`Channel`] in
//! [`channels`]; [`crate::mcap_out`] needs no change.
//!
//! Every message is one flat JSON object (so Foxglove plots each field): `t` (trajectory time, s)
//! first, then the channel's fields.

use pmc_kin::Joints;

use crate::pipeline::Trace;
use crate::{MOTORS, MOTOR_IDS};

/// The parts of `/motors/torque` after the totals `tau_*`: field prefix and what it is.
const TORQUE_PARTS: [(&str, &str); 5] = [
    ("inertial", "inertial torque I Psi_ddot"),
    ("velocity_product", "Coriolis and centrifugal torque C Psi_dot"),
    ("gravity", "torque holding against gravity"),
    ("friction", "torque against viscous and Coulomb friction"),
    ("external", "torque resisting the external wrench"),
];

/// One numeric field of a message.
#[derive(Clone, Debug, PartialEq)]
pub struct Field {
    /// JSON key.
    pub name: String,
    /// What it is, with its unit, e.g. `gripper position x_c (m)`.
    pub description: String,
}

impl Field {
    /// A field from its name and description (with unit).
    pub fn new(name: impl Into<String>, description: impl Into<String>) -> Self {
        Field { name: name.into(), description: description.into() }
    }
}

/// One channel: a topic with one message per sample time.
pub struct Channel<'a> {
    /// Topic, e.g. `/motors/angle`.
    pub topic: &'static str,
    /// Schema name, e.g. `pmc.MotorAngle`.
    pub schema_name: &'static str,
    /// What one message is.
    pub description: &'static str,
    /// The fields after `t`, in order.
    pub fields: Vec<Field>,
    /// Sample times (s, >= 0), one message each.
    pub times: &'a [f64],
    /// The field values at sample `k`, in the order of `fields`.
    pub values: Box<dyn Fn(usize) -> Vec<f64> + 'a>,
}

/// The JSON Schema (draft 2020-12) of one message of `channel`.
pub fn json_schema(channel: &Channel) -> serde_json::Value {
    let mut properties = serde_json::Map::new();
    properties.insert("t".into(), number("trajectory time (s)"));
    for f in &channel.fields {
        properties.insert(f.name.clone(), number(&f.description));
    }
    let required: Vec<&str> = std::iter::once("t").chain(channel.fields.iter().map(|f| f.name.as_str())).collect();
    serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": channel.schema_name,
        "description": channel.description,
        "type": "object",
        "properties": properties,
        "required": required,
    })
}

fn number(description: &str) -> serde_json::Value {
    serde_json::json!({ "type": "number", "description": description })
}

/// A channel with one field per motor, `psi_1L` .. `psi_2R`.
fn motor_channel<'a>(
    topic: &'static str,
    schema_name: &'static str,
    quantity: &'static str,
    unit: &str,
    times: &'a [f64],
    data: &'a [Joints],
) -> Channel<'a> {
    Channel {
        topic,
        schema_name,
        description: quantity,
        fields: MOTORS.iter().map(|m| Field::new(*m, format!("{quantity} of motor {} ({unit})", &m[4..]))).collect(),
        times,
        values: Box::new(move |k| data[k].iter().copied().collect()),
    }
}

/// The channels of a trace, in topic order of the file.
pub fn channels(trace: &Trace) -> Vec<Channel<'_>> {
    let cart = &trace.cartesian;
    let joint = &trace.joint;
    let t = cart.t();
    let peak_torque = trace.robot.motor.peak_torque;
    let pose_fields = [
        ("x", "gripper position x_c (m)"),
        ("y", "gripper position y_c (m)"),
        ("z", "gripper position z_c (m)"),
        ("phi", "gripper turn phi about +Z (rad)"),
        ("xd", "velocity of x_c (m/s)"),
        ("yd", "velocity of y_c (m/s)"),
        ("zd", "velocity of z_c (m/s)"),
        ("phid", "rate of phi (rad/s)"),
        ("xdd", "acceleration of x_c (m/s^2)"),
        ("ydd", "acceleration of y_c (m/s^2)"),
        ("zdd", "acceleration of z_c (m/s^2)"),
        ("phidd", "angular acceleration of phi (rad/s^2)"),
    ];
    vec![
        Channel {
            topic: "/reference/pose",
            schema_name: "pmc.ReferencePose",
            description: "reference pose of the gripper with its first two time derivatives",
            fields: pose_fields.iter().map(|(n, d)| Field::new(*n, *d)).collect(),
            times: t,
            values: Box::new(|k| cart.x()[k].iter().chain(cart.xd()[k].iter()).chain(cart.xdd()[k].iter()).copied().collect()),
        },
        motor_channel("/motors/angle", "pmc.MotorAngle", "angle", "rad", t, joint.psi()),
        motor_channel("/motors/speed", "pmc.MotorSpeed", "speed", "rad/s", t, joint.psi_d()),
        motor_channel("/motors/acceleration", "pmc.MotorAcceleration", "angular acceleration", "rad/s^2", t, joint.psi_dd()),
        Channel {
            topic: "/motors/torque",
            schema_name: "pmc.MotorTorque",
            description: "motor torques from the inverse dynamics: totals tau_* = inertial_* + velocity_product_* + gravity_* + friction_* + external_*",
            fields: MOTOR_IDS
                .iter()
                .map(|m| Field::new(format!("tau_{m}"), format!("torque of motor {m} (N m)")))
                .chain(TORQUE_PARTS.iter().flat_map(|(part, what)| {
                    MOTOR_IDS.iter().map(move |m| Field::new(format!("{part}_{m}"), format!("{what}, motor {m} (N m)")))
                }))
                .collect(),
            times: t,
            values: Box::new(|k| {
                let b = &trace.torques[k];
                [b.total, b.inertial, b.velocity_product, b.gravity, b.friction, b.external].iter().flat_map(|j| j.iter().copied()).collect()
            }),
        },
        Channel {
            topic: "/motors/torque_ratio",
            schema_name: "pmc.MotorTorqueRatio",
            description: "|tau| over the motor's peak torque, per motor",
            fields: MOTOR_IDS.iter().map(|m| Field::new(format!("ratio_{m}"), format!("|tau| of motor {m} over its peak torque (-)"))).collect(),
            times: t,
            values: Box::new(move |k| trace.torques[k].total.iter().map(|v| v.abs() / peak_torque).collect()),
        },
        Channel {
            topic: "/kinematics/condition",
            schema_name: "pmc.Condition",
            description: "2-norm condition number of the Jacobian dPsi/dx, pose in m and rad",
            fields: vec![Field::new("condition", "condition number of the Jacobian (-)")],
            times: t,
            values: Box::new(|k| vec![trace.condition[k]]),
        },
    ]
}
