//! What writing the trace costs against the simulation it records (issue 12: at most 20 %).
//!
//! `cargo run --release -p pmc-cli --example trace_cost [SCENARIO]` (default
//! `examples/simulate.toml`, 3 cycles at 4 Hz): times the whole computation, the closed-loop
//! simulation alone (`pmc_ctrl::sim::simulate` on the same reference, best of 10), and the trace
//! (`pipeline::mcap_bytes`, best of 10) with each compression, and prints sizes and message
//! counts (with the protobuf bytes per topic before compression), and how long building the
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

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "examples/simulate.toml".into());
    let scenario = Scenario::from_file(std::path::Path::new(&path))?;
    let t0 = Instant::now();
    let mut report = compute(&scenario, &NoProgress)?;
    let compute_s = t0.elapsed().as_secs_f64();
    let sim_s = match (&scenario.controller, &report.trace.schedule) {
        (Some(controller), schedule) => {
            let robot = &report.trace.robot;
            let dynamics = pmc_dyn::Dynamics::with_options(robot, report.trace.dyn_options);
            let motion = schedule.as_ref().map(|s| s.motion());
            let reference: &dyn pmc_kin::Motion = match &motion {
                Some(m) => m,
                None => &report.trace.cartesian,
            };
            let settings = scenario.simulation.clone().unwrap_or_default();
            let (s, r) = best_of(10, || {
                pmc_ctrl::sim::simulate(robot, &dynamics, reference, controller, &settings)
                    .map(|_| ())
                    .map_err(Box::new)
            });
            r?;
            Some(s)
        }
        _ => None,
    };
    println!("{path}: compute {compute_s:.3} s");
    if let Some(s) = sim_s {
        println!("  simulation alone: {s:.3} s (best of 10)");
    }
    let (fox_s, fox) = best_of(10, || pmc_cli::foxglove::encoded(&report));
    println!("  of which building the Foxglove channels: {fox_s:.3} s (best of 10)");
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
        "  of which encoding the pmc.* channels (protobuf) and merging every message in time order: {walk_s:.3} s (best of 10), {} bytes",
        walked?
    );
    for c in [Compression::Zstd, Compression::Lz4, Compression::None] {
        report.scenario.output.compression = c;
        let (s, bytes) = best_of(10, || mcap_bytes(&report));
        let bytes = bytes?;
        let summary = mcap::Summary::read(&bytes)?.ok_or("no summary")?;
        let stats = summary.stats.ok_or("no statistics")?;
        let share = sim_s.map_or(String::new(), |sim| {
            format!(", {:.1} % of the simulation", 100.0 * s / sim)
        });
        println!(
            "  trace {c:?}: {:.3} s{share}; {} bytes ({:.2} MB), {} messages on {} channels",
            s,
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
                    "    {topic}: {n} messages, {:.2} MB (protobuf, before compression)",
                    b as f64 / 1e6
                );
            }
        }
    }
    Ok(())
}
