//! The channels of the MCAP trace, data-driven: a [`Channel`] is a topic, a schema (a list of
//! numeric fields with their units) and the values at each of its sample times. To add a channel,
//! add its data to [`Trace`] and push one more [`Channel`] in [`channels`]; [`crate::mcap_out`]
//! needs no change.
//!
//! Every message is one flat protobuf message (so Foxglove plots each field; encoded by
//! [`crate::mcap_out`]): `timestamp` (`google.protobuf.Timestamp`, field 1), `t` (s, 2), then the
//! channel's fields (`double`, 3, 4, .. in the order of [`Channel::fields`]: append new fields
//! at the end so that numbers stay stable), each field's meaning and unit in the channel's
//! metadata (`field.NAME`). In a
//! simulation trace the channels along the reference repeat over every simulated cycle
//! ([`Repeat`]), so that all channels share one timeline. The trajectory channels have one message per sample of the (scheduled, if
//! any) trajectory; with `[schedule]`, `/reference/pose_original`, `/schedule/torque_original`
//! and `/schedule/c_t` add the unscheduled trajectory and the time scaling. With `[controller]`,
//! the `/sim/*` channels carry the closed loop, one message every `stride` control periods
//! (`output.decimate`, or automatic: at most `output.rate` messages per second and
//! [`MAX_SIM_MESSAGES`] per channel); their channel descriptions (metadata `description`) state the stride. The channels
//! along the reference are written at most `output.rate` per second too ([`rate_stride`]:
//! every `Trace::stride`-th sample), unless `output.full_rate`.

use pmc_ctrl::sim::ControllerKind;
use pmc_kin::Joints;

use crate::pipeline::{SimulationTrace, Trace};
use crate::{MOTORS, MOTOR_IDS};

/// Most messages per `/sim/*` channel with automatic decimation.
pub const MAX_SIM_MESSAGES: usize = 5000;

/// Default of `[output] rate`: at most 200 messages per second of trace time on each channel,
/// the rate of `/tf` ([`crate::foxglove::FRAME_RATE`]), so that plots and the 3D view share
/// their instants. 50 points over a 4 Hz cycle: on `examples/simulate.toml` the plotted torque
/// peaks (`/motors/torque`, `/sim/torque`) are within 0.8 % of the full-rate ones, the tracking
/// error's within 2.5 % (`tests/test_foxglove_trace.py`), and the trace costs a fraction of what
/// every sample would (`examples/trace_cost.rs`, `docs/measurements.md`). The summary's
/// figures are of every sample whatever the rate; `[output] full_rate = true` writes every
/// sample.
pub const DEFAULT_TRACE_RATE: f64 = 200.0;

/// The smallest stride over samples `t` (s, increasing) that writes at most `rate` messages
/// per second on average (every sample if they come no faster, or with `rate = None`).
pub fn rate_stride(t: &[f64], rate: Option<f64>) -> usize {
    match (t.first(), t.last()) {
        (Some(&first), Some(&last)) => rate_stride_span(t.len(), first, last, rate),
        _ => 1,
    }
}

/// [`rate_stride`] over `n` samples evenly spread from `first` to `last` (s).
pub fn rate_stride_span(n: usize, first: f64, last: f64, rate: Option<f64>) -> usize {
    let Some(rate) = rate.filter(|r| r.is_finite() && *r > 0.0) else {
        return 1;
    };
    if last > first && n > 1 {
        let sampled = (n - 1) as f64 / (last - first);
        stride_for(sampled, rate)
    } else {
        1
    }
}

/// Stride that brings `sampled` (Hz) down to at most `rate` (Hz), relative tolerance 1e-9.
fn stride_for(sampled: f64, rate: f64) -> usize {
    let s = ((sampled / rate) * (1.0 - 1e-9)).ceil();
    if s.is_finite() && s >= 1.0 {
        s.min(usize::MAX as f64) as usize
    } else {
        1
    }
}

/// Stride of the `/sim/*` channels for `n` control periods at `sample_rate` (Hz): `decimate`
/// if given; else at most `rate` messages per second (every period with `rate = None`), and
/// at most [`MAX_SIM_MESSAGES`] messages unless `rate` is `None` (full rate).
pub fn sim_stride(n: usize, sample_rate: f64, decimate: Option<usize>, rate: Option<f64>) -> usize {
    if let Some(d) = decimate {
        return d.max(1);
    }
    match rate {
        Some(rate) => stride_for(sample_rate, rate).max(n.div_ceil(MAX_SIM_MESSAGES)),
        None => 1,
    }
}

