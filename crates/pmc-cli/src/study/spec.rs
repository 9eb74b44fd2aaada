//! The `[study]` section: which inputs vary, over which levels, and how the points are drawn.
//!
//! ```toml
//! [study]
//! sampling = "grid"          # grid (default), random, latin (Latin hypercube) or sobol
//! seed = 1                   # random, latin, sobol: the generator's seed (default 0)
//! samples = 200              # random, latin, sobol: number of points (required there)
//! motors = "motors.toml"     # the motor catalogue (relative to the scenario file)
//! placement = "auto"         # place each point's cycle for its robot (default "scenario")
//!
//! [study.parameters]
//! "geometry.gear_ratio" = { min = 8, max = 40, count = 9 }   # grid: count levels, ends included
//! "payload.mass" = [0.0, 0.25, 0.5]                         # a list of levels
//! motor = ["400W", "750W"]                                  # names in the catalogue
//! frequency = [3.0, 4.0]                                    # cycle frequency (Hz)
//! method = ["none", "auto"]                                 # the schedule method
//! controller = ["none", "lqr"]                              # none, lqr, pid or feedforward
//! ```
//!
//! Any other key is a robot parameter by its TOML key path in the robot file (`robots/pmc.toml`):
//! `geometry.p`, `payload.mass`, `motor.rated_torque`; `limb.arm.mass` sets it in both limbs,
//! `limb.1.arm.mass` in limb 1 only. The path must name a number of the robot.
//!
//! Sampling, with `n` points and a parameter of `k` listed levels or a range `[min, max]`:
//! - `grid`: every combination, the first parameter (in key order) varying slowest; a range
//!   gives `count` evenly spaced levels `min + j (max - min) / (count - 1)`;
//! - `random`: each coordinate `u` uniform in `[0, 1)`, independently;
//! - `latin`: a Latin hypercube: along each parameter, point `i` takes `u = (pi(i) + v) / n`
//!   with `pi` a random permutation of `0..n` and `v` uniform in `[0, 1)`, so that each of the
//!   `n` strata holds exactly one point;
//! - `sobol`: the Sobol sequence with Owen scrambling, `u_d(i) = sobol_burley::sample(i, d, s)`
//!   (Burley, *Practical Hash-based Owen Scrambling*, JCGT 9(4) 2020; the Joe-Kuo
//!   `new-joe-kuo-6` direction numbers, Joe & Kuo, SIAM J. Sci. Comput. 30, 2008; the
//!   `sobol_burley` crate), at most [`SOBOL_MAX_POINTS`] points in at most
//!   [`SOBOL_MAX_DIMENSIONS`] parameters. Owen scrambling keeps the sequence's nets: the first
//!   `2^m` points put exactly one point in each of the `2^m` strata of every parameter, and one
//!   in each of the `2^m` cells `2^-a x 2^-b` (`a + b = m`) of every pair among the first
//!   parameters. Its seed `s` is the low 32 bits of SplitMix64's first output for `seed`.
//!
//! A range maps `u` to `min + u (max - min)`, a list to its level `floor(u k)`. The generator of
//! `random` and `latin` is SplitMix64 seeded by `seed`: the same spec gives the same points on
//! every machine (`sobol` is integer arithmetic too, its `f32` coordinates exact in `f64`).

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// Most points of one study: about 2 kB each in the store.
pub const MAX_STUDY_POINTS: usize = 10_000_000;

/// Most points of `sampling = "sobol"`: the sequence length of `sobol_burley` (`2^16`).
pub const SOBOL_MAX_POINTS: usize = 1 << 16;

/// Most parameters of `sampling = "sobol"`: the dimensions of `sobol_burley`'s direction numbers.
pub const SOBOL_MAX_DIMENSIONS: usize = sobol_burley::NUM_DIMENSIONS as usize;

/// `[study]` as written in the scenario file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudySpec {
    /// How points are drawn.
    #[serde(default)]
    pub sampling: Sampling,
    /// Seed of `random`, `latin` and `sobol`.
    #[serde(default)]
    pub seed: u64,
    /// Number of points of `random`, `latin` and `sobol` (not allowed with `grid`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub samples: Option<usize>,
    /// Where each point's Adept cycle is placed: the scenario's own placement, or searched for
    /// the point's robot (`auto`, [`pmc_kin::placement`]).
    #[serde(default, skip_serializing_if = "PlacementMode::is_scenario")]
    pub placement: PlacementMode,
    /// The motor catalogue (a TOML file of `[NAME]` tables, see `examples/catalogue/motors.toml`),
    /// resolved against the scenario file's directory; required by a `motor` parameter.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motors: Option<PathBuf>,
    /// The inputs that vary, by name, and their levels; checked by [`crate::study::Study::new`].
    pub parameters: BTreeMap<String, toml::Value>,
}

