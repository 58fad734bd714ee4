//! Replays every kept fuzz input (`regressions/<target>/*`, the crash inputs found so far) and,
//! if present, the local corpus (`corpus/<target>/*`) through the target bodies, on stable, as
//! a plain `cargo test`. An input listed in `KNOWN_BUGS` is a reported, not yet fixed bug: it
//! is replayed only by the `#[ignore]`d test.
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

type Body = fn(&[u8]);

const TARGETS: [(&str, Body); 6] = [
    ("calibrate", ecompass_fuzz::calibrate),
    ("ecompass_update", ecompass_fuzz::ecompass_update),
    ("ekf_update", ecompass_fuzz::ekf_update),
    ("ukf_update", ecompass_fuzz::ukf_update),
    ("records", ecompass_fuzz::records),
    ("drivers_decode", ecompass_fuzz::drivers::drivers_decode),
];

/// Inputs that reproduce a reported bug in code this work may not change (see FUZZING.md).
/// The fuzz bodies skip such inputs (`GUARD_KNOWN_BUGS`); the ignored test replays them
/// unguarded.
// The one listed here (ECompass accepting |a| ~ 1e18 m/s²) is fixed: `SampleError::OutOfRange`;
// its input now replays with the others.
const KNOWN_BUGS: &[&str] = &[];

fn inputs(dir: &str, target: &str) -> Vec<(String, Vec<u8>)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir).join(target);
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Vec::new();
    };
    let mut v: Vec<_> = entries
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_file())
        .map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            (name, std::fs::read(e.path()).unwrap())
        })
        .collect();
    v.sort();
    v
}

fn replay(dir: &str, known: bool) -> (usize, Vec<String>) {
    let mut n = 0;
    let mut failures = Vec::new();
    for (target, body) in TARGETS {
        for (name, data) in inputs(dir, target) {
            if KNOWN_BUGS.contains(&name.as_str()) != known {
                continue;
            }
            n += 1;
            let run = || {
                if known && target == "ecompass_update" {
                    ecompass_fuzz::ecompass_update_guarded(&data, false)
                } else {
                    body(&data)
                }
            };
            if catch_unwind(AssertUnwindSafe(run)).is_err() {
                failures.push(format!("{target}/{name}"));
            }
        }
    }
    (n, failures)
}

#[test]
fn kept_crash_inputs_pass() {
    let (n, failures) = replay("regressions", false);
    println!("replayed {n} regression inputs");
    assert!(failures.is_empty(), "failing: {failures:?}");
}

#[test]
fn local_corpus_passes() {
    let (n, failures) = replay("corpus", false);
    println!("replayed {n} corpus inputs");
    assert!(failures.is_empty(), "failing: {failures:?}");
}

#[test]
#[ignore = "known bugs, reported in FUZZING.md; run with --ignored once fixed"]
fn known_bug_inputs_pass() {
    let (n, failures) = replay("regressions", true);
    println!("replayed {n} known-bug inputs");
    assert!(failures.is_empty(), "failing: {failures:?}");
}
