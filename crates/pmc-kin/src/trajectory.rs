//! Cartesian and joint trajectories: time samples with values and their first two derivatives,
//! validated on construction (at least two samples, strictly increasing finite time, finite
//! values), and CSV input/output.
//!
//! CSV format: a header line, then one sample per line, `#` comments and blank lines ignored.
//! - `t,x,y,z,phi` (s, m, m, m, rad): positions only. Velocities and accelerations are taken
//!   from a cubic spline through the samples: periodic if the last pose equals the first (a
//!   closed cycle), otherwise clamped at rest at both ends (a pick-and-place move).
//! - `t,x,y,z,phi,xd,yd,zd,phid,xdd,ydd,zdd,phidd`: with the derivatives, used as given.

use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::TrajectoryError;
use crate::kinematics::{Joints, Kinematics, Pose};
use crate::spline::{spline_derivatives, SplineEnds};

/// The CSV header of a full Cartesian trajectory.
pub const CARTESIAN_CSV_HEADER: &str = "t,x,y,z,phi,xd,yd,zd,phid,xdd,ydd,zdd,phidd";
/// The CSV header of a positions-only Cartesian trajectory.
pub const POSITION_CSV_HEADER: &str = "t,x,y,z,phi";

/// Largest number of samples of a trajectory that pmc builds, reads or resamples: generated
/// cycles (`samples`), CSV rows, uniform resampling (`sample_rate` times the duration).
///
/// Memory budget: a Cartesian (or joint) trajectory takes 104 bytes per sample, 1.04 GB at the
/// limit; a run keeps several per-sample arrays (the motor trajectory, the torques by origin,
/// a schedule's before and after, the trace), about 1 kB per sample in all, so that a run at
/// the limit stays within about 10 GB (the CI machine has 24 GB). A request over it is a typo
/// by orders of magnitude (the default is 1001 samples; 10 kHz over a 1 s cycle is 10,001),
/// refused with an error naming it instead of an allocation failure that aborts the process.
pub const MAX_SAMPLES: usize = 10_000_000;

/// The last pose of a closed trajectory equals its first to this (m, rad): see
/// [`CartesianTrajectory::is_closed`] and [`CartesianTrajectory::from_positions`].
pub const CLOSED_POSE_TOLERANCE: f64 = 1e-9;

/// An open trajectory rests at an end where every rate component there is at most this
/// fraction of the largest over the trajectory (-): derivatives a user computed by differences
/// or wrote to a few digits leave a trace of speed at a rest pose, which moves the robot by
/// nothing a re-timing would see.
pub const MOVING_END_TOLERANCE: f64 = 1e-3;

/// The first and last of `v` differ by less than `tol` in every component.
fn ends_meet(v: &[Pose], tol: f64) -> bool {
    (v[0] - v[v.len() - 1]).amax() < tol
}

/// Largest CSV file read (bytes): 10 million rows with derivatives at full precision
/// ([`CartesianTrajectory::to_csv_string`] writes about 300 bytes a row) fit.
pub const MAX_CSV_BYTES: u64 = 4 << 30;

