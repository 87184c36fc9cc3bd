#![no_main]
//! Fuzz `landfix decode --format auto` detection: no panic; a detected format has the evidence
//! the rule asks for; detection is deterministic.
use landfix_proto::detect::{detect_among, evidence};
use landfix_proto::{Format, FormatChoice};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let r = FormatChoice::Auto.resolve_checked(data);
    assert_eq!(r, detect_among(data, &Format::ALL));
    if let Ok(f) = r {
        let n = data.len().min(landfix_proto::detect::DETECT_PREFIX_BYTES);
        let e = evidence(&data[..n], f);
        assert!(e.qualifies(), "{f} detected without evidence: {e:?}");
    } else {
        let _ = r.unwrap_err().to_string();
    }
    let _ = FormatChoice::Kvh.resolve_checked(data);
});
