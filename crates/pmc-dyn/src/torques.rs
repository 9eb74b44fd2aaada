//! Inverse dynamics along a whole trajectory and the motor checks (peak and RMS torque against
//! the motor ratings, peak speed against the maximum), and the search for the highest cycle
//! frequency the motors can take.

use serde::{Deserialize, Serialize};

use pmc_kin::{AdeptCycle, JointTrajectory, Joints, Kinematics, Motor, TrajectoryError};

use crate::error::DynError;
use crate::model::{Dynamics, TorqueBreakdown};
use crate::search::{highest_frequency, lowest_search_frequency, SearchStart};

/// Inverse dynamics at every sample of a joint trajectory (configuration by forward kinematics).
pub fn torque_trajectory(
    dynamics: &Dynamics,
    traj: &JointTrajectory,
) -> Result<Vec<TorqueBreakdown>, DynError> {
    let mut out = Vec::with_capacity(traj.len());
    for k in 0..traj.len() {
        let cfg = dynamics
            .configuration(&traj.psi()[k])
            .map_err(|source| DynError::AtSample {
                index: k,
                t: traj.t()[k],
                source,
            })?;
        let tb = dynamics.inverse_dynamics_at(&cfg, &traj.psi_d()[k], &traj.psi_dd()[k]);
        crate::model::check_result("motor torques", Some(k), &tb)?;
        out.push(tb);
    }
    Ok(out)
}

/// Time-weighted RMS (trapezoidal rule) of a per-motor quantity over a trajectory.
pub fn rms(t: &[f64], values: &[Joints]) -> Joints {
    let mut acc = Joints::zeros();
    for k in 1..t.len() {
        let dt = t[k] - t[k - 1];
        acc += (values[k].component_mul(&values[k]) + values[k - 1].component_mul(&values[k - 1]))
            * (0.5 * dt);
    }
    (acc / (t[t.len() - 1] - t[0])).map(f64::sqrt)
}

/// Motor names in the order of every per-motor array: `1L, 1R, 2L, 2R` (C-drive 1 left and
/// right, C-drive 2 left and right).
pub const MOTOR_IDS: [&str; 4] = ["1L", "1R", "2L", "2R"];

/// Serde of a motor index (0-3) as its name, `psi_1L` .. `psi_2R`, the name every output uses.
pub mod motor_name {
    use serde::{de::Error as _, ser::Error as _, Deserialize, Deserializer, Serializer};

    use super::MOTOR_IDS;

    /// The index as `psi_1L` .. `psi_2R`.
    pub fn serialize<S: Serializer>(m: &usize, s: S) -> Result<S::Ok, S::Error> {
        match MOTOR_IDS.get(*m) {
            Some(id) => s.serialize_str(&format!("psi_{id}")),
            None => Err(S::Error::custom(format!("motor index {m} is not 0-3"))),
        }
    }

    /// An optional index, as an optional name.
    pub mod option {
        use serde::{Deserialize, Deserializer, Serializer};

        /// `None` as `null`, an index as its name.
        pub fn serialize<S: Serializer>(m: &Option<usize>, s: S) -> Result<S::Ok, S::Error> {
            match m {
                Some(m) => super::serialize(m, s),
                None => s.serialize_none(),
            }
        }

        /// `null` as `None`, a name as its index.
        pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<usize>, D::Error> {
            #[derive(Deserialize)]
            struct Name(#[serde(deserialize_with = "super::deserialize")] usize);
            Ok(Option::<Name>::deserialize(d)?.map(|n| n.0))
        }
    }

    /// `psi_1L` .. `psi_2R` as the index.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
        let name = String::deserialize(d)?;
        MOTOR_IDS
            .iter()
            .position(|id| name.strip_prefix("psi_") == Some(id))
            .ok_or_else(|| {
                D::Error::custom(format!(
                    "unknown motor `{name}` (expected psi_1L, psi_1R, psi_2L or psi_2R)"
                ))
            })
    }
}

