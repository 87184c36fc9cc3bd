#![no_main]
//! Fuzz the ROS 1 bag reader (landfix-ros/src/ros1.rs): the input bytes as a `.bag`, read
//! from memory, and a readable one turned into samples as `landfix replay` does.
use libfuzzer_sys::fuzz_target;

#[path = "harness.rs"]
mod harness;

fuzz_target!(|data: &[u8]| harness::ros1_bag(data));
