#![no_main]
//! Fuzz the DBC loader: every (message, signal) of a parsed DBC (at most 32) through
//! `SignalDecoder` / `SignalEncoder`; frames made of the input bytes decode to finite values or
//! to an error — never a non-finite value, never a panic.
use landfix_proto::can::CanFrame;
use landfix_proto::can::dbc::{SignalDecoder, SignalEncoder};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(dbc) = can_dbc::Dbc::try_from(text) else {
        return;
    };
    let mut payload = [0u8; 8];
    for (i, b) in data.iter().rev().take(8).enumerate() {
        payload[i] = *b;
    }
    let pairs = dbc
        .messages
        .iter()
        .flat_map(|m| m.signals.iter().map(move |s| (m.name.clone(), s.name.clone())))
        .take(32);
    for (m, s) in pairs {
        if let Ok(mut d) = SignalDecoder::from_dbc_str(text, &m, &s) {
            let f = CanFrame::new(d.message_id(), false, &payload);
            if let Some(v) = d.decode(&f) {
                assert!(v.is_finite(), "{m}.{s}: decode gave {v}");
            }
            if let Ok(v) = d.decode_checked(&f) {
                assert!(v.is_finite(), "{m}.{s}: decode_checked gave {v}");
            }
        }
        if let Ok(mut e) = SignalEncoder::from_dbc_str(text, &m, &s) {
            let _ = e.encode(f64::from(payload[0]));
        }
    }
});