/// A motor limit: what a [`Violation`] exceeds, and which limit binds a frequency search.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Limit {
    /// `|tau|` at any instant against the motor's peak (instantaneous) torque.
    PeakTorque,
    /// `|psi_dot|` at any instant against the motor's maximum speed.
    Speed,
    /// The RMS of `tau` against the motor's rated (continuous, thermal) torque.
    RmsTorque,
}

impl Limit {
    /// Every limit, in the order they are reported.
    pub const ALL: [Limit; 3] = [Limit::PeakTorque, Limit::Speed, Limit::RmsTorque];

    /// Its name in messages and summaries: `peak torque`, `speed` or `RMS torque`.
    pub fn name(self) -> &'static str {
        match self {
            Limit::PeakTorque => "peak torque",
            Limit::Speed => "speed",
            Limit::RmsTorque => "RMS torque",
        }
    }

    /// Unit of the value and the rating: `N m` or `rad/s`.
    pub fn unit(self) -> &'static str {
        match self {
            Limit::PeakTorque | Limit::RmsTorque => "N m",
            Limit::Speed => "rad/s",
        }
    }

    /// The exponent `p` of its ratio's growth `r ~ f^p` with the cycle frequency under time
    /// scaling (speed 1, torques 2), from which a frequency search first predicts the crossing.
    pub fn exponent(self) -> f64 {
        match self {
            Limit::Speed => crate::search::SPEED_EXPONENT,
            Limit::PeakTorque | Limit::RmsTorque => crate::search::TORQUE_EXPONENT,
        }
    }
}

impl std::fmt::Display for Limit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The ratings a motor is checked against (all four motors are alike).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Ratings {
    /// Peak (instantaneous) torque (N m).
    pub peak_torque: f64,
    /// Rated (continuous) torque, the bound on the RMS torque (N m).
    pub rated_torque: f64,
    /// Maximum speed (rad/s).
    pub max_speed: f64,
}

impl Ratings {
    /// The rating of `limit` (N m or rad/s).
    pub fn of(&self, limit: Limit) -> f64 {
        match limit {
            Limit::PeakTorque => self.peak_torque,
            Limit::Speed => self.max_speed,
            Limit::RmsTorque => self.rated_torque,
        }
    }
}

impl From<&Motor> for Ratings {
    fn from(m: &Motor) -> Self {
        Ratings {
            peak_torque: m.peak_torque,
            rated_torque: m.rated_torque,
            max_speed: m.max_speed,
        }
    }
}

/// One motor over one limit: which, where and by how much.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Violation {
    /// The limit exceeded.
    pub limit: Limit,
    /// The motor, 0-3 ([`MOTOR_IDS`]: 1L, 1R, 2L, 2R); serialised by name, `psi_1L` ..
    /// `psi_2R`.
    #[serde(with = "motor_name")]
    pub motor: usize,
    /// Time of the worst excess (s): of the largest `|tau|` or `|psi_dot|`; for the RMS torque,
    /// of the motor's largest `|tau|` within the window the RMS is taken over. Serialised as
    /// `t_s`.
    #[serde(rename = "t_s")]
    pub t: f64,
    /// The motor's peak `|tau|` (N m), peak `|psi_dot|` (rad/s) or RMS torque (N m).
    pub value: f64,
    /// The rating it is held against (N m or rad/s).
    pub rating: f64,
    /// `value / rating` (-), above 1.
    pub ratio: f64,
}

impl Violation {
    /// A violation if `value` exceeds `rating` (a non-finite value is one too).
    pub fn check(limit: Limit, motor: usize, t: f64, value: f64, rating: f64) -> Option<Self> {
        (!(value <= rating)).then_some(Violation {
            limit,
            motor,
            t,
            value,
            rating,
            ratio: value / rating,
        })
    }

    /// The motor's name, `1L` .. `2R`.
    pub fn motor_id(&self) -> &'static str {
        MOTOR_IDS.get(self.motor).copied().unwrap_or("?")
    }
}

