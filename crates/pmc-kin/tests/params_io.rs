//! Integration tests of robot-parameter TOML (`pmc_kin::params`) and trajectory CSV
//! (`pmc_kin::trajectory`, `pmc_kin::io`): lossless round trips, the shipped robot file, errors
//! that name the key and the value, spline derivatives of a positions-only file, atomic writes.

use pmc_kin::params::DEFAULT_ROBOT_TOML;
use pmc_kin::trajectory::POSITION_CSV_HEADER;
use pmc_kin::*;
use std::path::PathBuf;

struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Any finite double, from random bits (all exponents, subnormals, both zeros).
    fn any_finite(&mut self) -> f64 {
        loop {
            let v = f64::from_bits(self.next_u64());
            if v.is_finite() {
                return v;
            }
        }
    }
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Equality down to the bit (`==` would let `-0.0` equal `0.0`): `{:?}` of `f64` is the
/// shortest representation that round-trips and keeps the sign of zero.
fn assert_bitwise_eq<T: std::fmt::Debug + PartialEq>(a: &T, b: &T) {
    assert_eq!(a, b);
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
}

fn tmp_dir(test: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("pmc-kin-params-io-{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn listing(dir: &PathBuf) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

// --------------------------------------------------------------------------------- TOML

#[test]
fn toml_round_trip_of_the_default_is_lossless() {
    let p = PmcParams::default();
    let text = p.to_toml_string();
    let q = PmcParams::from_toml_str(&text).unwrap();
    assert_bitwise_eq(&p, &q);
    // And the text is a fixed point.
    assert_eq!(q.to_toml_string(), text);
}

#[test]
fn toml_round_trip_of_awkward_values_is_lossless() {
    let mut p = PmcParams {
        name: "PMC \"test\" — Schönflies\n\tback\\slash 'quote' # not a comment".into(),
        ..PmcParams::default()
    };
    p.geometry.r = 0.1 + 0.2; // 0.30000000000000004
    p.geometry.l = 1.0 / 3.0 + 0.2;
    p.geometry.p = 1e-17;
    p.geometry.q = 5e-324; // the smallest subnormal
    p.geometry.gear_ratio = 1e300;
    p.limb[0].assembly_mode = AssemblyMode::Negative;
    p.limb[0].axis_height = -0.1 - 0.2;
    p.limb[0].collar_offset = [f64::MIN_POSITIVE, -2.5e-310];
    p.limb[1].axis_height = -0.0;
    p.limb[1].collar_offset = [123456789.12345679, -1e-17];
    p.limb[1].arm.mass = 0.1 + 0.7;
    p.limb[1].arm.com = [1e-17, -0.0, std::f64::consts::PI];
    p.limb[1].arm.inertia = [
        [1.0 / 3.0, 1e-17, 0.0],
        [1e-17, 0.1 + 0.2, -0.0],
        [0.0, -0.0, 2.0 / 3.0],
    ];
    p.peppermill.mass = f64::MAX;
    p.payload.mass = 0.0;
    p.payload.inertia = [[0.0; 3]; 3];
    p.payload.com = [-0.0, 1e-300, -1e300];
    p.motor.max_speed = 2.0 * std::f64::consts::PI * 100.0;
    p.motor.viscous_damping = 0.0;
    p.gravity = [0.1 + 0.2, -0.0, -9.80665];
    p.validate().unwrap();
    let text = p.to_toml_string();
    let q = PmcParams::from_toml_str(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_bitwise_eq(&p, &q);
    assert_eq!(q.to_toml_string(), text);
}

/// 300 parameter sets with every free coordinate drawn from random bit patterns (any finite
/// double), masses and lengths from their absolute values, inertias random SPD.
#[test]
fn toml_round_trip_of_random_bit_patterns_is_lossless() {
    let mut rng = Rng(7);
    for _ in 0..300 {
        let mut p = PmcParams::default();
        let pos = |rng: &mut Rng| loop {
            let v = rng.any_finite().abs();
            if v > 0.0 {
                return v;
            }
        };
        p.geometry.r = pos(&mut rng);
        p.geometry.l = pos(&mut rng);
        p.geometry.p = pos(&mut rng);
        p.geometry.q = pos(&mut rng);
        p.geometry.gear_ratio = pos(&mut rng);
        for limb in p.limb.iter_mut() {
            limb.axis_height = rng.any_finite();
            limb.collar_offset = [rng.any_finite(), rng.any_finite()];
            for b in [
                &mut limb.screw_left,
                &mut limb.screw_right,
                &mut limb.nut,
                &mut limb.arm,
                &mut limb.forearm,
            ] {
                b.mass = pos(&mut rng);
                b.com = [rng.any_finite(), rng.any_finite(), rng.any_finite()];
                // Random SPD: diagonally dominant with a random scale.
                let s = 10f64.powf(rng.unit() * 20.0 - 10.0);
                let o = [rng.unit() - 0.5, rng.unit() - 0.5, rng.unit() - 0.5].map(|v| v * s * 0.5);
                let d = [1.0 + rng.unit(), 1.0 + rng.unit(), 1.0 + rng.unit()].map(|v| v * s);
                b.inertia = [[d[0], o[0], o[1]], [o[0], d[1], o[2]], [o[1], o[2], d[2]]];
            }
        }
        p.gravity = [rng.any_finite(), rng.any_finite(), rng.any_finite()];
        p.motor.rated_torque = pos(&mut rng);
        p.motor.peak_torque = p.motor.rated_torque * (1.0 + rng.unit());
        p.validate()
            .unwrap_or_else(|e| panic!("generated an invalid set: {e}"));
        let text = p.to_toml_string();
        let q = PmcParams::from_toml_str(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert_bitwise_eq(&p, &q);
    }
}

#[test]
fn the_shipped_robot_file_loads() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../robots/pmc.toml");
    let p = PmcParams::from_toml_file(path).unwrap_or_else(|e| panic!("{e}"));
    assert_bitwise_eq(&p, &PmcParams::default());
    assert_eq!(std::fs::read_to_string(path).unwrap(), DEFAULT_ROBOT_TOML);
    // Its serialisation (comments dropped) loads to the same robot.
    assert_bitwise_eq(&PmcParams::from_toml_str(&p.to_toml_string()).unwrap(), &p);
}

/// The default file as a TOML table, edited, back to text.
fn edited(edit: impl FnOnce(&mut toml::Table)) -> String {
    let mut t: toml::Table = toml::from_str(DEFAULT_ROBOT_TOML).unwrap();
    edit(&mut t);
    toml::to_string(&t).unwrap()
}

fn table<'a>(t: &'a mut toml::Table, path: &[&str]) -> &'a mut toml::Table {
    let mut cur = t;
    for key in path {
        cur = cur.get_mut(*key).unwrap().as_table_mut().unwrap();
    }
    cur
}

fn limb_table(t: &mut toml::Table, i: usize) -> &mut toml::Table {
    t.get_mut("limb").unwrap().as_array_mut().unwrap()[i]
        .as_table_mut()
        .unwrap()
}

fn toml_error(text: &str) -> String {
    match PmcParams::from_toml_str(text) {
        Err(ParamError::Toml(m)) => m,
        other => panic!("expected a TOML error, got {other:?}"),
    }
}

#[test]
fn unknown_keys_are_named() {
    let cases: Vec<(&str, String)> = vec![
        (
            "colour",
            edited(|t| {
                t.insert("colour".into(), toml::Value::String("red".into()));
            }),
        ),
        (
            "bogus_length",
            edited(|t| {
                table(t, &["geometry"]).insert("bogus_length".into(), toml::Value::Float(1.0));
            }),
        ),
        (
            "elbow",
            edited(|t| {
                limb_table(t, 1).insert("elbow".into(), toml::Value::Integer(1));
            }),
        ),
        (
            "density",
            edited(|t| {
                limb_table(t, 0)
                    .get_mut("arm")
                    .unwrap()
                    .as_table_mut()
                    .unwrap()
                    .insert("density".into(), toml::Value::Float(2700.0));
            }),
        ),
        (
            "max_rpm",
            edited(|t| {
                table(t, &["motor"]).insert("max_rpm".into(), toml::Value::Float(6000.0));
            }),
        ),
        (
            "spin",
            edited(|t| {
                table(t, &["payload"]).insert("spin".into(), toml::Value::Float(0.0));
            }),
        ),
    ];
    for (key, text) in cases {
        let e = toml_error(&text);
        assert!(e.contains(&format!("unknown field `{key}`")), "{key}: {e}");
    }
    // And the TOML reader's line number comes through for hand-written text.
    let text =
        DEFAULT_ROBOT_TOML.replace("gear_ratio = 24.0", "gear_ratio = 24.0\nlead_angle = 3.0");
    let e = toml_error(&text);
    assert!(e.contains("lead_angle") && e.contains("line"), "{e}");
}

#[test]
fn missing_keys_are_named() {
    let cases: Vec<(&str, String)> = vec![
        (
            "q",
            edited(|t| {
                table(t, &["geometry"]).remove("q");
            }),
        ),
        (
            "gravity",
            edited(|t| {
                t.remove("gravity");
            }),
        ),
        (
            "name",
            edited(|t| {
                t.remove("name");
            }),
        ),
        (
            "inertia",
            edited(|t| {
                limb_table(t, 1)
                    .get_mut("forearm")
                    .unwrap()
                    .as_table_mut()
                    .unwrap()
                    .remove("inertia");
            }),
        ),
        (
            "assembly_mode",
            edited(|t| {
                limb_table(t, 0).remove("assembly_mode");
            }),
        ),
        (
            "max_speed",
            edited(|t| {
                table(t, &["motor"]).remove("max_speed");
            }),
        ),
        (
            "peppermill",
            edited(|t| {
                t.remove("peppermill");
            }),
        ),
    ];
    for (key, text) in cases {
        assert!(
            PmcParams::from_toml_str(&text).is_err(),
            "removing {key} must fail"
        );
        let e = toml_error(&text);
        assert!(e.contains(&format!("missing field `{key}`")), "{key}: {e}");
    }
    // A third limb, a wrong type, an unknown assembly mode.
    let three = edited(|t| {
        let l = t.get_mut("limb").unwrap().as_array_mut().unwrap();
        let extra = l[0].clone();
        l.push(extra);
    });
    assert!(
        PmcParams::from_toml_str(&three).is_err(),
        "a third [[limb]] must not be ignored"
    );
    let e = toml_error(&three);
    assert!(e.contains("limb") && e.contains("invalid length 3"), "{e}");
    let one = edited(|t| {
        t.get_mut("limb").unwrap().as_array_mut().unwrap().pop();
    });
    let e = toml_error(&one);
    assert!(e.contains("limb") && e.contains("invalid length 1"), "{e}");
    let e = toml_error(&DEFAULT_ROBOT_TOML.replace("r = 0.25 ", "r = \"0.25\" "));
    assert!(e.contains("invalid type") && e.contains("line"), "{e}");
    let e = toml_error(&DEFAULT_ROBOT_TOML.replacen(
        "assembly_mode = \"positive\"",
        "assembly_mode = \"upwards\"",
        1,
    ));
    assert!(
        e.contains("upwards") && e.contains("positive") && e.contains("negative"),
        "{e}"
    );
}

fn invalid(text: &str) -> (String, String, String) {
    match PmcParams::from_toml_str(text) {
        Err(ParamError::Invalid { key, value, reason }) => {
            let msg = PmcParams::from_toml_str(text).unwrap_err().to_string();
            assert!(
                msg.contains(&key) && msg.contains(&value),
                "message must name key and value: {msg}"
            );
            (key, value, reason)
        }
        other => panic!("expected an Invalid error, got {other:?}"),
    }
}

fn set_float(t: &mut toml::Table, path: &[&str], v: f64) {
    // path: table keys, with "1"/"2" meaning limb 1/2, then the field.
    let (field, tables) = path.split_last().unwrap();
    let mut cur: &mut toml::Table = t;
    let mut it = tables.iter().peekable();
    while let Some(k) = it.next() {
        if *k == "limb" {
            let i: usize = it.next().unwrap().parse().unwrap();
            cur = cur.get_mut("limb").unwrap().as_array_mut().unwrap()[i - 1]
                .as_table_mut()
                .unwrap();
        } else {
            cur = cur.get_mut(*k).unwrap().as_table_mut().unwrap();
        }
    }
    cur.insert(field.to_string(), toml::Value::Float(v));
}

#[test]
fn non_positive_lengths_and_masses_are_named_with_their_value() {
    let cases: &[(&[&str], f64, &str, &str)] = &[
        (&["geometry", "r"], 0.0, "geometry.r", "0"),
        (&["geometry", "l"], -0.45, "geometry.l", "-0.45"),
        (&["geometry", "p"], -0.0, "geometry.p", "-0"),
        (&["geometry", "q"], f64::NAN, "geometry.q", "NaN"),
        (
            &["geometry", "gear_ratio"],
            f64::INFINITY,
            "geometry.gear_ratio",
            "inf",
        ),
        (
            &["limb", "1", "screw_left", "mass"],
            0.0,
            "limb[1].screw_left.mass",
            "0",
        ),
        (
            &["limb", "2", "nut", "mass"],
            -1.8,
            "limb[2].nut.mass",
            "-1.8",
        ),
        (
            &["limb", "2", "forearm", "mass"],
            -1e-300,
            "limb[2].forearm.mass",
            "-0.000",
        ),
        (&["peppermill", "mass"], -0.6, "peppermill.mass", "-0.6"),
        (&["payload", "mass"], -0.1, "payload.mass", "-0.1"),
        (&["motor", "max_speed"], 0.0, "motor.max_speed", "0"),
        (
            &["motor", "rotor_inertia"],
            -3.4e-5,
            "motor.rotor_inertia",
            "-0.000034",
        ),
        (
            &["motor", "viscous_damping"],
            -2e-4,
            "motor.viscous_damping",
            "-0.0002",
        ),
        (&["motor", "peak_torque"], 1.0, "motor.peak_torque", "1"), // below the rated 1.27 N m
    ];
    for (path, v, key, value) in cases {
        let (k, val, reason) = invalid(&edited(|t| set_float(t, path, *v)));
        assert_eq!(&k, key);
        assert!(
            val.starts_with(value),
            "{key}: value `{val}` should start with `{value}`"
        );
        assert!(!reason.is_empty());
    }
    // Zero is fine where the notes allow it: payload mass (with zero inertia), damping.
    let ok = edited(|t| {
        set_float(t, &["payload", "mass"], 0.0);
        set_float(t, &["motor", "viscous_damping"], 0.0);
        let z = toml::Value::Array(vec![
            toml::Value::Array(vec![toml::Value::Float(0.0); 3]);
            3
        ]);
        table(t, &["payload"]).insert("inertia".into(), z);
    });
    PmcParams::from_toml_str(&ok).unwrap();
}

fn set_inertia(t: &mut toml::Table, limb: Option<usize>, body: &str, m: [[f64; 3]; 3]) {
    let v = toml::Value::Array(
        m.iter()
            .map(|r| toml::Value::Array(r.iter().map(|x| toml::Value::Float(*x)).collect()))
            .collect(),
    );
    let tab = match limb {
        Some(i) => limb_table(t, i - 1)
            .get_mut(body)
            .unwrap()
            .as_table_mut()
            .unwrap(),
        None => table(t, &[body]),
    };
    tab.insert("inertia".into(), v);
}

#[test]
fn inertia_that_is_not_spd_is_named_with_its_value() {
    let d = [[2.6e-3, 0.0, 0.0], [0.0, 1.0e-4, 0.0], [0.0, 0.0, 2.6e-3]];
    let mut unsym = d;
    unsym[0][2] = 1e-4;
    let indefinite = [[1e-3, 0.0, 0.0], [0.0, -1e-3, 0.0], [0.0, 0.0, 1e-3]];
    // Symmetric, positive diagonal, but indefinite (eigenvalues 5, -1, -1 times 1e-3).
    let off = [[1e-3, 2e-3, 2e-3], [2e-3, 1e-3, 2e-3], [2e-3, 2e-3, 1e-3]];
    let singular = [[1e-3, 0.0, 0.0], [0.0, 1e-3, 0.0], [0.0, 0.0, 0.0]];
    type Case<'a> = (
        Option<usize>,
        &'a str,
        [[f64; 3]; 3],
        &'a str,
        &'a str,
        &'a str,
    );
    let cases: &[Case] = &[
        (
            Some(1),
            "arm",
            unsym,
            "limb[1].arm.inertia",
            "not symmetric",
            "0.0001",
        ),
        (
            Some(2),
            "forearm",
            indefinite,
            "limb[2].forearm.inertia",
            "positive definite",
            "-0.001",
        ),
        (
            Some(2),
            "screw_right",
            off,
            "limb[2].screw_right.inertia",
            "positive definite",
            "0.002",
        ),
        (
            None,
            "peppermill",
            singular,
            "peppermill.inertia",
            "positive definite",
            "[[0.001, 0.0, 0.0]",
        ),
        (
            None,
            "peppermill",
            [[0.0; 3]; 3],
            "peppermill.inertia",
            "positive definite",
            "[[0.0",
        ),
        // The payload may be a point mass (zero inertia), but never indefinite.
        (
            None,
            "payload",
            indefinite,
            "payload.inertia",
            "positive semi-definite",
            "-0.001",
        ),
    ];
    for (limb, body, m, key, why, shown) in cases {
        let (k, val, reason) = invalid(&edited(|t| set_inertia(t, *limb, body, *m)));
        assert_eq!(&k, key);
        assert!(reason.contains(why), "{key}: {reason}");
        assert!(
            val.contains(shown),
            "{key}: value {val} should show {shown}"
        );
    }
    // A point-mass payload (positive mass, zero inertia) is accepted.
    PmcParams::from_toml_str(&edited(|t| set_inertia(t, None, "payload", [[0.0; 3]; 3]))).unwrap();
    // A positive definite tensor with products of inertia is accepted.
    let spd = [[3e-3, 1e-3, -5e-4], [1e-3, 2e-3, 2e-4], [-5e-4, 2e-4, 4e-3]];
    PmcParams::from_toml_str(&edited(|t| set_inertia(t, Some(1), "arm", spd))).unwrap();
}

