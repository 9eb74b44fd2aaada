//! The one rule for output paths, so that an output never destroys data: an output must resolve
//! (canonically: relative to the working directory, after `..` and symbolic links) to a regular
//! file or to a new path, and to no input of the run (the scenario file, the robot file, the CSV
//! trajectory) and no other output of the same run. A device node, a FIFO, a socket or a
//! directory is refused (writing whole-or-nothing through a temporary file and a rename would
//! replace it with a regular file). Used by [`crate::pipeline::write_outputs`], by `pmc run`
//! (for the scenario file) and by Python's `Report.write_mcap`.

use std::path::{Component, Path, PathBuf};

use crate::error::CliError;
use crate::scenario::{Scenario, TrajectorySpec};

/// `path` resolved: absolute, `.` and `..` applied, every symbolic link of an existing prefix
/// followed (the part that does not exist yet is taken as spelled).
pub fn resolve(path: &Path) -> std::io::Result<PathBuf> {
    let absolute = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir()?.join(path)
    };
    let mut out = PathBuf::new();
    for c in absolute.components() {
        match c {
            Component::Prefix(_) | Component::RootDir => out.push(c.as_os_str()),
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            Component::Normal(name) => {
                out.push(name);
                if out.symlink_metadata().is_ok() {
                    // Exists: follow its links (a dangling link stays as spelled).
                    if let Ok(real) = out.canonicalize() {
                        out = real;
                    }
                }
            }
        }
    }
    Ok(out)
}

/// The identity of an existing file (device and inode on Unix, so that hard links compare
/// equal too), else none.
fn identity(path: &Path) -> Option<(u64, u64)> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        std::fs::metadata(path).ok().map(|m| (m.dev(), m.ino()))
    }
    #[cfg(not(unix))]
    {
        let _ = path;
        None
    }
}

/// A path as given, resolved, and its file's identity (if it exists).
type Resolved<'a> = (&'a Path, PathBuf, Option<(u64, u64)>);

/// What an existing path is, if not a regular file.
fn not_regular(path: &Path) -> Option<&'static str> {
    let meta = std::fs::metadata(path).ok()?;
    let ft = meta.file_type();
    if ft.is_file() {
        return None;
    }
    if ft.is_dir() {
        return Some("a directory");
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if ft.is_fifo() {
            return Some("a FIFO (named pipe)");
        }
        if ft.is_char_device() || ft.is_block_device() {
            return Some("a device node");
        }
        if ft.is_socket() {
            return Some("a socket");
        }
    }
    Some("not a regular file")
}

/// A refused output: a file-access error (`FileAccessError` in Python) naming the path.
fn refuse(output: &Path, message: String) -> CliError {
    CliError::io(
        output,
        std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("refused as an output: {message}"),
        ),
    )
}

/// Check a run's outputs against the rule (see the module): each must be a regular file or a
/// new path, none may be one of `inputs` or another of `outputs`, however spelled. The error
/// names the output and what it collides with. Inputs that do not exist are ignored.
pub fn check_outputs(outputs: &[&Path], inputs: &[&Path]) -> Result<(), CliError> {
    let resolved = |p: &Path| resolve(p).map_err(|e| CliError::io(p, e));
    let mut seen: Vec<Resolved> = Vec::new();
    let inputs: Vec<Resolved> = inputs
        .iter()
        .filter(|p| p.exists())
        .map(|p| Ok((*p, resolved(p)?, identity(p))))
        .collect::<Result<_, CliError>>()?;
    for &out in outputs {
        if let Some(what) = not_regular(out) {
            return Err(refuse(
                out,
                format!("is {what}, not a regular file: name a regular file or a new path"),
            ));
        }
        let real = resolved(out)?;
        let id = identity(out);
        let same = |(_, r, i): &&Resolved| *r == real || (id.is_some() && *i == id);
        if let Some((input, r, _)) = inputs.iter().find(same) {
            return Err(refuse(
                out,
                format!(
                    "is the input file {} ({}): refused, writing would destroy it",
                    input.display(),
                    r.display()
                ),
            ));
        }
        if let Some((other, r, _)) = seen.iter().find(same) {
            return Err(refuse(
                out,
                format!(
                    "is the same file as the output {} ({}): each output needs its own path",
                    other.display(),
                    r.display()
                ),
            ));
        }
        seen.push((out, real, id));
    }
    Ok(())
}