impl std::fmt::Display for Violation {
    /// E.g. `2L peak torque 4.420 N m > 3.820 N m (116 %) at t = 0.1230 s`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let unit = self.limit.unit();
        let digits = match self.limit {
            Limit::Speed => 1,
            Limit::PeakTorque | Limit::RmsTorque => 3,
        };
        write!(
            f,
            "{} {} {:.digits$} {unit} > {:.digits$} {unit} ({:.0} %)",
            self.motor_id(),
            self.limit,
            self.value,
            self.rating,
            100.0 * self.ratio
        )?;
        match self.limit {
            Limit::RmsTorque => write!(f, ", largest |tau| at t = {:.4} s", self.t),
            Limit::PeakTorque | Limit::Speed => write!(f, " at t = {:.4} s", self.t),
        }
    }
}

/// Sort violations worst first (highest ratio), then by limit and motor.
pub fn sort_violations(v: &mut [Violation]) {
    v.sort_by(|a, b| {
        b.ratio
            .total_cmp(&a.ratio)
            .then((a.limit as u8).cmp(&(b.limit as u8)))
            .then(a.motor.cmp(&b.motor))
    });
}

/// Motor checks along one trajectory (all arrays per motor: 1L, 1R, 2L, 2R).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MotorCheck {
    /// Peak `|tau|` (N m).
    pub peak_torque: [f64; 4],
    /// Time of the peak torque (s).
    pub peak_torque_time: [f64; 4],
    /// RMS torque over the trajectory (N m).
    pub rms_torque: [f64; 4],
    /// Peak `|psi_dot|` (rad/s).
    pub peak_speed: [f64; 4],
    /// Time of the peak speed (s).
    pub peak_speed_time: [f64; 4],
    /// Peak torque over the motor's peak rating (-).
    pub peak_torque_ratio: [f64; 4],
    /// RMS torque over the motor's rated (continuous) torque (-).
    pub rms_torque_ratio: [f64; 4],
    /// Peak speed over the motor's maximum speed (-).
    pub speed_ratio: [f64; 4],
    /// Index (0-3) of the motor working hardest (highest peak-torque ratio); serialised by
    /// name, `psi_1L` .. `psi_2R`.
    #[serde(serialize_with = "motor_name::serialize")]
    pub hardest_motor: usize,
    /// Every motor within its peak torque, rated RMS torque and maximum speed: no
    /// [`MotorCheck::violations`].
    pub limits_ok: bool,
    /// The ratings checked against.
    pub ratings: Ratings,
}

/// Per motor, the largest `|v|` and the time of its first occurrence.
fn peaks_with_time(t: &[f64], values: &[Joints]) -> ([f64; 4], [f64; 4]) {
    let mut peak = [0.0; 4];
    let mut when = [t.first().copied().unwrap_or(0.0); 4];
    for (k, v) in values.iter().enumerate() {
        for m in 0..4 {
            if v[m].abs() > peak[m] {
                peak[m] = v[m].abs();
                when[m] = t[k];
            }
        }
    }
    (peak, when)
}

/// The motor (0-3) with the largest of the ratios `r` (the last of equal ones).
fn worst_of(r: &[f64; 4]) -> usize {
    (0..4).max_by(|&a, &b| r[a].total_cmp(&r[b])).unwrap_or(0)
}

impl MotorCheck {
    /// Evaluate a trajectory and its torques against the motor data.
    pub fn new(motor: &Motor, t: &[f64], psi_d: &[Joints], tau: &[Joints]) -> Self {
        let ratings = Ratings::from(motor);
        let (peak, when) = peaks_with_time(t, tau);
        let (speed, speed_when) = peaks_with_time(t, psi_d);
        let rms_t: [f64; 4] = rms(t, tau).into();
        let ratio = |v: [f64; 4], lim: f64| v.map(|x| x / lim);
        let ptr = ratio(peak, ratings.peak_torque);
        let rtr = ratio(rms_t, ratings.rated_torque);
        let sr = ratio(speed, ratings.max_speed);
        let hardest = worst_of(&ptr);
        let within = (0..4).all(|m| ptr[m] <= 1.0 && rtr[m] <= 1.0 && sr[m] <= 1.0);
        MotorCheck {
            peak_torque: peak,
            peak_torque_time: when,
            rms_torque: rms_t,
            peak_speed: speed,
            peak_speed_time: speed_when,
            peak_torque_ratio: ptr,
            rms_torque_ratio: rtr,
            speed_ratio: sr,
            hardest_motor: hardest,
            limits_ok: within,
            ratings,
        }
    }