fn check_samples(t: &[f64], fields: [(&'static str, &[Pose]); 3]) -> Result<(), TrajectoryError> {
    if t.len() < 2 {
        return Err(TrajectoryError::TooShort(t.len()));
    }
    for (what, v) in fields {
        if v.len() != t.len() {
            return Err(TrajectoryError::LengthMismatch {
                what,
                got: v.len(),
                expected: t.len(),
            });
        }
    }
    for (index, &tk) in t.iter().enumerate() {
        if !tk.is_finite() {
            return Err(TrajectoryError::NonFinite { what: "t", index });
        }
        if index > 0 && !(tk > t[index - 1]) {
            return Err(TrajectoryError::NonMonotonicTime {
                index,
                t_prev: t[index - 1],
                t: tk,
            });
        }
        for (what, v) in fields {
            if !v[index].iter().all(|c| c.is_finite()) {
                return Err(TrajectoryError::NonFinite { what, index });
            }
        }
    }
    Ok(())
}

/// A pose trajectory `x(t)` with `x_dot` and `x_ddot` at the same instants (SI units).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawTrajectory<Pose>", into = "RawTrajectory<Pose>")]
pub struct CartesianTrajectory {
    t: Vec<f64>,
    x: Vec<Pose>,
    xd: Vec<Pose>,
    xdd: Vec<Pose>,
}

impl CartesianTrajectory {
    /// Build and validate.
    pub fn new(
        t: Vec<f64>,
        x: Vec<Pose>,
        xd: Vec<Pose>,
        xdd: Vec<Pose>,
    ) -> Result<Self, TrajectoryError> {
        check_samples(&t, [("x", &x), ("xd", &xd), ("xdd", &xdd)])?;
        Ok(CartesianTrajectory { t, x, xd, xdd })
    }

    /// Build from positions only; derivatives from a cubic spline (periodic if the path is
    /// closed, i.e. the last pose equals the first to [`CLOSED_POSE_TOLERANCE`], else at rest
    /// at both ends): the result [`is_closed`](Self::is_closed) exactly when its poses meet.
    pub fn from_positions(t: Vec<f64>, x: Vec<Pose>) -> Result<Self, TrajectoryError> {
        let zeros = vec![Pose::zeros(); x.len()];
        check_samples(&t, [("x", &x), ("x", &zeros), ("x", &zeros)])?;
        let ends = if ends_meet(&x, CLOSED_POSE_TOLERANCE) {
            SplineEnds::Periodic
        } else {
            SplineEnds::Clamped
        };
        let mut xd = vec![Pose::zeros(); x.len()];
        let mut xdd = vec![Pose::zeros(); x.len()];
        let mut column = vec![0.0; x.len()];
        for c in 0..4 {
            for (v, p) in column.iter_mut().zip(&x) {
                *v = p[c];
            }
            let (d1, d2) = spline_derivatives(&t, &column, ends);
            for k in 0..x.len() {
                xd[k][c] = d1[k];
                xdd[k][c] = d2[k];
            }
        }
        CartesianTrajectory::new(t, x, xd, xdd)
    }

    /// Sample times (s).
    pub fn t(&self) -> &[f64] {
        &self.t
    }
    /// Poses (m, rad).
    pub fn x(&self) -> &[Pose] {
        &self.x
    }
    /// Pose rates (m/s, rad/s).
    pub fn xd(&self) -> &[Pose] {
        &self.xd
    }
    /// Pose accelerations (m/s^2, rad/s^2).
    pub fn xdd(&self) -> &[Pose] {
        &self.xdd
    }
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }
    /// Never true: a trajectory has at least two samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
    /// Duration `t_last - t_first` (s).
    pub fn duration(&self) -> f64 {
        self.t[self.t.len() - 1] - self.t[0]
    }

    /// Whether the trajectory is a closed cycle, to be run over and over: its last sample's
    /// pose equals its first's to [`CLOSED_POSE_TOLERANCE`] (m, rad), and so do its rate and
    /// acceleration, each to `1e-6` of its largest component over the trajectory (plus
    /// `1e-9`): a cycle whose derivatives were written to a CSV with six or more significant
    /// digits is still one. A trajectory at rest at both ends in the same pose is closed too.
    pub fn is_closed(&self) -> bool {
        let scaled = |v: &[Pose]| 1e-6 * v.iter().fold(0.0_f64, |m, p| m.max(p.amax())) + 1e-9;
        ends_meet(&self.x, CLOSED_POSE_TOLERANCE)
            && ends_meet(&self.xd, scaled(&self.xd))
            && ends_meet(&self.xdd, scaled(&self.xdd))
    }

    /// The first end sample (`0` or `len() - 1`) at which an open trajectory moves, with its
    /// largest rate component there (m/s or rad/s): `None` for a closed one
    /// ([`is_closed`](Self::is_closed)) and for one at rest at both ends (every rate component
    /// there within [`MOVING_END_TOLERANCE`] of the largest over the trajectory). Such a
    /// trajectory is neither a cycle run over and over nor a move from rest to rest.
    pub fn moving_open_end(&self) -> Option<(usize, f64)> {
        if self.is_closed() {
            return None;
        }
        let scale = self.xd.iter().fold(0.0_f64, |m, p| m.max(p.amax()));
        [0, self.len() - 1]
            .into_iter()
            .map(|k| (k, self.xd[k].amax()))
            .find(|&(_, v)| v > MOVING_END_TOLERANCE * scale)
    }

    /// Pose, rate and acceleration at any time `t` in `[t_first, t_last]` (clamped outside) by
    /// quintic Hermite interpolation of the samples' positions, velocities and accelerations
    /// (exact for quintics, C2 across samples). `hint` is a sample index to start the search
    /// from (the previous result's, for sequential access); returns the interval index used.
    pub fn interpolate(&self, t: f64, hint: usize) -> (Pose, Pose, Pose, usize) {
        let ts = &self.t;
        let n = ts.len();
        let t = t.clamp(ts[0], ts[n - 1]);
        let mut k = hint.min(n - 2);
        if !(ts[k] <= t && t <= ts[k + 1]) {
            k = match ts.binary_search_by(|v| v.total_cmp(&t)) {
                Ok(i) => i.min(n - 2),
                Err(i) => i.saturating_sub(1).min(n - 2),
            };
        }
        let h = ts[k + 1] - ts[k];
        let u = (t - ts[k]) / h;
        let (p0, v0, a0) = (self.x[k], self.xd[k] * h, self.xdd[k] * (h * h));
        let (p1, v1, a1) = (self.x[k + 1], self.xd[k + 1] * h, self.xdd[k + 1] * (h * h));
        let dp = p1 - p0;
        let c3 = dp * 10.0 - v0 * 6.0 - v1 * 4.0 - (a0 * 3.0 - a1) * 0.5;
        let c4 = dp * -15.0 + v0 * 8.0 + v1 * 7.0 + (a0 * 3.0 - a1 * 2.0) * 0.5;
        let c5 = dp * 6.0 - (v0 + v1) * 3.0 - (a0 - a1) * 0.5;
        let c2 = a0 * 0.5;
        let x = p0 + (v0 + (c2 + (c3 + (c4 + c5 * u) * u) * u) * u) * u;
        let xd = (v0 + (c2 * 2.0 + (c3 * 3.0 + (c4 * 4.0 + c5 * (5.0 * u)) * u) * u) * u) / h;
        let xdd = (c2 * 2.0 + (c3 * 6.0 + (c4 * 12.0 + c5 * (20.0 * u)) * u) * u) / (h * h);
        (x, xd, xdd, k)
    }

    /// Parse CSV text (see the module documentation); `source` names the file in errors.
    /// A UTF-8 byte order mark at the start of the text (as some spreadsheet programs write
    /// it) is skipped.
    pub fn from_csv_str(text: &str, source: &str) -> Result<Self, TrajectoryError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let csv_err = |line: usize, message: String| TrajectoryError::Csv {
            path: source.to_string(),
            line,
            message,
        };
        let mut header: Option<usize> = None;
        // Room for every line (an upper bound on the rows, at most the limit), reserved
        // fallibly: the size comes from the file.
        let lines = text.lines().count().min(MAX_SAMPLES + 1);
        let reserve = |v: &mut Vec<Pose>| v.try_reserve_exact(lines);
        let mut t: Vec<f64> = Vec::new();
        let (mut x, mut xd, mut xdd) = (Vec::new(), Vec::new(), Vec::new());
        t.try_reserve_exact(lines)
            .and_then(|()| reserve(&mut x))
            .map_err(|e| csv_err(1, format!("cannot allocate memory for {lines} rows: {e}")))?;
        for (n, raw) in text.lines().enumerate() {
            let line_no = n + 1;
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let Some(cols) = header else {
                let names: Vec<String> = line
                    .split(',')
                    .map(|s| s.trim().to_ascii_lowercase())
                    .collect();
                let joined = names.join(",");
                header = Some(if joined == POSITION_CSV_HEADER {
                    5
                } else if joined == CARTESIAN_CSV_HEADER {
                    13
                } else {
                    return Err(csv_err(
                        line_no,
                        format!("header must be `{POSITION_CSV_HEADER}` or `{CARTESIAN_CSV_HEADER}`, found `{line}`"),
                    ));
                });
                continue;
            };
            if t.len() == MAX_SAMPLES {
                return Err(csv_err(
                    line_no,
                    format!("more than {MAX_SAMPLES} rows (the limit of a trajectory)"),
                ));
            }
            if cols == 13 && xd.is_empty() {
                reserve(&mut xd)
                    .and_then(|()| reserve(&mut xdd))
                    .map_err(|e| {
                        csv_err(
                            line_no,
                            format!("cannot allocate memory for {lines} rows: {e}"),
                        )
                    })?;
            }
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            if fields.len() != cols {
                return Err(csv_err(
                    line_no,
                    format!("expected {cols} fields, found {}", fields.len()),
                ));
            }
            let mut v = [0.0; 13];
            for (k, f) in fields.iter().enumerate() {
                v[k] = f.parse::<f64>().map_err(|_| {
                    csv_err(line_no, format!("field {} (`{f}`) is not a number", k + 1))
                })?;
                if !v[k].is_finite() {
                    return Err(csv_err(
                        line_no,
                        format!("field {} (`{f}`) is not finite", k + 1),
                    ));
                }
            }
            if let Some(&prev) = t.last() {
                if !(v[0] > prev) {
                    return Err(csv_err(
                        line_no,
                        format!("time {} s does not increase (previous {prev} s)", v[0]),
                    ));
                }
            }
            t.push(v[0]);
            x.push(Pose::new(v[1], v[2], v[3], v[4]));
            if cols == 13 {
                xd.push(Pose::new(v[5], v[6], v[7], v[8]));
                xdd.push(Pose::new(v[9], v[10], v[11], v[12]));
            }
        }
        match header {
            None => Err(csv_err(1, "empty file: no header".into())),
            Some(5) => CartesianTrajectory::from_positions(t, x),
            Some(_) => CartesianTrajectory::new(t, x, xd, xdd),
        }
    }

    /// Read a CSV file (at most [`MAX_CSV_BYTES`], read into memory reserved fallibly).
    pub fn from_csv_file(path: impl AsRef<Path>) -> Result<Self, TrajectoryError> {
        use std::io::Read as _;
        let path = path.as_ref();
        let io = |message: String| TrajectoryError::Io {
            path: path.display().to_string(),
            message,
        };
        let file = std::fs::File::open(path).map_err(|e| io(e.to_string()))?;
        let size = file.metadata().map_err(|e| io(e.to_string()))?.len();
        if size > MAX_CSV_BYTES {
            return Err(io(format!(
                "{size} bytes, more than the limit of {MAX_CSV_BYTES} bytes for a trajectory CSV"
            )));
        }
        let mut text = String::new();
        text.try_reserve_exact(size as usize)
            .map_err(|e| io(format!("cannot allocate {size} bytes to read it: {e}")))?;
        // `take`: a file that grows while it is read stops at the limit (and is then refused
        // by the row count or the parse).
        file.take(MAX_CSV_BYTES)
            .read_to_string(&mut text)
            .map_err(|e| io(e.to_string()))?;
        Self::from_csv_str(&text, &path.display().to_string())
    }

    /// CSV text with the full header (positions and both derivatives), full precision.
    pub fn to_csv_string(&self) -> String {
        let mut s = String::with_capacity(self.len() * 200);
        s.push_str(CARTESIAN_CSV_HEADER);
        s.push('\n');
        for k in 0..self.len() {
            let _ = write!(s, "{:e}", self.t[k]);
            for v in self.x[k]
                .iter()
                .chain(self.xd[k].iter())
                .chain(self.xdd[k].iter())
            {
                let _ = write!(s, ",{v:e}");
            }
            s.push('\n');
        }
        s
    }

    /// Write the CSV file whole or not at all.
    pub fn write_csv(&self, path: impl AsRef<Path>) -> Result<(), TrajectoryError> {
        let path = path.as_ref();
        crate::io::write_atomic(path, self.to_csv_string().as_bytes()).map_err(|e| {
            TrajectoryError::Io {
                path: path.display().to_string(),
                message: e.to_string(),
            }
        })
    }

    /// The motor-space trajectory through inverse kinematics and the velocity and acceleration
    /// maps; the first kinematic failure is reported with its sample.
    pub fn to_joint(&self, kin: &Kinematics) -> Result<JointTrajectory, TrajectoryError> {
        let n = self.len();
        let (mut psi, mut psi_d, mut psi_dd) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        for k in 0..n {
            let js = kin
                .joint_state(&self.x[k], &self.xd[k], &self.xdd[k])
                .map_err(|source| TrajectoryError::Kinematics {
                    index: k,
                    t: self.t[k],
                    source,
                })?;
            psi.push(js.psi);
            psi_d.push(js.psi_d);
            psi_dd.push(js.psi_dd);
        }
        JointTrajectory::new(self.t.clone(), psi, psi_d, psi_dd)
    }
}