/// Where a study point's cycle is placed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PlacementMode {
    /// The scenario's own `[trajectory.adept]` placement, at every point.
    #[default]
    Scenario,
    /// For each point, the centre where its robot reaches the whole cycle best conditioned
    /// ([`pmc_kin::place_cycle`]).
    Auto,
}

impl PlacementMode {
    /// Whether it is the default, the scenario's placement.
    pub fn is_scenario(&self) -> bool {
        *self == PlacementMode::Scenario
    }
}

/// How the points of a study are drawn.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sampling {
    /// Every combination of the levels.
    #[default]
    Grid,
    /// Independent uniform draws.
    Random,
    /// A Latin hypercube.
    Latin,
    /// An Owen-scrambled Sobol sequence.
    Sobol,
}

/// The levels of one parameter.
#[derive(Clone, Debug, PartialEq)]
pub enum Levels {
    /// Listed numbers.
    Numbers(Vec<f64>),
    /// Listed names (motor, method, controller).
    Names(Vec<String>),
    /// `[min, max]`; with `count`, that many evenly spaced levels (grid).
    Range {
        /// Lower end.
        min: f64,
        /// Upper end (`>= min`).
        max: f64,
        /// Levels of a grid (`None` for random, latin and sobol).
        count: Option<usize>,
    },
}

/// One input of a point: a number or a name.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Value {
    /// A number (a robot parameter, the frequency).
    Number(f64),
    /// A name (motor, method, controller).
    Name(String),
}

impl Levels {
    /// Parse `value` (a list of numbers, a list of names or `{ min, max, count }`); `key` names
    /// the parameter in errors, `grid` says whether a range needs its `count`.
    pub fn parse(key: &str, value: &toml::Value, grid: bool) -> Result<Levels, String> {
        let at = format!("study.parameters.\"{key}\"");
        match value {
            toml::Value::Array(items) => {
                if items.is_empty() {
                    return Err(format!("{at}: an empty list (give at least one level)"));
                }
                if items.iter().all(|v| v.as_str().is_some()) {
                    let names = items.iter().filter_map(|v| v.as_str()).map(String::from);
                    return Ok(Levels::Names(names.collect()));
                }
                let numbers = items
                    .iter()
                    .map(|v| {
                        v.as_float()
                            .or_else(|| v.as_integer().map(|i| i as f64))
                            .filter(|x| x.is_finite())
                    })
                    .collect::<Option<Vec<f64>>>()
                    .ok_or_else(|| {
                        format!("{at}: a list of finite numbers or of names, not {value}")
                    })?;
                Ok(Levels::Numbers(numbers))
            }
            toml::Value::Table(t) => Self::range(&at, t, grid),
            other => Err(format!(
                "{at} = {other}: expected a list of levels or {{ min, max{} }}",
                if grid { ", count" } else { "" }
            )),
        }
    }

    fn range(at: &str, t: &toml::Table, grid: bool) -> Result<Levels, String> {
        if let Some(k) = t
            .keys()
            .find(|k| !["min", "max", "count"].contains(&k.as_str()))
        {
            return Err(format!("{at}.{k}: unknown key (expected min, max, count)"));
        }
        let number = |k: &str| -> Result<f64, String> {
            let v = t.get(k).ok_or_else(|| format!("{at}.{k}: missing"))?;
            v.as_float()
                .or_else(|| v.as_integer().map(|i| i as f64))
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("{at}.{k} = {v}: must be a finite number"))
        };
        let (min, max) = (number("min")?, number("max")?);
        if !(max >= min) {
            return Err(format!("{at}: an empty range, max = {max} < min = {min}"));
        }
        let count = match (t.get("count"), grid) {
            (None, true) => {
                return Err(format!(
                    "{at}.count: missing (a grid needs the number of levels)"
                ))
            }
            (None, false) => None,
            (Some(_), false) => {
                return Err(format!(
                    "{at}.count: only a grid takes a count (random, latin and sobol draw in [min, max])"
                ))
            }
            (Some(v), true) => match v.as_integer() {
                Some(c) if c >= 2 || (c == 1 && min == max) => Some(c as usize),
                _ => {
                    return Err(format!(
                        "{at}.count = {v}: must be an integer of at least 2 (1 only with min = max)"
                    ))
                }
            },
        };
        Ok(Levels::Range { min, max, count })
    }

    /// The levels of a grid.
    pub fn grid(&self) -> Vec<Value> {
        match self {
            Levels::Numbers(v) => v.iter().map(|&x| Value::Number(x)).collect(),
            Levels::Names(v) => v.iter().cloned().map(Value::Name).collect(),
            Levels::Range { min, max, count } => {
                let n = count.unwrap_or(1);
                (0..n)
                    .map(|j| match n {
                        1 => Value::Number(*min),
                        _ => Value::Number(min + (max - min) * j as f64 / (n - 1) as f64),
                    })
                    .collect()
            }
        }
    }

    /// Number of grid levels.
    pub fn len(&self) -> usize {
        match self {
            Levels::Numbers(v) => v.len(),
            Levels::Names(v) => v.len(),
            Levels::Range { count, .. } => count.unwrap_or(1),
        }
    }

    /// Whether there are no levels (never, once parsed).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The level at `u` in `[0, 1)`: `min + u (max - min)` for a range, level `floor(u k)` of a list.
    pub fn at(&self, u: f64) -> Value {
        let pick = |k: usize| ((u * k as f64) as usize).min(k - 1);
        match self {
            Levels::Numbers(v) => Value::Number(v[pick(v.len())]),
            Levels::Names(v) => Value::Name(v[pick(v.len())].clone()),
            Levels::Range { min, max, .. } => Value::Number(min + u * (max - min)),
        }
    }
}