/// The parts of `/motors/torque` after the totals `tau_*`: field prefix and what it is.
const TORQUE_PARTS: [(&str, &str); 5] = [
    ("inertial", "inertial torque I Psi_ddot"),
    (
        "velocity_product",
        "Coriolis and centrifugal torque C Psi_dot",
    ),
    ("gravity", "torque holding against gravity"),
    ("friction", "torque against viscous and Coulomb friction"),
    ("external", "torque resisting the external wrench"),
];

/// One numeric field of a message.
#[derive(Clone, Debug, PartialEq)]
pub struct Field {
    /// Field name (a protobuf identifier).
    pub name: String,
    /// What it is, with its unit, e.g. `gripper position x_c (m)`.
    pub description: String,
}

impl Field {
    /// A field from its name and description (with unit).
    pub fn new(name: impl Into<String>, description: impl Into<String>) -> Self {
        Field {
            name: name.into(),
            description: description.into(),
        }
    }
}

/// One channel: a topic with one message per sample time.
pub struct Channel<'a> {
    /// Topic, e.g. `/motors/angle`.
    pub topic: &'static str,
    /// Schema name, e.g. `pmc.MotorAngle`.
    pub schema_name: &'static str,
    /// What one message is.
    pub description: String,
    /// The fields after `t`, in order.
    pub fields: Vec<Field>,
    /// Sample times (s, >= 0); samples `0, stride, 2 stride, ..` each make one message.
    pub times: &'a [f64],
    /// Every `stride`-th sample is written (1: all).
    pub stride: usize,
    /// Sample `k` of `times` is sample `k * sequence_step` of its source (the `/sim/*`
    /// channels' samples are every `stride`-th control period): the messages' sequence
    /// numbers count the source's samples.
    pub sequence_step: usize,
    /// Repetition over cycles: one timeline with the simulation, whose cycles repeat the reference.
    pub repeat: Repeat,
    /// The field values at sample `k`, in the order of `fields`.
    pub values: Box<dyn Fn(usize) -> Vec<f64> + Sync + 'a>,
}

/// How a channel repeats its samples: `cycles` times, each shifted by `period` (s). A cycle whose
/// first sample falls on the previous cycle's last one (a closed cycle) skips it, so no instant
/// has two messages.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Repeat {
    /// Number of cycles (>= 1).
    pub cycles: usize,
    /// Time shift from one cycle to the next (s).
    pub period: f64,
}

impl Repeat {
    /// Written once, unshifted.
    pub const ONCE: Repeat = Repeat {
        cycles: 1,
        period: 0.0,
    };

    /// The repetition that makes a trajectory of sample times `t` cover `[t_0, t_end]`: as many
    /// cycles of its duration as it takes (at least one).
    pub fn covering(t: &[f64], t_end: f64) -> Repeat {
        let (Some(&first), Some(&last)) = (t.first(), t.last()) else {
            return Repeat::ONCE;
        };
        let period = last - first;
        if !(period > 0.0) || !(t_end > last) {
            return Repeat::ONCE;
        }
        let cycles = ((t_end - first) / period - 1e-9).ceil().max(1.0) as usize;
        Repeat { cycles, period }
    }
}

/// One message of a channel: sample `k` of cycle `cycle`, at `time` (s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Index into the channel's samples.
    pub k: usize,
    /// Time of the message (s): `times[k] + cycle * period`.
    pub time: f64,
    /// Running message number within the channel's samples over all cycles (`cycle * n + k`).
    pub sequence: usize,
}

impl Channel<'_> {
    /// The samples written in one cycle, in order.
    pub fn samples(&self) -> impl Iterator<Item = usize> {
        (0..self.times.len()).step_by(self.stride.max(1))
    }

    /// The messages written, over every cycle of [`Channel::repeat`], in time order.
    pub fn messages(&self) -> impl Iterator<Item = Sample> + '_ {
        repeated(self.times, self.stride, self.repeat)
    }

    /// The messages of cycle `cycle` of [`Channel::repeat`], in time order.
    pub fn messages_of_cycle(&self, cycle: usize) -> impl Iterator<Item = Sample> + '_ {
        repeated_cycles(self.times, self.stride, self.repeat, cycle..cycle + 1)
    }
}