/// A motor-space trajectory `Psi(t)` with `Psi_dot`, `Psi_ddot` (rad, rad/s, rad/s^2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawTrajectory<Joints>", into = "RawTrajectory<Joints>")]
pub struct JointTrajectory {
    t: Vec<f64>,
    psi: Vec<Joints>,
    psi_d: Vec<Joints>,
    psi_dd: Vec<Joints>,
}

impl JointTrajectory {
    /// Build and validate.
    pub fn new(
        t: Vec<f64>,
        psi: Vec<Joints>,
        psi_d: Vec<Joints>,
        psi_dd: Vec<Joints>,
    ) -> Result<Self, TrajectoryError> {
        check_samples(&t, [("psi", &psi), ("psi_d", &psi_d), ("psi_dd", &psi_dd)])?;
        Ok(JointTrajectory {
            t,
            psi,
            psi_d,
            psi_dd,
        })
    }
    /// Sample times (s).
    pub fn t(&self) -> &[f64] {
        &self.t
    }
    /// Motor angles (rad).
    pub fn psi(&self) -> &[Joints] {
        &self.psi
    }
    /// Motor speeds (rad/s).
    pub fn psi_d(&self) -> &[Joints] {
        &self.psi_d
    }
    /// Motor accelerations (rad/s^2).
    pub fn psi_dd(&self) -> &[Joints] {
        &self.psi_dd
    }
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }
    /// Never true: a trajectory has at least two samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
    /// Per motor, the largest magnitude of a per-sample quantity.
    pub fn peak(values: &[Joints]) -> Joints {
        values
            .iter()
            .fold(Joints::zeros(), |m, v| m.zip_map(v, |a, b| a.max(b.abs())))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_errors_name_the_line() {
        let text = "t,x,y,z,phi\n0,0,0,0,0\n0.1,0,0,oops,0\n";
        let e = CartesianTrajectory::from_csv_str(text, "a.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("a.csv: line 3") && e.contains("oops"), "{e}");
        let text = "t,x,y,z,phi\n0,0,0,0,0\n0.1,0,0,0\n";
        let e = CartesianTrajectory::from_csv_str(text, "a.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 3") && e.contains("expected 5 fields"),
            "{e}"
        );
        let text = "# comment\nt,x,y,z,phi\n0,0,0,0,0\n0.1,0,0,0,0\n0.1,1,0,0,0\n";
        let e = CartesianTrajectory::from_csv_str(text, "a.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 5") && e.contains("does not increase"),
            "{e}"
        );
        let text = "time,x,y,z\n";
        let e = CartesianTrajectory::from_csv_str(text, "a.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 1") && e.contains("header"), "{e}");
        let text = "t,x,y,z,phi\n0,0,0,0,0\n0.1,0,0,nan,0\n";
        let e = CartesianTrajectory::from_csv_str(text, "a.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 3") && e.contains("not finite"), "{e}");
        assert!(CartesianTrajectory::from_csv_str("", "a.csv").is_err());
    }

    /// A circle's CSV with its derivatives, `digits` significant digits, `turns` turns in 1 s.
    fn circle_csv(turns: f64, digits: usize) -> String {
        let mut text = format!("{CARTESIAN_CSV_HEADER}\n");
        let w = std::f64::consts::TAU * turns;
        for k in 0..=100 {
            let t = k as f64 / 100.0;
            let (c, s) = ((w * t).cos(), (w * t).sin());
            let v = [
                0.1 * c,
                0.1 * s,
                -0.5,
                0.0,
                -0.1 * w * s,
                0.1 * w * c,
                0.0,
                0.0,
            ];
            let a = [-0.1 * w * w * c, -0.1 * w * w * s, 0.0, 0.0];
            let fields: Vec<String> = v
                .iter()
                .chain(&a)
                .map(|x| format!("{x:.digits$e}"))
                .collect();
            text += &format!("{t},{}\n", fields.join(","));
        }
        text
    }

    #[test]
    fn closed_trajectories_and_moving_open_ends() {
        // A whole turn with its derivatives written to 7 significant digits closes (its ends'
        // rates agree to 1e-6 of the largest); half a turn does not, and moves at both ends.
        let whole = CartesianTrajectory::from_csv_str(&circle_csv(1.0, 6), "c.csv").unwrap();
        assert!(whole.is_closed());
        assert_eq!(whole.moving_open_end(), None);
        let half = CartesianTrajectory::from_csv_str(&circle_csv(0.5, 6), "c.csv").unwrap();
        assert!(!half.is_closed());
        let (end, v) = half.moving_open_end().expect("moving");
        assert!(
            end == 0 && (v - 0.1 * std::f64::consts::PI).abs() < 1e-6,
            "{end} {v}"
        );
        // Positions only: the closed path's periodic spline closes; the open path's clamped
        // spline rests at both ends.
        let positions = |turns: f64| {
            let (t, x): (Vec<f64>, Vec<Pose>) = (0..=100)
                .map(|k| {
                    let (t, a) = (
                        k as f64 / 100.0,
                        std::f64::consts::TAU * turns * k as f64 / 100.0,
                    );
                    (t, Pose::new(0.1 * a.cos(), 0.1 * a.sin(), -0.5, 0.0))
                })
                .unzip();
            CartesianTrajectory::from_positions(t, x).unwrap()
        };
        assert!(positions(1.0).is_closed() && positions(1.0).xd()[0].amax() > 0.5);
        let open = positions(0.5);
        assert!(!open.is_closed());
        assert_eq!(open.moving_open_end(), None);
        // A trace of speed at a rest pose (a rate a user differenced) is rest; more is not.
        let peak = open.xd().iter().fold(0.0_f64, |m, p| m.max(p.amax()));
        for (f, moving) in [(1e-4, false), (1e-2, true)] {
            let mut xd = open.xd().to_vec();
            xd[0][0] = f * peak;
            let t = CartesianTrajectory::new(
                open.t().to_vec(),
                open.x().to_vec(),
                xd,
                open.xdd().to_vec(),
            )
            .unwrap();
            assert_eq!(t.moving_open_end().is_some(), moving, "{f}");
        }
    }

    #[test]
    fn a_utf8_bom_before_the_header_is_skipped() {
        let body = "t,x,y,z,phi\n0,0.3,0.3,-0.42,0\n0.5,0.31,0.3,-0.42,0\n1,0.3,0.3,-0.42,0\n";
        let plain = CartesianTrajectory::from_csv_str(body, "a.csv").unwrap();
        let with_bom = CartesianTrajectory::from_csv_str(&format!("\u{feff}{body}"), "a.csv")
            .unwrap_or_else(|e| panic!("a BOM is refused: {e}"));
        assert_eq!(plain.t, with_bom.t);
        assert_eq!(plain.x, with_bom.x);
        // Only at the start: a BOM inside a field is still not a number.
        let inner = "t,x,y,z,phi\n0,\u{feff}0,0,0,0\n";
        assert!(CartesianTrajectory::from_csv_str(inner, "a.csv").is_err());
    }

    #[test]
    fn interpolation_is_exact_on_a_quintic_and_hits_the_samples() {
        let f = |t: f64| {
            (
                t.powi(5) - 2.0 * t.powi(3) + t,
                5.0 * t.powi(4) - 6.0 * t * t + 1.0,
                20.0 * t.powi(3) - 12.0 * t,
            )
        };
        let t: Vec<f64> = vec![0.0, 0.3, 0.7, 1.6];
        let p = |g: fn(&(f64, f64, f64)) -> f64| {
            t.iter()
                .map(|&t| Pose::new(g(&f(t)), 0.0, 0.0, 0.0))
                .collect::<Vec<_>>()
        };
        let traj = CartesianTrajectory::new(t.clone(), p(|v| v.0), p(|v| v.1), p(|v| v.2)).unwrap();
        for &s in &[0.0, 0.1, 0.3, 0.5, 1.0, 1.6] {
            let (x, xd, xdd, _) = traj.interpolate(s, 0);
            let (a, b, c) = f(s);
            assert!(
                (x[0] - a).abs() < 1e-12 && (xd[0] - b).abs() < 1e-11 && (xdd[0] - c).abs() < 1e-9,
                "{s}"
            );
        }
    }

    #[test]
    fn construction_validates() {
        let p = vec![Pose::zeros(); 3];
        let e = CartesianTrajectory::new(vec![0.0, 1.0, 1.0], p.clone(), p.clone(), p.clone())
            .unwrap_err();
        assert!(matches!(
            e,
            TrajectoryError::NonMonotonicTime { index: 2, .. }
        ));
        let mut q = p.clone();
        q[1][2] = f64::NAN;
        let e = CartesianTrajectory::new(vec![0.0, 1.0, 2.0], p.clone(), q, p.clone()).unwrap_err();
        assert!(matches!(
            e,
            TrajectoryError::NonFinite {
                what: "xd",
                index: 1
            }
        ));
        let e = CartesianTrajectory::new(
            vec![0.0],
            vec![Pose::zeros()],
            vec![Pose::zeros()],
            vec![Pose::zeros()],
        )
        .unwrap_err();
        assert!(matches!(e, TrajectoryError::TooShort(1)));
    }
}

