//! The highest Adept-cycle frequency a scheduled cycle reaches, per limit (peak torque, speed,
//! rated RMS torque): each trial frequency scheduled and measured as run.

use pmc_dyn::{highest_frequency, Dynamics, FrequencyLimit, Limit, SearchStart};
use pmc_kin::{AdeptCycle, Motor};

use super::{max4, schedule, Effort, Method, ScheduleError, ScheduleSettings};
use crate::path::PathError;

/// Most samples of the as-run evaluation of one trial cycle in [`max_frequency`].
pub const MAX_FREQUENCY_SAMPLES: f64 = 100_000.0;

/// The effort as run of the cycle of `template` at frequency `f`, sampled at `samples` points and
/// scheduled by `settings`: one trial of a frequency search. Evaluated at the sample rate, but at
/// most [`MAX_FREQUENCY_SAMPLES`] samples over the cycle (a search may go down to
/// [`pmc_dyn::lowest_search_frequency`]: cycles of minutes).
fn trial_effort(
    dynamics: &Dynamics,
    motor: &Motor,
    template: &AdeptCycle,
    samples: usize,
    settings: &ScheduleSettings,
    f: f64,
) -> Result<Effort, ScheduleError> {
    let cycle = AdeptCycle {
        frequency: f,
        ..template.clone()
    };
    let traj = cycle.sample(samples)?;
    let settings = ScheduleSettings {
        sample_rate: settings.sample_rate.min(MAX_FREQUENCY_SAMPLES * f),
        ..settings.clone()
    };
    Ok(schedule(dynamics, motor, &traj, &settings)?.after.effort)
}

/// The motor (0-3) furthest over `limit` in an effort (all motors share one rating).
fn worst_motor(e: &Effort, limit: Limit) -> usize {
    let v = match limit {
        Limit::PeakTorque => &e.peak_torque,
        Limit::Speed => &e.peak_speed,
        Limit::RmsTorque => &e.rms_torque,
    };
    (0..4).fold(0, |m, i| if v[i] > v[m] { i } else { m })
}

/// The highest Adept-cycle frequency (Hz, to `tol`) per limit (peak torque, speed, rated RMS
/// torque) and the one that binds, as [`pmc_dyn::adept_frequency_limit`] finds them for the
/// cycle as given, here for the cycle of `template` sampled at `samples` points and scheduled by
/// `settings` at every trial frequency, each trial measured as run. Each search starts at the
/// template's own frequency ([`pmc_dyn::search`]); trials are shared between the searches.
/// `optimized`, whose trials each run an optimiser, starts each search where `auto`'s (its
/// starting point, cheap) found that limit, so that its own trials only confirm. A trial
/// frequency at which the method's own bounds cannot hold ([`PathError::Infeasible`]: `smooth`'s
/// rate bounds, or the peak torque under its RMS objective) counts as over every limit.
pub fn frequency_limits(
    dynamics: &Dynamics,
    motor: &Motor,
    template: &AdeptCycle,
    samples: usize,
    settings: &ScheduleSettings,
    f_max: f64,
    tol: f64,
) -> Result<FrequencyLimit, ScheduleError> {
    let trials = Trials {
        dynamics,
        motor,
        template,
        samples,
        settings,
        done: std::sync::Mutex::new(Vec::new()),
    };
    let starts = trials.search_starts(f_max, tol)?;
    trials.shared_starts(&starts)?;
    let found = trials.searches(&starts, f_max, tol)?;
    FrequencyLimit::from_searches(found, f_max, |limit, f| {
        trials.motor_over(limit, f, f_max, tol)
    })
}

/// The trials of a frequency search, shared by its three searches (which run in parallel):
/// each trial frequency's effort as run, or `None` where the method's own bounds cannot hold
/// at that frequency (over every limit).
struct Trials<'a> {
    dynamics: &'a Dynamics,
    motor: &'a Motor,
    template: &'a AdeptCycle,
    samples: usize,
    settings: &'a ScheduleSettings,
    done: std::sync::Mutex<Vec<(f64, Option<Effort>)>>,
}

