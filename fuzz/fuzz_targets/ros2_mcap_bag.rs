#![no_main]
//! Fuzz the rosbag2 MCAP reader (landfix-ros/src/ros2_mcap.rs over the hardened walker in
//! landfix-proto/src/mcap.rs): the input bytes as a ROS 2 `.mcap`, read from memory, and a
//! readable one turned into samples as `landfix replay` does.
use libfuzzer_sys::fuzz_target;

#[path = "harness.rs"]
mod harness;

fuzz_target!(|data: &[u8]| harness::ros2_mcap_bag(data));
