#![no_main]
//! Fuzz ROS 2 bag directories (landfix-ros/src/bag.rs: `metadata.yaml` and its storage file
//! list, then the storage readers): `metadata.yaml`, a NUL, then a storage file (its first byte
//! picks `.db3`, `.mcap`, `.bag` or none), written to a temporary directory and read as
//! `landfix replay DIR` reads it.
use libfuzzer_sys::fuzz_target;

#[path = "harness.rs"]
mod harness;

fuzz_target!(|data: &[u8]| harness::ros2_bag_dir(data));
