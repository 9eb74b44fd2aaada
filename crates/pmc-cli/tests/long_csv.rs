//! Long CSV trajectories through `pmc schedule --method auto`, whose cost must be linear in the input:
//! a benchmark run on demand, not a timed assertion (timings on a shared machine are noise).
//!
//! ```text
//! cargo test --release -p pmc-cli --test long_csv -- --ignored --nocapture
//! ```
//!
//! The CSV is the default robot's Adept cycle at 1 Hz, positions only (`t,x,y,z,phi`), at 62,500,
//! 250,000 and 1,000,000 rows: the derivatives come from the spline and carry its rounding noise,
//! a local maximum of the torques every few samples. The run must find the four critical points
//! of the cycle at 1001 samples and cut the peak torque as much (17.9 %); it prints the wall time
//! and the time per row of each size, which stays about the same from size to size for a cost
//! linear in the length (`docs/measurements.md` has the figures).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

use pmc_kin::AdeptCycle;

fn positions_csv(rows: usize) -> String {
    let c = AdeptCycle::at_frequency(1.0).sample(rows).unwrap();
    let mut s = String::with_capacity(rows * 100);
    s.push_str("t,x,y,z,phi\n");
    for (t, x) in c.t().iter().zip(c.x()) {
        writeln!(s, "{t},{},{},{},{}", x[0], x[1], x[2], x[3]).unwrap();
    }
    s
}

#[test]
#[ignore = "benchmark: about 10 s; run with --ignored --nocapture"]
fn a_million_row_csv_goes_through_auto_in_time_proportional_to_its_length() {
    let dir: PathBuf =
        std::env::temp_dir().join(format!("pmc-cli-long-csv-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut per_row = Vec::new();
    for rows in [62_500, 250_000, 1_000_000] {
        let path = dir.join(format!("cycle_{rows}.csv"));
        std::fs::write(&path, positions_csv(rows)).unwrap();
        let start = Instant::now();
        let out = Command::new(env!("CARGO_BIN_EXE_pmc"))
            .args(["schedule", "--method", "auto", "--json", "--trajectory"])
            .arg(&path)
            .output()
            .expect("run pmc");
        let seconds = start.elapsed().as_secs_f64();
        std::fs::remove_file(&path).unwrap();
        assert!(
            out.status.success(),
            "{rows} rows: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let points = v["critical_points"].as_array().unwrap();
        let times: Vec<f64> = points.iter().map(|p| p["t"].as_f64().unwrap()).collect();
        let cut = v["peak_torque_reduction"].as_f64().unwrap();
        per_row.push(seconds / rows as f64);
        eprintln!(
            "{rows:>9} rows: {seconds:6.2} s, {:5.2} us/row; critical points at {times:?}; peak torque cut {:.1} %",
            1e6 * seconds / rows as f64,
            100.0 * cut
        );
        assert_eq!(times.len(), 4, "{rows} rows: {times:?}");
        for (t, expected) in times.iter().zip([0.15, 0.35, 0.65, 0.85]) {
            assert!((t - expected).abs() < 1e-3, "{rows} rows: {times:?}");
        }
        assert!((cut - 0.179).abs() < 2e-3, "{rows} rows: cut {cut}");
    }
    let _ = std::fs::remove_dir_all(&dir);
    eprintln!(
        "per-row time at 1M rows over 62,500: {:.2} (1 for a linear cost, 16 for a quadratic one)",
        per_row[2] / per_row[0]
    );
}