/// SplitMix64 (Steele, Lea & Flood 2014): a small generator, the same on every platform.
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator seeded by `seed`.
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `[0, 1)`, on the grid of `2^-53`.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// Uniform in `0..n` (`n > 0`), by Lemire's multiply-shift (bias below `n / 2^64`).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.next_u64() as u128 * n as u128) >> 64) as usize
    }
}

/// Why `n` points in `dims` dimensions cannot be drawn by `sampling`, if they cannot (`sobol`
/// beyond its sequence length or dimensions).
pub fn sampling_limit(sampling: Sampling, n: usize, dims: usize) -> Option<String> {
    if sampling != Sampling::Sobol {
        None
    } else if n > SOBOL_MAX_POINTS {
        Some(format!(
            "study.samples = {n}: sobol draws at most {SOBOL_MAX_POINTS} points (2^16)"
        ))
    } else if dims > SOBOL_MAX_DIMENSIONS {
        Some(format!(
            "study.parameters: {dims} parameters, sobol has at most {SOBOL_MAX_DIMENSIONS}"
        ))
    } else {
        None
    }
}

/// The unit coordinates of `n` points in `dims` dimensions, row by row: independent uniforms
/// (`random`), a Latin hypercube (`latin`) or the scrambled Sobol sequence (`sobol`, within
/// [`sampling_limit`]).
pub fn unit_points(sampling: Sampling, n: usize, dims: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = SplitMix64::new(seed);
    match sampling {
        Sampling::Sobol => {
            let s = rng.next_u64() as u32;
            (0..n as u32)
                .map(|i| {
                    (0..dims as u32)
                        .map(|d| f64::from(sobol_burley::sample(i, d, s)))
                        .collect()
                })
                .collect()
        }
        Sampling::Latin => {
            let strata: Vec<Vec<usize>> = (0..dims)
                .map(|_| {
                    let mut p: Vec<usize> = (0..n).collect();
                    for i in (1..n).rev() {
                        p.swap(i, rng.below(i + 1));
                    }
                    p
                })
                .collect();
            (0..n)
                .map(|i| {
                    (0..dims)
                        .map(|d| (strata[d][i] as f64 + rng.uniform()) / n as f64)
                        .collect()
                })
                .collect()
        }
        _ => (0..n)
            .map(|_| (0..dims).map(|_| rng.uniform()).collect())
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn latin_hypercube_has_one_point_per_stratum() {
        let n = 37;
        let pts = unit_points(Sampling::Latin, n, 3, 7);
        for d in 0..3 {
            let mut strata: Vec<usize> = pts.iter().map(|p| (p[d] * n as f64) as usize).collect();
            strata.sort();
            assert_eq!(strata, (0..n).collect::<Vec<_>>(), "dimension {d}");
        }
        assert_eq!(pts, unit_points(Sampling::Latin, n, 3, 7));
        assert_ne!(pts, unit_points(Sampling::Latin, n, 3, 8));
    }

    /// The strata of width `1/2^a` (dimension `d`) times `1/2^b` (dimension `e`) that the
    /// points fall in, sorted.
    fn cells(pts: &[Vec<f64>], d: usize, a: u32, e: usize, b: u32) -> Vec<(usize, usize)> {
        let cell = |u: f64, k: u32| (u * f64::from(1u32 << k)) as usize;
        let mut c: Vec<(usize, usize)> =
            pts.iter().map(|p| (cell(p[d], a), cell(p[e], b))).collect();
        c.sort();
        c
    }

    #[test]
    fn sobol_points_are_stratified_as_sobol_nets() {
        let dims = 6;
        for m in [4u32, 8] {
            let n = 1usize << m;
            let pts = unit_points(Sampling::Sobol, n, dims, 11);
            assert!(pts.iter().flatten().all(|u| (0.0..1.0).contains(u)));
            // One point in each of the n strata of every dimension.
            for d in 0..dims {
                let all: Vec<(usize, usize)> = (0..n).map(|j| (j, 0)).collect();
                assert_eq!(cells(&pts, d, m, d, 0), all, "dimension {d}, n = {n}");
            }
            // The first two dimensions form a (0, m, 2)-net: one point in every elementary cell.
            for a in 0..=m {
                let want: Vec<(usize, usize)> = (0..1usize << a)
                    .flat_map(|i| (0..1usize << (m - a)).map(move |j| (i, j)))
                    .collect();
                assert_eq!(
                    cells(&pts, 0, a, 1, m - a),
                    want,
                    "cells 2^-{a} x 2^-{}",
                    m - a
                );
            }
        }
        // A prefix that is not a power of two still holds at most one point per stratum of
        // the next power of two.
        let pts = unit_points(Sampling::Sobol, 100, 3, 11);
        for d in 0..3 {
            let c = cells(&pts, d, 7, d, 0);
            assert!(c.windows(2).all(|w| w[0] != w[1]), "dimension {d}");
        }
    }

    #[test]
    fn sobol_points_follow_their_seed() {
        let a = unit_points(Sampling::Sobol, 64, 3, 5);
        assert_eq!(a, unit_points(Sampling::Sobol, 64, 3, 5));
        let b = unit_points(Sampling::Sobol, 64, 3, 6);
        assert_ne!(a, b);
        // Different seeds: different points, not a permutation of the same ones.
        let mut sa: Vec<f64> = a.iter().map(|p| p[0]).collect();
        let mut sb: Vec<f64> = b.iter().map(|p| p[0]).collect();
        sa.sort_by(f64::total_cmp);
        sb.sort_by(f64::total_cmp);
        assert_ne!(sa, sb);
        // The first points of a longer draw are the shorter draw.
        assert_eq!(unit_points(Sampling::Sobol, 16, 3, 5), a[..16].to_vec());
        assert!(sampling_limit(Sampling::Sobol, 1 << 16, 256).is_none());
        assert!(sampling_limit(Sampling::Sobol, (1 << 16) + 1, 2)
            .unwrap()
            .contains("2^16"));
        assert!(sampling_limit(Sampling::Sobol, 8, 257)
            .unwrap()
            .contains("at most 256"));
    }

    #[test]
    fn random_points_are_uniform() {
        let pts = unit_points(Sampling::Random, 20_000, 2, 1);
        let mean: f64 = pts.iter().map(|p| p[0]).sum::<f64>() / pts.len() as f64;
        // Standard error of the mean of U(0,1) over 20,000 draws: 0.002.
        assert!((mean - 0.5).abs() < 0.01, "{mean}");
        assert!(pts
            .iter()
            .all(|p| p.iter().all(|&u| (0.0..1.0).contains(&u))));
    }

    #[test]
    fn levels_parse_and_name_their_errors() {
        let v = |s: &str| toml::from_str::<toml::Table>(&format!("x = {s}")).unwrap()["x"].clone();
        let r = Levels::parse("g", &v("{ min = 8, max = 40, count = 5 }"), true).unwrap();
        assert_eq!(
            r.grid(),
            [8.0, 16.0, 24.0, 32.0, 40.0].map(Value::Number).to_vec()
        );
        assert_eq!(r.at(0.5), Value::Number(24.0));
        let l = Levels::parse("m", &v("[\"a\", \"b\"]"), true).unwrap();
        assert_eq!(
            (l.at(0.49), l.at(0.99)),
            (Value::Name("a".into()), Value::Name("b".into()))
        );
        for (text, grid, needle) in [
            ("[]", true, "study.parameters.\"k\": an empty list"),
            (
                "{ min = 2, max = 1, count = 3 }",
                true,
                "an empty range, max = 1 < min = 2",
            ),
            ("{ min = 1, max = 2 }", true, "count: missing"),
            (
                "{ min = 1, max = 2, count = 3 }",
                false,
                "only a grid takes a count",
            ),
            ("{ min = 1, max = 2, count = 0 }", true, "count = 0"),
            ("{ min = 1, max = 2, step = 1 }", true, "step: unknown key"),
            ("[1, \"a\"]", true, "a list of finite numbers or of names"),
            ("3", true, "expected a list of levels"),
        ] {
            let e = Levels::parse("k", &v(text), grid).unwrap_err();
            assert!(e.contains(needle), "{text}: {e}");
        }
    }
}
