//! A study runs in the thread pool its caller chose, nested parallel sections included: the
//! schedule's frequency searches (`rayon::join`), the path tables of `optimal`
//! (`pmc_ctrl::path::source`, `par_iter`) and the closed loop's reference run on the study's
//! pool, and rayon's global pool (one thread per core) is never started. Linux: the process's
//! threads are counted in `/proc/self/task`. One test in this binary, so that no other test's
//! threads are counted.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use pmc_cli::pipeline::Progress;
use pmc_cli::study::{RunOptions, Status, Study};
use pmc_cli::Scenario;

fn threads_now() -> usize {
    std::fs::read_dir("/proc/self/task").map_or(0, |d| d.count())
}

/// At each finished point: the process's threads and the pool's size as the point saw it.
#[derive(Default)]
struct Seen {
    most_threads: AtomicUsize,
    pool_sizes: Mutex<Vec<usize>>,
}

impl Progress for Seen {
    fn tick(&self) {
        self.most_threads.fetch_max(threads_now(), Ordering::SeqCst);
        self.pool_sizes
            .lock()
            .unwrap()
            .push(rayon::current_num_threads());
    }
}

#[cfg(target_os = "linux")]
#[test]
fn a_study_on_one_thread_runs_every_parallel_section_on_that_thread() {
    let text = "[trajectory]\nkind = \"adept\"\nfrequency = 3.0\n[study]\n[study.parameters]\nmethod = [\"auto\", \"optimal\"]\ncontroller = [\"none\", \"lqr\"]\n";
    let examples = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples");
    let scenario = Scenario::from_toml_str(text, "s.toml", &examples).unwrap();
    let study = Study::new(&scenario, "s.toml").unwrap();
    let before = threads_now();
    assert!(before >= 1);
    let seen = Seen::default();
    let options = RunOptions {
        threads: 1,
        store: None,
    };
    let ran = pmc_cli::study::run(&study, &options, &seen).unwrap();
    assert_eq!(ran.computed, 4);
    assert!(ran.records.iter().any(|r| r.status == Status::Ok));
    // The study's pool adds one thread; rayon's global pool would add one per core and keep
    // them for the life of the process.
    let most = seen.most_threads.load(Ordering::SeqCst);
    assert_eq!(
        most,
        before + 1,
        "{before} threads before, {most} during the study"
    );
    assert_eq!(*seen.pool_sizes.lock().unwrap(), [1, 1, 1, 1]);
    // The count does see the global pool once something starts it (after the study's pool
    // thread has gone).
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
    while threads_now() > before && std::time::Instant::now() < deadline {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    assert_eq!(
        threads_now(),
        before,
        "the study's pool thread ends with the study"
    );
    rayon::join(|| (), || ());
    let global = threads_now();
    assert_eq!(
        global,
        before + rayon::current_num_threads(),
        "with the global pool"
    );
}
