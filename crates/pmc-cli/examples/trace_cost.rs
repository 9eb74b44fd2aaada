//! What writing the trace costs against the simulation it records.
//!
//! `cargo run --release -p pmc-cli --example trace_cost [SCENARIO]` (default
//! `examples/simulate.toml`, 3 cycles at 4 Hz): times the whole computation; the closed-loop
//! simulation alone (`pmc_ctrl::sim::simulate` on the same reference) and the default trace
//! (`pipeline::mcap_bytes`, zstd) interleaved, `TRACE_COST_RUNS` times (20), and prints their
//! medians and the trace's share of the simulation; then the trace with each compression (best
//! of 10), and prints sizes and message counts (with the protobuf bytes per topic before compression), and how long building the
//! Foxglove channels (`foxglove::encoded`) and encoding and merging the `pmc.*` channels take of
//! the trace's time.

use std::time::Instant;

use pmc_cli::mcap_out::Compression;
use pmc_cli::pipeline::{compute, mcap_bytes, NoProgress};
use pmc_cli::Scenario;

fn best_of<T>(n: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut out = None;
    for _ in 0..n {
        let t0 = Instant::now();
        let v = f();
        best = best.min(t0.elapsed().as_secs_f64());
        out = Some(v);
    }
    (best, out.expect("n >= 1"))
}

/// Median of `x` (not empty).
fn median(mut x: Vec<f64>) -> f64 {
    x.sort_by(f64::total_cmp);
    let n = x.len();
    if n % 2 == 1 {
        x[n / 2]
    } else {
        0.5 * (x[n / 2 - 1] + x[n / 2])
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "examples/simulate.toml".into());
    let runs: usize = std::env::var("TRACE_COST_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .filter(|&n| n > 0)
        .unwrap_or(20);
    let scenario = Scenario::from_file(std::path::Path::new(&path))?;
    let t0 = Instant::now();
    let mut report = compute(&scenario, &NoProgress)?;
    let compute_s = t0.elapsed().as_secs_f64();
    println!("{path}: compute {compute_s:.3} s");
    let simulate = || -> Result<(), Box<dyn std::error::Error>> {
        if let Some(controller) = &scenario.controller {
            let robot = &report.trace.robot;
            let dynamics = pmc_dyn::Dynamics::with_options(robot, report.trace.dyn_options);
            let motion = report.trace.schedule.as_ref().map(|s| s.motion());
            let reference: &dyn pmc_kin::Motion = match &motion {
                Some(m) => m,
                None => &report.trace.cartesian,
            };
            let settings = scenario.simulation.clone().unwrap_or_default();
            pmc_ctrl::sim::simulate(robot, &dynamics, reference, controller, &settings)?;
        }
        Ok(())
    };
    // The simulation and the default (zstd) trace, interleaved so that both meet the same load.
    let (mut sims, mut traces) = (Vec::with_capacity(runs), Vec::with_capacity(runs));
    for _ in 0..runs {
        let t0 = Instant::now();
        simulate()?;
        sims.push(t0.elapsed().as_secs_f64());
        let t0 = Instant::now();
        std::hint::black_box(mcap_bytes(&report)?);
        traces.push(t0.elapsed().as_secs_f64());
    }
    let share: Vec<f64> = sims.iter().zip(&traces).map(|(s, t)| t / s).collect();
    let (sim_s, trace_s) = (median(sims.clone()), median(traces.clone()));
    if scenario.controller.is_some() {
        println!(
            "  simulation alone: median {sim_s:.4} s; the trace ({:?}): median {trace_s:.4} s, \
             {:.1} % of the simulation (median of {runs} interleaved runs; per run {:.1}-{:.1} %)",
            report.scenario.output.compression,
            100.0 * median(share.clone()),
            100.0 * share.iter().copied().fold(f64::INFINITY, f64::min),
            100.0 * share.iter().copied().fold(0.0, f64::max),
        );
    }
    let (fox_s, fox) = best_of(10, || pmc_cli::foxglove::encoded(&report));
    println!("  of which building the Foxglove channels: {fox_s:.4} s (best of 10)");
    let fox = fox?;
    let pmc = pmc_cli::channels::channels(&report.trace);
    let (walk_s, walked) = best_of(10, || {
        let mut bytes = 0usize;
        pmc_cli::mcap_out::for_each_message(&pmc, &fox, |m| {
            bytes += m.data.len();
            Ok(std::ops::ControlFlow::Continue(()))
        })
        .map(|()| bytes)
    });
    println!(
        "  of which encoding the pmc.* channels (protobuf) and merging every message in time order: {walk_s:.4} s (best of 10), {} bytes",
        walked?
    );
    for c in [Compression::Zstd, Compression::Lz4, Compression::None] {
        report.scenario.output.compression = c;
        let (s, bytes) = best_of(10, || mcap_bytes(&report));
        let bytes = bytes?;
        let summary = mcap::Summary::read(&bytes)?.ok_or("no summary")?;
        let stats = summary.stats.ok_or("no statistics")?;
        println!(
            "  trace {c:?}: {s:.4} s (best of 10); {} bytes ({:.2} MB), {} messages on {} channels",
            bytes.len(),
            bytes.len() as f64 / 1e6,
            stats.message_count,
            stats.channel_count
        );
        if c == Compression::Zstd {
            let mut bytes_of = std::collections::BTreeMap::<String, usize>::new();
            for m in mcap::MessageStream::new(&bytes)? {
                let m = m?;
                *bytes_of.entry(m.channel.topic.clone()).or_default() += m.data.len();
            }
            let mut counts: Vec<(String, u64)> = stats
                .channel_message_counts
                .iter()
                .map(|(id, n)| (summary.channels[id].topic.clone(), *n))
                .collect();
            counts.sort();
            for (topic, n) in counts {
                let b = bytes_of.get(&topic).copied().unwrap_or(0);
                println!(
                    "    {topic}: {n} messages, {:.3} MB (protobuf, before compression)",
                    b as f64 / 1e6
                );
            }
        }
    }
    Ok(())
}
