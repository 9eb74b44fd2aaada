//! The store of a study: one JSON file per finished point, `DIR/points/KEY.json`, so that a
//! rerun skips what is there and a stopped run resumes where it stopped.
//!
//! - The key is a hash of what decides the point's result: the point's scenario and robot as
//!   canonical TOML (every default filled in) and pmc's version. The hash is FNV-1a over 128 bits
//!   (offset basis `0x6c62272e07bb014262b821756295c58d`, prime `2^88 + 0x13b`), written as 32 hex
//!   digits; a record also keeps its key, and one whose key or version differs is not reused.
//! - Each record is written to a temporary file in the same directory, then renamed over its
//!   name ([`pmc_kin::io::Staged`]): a kill at any instant (SIGINT, SIGKILL) leaves either the
//!   whole record or none, since the system keeps what a killed process wrote. A record that
//!   does not parse counts as absent and is computed again, so the record is not synced to the
//!   disk first: a power loss may lose or tear records the system had not yet written, and a
//!   rerun computes those again (a sync per record would cost more than a point's own time on
//!   a slow disk, the store's target being 1 % of it).
//! - One run at a time: opening the store takes an exclusive lock on `DIR/lock`
//!   ([`std::fs::File::try_lock`]; the system releases it when the process ends, killed or
//!   not); a second run on the same store fails with a clear error. Temporary files a killed
//!   run left behind are removed when the lock is taken.

use std::fs::File;
use std::path::{Path, PathBuf};

use pmc_kin::PmcParams;

use super::Record;
use crate::error::CliError;
use crate::scenario::Scenario;

/// FNV-1a, 128 bits, of `text`, as 32 hex digits.
pub fn hash_hex(text: &str) -> String {
    const OFFSET: u128 = 0x6c62272e07bb014262b821756295c58d;
    const PRIME: u128 = (1 << 88) + 0x13b;
    let h = text
        .bytes()
        .fold(OFFSET, |h, b| (h ^ b as u128).wrapping_mul(PRIME));
    format!("{h:032x}")
}

/// Hash of a robot's parameters (its canonical TOML).
pub fn robot_hash(robot: &PmcParams) -> String {
    hash_hex(&robot.to_toml_string())
}

/// The store key of a point: its scenario and robot (canonical TOML) and pmc's version.
pub fn point_key(scenario: &Scenario, robot: &PmcParams) -> String {
    let scenario = scenario.to_toml_string().unwrap_or_default();
    hash_hex(&format!(
        "pmc {}\n[scenario]\n{scenario}\n[robot]\n{}",
        crate::VERSION,
        robot.to_toml_string()
    ))
}

/// An open store, locked for this process until dropped.
#[derive(Debug)]
pub struct Store {
    dir: PathBuf,
    _lock: File,
}

impl Store {
    /// Open (creating it if needed) and lock the store at `dir`.
    pub fn open(dir: &Path) -> Result<Store, CliError> {
        let points = dir.join("points");
        std::fs::create_dir_all(&points).map_err(|e| CliError::io(&points, e))?;
        let path = dir.join("lock");
        let lock = File::options()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .map_err(|e| CliError::io(&path, e))?;
        match lock.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                return Err(CliError::scenario(
                    dir.display().to_string(),
                    "the study store is in use by another run (its lock file is held); wait for it or use another store",
                ))
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(CliError::io(&path, e)),
        }
        let store = Store {
            dir: dir.to_path_buf(),
            _lock: lock,
        };
        store.remove_stale_temporaries();
        Ok(store)
    }

    fn remove_stale_temporaries(&self) {
        let Ok(entries) = std::fs::read_dir(self.dir.join("points")) else {
            return;
        };
        for entry in entries.flatten() {
            let name = entry.file_name();
            let name = name.to_string_lossy();
            if name.starts_with('.') && name.contains(".tmp") {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }

    fn path(&self, key: &str) -> PathBuf {
        self.dir.join("points").join(format!("{key}.json"))
    }

    /// The record under `key`, if one is there, whole, of this key and pmc version.
    pub fn get(&self, key: &str) -> Option<Record> {
        let text = std::fs::read_to_string(self.path(key)).ok()?;
        let record: Record = serde_json::from_str(&text).ok()?;
        (record.key == key && record.version == crate::VERSION).then_some(record)
    }

    /// Commit a record (atomically: temporary file, rename; not synced, see the module
    /// documentation).
    pub fn put(&self, record: &Record) -> Result<(), CliError> {
        use std::io::Write;
        let path = self.path(&record.key);
        let text = serde_json::to_string(record)?;
        let io = |e| CliError::io(&path, e);
        let (staged, mut file) = pmc_kin::io::Staged::create(&path).map_err(io)?;
        file.write_all(text.as_bytes()).map_err(io)?;
        drop(file);
        staged.commit().map_err(io)
    }

    /// Number of records in the store.
    pub fn len(&self) -> usize {
        std::fs::read_dir(self.dir.join("points")).map_or(0, |d| {
            d.flatten()
                .filter(|e| e.file_name().to_string_lossy().ends_with(".json"))
                .count()
        })
    }

    /// Whether the store holds no record.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::Status;

    #[test]
    fn fnv1a_128_matches_its_reference_values() {
        // The FNV reference: the empty string hashes to the offset basis; "a" as published.
        assert_eq!(hash_hex(""), "6c62272e07bb014262b821756295c58d");
        assert_eq!(hash_hex("a"), "d228cb696f1a8caf78912b704e4a8964");
    }

    #[test]
    fn store_commits_reads_back_and_locks() {
        let dir = std::env::temp_dir().join(format!("pmc-store-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let store = Store::open(&dir).unwrap();
        let r = Record::new("k1".into(), vec![], "h".into(), Err("unreachable".into()));
        store.put(&r).unwrap();
        assert_eq!(store.get("k1"), Some(r.clone()));
        assert_eq!(store.get("k2"), None);
        assert_eq!(store.len(), 1);
        assert_eq!(store.get("k1").unwrap().status, Status::Failed);
        // A torn record counts as absent.
        std::fs::write(dir.join("points/k3.json"), "{\"key\": \"k3\", \"inp").unwrap();
        assert_eq!(store.get("k3"), None);
        let e = Store::open(&dir).unwrap_err().to_string();
        assert!(e.contains("in use by another run"), "{e}");
        drop(store);
        std::fs::write(dir.join("points/.k9.json.tmp1-0"), "x").unwrap();
        let again = Store::open(&dir).unwrap();
        assert!(!dir.join("points/.k9.json.tmp1-0").exists());
        assert_eq!(again.get("k1"), Some(r));
        std::fs::remove_dir_all(&dir).ok();
    }
}