/// Samples `0, stride, ..` of `times`, repeated as `repeat` says (see [`Repeat`]).
pub fn repeated(times: &[f64], stride: usize, repeat: Repeat) -> impl Iterator<Item = Sample> + '_ {
    repeated_cycles(times, stride, repeat, 0..repeat.cycles.max(1))
}

/// The samples of [`repeated`] in its cycles `cycles` only (a cycle at a time: the trace is
/// written so, in memory of one cycle).
pub fn repeated_cycles(
    times: &[f64],
    stride: usize,
    repeat: Repeat,
    cycles: std::ops::Range<usize>,
) -> impl Iterator<Item = Sample> + '_ {
    let n = times.len();
    let closed = n > 1
        && repeat.cycles > 1
        && (times[0] + repeat.period - times[n - 1]).abs() <= 1e-9 * repeat.period.abs().max(1.0);
    let cycles = cycles.start..cycles.end.min(repeat.cycles.max(1));
    cycles.flat_map(move |c| {
        (0..n)
            .step_by(stride.max(1))
            .filter(move |&k| !(closed && c > 0 && k == 0))
            .map(move |k| Sample {
                k,
                time: times[k] + c as f64 * repeat.period,
                sequence: c * n + k,
            })
    })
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
        description: quantity.into(),
        fields: MOTORS
            .iter()
            .map(|m| Field::new(*m, format!("{quantity} of motor {} ({unit})", &m[4..])))
            .collect(),
        times,
        stride: 1,
        sequence_step: 1,
        repeat: Repeat::ONCE,
        values: Box::new(move |k| data[k].iter().copied().collect()),
    }
}

/// One field per motor: `{prefix}_{1L..2R}`, described as `{what} of motor {id} ({unit})`.
fn motor_fields(prefix: &str, what: &str, unit: &str) -> impl Iterator<Item = Field> {
    let (prefix, what, unit) = (prefix.to_string(), what.to_string(), unit.to_string());
    MOTOR_IDS.into_iter().map(move |m| {
        Field::new(
            format!("{prefix}_{m}"),
            format!("{what} of motor {m} ({unit})"),
        )
    })
}

/// Fields of a pose with its derivatives, in the order of `CartesianTrajectory`'s x, xd, xdd.
const POSE_FIELDS: [(&str, &str); 12] = [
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

fn pose_channel<'a>(
    topic: &'static str,
    schema_name: &'static str,
    description: String,
    cart: &'a pmc_kin::CartesianTrajectory,
) -> Channel<'a> {
    Channel {
        topic,
        schema_name,
        description,
        fields: POSE_FIELDS
            .iter()
            .map(|(n, d)| Field::new(*n, *d))
            .collect(),
        times: cart.t(),
        stride: 1,
        sequence_step: 1,
        repeat: Repeat::ONCE,
        values: Box::new(|k| {
            cart.x()[k]
                .iter()
                .chain(cart.xd()[k].iter())
                .chain(cart.xdd()[k].iter())
                .copied()
                .collect()
        }),
    }
}

/// Names of the components of `sigma_v` (per drive: translation `u`, rotation `th`).
const SIGMA_IDS: [&str; 4] = ["1u", "1th", "2u", "2th"];

