#![no_main]
//! Fuzz the Candump framer + decoder: no panics, chunking-invariant output.
use landfix_proto::{DecoderOptions, Format};
use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    common::check(Format::Candump, DecoderOptions::default(), data);
});
