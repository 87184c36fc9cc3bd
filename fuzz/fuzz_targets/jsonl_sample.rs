#![no_main]
//! Fuzz the JSON Lines sample parser (`replay` input): every line of the input through
//! `serde_json` into `landfix_core::Sample`; no panic, the checks run, a finite sample
//! round-trips.
use landfix_core::Sample;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    for line in data.split(|&b| b == b'\n') {
        let Ok(text) = std::str::from_utf8(line) else {
            continue;
        };
        let Ok(s) = serde_json::from_str::<Sample>(text) else {
            continue;
        };
        let finite = s.is_finite();
        let _ = s.is_plausible();
        let _ = s.data.kind();
        if finite {
            let back = serde_json::to_string(&s).expect("a finite sample serialises");
            let again: Sample = serde_json::from_str(&back).expect("and parses back");
            assert_eq!(format!("{again:?}"), format!("{s:?}"), "round trip changed it");
        }
    }
});
