#![no_main]
//! Fuzz the Nmea framer + decoder: no panics, chunking-invariant output.
use landfix_proto::{DecoderOptions, Format};
use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    common::check(Format::Nmea, DecoderOptions::default(), data);
});