/// The serialised form of a trajectory: times and three arrays of 4-vectors (a value and its
/// first two time derivatives). Deserialising validates it as [`CartesianTrajectory::new`] and
/// [`JointTrajectory::new`] do.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTrajectory<V> {
    t: Vec<f64>,
    value: Vec<V>,
    rate: Vec<V>,
    acceleration: Vec<V>,
}

impl From<CartesianTrajectory> for RawTrajectory<Pose> {
    fn from(c: CartesianTrajectory) -> Self {
        RawTrajectory {
            t: c.t,
            value: c.x,
            rate: c.xd,
            acceleration: c.xdd,
        }
    }
}

impl TryFrom<RawTrajectory<Pose>> for CartesianTrajectory {
    type Error = TrajectoryError;
    fn try_from(r: RawTrajectory<Pose>) -> Result<Self, TrajectoryError> {
        CartesianTrajectory::new(r.t, r.value, r.rate, r.acceleration)
    }
}

impl From<JointTrajectory> for RawTrajectory<Joints> {
    fn from(j: JointTrajectory) -> Self {
        RawTrajectory {
            t: j.t,
            value: j.psi,
            rate: j.psi_d,
            acceleration: j.psi_dd,
        }
    }
}

impl TryFrom<RawTrajectory<Joints>> for JointTrajectory {
    type Error = TrajectoryError;
    fn try_from(r: RawTrajectory<Joints>) -> Result<Self, TrajectoryError> {
        JointTrajectory::new(r.t, r.value, r.rate, r.acceleration)
    }
}
