#![no_main]
//! Fuzz the daemon configuration: TOML → `landfix_io::config::DaemonConfig` → `validate`, and
//! the estimator table of a valid one. No panic.
use landfix_io::config::DaemonConfig;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(c) = DaemonConfig::from_toml_str(text)
        && c.validate().is_ok()
    {
        let _ = landfix_io::pipeline::estimator_config(&c);
    }
});
