#![no_main]
//! Fuzz the ROS 1 and CDR message decoders (landfix-ros/src/msgs.rs, wire.rs): the first byte
//! picks type and serialisation, the rest is the message.
use libfuzzer_sys::fuzz_target;

#[path = "harness.rs"]
mod harness;

fuzz_target!(|data: &[u8]| harness::ros_msgs(data));