    /// The largest of the peak-torque and speed ratios: above 1, some motor is out of its
    /// instantaneous limits.
    pub fn peak_ratio(&self) -> f64 {
        self.peak_torque_ratio
            .iter()
            .chain(&self.speed_ratio)
            .fold(0.0_f64, |m, &v| m.max(v))
    }

    /// Every motor's ratio for one limit (-).
    fn ratios(&self, limit: Limit) -> &[f64; 4] {
        match limit {
            Limit::PeakTorque => &self.peak_torque_ratio,
            Limit::Speed => &self.speed_ratio,
            Limit::RmsTorque => &self.rms_torque_ratio,
        }
    }

    /// The largest ratio over the motors for one limit (-).
    pub fn ratio(&self, limit: Limit) -> f64 {
        self.ratios(limit).iter().fold(0.0_f64, |m, &v| m.max(v))
    }

    /// The motor (0-3) with the largest ratio for one limit.
    pub fn worst_motor(&self, limit: Limit) -> usize {
        worst_of(self.ratios(limit))
    }

    /// Every motor over every limit, worst first (empty if all are within).
    pub fn violations(&self) -> Vec<Violation> {
        let mut out = Vec::new();
        for m in 0..4 {
            let checks = [
                (
                    Limit::PeakTorque,
                    self.peak_torque_time[m],
                    self.peak_torque[m],
                ),
                (Limit::Speed, self.peak_speed_time[m], self.peak_speed[m]),
                (
                    Limit::RmsTorque,
                    self.peak_torque_time[m],
                    self.rms_torque[m],
                ),
            ];
            for (limit, t, value) in checks {
                out.extend(Violation::check(limit, m, t, value, self.ratings.of(limit)));
            }
        }
        sort_violations(&mut out);
        out
    }
}

/// Motor checks of the Adept cycle `template` run at frequency `f`, sampled at `samples` points.
pub fn adept_check(
    dynamics: &Dynamics,
    motor: &Motor,
    template: &AdeptCycle,
    f: f64,
    samples: usize,
) -> Result<MotorCheck, DynError> {
    let kin: &Kinematics = &dynamics.bodies.kin;
    let cycle = AdeptCycle {
        frequency: f,
        ..template.clone()
    };
    let traj = cycle.sample(samples)?.to_joint(kin)?;
    let tau: Vec<Joints> = torque_trajectory(dynamics, &traj)?
        .iter()
        .map(|b| b.total)
        .collect();
    Ok(MotorCheck::new(motor, traj.t(), traj.psi_d(), &tau))
}

/// Which limit is reached first as the cycle frequency rises. Each frequency is the highest in
/// `(0, f_max]` with every motor within that limit (to 1e-3 Hz): `f_max` if the limit is not
/// reached up to it, `None` if it is exceeded even at [`lowest_search_frequency`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrequencyLimit {
    /// The highest frequency (Hz) with every motor within its peak torque.
    pub peak_torque_frequency: Option<f64>,
    /// The highest frequency (Hz) with every motor within its maximum speed.
    pub speed_frequency: Option<f64>,
    /// The highest frequency (Hz) with every motor's RMS torque over the cycle (the cycle run
    /// back to back) within its rated torque: the thermal limit.
    pub rms_torque_frequency: Option<f64>,
    /// The motor (0-3) that first exceeds its peak torque; serialised by name.
    #[serde(with = "motor_name::option")]
    pub first_motor: Option<usize>,
    /// The limit with the lowest frequency: the one that binds (`None` if none is reached up to
    /// `f_max`).
    pub binding: Option<Limit>,
    /// The motor (0-3) that first exceeds the binding limit; serialised by name.
    #[serde(with = "motor_name::option")]
    pub binding_motor: Option<usize>,
}

