#![no_main]
//! Fuzz the Xsens Xbus framer and decoders (MTData2, and legacy MTData with a layout taken
//! from the first 6 input bytes).
use landfix_proto::{DecoderOptions, Format, xsens::LegacyConfig};
use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    common::check(Format::Xsens, DecoderOptions::default(), data);
    if data.len() >= 6 {
        let cfg = LegacyConfig {
            output_mode: u16::from_be_bytes([data[0], data[1]]),
            output_settings: u32::from_be_bytes([data[2], data[3], data[4], data[5]]),
        };
        let opts = DecoderOptions {
            xsens_legacy: cfg,
            ..DecoderOptions::default()
        };
        common::check(Format::Xsens, opts, &data[6..]);
    }
});