impl Trials<'_> {
    /// Where each search of [`frequency_limits`] starts (peak torque, speed, RMS torque): the
    /// template's frequency, or for `optimized` the limits `auto` finds (the template's
    /// frequency for a limit `auto` does not find).
    fn search_starts(&self, f_max: f64, tol: f64) -> Result<[f64; 3], ScheduleError> {
        let (t, settings) = (self.template, self.settings);
        Ok(match settings.method {
            Method::Optimized => {
                let auto = ScheduleSettings {
                    method: Method::Auto,
                    ..settings.clone()
                };
                let found = frequency_limits(
                    self.dynamics,
                    self.motor,
                    t,
                    self.samples,
                    &auto,
                    f_max,
                    tol,
                )?;
                Limit::ALL.map(|l| found.of(l).unwrap_or(t.frequency))
            }
            _ => [t.frequency; 3],
        })
    }

    /// Tries once, before the searches part, each start that several searches share.
    fn shared_starts(&self, starts: &[f64; 3]) -> Result<(), ScheduleError> {
        for (i, f) in starts.iter().enumerate() {
            let shared = starts.iter().filter(|g| *g == f).count() > 1;
            if shared && !starts[..i].contains(f) {
                self.effort(*f)?;
            }
        }
        Ok(())
    }

    /// The three searches (peak torque, speed, RMS torque) from `starts`, in parallel; the
    /// first error in that order.
    fn searches(
        &self,
        starts: &[f64; 3],
        f_max: f64,
        tol: f64,
    ) -> Result<[Option<f64>; 3], ScheduleError> {
        let search = |limit: Limit, start: f64| {
            let start = SearchStart {
                frequency: start,
                exponent: limit.exponent(),
            };
            let ratio = |f| self.effort(f).map(|e| self.ratio(e.as_ref(), limit));
            highest_frequency(ratio, start, f_max, tol)
        };
        let (ft, (fs, fr)) = rayon::join(
            || search(Limit::PeakTorque, starts[0]),
            || {
                rayon::join(
                    || search(Limit::Speed, starts[1]),
                    || search(Limit::RmsTorque, starts[2]),
                )
            },
        );
        Ok([ft?, fs?, fr?])
    }

    /// The lowest trial frequency that `pick` accepts, and its effort.
    fn cached(&self, pick: &dyn Fn(f64, Option<&Effort>) -> bool) -> Option<(f64, Option<Effort>)> {
        let done = self.done.lock().unwrap_or_else(|e| e.into_inner());
        done.iter()
            .filter(|(g, e)| pick(*g, e.as_ref()))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .cloned()
    }

    /// The effort as run at frequency `f` (tried once).
    fn effort(&self, f: f64) -> Result<Option<Effort>, ScheduleError> {
        if let Some((_, e)) = self.cached(&|g, _| g == f) {
            return Ok(e);
        }
        let (d, m, t, n) = (self.dynamics, self.motor, self.template, self.samples);
        let e = match trial_effort(d, m, t, n, self.settings, f) {
            Ok(e) => Some(e),
            Err(ScheduleError::Path(PathError::Infeasible { .. })) => None,
            Err(e) => return Err(e),
        };
        let mut done = self.done.lock().unwrap_or_else(|e| e.into_inner());
        done.push((f, e.clone()));
        Ok(e)
    }

    /// The ratio to `limit` of an effort (infinite where the bounds cannot hold).
    fn ratio(&self, e: Option<&Effort>, limit: Limit) -> f64 {
        match (e, limit) {
            (None, _) => f64::INFINITY,
            (Some(e), Limit::PeakTorque) => e.peak_torque_ratio,
            (Some(e), Limit::Speed) => e.speed_ratio,
            (Some(e), Limit::RmsTorque) => max4(&e.rms_torque) / self.motor.rated_torque,
        }
    }

    /// Just above a frequency found (the bracket's upper trial, within `tol` of it; or at the
    /// lowest tried, if even that is over), the motor that is over (none named where the
    /// method's bounds cannot hold there).
    fn motor_over(
        &self,
        limit: Limit,
        f: Option<f64>,
        f_max: f64,
        tol: f64,
    ) -> Result<Option<usize>, ScheduleError> {
        let e = match f {
            Some(f) if f >= f_max => return Ok(None),
            Some(f) => {
                let over = |g: f64, e: Option<&Effort>| {
                    g > f && g <= f + tol && self.ratio(e, limit) > 1.0
                };
                match self.cached(&over) {
                    Some((_, e)) => e,
                    None => self.effort((f + tol).min(f_max))?,
                }
            }
            None => self.effort(pmc_dyn::lowest_search_frequency(f_max))?,
        };
        Ok(e.map(|e| worst_motor(&e, limit)))
    }
}

/// The highest Adept-cycle frequency (Hz, to `tol`) at which the scheduled cycle keeps every
/// motor within its peak torque and maximum speed; `None` if not even
/// [`pmc_dyn::lowest_search_frequency`]. The search starts at the template's frequency. A trial
/// frequency at which the method's own bounds cannot hold (a `smooth` torque-rate bound that no
/// re-timing within that cycle time meets: [`PathError::Infeasible`]) counts as over the limit.
pub fn max_frequency(
    dynamics: &Dynamics,
    motor: &Motor,
    template: &AdeptCycle,
    samples: usize,
    settings: &ScheduleSettings,
    f_max: f64,
    tol: f64,
) -> Result<Option<f64>, ScheduleError> {
    let start = SearchStart {
        frequency: template.frequency,
        exponent: Limit::PeakTorque.exponent(),
    };
    highest_frequency(
        |f| match trial_effort(dynamics, motor, template, samples, settings, f) {
            Ok(e) => Ok(e.peak_torque_ratio.max(e.speed_ratio)),
            Err(ScheduleError::Path(PathError::Infeasible { .. })) => Ok(f64::INFINITY),
            Err(e) => Err(e),
        },
        start,
        f_max,
        tol,
    )
}