/// The `/sim/*` channels.
fn sim_channels(sim: &SimulationTrace) -> Vec<Channel<'_>> {
    let h = &sim.history;
    let n = sim.periods;
    let messages = h.t.len();
    let rate = sim.sample_rate / sim.stride.max(1) as f64;
    let note = format!(
        "; decimated: every {} control period(s) of {} Hz, i.e. {messages} of {n} periods ({rate} messages/s; stride from output.decimate, \
         or automatic: output.rate, at most {MAX_SIM_MESSAGES} messages)",
        sim.stride, sim.sample_rate
    );
    // The histories hold the written periods only: every entry is written.
    let t = h.t.as_slice();
    let stride = 1;
    let sequence_step = sim.stride.max(1);
    let mut out = vec![
        Channel {
            topic: "/sim/state",
            schema_name: "pmc.SimState",
            description: format!("closed loop ({}): true motor angles and speeds of the plant, and the reference angles{note}", sim.controller),
            fields: motor_fields("psi", "angle", "rad")
                .chain(motor_fields("psi_d", "speed", "rad/s"))
                .chain(motor_fields("psi_ref", "reference angle", "rad"))
                .collect(),
            times: t,
            stride,
            sequence_step,
            repeat: Repeat::ONCE,
            values: Box::new(|k| h.psi[k].iter().chain(h.psi_d[k].iter()).chain(h.psi_ref[k].iter()).copied().collect()),
        },
        Channel {
            topic: "/sim/torque",
            schema_name: "pmc.SimTorque",
            description: format!("closed loop ({}): feed-forward (inverse dynamics), feedback and applied (held, after saturation) motor torques{note}", sim.controller),
            fields: motor_fields("ff", "feed-forward torque", "N m")
                .chain(motor_fields("fb", "feedback torque", "N m"))
                .chain(motor_fields("tau", "applied torque", "N m"))
                .collect(),
            times: t,
            stride,
            sequence_step,
            repeat: Repeat::ONCE,
            values: Box::new(|k| h.tau_ff[k].iter().chain(h.tau_fb[k].iter()).chain(h.tau[k].iter()).copied().collect()),
        },
        Channel {
            topic: "/sim/tracking",
            schema_name: "pmc.SimTracking",
            description: format!("closed loop ({}): gripper position and orientation errors (forward kinematics) and motor-angle errors psi_ref - psi{note}", sim.controller),
            fields: [
                Field::new("position_error_mm", "gripper position error |p - p_ref| (mm)"),
                Field::new("orientation_error_deg", "gripper orientation error |phi - phi_ref| (deg)"),
            ]
            .into_iter()
            .chain(motor_fields("joint_error", "angle error psi_ref - psi", "rad"))
            .collect(),
            times: t,
            stride,
            sequence_step,
            repeat: Repeat::ONCE,
            values: Box::new(|k| {
                let e: Joints = h.psi_ref[k] - h.psi[k];
                [h.position_error_mm[k], h.orientation_error_deg[k]].into_iter().chain(e.iter().copied()).collect()
            }),
        },
    ];
    if sim.controller == ControllerKind::Lqr {
        out.push(Channel {
            topic: "/sim/observer",
            schema_name: "pmc.SimObserver",
            description: format!("minimum-order observer: estimated and true normalised speeds sigma_v = J_v psi_d per C-drive (u: translation, th: rotation){note}"),
            fields: SIGMA_IDS
                .iter()
                .map(|c| Field::new(format!("sigma_v_hat_{c}"), format!("observer estimate of sigma_v, drive {} {} (m/s)", &c[..1], &c[1..])))
                .chain(SIGMA_IDS.iter().map(|c| Field::new(format!("sigma_v_{c}"), format!("true sigma_v, drive {} {} (m/s)", &c[..1], &c[1..]))))
                .collect(),
            times: t,
            stride,
            sequence_step,
            repeat: Repeat::ONCE,
            values: Box::new(|k| h.sigma_v_hat[k].iter().chain(h.sigma_v[k].iter()).copied().collect()),
        });
    }
    out
}

