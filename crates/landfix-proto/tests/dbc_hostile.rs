//! A DBC whose scaling overflows is rejected at load with the signal named; a decoded value that is
//! not finite is an error, never a silent `null` (issue 11).

use landfix_proto::can::CanFrame;
use landfix_proto::can::dbc::{DbcError, Order, SignalDecoder, SignalError, SignalSpec};

const VEHICLE: &str = include_str!("../data/landfix-vehicle.dbc");

fn with_speed_scaling(scaling: &str, range: &str) -> String {
    VEHICLE.replace(
        r#"SG_ SPEED : 47|16@0+ (0.01,0) [0|250] "km/h""#,
        &format!(r#"SG_ SPEED : 47|16@0+ ({scaling}) [{range}] "km/h""#),
    )
}

#[test]
fn the_vehicle_dbc_still_loads() {
    assert!(SignalDecoder::from_dbc_str(VEHICLE, "VEHICLE_SPEED", "SPEED").is_ok());
}

#[test]
fn overflowing_or_non_finite_scaling_is_rejected_with_the_signal_named() {
    for (scaling, range, what) in [
        ("1e308,0", "0|250", "factor"),
        ("1e999,0", "0|250", "factor"),
        ("0,0", "0|250", "factor"),
        ("0.01,1e999", "0|250", "offset"),
        ("0.01,0", "0|1e999", "maximum"),
        ("0.01,0", "-1e999|250", "minimum"),
    ] {
        let text = with_speed_scaling(scaling, range);
        assert!(text.contains(scaling), "test DBC not patched");
        match SignalDecoder::from_dbc_str(&text, "VEHICLE_SPEED", "SPEED") {
            Err(e @ DbcError::Scaling { .. }) => {
                let msg = e.to_string();
                assert!(msg.contains("\"SPEED\"") && msg.contains(what), "{msg}");
            }
            Err(DbcError::Parse(p)) => panic!("({scaling}) [{range}]: parser refused: {p}"),
            other => panic!("({scaling}) [{range}]: {other:?}"),
        }
    }
    // Large but finite scaling of a 16-bit value is fine.
    let ok = with_speed_scaling("1e300,0", "0|250");
    assert!(SignalDecoder::from_dbc_str(&ok, "VEHICLE_SPEED", "SPEED").is_ok());
}

#[test]
fn signal_spec_refuses_overflow_too() {
    let e = SignalSpec::new("W", 0, 64, Order::Intel, false, 1e300, 0.0, "").unwrap_err();
    assert!(matches!(e, DbcError::Scaling { .. }), "{e:?}");
    assert!(SignalSpec::new("W", 0, 16, Order::Intel, false, f64::NAN, 0.0, "").is_err());
}

#[test]
fn a_non_finite_physical_value_is_an_error_not_a_value() {
    let mut d = SignalDecoder::from_dbc_str(VEHICLE, "VEHICLE_SPEED", "SPEED").unwrap();
    // Scaling made non-finite after loading (the fields are public).
    d.spec.factor = f64::INFINITY;
    let f = CanFrame::new(0xB4, false, &[0, 0, 0, 0, 0x1D, 0x0B, 0x7A, 0x5E]);
    assert_eq!(d.decode_checked(&f), Err(SignalError::NonFinite));
    assert_eq!(d.decode(&f), None);
}
