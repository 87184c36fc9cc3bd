#![no_main]
//! Fuzz the arrival sidecar of a raw capture (`landfix_io::sidecar::parse`): a parsed sidecar
//! covers the capture exactly, in order, with times that never step back. No panic.
use libfuzzer_sys::fuzz_target;

#[path = "harness.rs"]
mod harness;

fuzz_target!(|data: &[u8]| harness::sidecar(data));
