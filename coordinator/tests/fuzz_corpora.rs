//! The fuzz targets' committed inputs, replayed on stable Rust.
//!
//! `make fuzz` runs the cargo-fuzz targets in `fuzz/fuzz_targets/` on a
//! nightly toolchain; `cargo test` (so `make test`) runs every committed
//! seed (`fuzz/seeds/<target>/`) and every input that once found a bug
//! (`fuzz/regressions/<target>/`) through the same entry points
//! (`dusk_renderer::fuzzing`, `dusk_coordinator::fuzzing`), so a
//! regression fails here without a nightly build. Both crates' targets are
//! here: the coordinator depends on the renderer.
//!
//! As under libFuzzer, a hang or a huge allocation is a failure too, not
//! only a panic: every input must finish within [`SLOW`], and the process's
//! peak resident memory stay under [`PEAK_RSS`] (where Linux reports it).

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use dusk_coordinator::fuzzing as coordinator;
use dusk_renderer::fuzzing as renderer;

/// A fuzz target's entry point: any bytes, and a panic is a bug.
type Entry = fn(&[u8]);

/// Each fuzz target by name, with its entry point.
const TARGETS: [(&str, Entry); 6] = [
    ("scene", renderer::scene),
    ("obj", renderer::obj),
    ("frame_list", coordinator::frame_list),
    ("tile", coordinator::tile),
    ("submission", coordinator::submission),
    ("query_and_path", coordinator::query_and_path),
];

/// The longest an input may take (they take milliseconds; libFuzzer's
/// limit in `make fuzz` is 10 s of a slower, instrumented build).
const SLOW: Duration = Duration::from_secs(10);

/// The most resident memory the test process may ever have held, in KiB
/// (`make fuzz` runs with `-rss_limit_mb=2048`; these inputs need tens of
/// MiB).
const PEAK_RSS: u64 = 1 << 20;

/// The process's peak resident memory in KiB (`VmHWM`), if known.
fn peak_rss() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz")
}

/// The files of `dir`, sorted; `None` when it does not exist.
fn files(dir: &Path) -> Option<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).ok()?;
    let mut files: Vec<PathBuf> = entries
        .map(|e| e.expect("a readable folder").path())
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    Some(files)
}

/// Runs every seed and regression input of `target`; fails naming each
/// input that panicked, was slow or took a great deal of memory, and when
/// the seeds are missing or a folder empty.
fn replay(target: &str) {
    let entry = TARGETS
        .iter()
        .find(|(name, _)| *name == target)
        .map(|(_, entry)| *entry)
        .expect("a known target");
    let seeds = fuzz_dir().join("seeds").join(target);
    let mut inputs = files(&seeds).unwrap_or_else(|| panic!("no seed corpus {}", seeds.display()));
    assert!(
        !inputs.is_empty(),
        "the seed corpus {} is empty",
        seeds.display()
    );
    let regressions = fuzz_dir().join("regressions").join(target);
    if let Some(found) = files(&regressions) {
        assert!(!found.is_empty(), "{} is empty", regressions.display());
        inputs.extend(found);
    }
    let failed: Vec<String> = inputs
        .iter()
        .filter_map(|input| {
            let data = std::fs::read(input).expect("a readable input");
            let started = Instant::now();
            let panicked = catch_unwind(AssertUnwindSafe(|| entry(&data))).is_err();
            let took = started.elapsed();
            let why = if panicked {
                "panicked (output above)".to_string()
            } else if took > SLOW {
                format!("took {took:?}")
            } else if let Some(kib) = peak_rss().filter(|&kib| kib > PEAK_RSS) {
                format!("the process peaked at {} MiB", kib >> 10)
            } else {
                return None;
            };
            Some(format!("{}: {why}", input.display()))
        })
        .collect();
    assert!(
        failed.is_empty(),
        "{target}: {} of {} inputs failed: {failed:#?}",
        failed.len(),
        inputs.len()
    );
}

#[test]
fn every_fuzz_target_is_replayed() {
    let dir = fuzz_dir().join("fuzz_targets");
    let mut found: Vec<String> = files(&dir)
        .unwrap_or_else(|| panic!("no {}", dir.display()))
        .iter()
        .filter_map(|p| Some(p.file_stem()?.to_str()?.to_string()))
        .collect();
    found.sort();
    let mut replayed: Vec<String> = TARGETS.iter().map(|(n, _)| n.to_string()).collect();
    replayed.sort();
    assert_eq!(found, replayed, "fuzz/fuzz_targets/ against TARGETS");
}

#[test]
fn scene() {
    replay("scene");
}

#[test]
fn obj() {
    replay("obj");
}

#[test]
fn frame_list() {
    replay("frame_list");
}

#[test]
fn tile() {
    replay("tile");
}

#[test]
fn submission() {
    replay("submission");
}

#[test]
fn query_and_path() {
    replay("query_and_path");
}