/// The input files a scenario reads: the robot file and the CSV trajectory (those set).
pub fn inputs_of(scenario: &Scenario) -> Vec<&Path> {
    let mut inputs: Vec<&Path> = Vec::new();
    if let Some(f) = &scenario.robot.file {
        inputs.push(f);
    }
    if let TrajectorySpec::Csv(c) = &scenario.trajectory {
        inputs.push(&c.path);
    }
    inputs
}

/// The files a run of `scenario` may write (the trace, the trajectory CSV, the sweep's JSON and
/// CSV with a sweep, the summary JSON), for a check before the run.
pub fn planned_outputs(scenario: &Scenario) -> Vec<PathBuf> {
    let out = &scenario.output;
    let mut files = Vec::new();
    if out.trace {
        files.push(out.mcap_path());
    }
    files.extend(out.trajectory_csv_path());
    if scenario.sweep.is_some() {
        files.extend(out.sweep_json_path());
        files.extend(out.sweep_csv_path());
    }
    files.extend(out.summary_path());
    files
}

/// Before a run of `pmc run FILE`: its planned outputs against the rule, `scenario_file` an
/// input too (so that `--trace FILE` naming the scenario is refused before computing).
pub fn check_run(scenario: &Scenario, scenario_file: &Path) -> Result<(), CliError> {
    let outputs = planned_outputs(scenario);
    let outputs: Vec<&Path> = outputs.iter().map(PathBuf::as_path).collect();
    let mut inputs = inputs_of(scenario);
    inputs.push(scenario_file);
    check_outputs(&outputs, &inputs)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("pmc-outpath-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(d.join("D")).unwrap();
        d
    }

    #[test]
    fn the_same_file_spelled_two_ways_is_one_output() {
        let d = tmp("spelling");
        let a = d.join("D/x.mcap");
        let b = d.join("D/../D/./x.mcap");
        let err = check_outputs(&[&a, &b], &[]).unwrap_err().to_string();
        assert!(err.contains("same file as the output"), "{err}");
        // Relative against absolute.
        let cwd = std::env::current_dir().unwrap();
        let rel = PathBuf::from("pmc-outpath-rel.csv");
        let abs = cwd.join(&rel);
        assert!(check_outputs(&[&rel, &abs], &[]).is_err());
        assert!(check_outputs(&[&a, &d.join("D/y.mcap")], &[]).is_ok());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn an_input_behind_a_symlink_or_dotdot_is_refused() {
        let d = tmp("input");
        let input = d.join("scenario.toml");
        std::fs::write(&input, "x").unwrap();
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(&input, d.join("link.mcap")).unwrap();
            let err = check_outputs(&[&d.join("link.mcap")], &[&input]).unwrap_err();
            assert!(err.to_string().contains("input file"), "{err}");
            // Through a linked directory too.
            std::os::unix::fs::symlink(&d, d.join("D/up")).unwrap();
            assert!(check_outputs(&[&d.join("D/up/scenario.toml")], &[&input]).is_err());
        }
        assert!(check_outputs(&[&d.join("D/../scenario.toml")], &[&input]).is_err());
        assert!(std::fs::read_to_string(&input).unwrap() == "x");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_directory_or_device_is_not_an_output() {
        let d = tmp("kinds");
        let err = check_outputs(&[&d.join("D")], &[]).unwrap_err().to_string();
        assert!(err.contains("a directory"), "{err}");
        #[cfg(unix)]
        {
            let err = check_outputs(&[Path::new("/dev/null")], &[]).unwrap_err();
            assert!(err.to_string().contains("device node"), "{err}");
        }
        std::fs::remove_dir_all(&d).unwrap();
    }
}