impl FrequencyLimit {
    /// The limit from the three searches' frequencies (peak torque, speed, RMS torque; `None`
    /// if over even at the lowest tried), with the binding limit and the motors that are over:
    /// `motor_over(limit, f)` names the motor over `limit` just above `f`. Shared by the cycle
    /// as given and the scheduled searches.
    pub fn from_searches<E>(
        [ft, fs, fr]: [Option<f64>; 3],
        f_max: f64,
        mut motor_over: impl FnMut(Limit, Option<f64>) -> Result<Option<usize>, E>,
    ) -> Result<Self, E> {
        let mut limit = FrequencyLimit {
            peak_torque_frequency: ft,
            speed_frequency: fs,
            rms_torque_frequency: fr,
            first_motor: motor_over(Limit::PeakTorque, ft)?,
            binding: None,
            binding_motor: None,
        };
        limit.binding = limit.binding_limit(f_max);
        if let Some(l) = limit.binding {
            limit.binding_motor = motor_over(l, limit.of(l))?;
        }
        Ok(limit)
    }

    /// The highest frequency within every limit (Hz): the lowest of the three, `None` if some
    /// limit is exceeded even at [`lowest_search_frequency`].
    pub fn frequency(&self) -> Option<f64> {
        let all = [
            self.peak_torque_frequency,
            self.speed_frequency,
            self.rms_torque_frequency,
        ];
        all.iter()
            .try_fold(f64::INFINITY, |m, f| f.map(|f| m.min(f)))
    }

    /// The limit with the lowest frequency, the one that binds (`None`, over even at the lowest
    /// frequency tried, is the lowest of all); `None` if every limit holds up to `f_max`.
    pub fn binding_limit(&self, f_max: f64) -> Option<Limit> {
        let key = |l: Limit| self.of(l).unwrap_or(f64::NEG_INFINITY);
        Limit::ALL
            .into_iter()
            .filter(|&l| key(l) < f_max)
            .min_by(|&a, &b| key(a).total_cmp(&key(b)))
    }

    /// The highest frequency (Hz) within one limit.
    pub fn of(&self, limit: Limit) -> Option<f64> {
        match limit {
            Limit::PeakTorque => self.peak_torque_frequency,
            Limit::Speed => self.speed_frequency,
            Limit::RmsTorque => self.rms_torque_frequency,
        }
    }
}

/// Search the Adept-cycle frequencies at which the first motor exceeds its peak torque, its
/// maximum speed and its rated RMS torque (up to `f_max`, to 1e-3 Hz), and which binds.
pub fn adept_frequency_limit(
    dynamics: &Dynamics,
    motor: &Motor,
    template: &AdeptCycle,
    samples: usize,
    f_max: f64,
) -> Result<FrequencyLimit, DynError> {
    let check = |f: f64| adept_check(dynamics, motor, template, f, samples);
    // Too few samples to see the cycle move (2 samples are its two rest poses): no limit is
    // ever reached on them, and the search would report its upper end as the limit.
    if check(f_max)?.peak_speed.iter().all(|v| *v == 0.0) {
        return Err(TrajectoryError::Invalid {
            key: "samples",
            value: samples as f64,
            reason: "are too few to judge the cycle: on them its motors do not move (use more, e.g. the default 1001)",
        }
        .into());
    }
    let search = |limit: Limit| {
        let start = SearchStart {
            frequency: template.frequency,
            exponent: limit.exponent(),
        };
        highest_frequency(|f| check(f).map(|c| c.ratio(limit)), start, f_max, 1e-3)
    };
    let ft = search(Limit::PeakTorque)?;
    let fs = search(Limit::Speed)?;
    let fr = search(Limit::RmsTorque)?;
    // Just above a frequency found (or at the lowest frequency tried, if even that is over),
    // the motor that is over.
    let lowest = lowest_search_frequency(f_max);
    let motor_over = |limit: Limit, f: Option<f64>| -> Result<Option<usize>, DynError> {
        match f {
            Some(f) if f >= f_max => Ok(None),
            Some(f) => Ok(Some(check((f + 2e-3).min(f_max))?.worst_motor(limit))),
            None => Ok(Some(check(lowest)?.worst_motor(limit))),
        }
    };
    FrequencyLimit::from_searches([ft, fs, fr], f_max, motor_over)
}
