#![no_main]
//! Fuzz the estimator configuration: TOML → `landfix_core::config::Config` → `validate`, and a
//! validated config builds an engine. No panic.
use landfix_core::config::Config;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(c) = Config::from_toml_str(text)
        && c.validate().is_ok()
    {
        let _ = landfix_core::engine::Engine::new(&c);
    }
});
