//! `pmc-cli`: the application layer. Runs a PMC scenario (robot + trajectory, optionally
//! velocity scheduling, a closed-loop simulation and a controller sweep, + outputs) and writes
//! an MCAP trace and a summary. The `pmc` binary (feature `cli`, on by default) is a thin shell
//! over [`pipeline::run`] (= [`pipeline::compute`] + [`pipeline::write_outputs`]); the Python
//! bindings (`pmc.run`, `pmc.Scenario`, `pmc.Report`) call [`pipeline::compute`] and
//! [`pipeline::write_mcap`] on the same [`Scenario`] (`pmc schedule`, `simulate`, `sweep` build
//! scenarios too; `pmc schedule --all` is [`pipeline::compare_schedules`]). Errors know their
//! kind ([`error::Classify`]), which the bindings map to one exception class each.
//!
//! Modules, one purpose each:
//! - [`scenario`]: the scenario file (TOML) and its validation;
//! - [`pipeline`]: [`pipeline::run`], from a scenario to a [`pipeline::Report`];
//! - [`conditioning`]: a trajectory's reachability and condition-number check (pipeline and Python);
//! - [`summary`]: the run's key figures, as a table or JSON (schedule, simulation, sweep too);
//! - [`channels`]: which per-sample channels go into the trace;
//! - [`foxglove`]: the channels of Foxglove's well-known schemas (frames, scene, poses, log);
//! - [`mcap_out`]: writes channels and metadata as an MCAP file (protobuf messages, compressed);
//! - [`outpath`]: the one rule for output paths (no input, no other output, no device node);
//! - [`study`]: design studies, one scenario over many points of its inputs, resumable;
//! - [`error`]: the error type, [`CliError`], and the error kinds of the workspace ([`error::ErrorKind`]);
//! - [`interrupt`]: Ctrl-C and SIGTERM turned into a stop request while a run computes;
//! - `live` (feature `live`, on with `cli`): the live view, a run served over Foxglove's
//!   WebSocket protocol.
#![warn(missing_docs)]

pub mod channels;
pub mod conditioning;
pub mod error;
pub mod foxglove;
pub mod interrupt;
#[cfg(feature = "live")]
pub mod live;
pub mod mcap_out;
pub mod outpath;
pub mod pipeline;
pub mod protobuf;
pub mod scenario;
pub mod study;
pub mod summary;
pub mod verdict;

pub use error::CliError;
pub use pipeline::{
    check, compare_schedules, compute, run, run_with_progress, write_mcap, write_outputs, Progress,
    Report, Trace,
};
pub use scenario::Scenario;
pub use summary::Summary;

/// Version of pmc (the workspace version), recorded in traces and summaries.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// Names of the four motors, in the order of `pmc_kin::Joints`.
pub const MOTORS: [&str; 4] = ["psi_1L", "psi_1R", "psi_2L", "psi_2R"];

/// Short names of the four motors (C-drive and screw), in the same order: field suffixes of the
/// torque channels and names in the summary text.
pub const MOTOR_IDS: [&str; 4] = ["1L", "1R", "2L", "2R"];