/// The channels of a trace, in topic order of the file.
pub fn channels(trace: &Trace) -> Vec<Channel<'_>> {
    let cart = &trace.cartesian;
    let joint = &trace.joint;
    let t = cart.t();
    let peak_torque = trace.robot.motor.peak_torque;
    let scheduled = trace.schedule.as_ref().map(|s| s.method);
    let pose_description = match scheduled {
        Some(m) => format!("reference pose of the gripper with its first two time derivatives, scheduled ({m}): the retimed trajectory"),
        None => "reference pose of the gripper with its first two time derivatives".into(),
    };
    let mut out = vec![
        pose_channel("/reference/pose", "pmc.ReferencePose", pose_description, cart),
        motor_channel("/motors/angle", "pmc.MotorAngle", "angle", "rad", t, joint.psi()),
        motor_channel("/motors/speed", "pmc.MotorSpeed", "speed", "rad/s", t, joint.psi_d()),
        motor_channel("/motors/acceleration", "pmc.MotorAcceleration", "angular acceleration", "rad/s^2", t, joint.psi_dd()),
        Channel {
            topic: "/motors/torque",
            schema_name: "pmc.MotorTorque",
            description: "motor torques from the inverse dynamics: totals tau_* = inertial_* + velocity_product_* + gravity_* + friction_* + external_*".into(),
            fields: MOTOR_IDS
                .iter()
                .map(|m| Field::new(format!("tau_{m}"), format!("torque of motor {m} (N m)")))
                .chain(TORQUE_PARTS.iter().flat_map(|(part, what)| {
                    MOTOR_IDS.iter().map(move |m| Field::new(format!("{part}_{m}"), format!("{what}, motor {m} (N m)")))
                }))
                .collect(),
            times: t,
            stride: 1,
            sequence_step: 1,
            repeat: Repeat::ONCE,
            values: Box::new(|k| {
                let b = &trace.torques[k];
                [b.total, b.inertial, b.velocity_product, b.gravity, b.friction, b.external].iter().flat_map(|j| j.iter().copied()).collect()
            }),
        },
        Channel {
            topic: "/motors/torque_ratio",
            schema_name: "pmc.MotorTorqueRatio",
            description: "|tau| over the motor's peak torque, per motor".into(),
            fields: MOTOR_IDS.iter().map(|m| Field::new(format!("ratio_{m}"), format!("|tau| of motor {m} over its peak torque (-)"))).collect(),
            times: t,
            stride: 1,
            sequence_step: 1,
            repeat: Repeat::ONCE,
            values: Box::new(move |k| trace.torques[k].total.iter().map(|v| v.abs() / peak_torque).collect()),
        },
        Channel {
            topic: "/kinematics/condition",
            schema_name: "pmc.Condition",
            description: "2-norm condition number of the Jacobian dPsi/dx, pose in m and rad".into(),
            fields: vec![Field::new("condition", "condition number of the Jacobian (-)")],
            times: t,
            stride: 1,
            sequence_step: 1,
            repeat: Repeat::ONCE,
            values: Box::new(|k| vec![trace.condition[k]]),
        },
    ];
    if let Some(s) = &trace.schedule {
        let before = &s.before;
        let (t0, t1) = (before.cartesian.t(), s.after.cartesian.t());
        debug_assert_eq!(t0, t1, "before and after share the instants as run");
        out.push(pose_channel(
            "/reference/pose_original",
            "pmc.ReferencePose",
            "reference pose of the gripper with its first two time derivatives, as given (before scheduling), at the same instants as the scheduled one".into(),
            &before.cartesian,
        ));
        out.push(Channel {
            topic: "/schedule/torque_original",
            schema_name: "pmc.ScheduleTorqueOriginal",
            description: "motor torques of the trajectory as given (before scheduling), at the same instants as the scheduled one".into(),
            fields: motor_fields("tau", "torque before scheduling", "N m").collect(),
            times: t0,
            stride: 1,
            sequence_step: 1,
            repeat: Repeat::ONCE,
            values: Box::new(|k| before.torque[k].iter().copied().collect()),
        });
        out.push(Channel {
            topic: "/schedule/c_t",
            schema_name: "pmc.ScheduleTimeScaling",
            description: format!(
                "time scaling ({}): one message per sample of the motion as run, at its time t = t_new; t_original is the time on the original clock of the pose it reaches, C_t = dt_new/dt_original there",
                s.method
            ),
            fields: vec![
                Field::new("t_original", "time on the original clock of the pose reached (s)"),
                Field::new("t_new", "time of the sample after scheduling (s)"),
                Field::new("c_t", "time-step scaling C_t = dt_new/dt_original (-)"),
            ],
            times: t1,
            stride: 1,
            sequence_step: 1,
            repeat: Repeat::ONCE,
            values: Box::new(move |k| vec![s.t_original[k], t1[k], s.c_t[k]]),
        });
    }
    // Every channel along the reference at the trace's rate ([output] rate).
    for c in &mut out {
        c.stride = trace.stride;
    }
    if let Some(sim) = &trace.simulation {
        // One timeline: the reference and everything along it repeat over the simulated cycles.
        let repeat = timeline(trace);
        for c in &mut out {
            c.repeat = repeat;
        }
        out.extend(sim_channels(sim));
    }
    out
}

/// How the channels along the reference repeat: once, or over every simulated cycle in a
/// simulation trace (so that they cover the span of `/sim/*`).
pub fn timeline(trace: &Trace) -> Repeat {
    match &trace.simulation {
        Some(sim) => match sim.t_end() {
            Some(t_end) => Repeat::covering(trace.cartesian.t(), t_end),
            None => Repeat::ONCE,
        },
        None => Repeat::ONCE,
    }
}
