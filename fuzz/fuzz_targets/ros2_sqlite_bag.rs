#![no_main]
//! Fuzz the rosbag2 sqlite reader (landfix-ros/src/ros2_sqlite.rs): the input bytes as a
//! `.db3` image deserialised in memory, and a readable one turned into samples.
use libfuzzer_sys::fuzz_target;

#[path = "harness.rs"]
mod harness;

fuzz_target!(|data: &[u8]| harness::ros2_sqlite_bag(data));