#[test]
fn file_errors_name_the_file() {
    let dir = tmp_dir("file-errors");
    let missing = dir.join("does-not-exist.toml");
    match PmcParams::from_toml_file(&missing) {
        Err(ParamError::Io { path, .. }) => assert!(path.contains("does-not-exist.toml")),
        other => panic!("{other:?}"),
    }
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, DEFAULT_ROBOT_TOML.replace("q = 0.05 ", "qq = 0.05 ")).unwrap();
    let e = PmcParams::from_toml_file(&bad).unwrap_err().to_string();
    assert!(e.contains("bad.toml") && e.contains("qq"), "{e}");
    let neg = dir.join("neg.toml");
    std::fs::write(&neg, DEFAULT_ROBOT_TOML.replace("l = 0.45 ", "l = -0.45 ")).unwrap();
    let e = PmcParams::from_toml_file(&neg).unwrap_err();
    assert!(
        matches!(&e, ParamError::Invalid { key, value, .. } if key == "geometry.l" && value == "-0.45"),
        "{e:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------------------------- CSV

#[test]
fn csv_round_trip_of_a_sampled_adept_cycle_is_exact() {
    for (f, n, overlap) in [(1.0, 2001, 0.5), (3.0, 1777, 0.37), (4.0, 2, 0.0)] {
        let c = AdeptCycle {
            frequency: f,
            overlap,
            ..AdeptCycle::default()
        };
        let tr = c.sample(n).unwrap();
        let text = tr.to_csv_string();
        assert_eq!(text.lines().count(), n + 1);
        let back = CartesianTrajectory::from_csv_str(&text, "<adept>").unwrap();
        assert_bitwise_eq(&back, &tr);
    }
}

#[test]
fn csv_round_trip_of_random_bit_patterns_is_exact() {
    let mut rng = Rng(11);
    let n = 500;
    let mut t = Vec::with_capacity(n);
    let mut acc = -1e3;
    for _ in 0..n {
        acc += 1e-9 + rng.unit() * 10.0;
        t.push(acc);
    }
    let pose = |rng: &mut Rng| Pose::from_fn(|_, _| rng.any_finite());
    let (x, xd, xdd): (Vec<Pose>, Vec<Pose>, Vec<Pose>) = (0..n)
        .map(|_| (pose(&mut rng), pose(&mut rng), pose(&mut rng)))
        .fold(
            (vec![], vec![], vec![]),
            |(mut a, mut b, mut c), (p, q, r)| {
                a.push(p);
                b.push(q);
                c.push(r);
                (a, b, c)
            },
        );
    let tr = CartesianTrajectory::new(t, x, xd, xdd).unwrap();
    let back = CartesianTrajectory::from_csv_str(&tr.to_csv_string(), "<random>").unwrap();
    assert_bitwise_eq(&back, &tr);
}

fn positions_csv(tr: &CartesianTrajectory) -> String {
    let mut s = format!("# positions only\n{POSITION_CSV_HEADER}\n");
    for k in 0..tr.len() {
        let x = tr.x()[k];
        s += &format!(
            "{:e},{:e},{:e},{:e},{:e}\n",
            tr.t()[k],
            x[0],
            x[1],
            x[2],
            x[3]
        );
    }
    s
}

/// Worst error of the spline's derivatives against the analytic ones, relative to each
/// coordinate's peak: (velocity, acceleration).
fn spline_error(spline: &CartesianTrajectory, exact: &CartesianTrajectory) -> (f64, f64) {
    let (mut vpk, mut apk) = (Pose::zeros(), Pose::zeros());
    for k in 0..exact.len() {
        vpk = vpk.zip_map(&exact.xd()[k], |m, v| m.max(v.abs()));
        apk = apk.zip_map(&exact.xdd()[k], |m, v| m.max(v.abs()));
    }
    let (mut ev, mut ea) = (0.0_f64, 0.0_f64);
    for k in 0..exact.len() {
        assert_eq!(spline.t()[k], exact.t()[k]);
        assert_eq!(spline.x()[k], exact.x()[k]);
        for i in 0..4 {
            ev = ev.max((spline.xd()[k][i] - exact.xd()[k][i]).abs() / vpk[i]);
            ea = ea.max((spline.xdd()[k][i] - exact.xdd()[k][i]).abs() / apk[i]);
        }
    }
    (ev, ea)
}

/// A positions-only CSV of the Adept cycle, 2001 samples: the periodic spline's velocities and
/// accelerations at the knots are within 1e-6 and 3e-4 of each coordinate's analytic peak
/// (measured, at 1 Hz and at 4 Hz alike: 8.5e-8 and 6.5e-5; with 4001 samples 1.1e-8 and
/// 1.6e-5, i.e. orders h^3 and h^2). Halving the step must shrink the errors at those orders.
#[test]
fn positions_only_csv_gives_close_derivatives() {
    let mut errs = vec![];
    for f in [1.0, 4.0] {
        let c = AdeptCycle::at_frequency(f);
        for n in [2001, 4001] {
            let exact = c.sample(n).unwrap();
            let spline =
                CartesianTrajectory::from_csv_str(&positions_csv(&exact), "<positions>").unwrap();
            // Closed path: periodic spline, equal derivatives at both ends.
            let (vpk, apk) = (
                JointTrajectory::peak(exact.xd()).amax(),
                JointTrajectory::peak(exact.xdd()).amax(),
            );
            assert!((spline.xd()[0] - spline.xd()[n - 1]).amax() < 1e-12 * vpk);
            assert!((spline.xdd()[0] - spline.xdd()[n - 1]).amax() < 1e-12 * apk);
            let (ev, ea) = spline_error(&spline, &exact);
            println!("{f} Hz, {n} samples: spline velocity error {ev:.3e}, acceleration error {ea:.3e} (relative to peaks)");
            if n == 2001 {
                assert!(ev < 1e-6 && ea < 3e-4, "{f} Hz: {ev:e} {ea:e}");
            }
            errs.push((ev, ea));
        }
    }
    for pair in errs.chunks(2) {
        assert!(
            pair[1].0 < 0.2 * pair[0].0 && pair[1].1 < 0.35 * pair[0].1,
            "no convergence at h^3, h^2: {pair:?}"
        );
    }
    // An open move (the first half, rest to rest): clamped spline, zero velocity at the ends.
    let c = AdeptCycle::default();
    let half = c.sample(2001).unwrap();
    let n = 1001;
    let open = CartesianTrajectory::new(
        half.t()[..n].to_vec(),
        half.x()[..n].to_vec(),
        half.xd()[..n].to_vec(),
        half.xdd()[..n].to_vec(),
    )
    .unwrap();
    let spline = CartesianTrajectory::from_csv_str(&positions_csv(&open), "<half>").unwrap();
    assert_eq!(spline.xd()[0], Pose::zeros());
    assert!(spline.xd()[n - 1].amax() < 1e-12);
    let (ev, ea) = spline_error(&spline, &open);
    println!("open half cycle, 1001 samples: clamped spline velocity error {ev:.3e}, acceleration error {ea:.3e}");
    assert!(ev < 1e-6 && ea < 3e-4, "{ev:e} {ea:e}");
}

#[test]
fn write_csv_is_whole_and_leaves_no_temporary_file() {
    let dir = tmp_dir("write-csv");
    let path = dir.join("adept.csv");
    let tr = AdeptCycle::at_frequency(2.0).sample(2001).unwrap();
    // Over an existing, longer file: the result is exactly the new text.
    std::fs::write(&path, "x".repeat(1 << 20)).unwrap();
    tr.write_csv(&path).unwrap();
    assert_eq!(std::fs::read_to_string(&path).unwrap(), tr.to_csv_string());
    assert_bitwise_eq(&CartesianTrajectory::from_csv_file(&path).unwrap(), &tr);
    assert_eq!(listing(&dir), vec!["adept.csv".to_string()]);
    // Shorter content over it.
    let short = AdeptCycle::default().sample(3).unwrap();
    short.write_csv(&path).unwrap();
    assert_eq!(
        std::fs::read_to_string(&path).unwrap(),
        short.to_csv_string()
    );
    assert_eq!(listing(&dir), vec!["adept.csv".to_string()]);
    // A relative-looking bare file name in a subdirectory works too.
    let sub = dir.join("sub");
    std::fs::create_dir(&sub).unwrap();
    short.write_csv(sub.join("b.csv")).unwrap();
    assert_eq!(listing(&sub), vec!["b.csv".to_string()]);

    // Failure: the target is a directory. The error names the path, the directory is
    // untouched, and no temporary file is left behind.
    let target = dir.join("is-a-dir.csv");
    std::fs::create_dir(&target).unwrap();
    std::fs::write(target.join("keep"), "keep").unwrap();
    match tr.write_csv(&target) {
        Err(TrajectoryError::Io { path, .. }) => assert!(path.contains("is-a-dir.csv")),
        other => panic!("{other:?}"),
    }
    assert_eq!(
        listing(&dir),
        vec![
            "adept.csv".to_string(),
            "is-a-dir.csv".to_string(),
            "sub".to_string()
        ]
    );
    assert_eq!(listing(&target), vec!["keep".to_string()]);
    // Failure: the directory does not exist; nothing is created.
    let nowhere = dir.join("missing").join("x.csv");
    assert!(matches!(
        tr.write_csv(&nowhere),
        Err(TrajectoryError::Io { .. })
    ));
    assert!(!dir.join("missing").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 11: a CSV larger than the limit is refused by its size before it is read (a sparse
/// file: nothing is written to disk), and one with more rows than `MAX_SAMPLES` at the row
/// after the limit.
#[test]
fn oversized_csv_is_refused_before_reading() {
    use pmc_kin::trajectory::{MAX_CSV_BYTES, MAX_SAMPLES};
    let path = std::env::temp_dir().join(format!("pmc-huge-{}.csv", std::process::id()));
    let f = std::fs::File::create(&path).unwrap();
    f.set_len(MAX_CSV_BYTES + 1).unwrap();
    drop(f);
    let e = CartesianTrajectory::from_csv_file(&path).unwrap_err();
    let _ = std::fs::remove_file(&path);
    assert!(matches!(e, TrajectoryError::Io { .. }), "{e}");
    assert!(e.to_string().contains("more than the limit"), "{e}");

    let mut text = String::with_capacity(8 * (MAX_SAMPLES + 2));
    text.push_str(POSITION_CSV_HEADER);
    text.push('\n');
    for k in 0..=MAX_SAMPLES {
        // Times strictly increasing to the last row; the content is not parsed past the limit.
        text.push_str(&format!("{k},0,0,0,0\n"));
    }
    let e = CartesianTrajectory::from_csv_str(&text, "big.csv").unwrap_err();
    assert!(
        e.to_string().contains(&format!(
            "line {}: more than {MAX_SAMPLES} rows",
            MAX_SAMPLES + 2
        )),
        "{e}"
    );
}
