//! Every committed fuzz input — the seeds (`fuzz/seeds/<target>/`, hand-made inputs and a small
//! sample of a minimised campaign corpus, `cmin-*`) and the inputs a fuzzer once failed on
//! (`fuzz/regressions/<target>/`) — replayed through the fuzz targets' own bodies
//! (`fuzz/fuzz_targets/harness.rs`, the same file the fuzz binaries include). This is how CI keeps
//! the campaigns' findings fixed without building the instrumented binaries. The campaign corpora
//! themselves (`fuzz/corpus/`, git-ignored, grown by `.ci/fuzz-campaign`) are not replayed here.

#[path = "../../../fuzz/fuzz_targets/harness.rs"]
mod harness;

use std::path::Path;

#[test]
fn every_committed_fuzz_input_passes_its_target() {
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../fuzz"));
    let mut failures = Vec::new();
    let mut total = 0usize;
    for (target, body) in harness::TARGETS {
        let started = std::time::Instant::now();
        let mut n = 0usize;
        for kind in ["seeds", "regressions"] {
            let Ok(dir) = std::fs::read_dir(root.join(kind).join(target)) else {
                continue;
            };
            let mut files: Vec<_> = dir.flatten().map(|e| e.path()).collect();
            files.sort();
            for f in files {
                let data = std::fs::read(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
                if std::panic::catch_unwind(|| body(&data)).is_err() {
                    failures.push(f.display().to_string());
                }
                n += 1;
            }
        }
        // Each target has committed seeds (`fuzz/seeds/<target>/`).
        assert!(n > 0, "no committed inputs for fuzz target {target}");
        eprintln!(
            "{target}: {n} inputs, {:.0} ms",
            started.elapsed().as_secs_f64() * 1e3
        );
        total += n;
    }
    assert!(
        failures.is_empty(),
        "{} of {total} inputs failed: {failures:#?}",
        failures.len()
    );
    eprintln!("{total} fuzz inputs replayed");
}
