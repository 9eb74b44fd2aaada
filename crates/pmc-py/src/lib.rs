//! Python bindings of `pmc` (`import pmc`): a thin layer of conversions and calls into the Rust
//! crates; no robot mathematics lives here.
//!
//! - [`convert`]: numpy <-> `nalgebra` conversions and the error mapping, shared by all modules;
//! - [`robot`]: `pmc.Robot` (parameters, kinematics);
//! - [`trajectory`]: `pmc.CartesianTrajectory`, `pmc.JointTrajectory`, `pmc.adept_cycle`;
//! - [`dynamics`]: `Robot.inverse_dynamics`, `mass_matrix`, `forward_dynamics`, `motor_check`,
//!   `frequency_limit` (calls into `pmc-dyn`);
//! - [`schedule`]: `pmc.TimeScaling`, `pmc.table1_regions`, `pmc.find_peaks`,
//!   `pmc.peak_width_at`, `pmc.critical_points`, `pmc.Schedule`, `Robot.schedule`,
//!   `Robot.max_frequency` (calls into `pmc-kin::timescale` and `pmc-ctrl::schedule`);
//! - [`retime`]: `pmc.retime`, `pmc.Retiming`: any robot's joint path re-timed at a duration
//!   (calls into `pmc-ctrl::path::retime`);
//! - [`control`]: `pmc.care`, `pmc.lqr`, `pmc.j_p`, `pmc.j_v`, `pmc.SimulationResult`,
//!   `Robot.drive_model`, `state_space`, `drive_state_space`, `simulate`, `sweep` (calls into
//!   `pmc-ctrl`).
//! - [`study`]: `pmc.StudyPlan`, `pmc.StudyStore`, the design studies of `pmc study` (for
//!   `pmc.study`).
//!
//! The Python package (`python/pmc/`) re-exports these from the extension module `pmc._pmc`.

use pyo3::prelude::*;

pub mod app;
pub mod control;
pub mod convert;
pub mod dynamics;
pub mod retime;
pub mod robot;
pub mod schedule;
pub mod smooth;
pub mod state;
pub mod study;
pub mod trajectory;

/// Planning and tracking trajectories on the Peppermill Carrier (PMC), a two-limb parallel
/// Schönflies robot: the compiled core of the ``pmc`` package.
#[pymodule]
fn _pmc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    convert::add_exceptions(m)?;
    // The default torque-rate bound of `smooth`, a multiple of the unscheduled cycle's peak
    // torque rate (`relative_torque_rate_limit`).
    m.add(
        "DEFAULT_RELATIVE_TORQUE_RATE",
        pmc_ctrl::schedule::smooth::DEFAULT_RELATIVE_TORQUE_RATE,
    )?;
    // The paper's Table 1 `(t_i/T, A_i, B_i/T)` and its reported cuts at 1 Hz.
    m.add("TABLE1", pmc_kin::timescale::TABLE1.to_vec())?;
    m.add(
        "PAPER_ACCELERATION_CUT",
        pmc_kin::timescale::PAPER_ACCELERATION_CUT,
    )?;
    m.add("PAPER_TORQUE_CUT", pmc_kin::timescale::PAPER_TORQUE_CUT)?;
    // The body frames of `Robot.body_frames` and of the trace's `/tf`, and each one's parent.
    let frames = pmc_cli::foxglove::FRAMES;
    m.add(
        "FRAME_NAMES",
        frames.iter().map(|f| f.0).collect::<Vec<_>>(),
    )?;
    m.add(
        "FRAME_PARENTS",
        frames.iter().map(|f| f.1).collect::<Vec<_>>(),
    )?;
    m.add_class::<robot::Robot>()?;
    m.add_class::<app::Scenario>()?;
    m.add_class::<app::Report>()?;
    m.add_function(wrap_pyfunction!(app::run, m)?)?;
    m.add_class::<trajectory::CartesianTrajectory>()?;
    m.add_class::<trajectory::JointTrajectory>()?;
    m.add_function(wrap_pyfunction!(trajectory::adept_cycle, m)?)?;
    m.add_class::<schedule::TimeScaling>()?;
    m.add_class::<schedule::Schedule>()?;
    m.add_function(wrap_pyfunction!(schedule::table1_regions, m)?)?;
    m.add_function(wrap_pyfunction!(schedule::find_peaks, m)?)?;
    m.add_function(wrap_pyfunction!(schedule::peak_width_at, m)?)?;
    m.add_function(wrap_pyfunction!(schedule::critical_points, m)?)?;
    m.add_class::<retime::Retiming>()?;
    m.add_function(wrap_pyfunction!(retime::retime, m)?)?;
    m.add_class::<control::SimulationResult>()?;
    m.add_function(wrap_pyfunction!(control::py_care, m)?)?;
    m.add_function(wrap_pyfunction!(control::py_lqr, m)?)?;
    m.add_function(wrap_pyfunction!(control::j_p, m)?)?;
    m.add_function(wrap_pyfunction!(control::j_v, m)?)?;
    m.add_class::<study::StudyPlan>()?;
    m.add_class::<study::StudyStore>()?;
    Ok(())
}
