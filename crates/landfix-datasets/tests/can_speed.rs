//! What comma2k19's CAN speed signals measure, against `global_pose`'s speed (`|v|`, ECEF):
//! decodes the raw frames of message 0xB4 (dashboard `SPEED`) and 0xAA (`WHEEL_SPEEDS`, four
//! wheels) and compares them with `processed_log/CAN/speed`, the signal the adapter feeds as the
//! odometer. `cargo test --release -p landfix-datasets --test can_speed -- --nocapture` prints
//! the ratios quoted in docs/datasets.md.

use landfix_datasets::comma2k19::Comma2k19Raw;
use landfix_datasets::npy::{NpyData, read_npy};
use landfix_datasets::shared_data_dir;

type Series = Vec<(f64, f64)>;

/// Big-endian u16 at byte `i`.
fn be16(d: &[u8], i: usize) -> f64 {
    f64::from(u16::from_be_bytes([d[i], d[i + 1]]))
}

/// (0xB4 SPEED, mean of the 0xAA wheel speeds), (t_boot_s, m/s), from the Toyota DBC:
/// SPEED bytes 5–6 × 0.01 km/h; each wheel 2 bytes × 0.01 − 67.67 km/h.
fn decode_raw_can() -> (Series, Series) {
    let dir = shared_data_dir("comma2k19-rav4-seg40").join("processed_log/CAN/raw_can");
    let t = read_npy(&dir.join("t")).unwrap().as_f64().unwrap();
    let addr = read_npy(&dir.join("address")).unwrap().as_f64().unwrap();
    let NpyData::Bytes { item_size, data } = read_npy(&dir.join("data")).unwrap().data else {
        panic!("raw_can/data is not a byte-string array")
    };
    assert_eq!(item_size, 8);
    let (mut b4, mut aa) = (Vec::new(), Vec::new());
    for (i, (&t, &a)) in t.iter().zip(&addr).enumerate() {
        let d = &data[8 * i..8 * i + 8];
        if a == f64::from(0xB4) {
            b4.push((t, be16(d, 5) * 0.01 / 3.6));
        } else if a == f64::from(0xAA) {
            let w: f64 = (0..4).map(|k| be16(d, 2 * k) * 0.01 - 67.67).sum();
            aa.push((t, w / 4.0 / 3.6));
        }
    }
    (b4, aa)
}

fn interp(s: &[(f64, f64)], t: f64) -> Option<f64> {
    let j = s.partition_point(|p| p.0 < t);
    if j == 0 || j >= s.len() {
        return None;
    }
    let ((t0, v0), (t1, v1)) = (s[j - 1], s[j]);
    Some(v0 + (v1 - v0) * (t - t0) / (t1 - t0))
}

/// Least-squares `truth = k·raw` over raw speeds above 3 m/s, truth at `t + lag_s`.
fn coefficient(raw: &[(f64, f64)], truth: &[(f64, f64)], lag_s: f64) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for &(t, v) in raw.iter().filter(|p| p.1 > 3.0) {
        if let Some(r) = interp(truth, t + lag_s) {
            num += v * r;
            den += v * v;
        }
    }
    num / den
}

#[test]
fn can_speed_is_the_mean_wheel_speed_and_reads_low_against_global_pose() {
    let raw = Comma2k19Raw::read(&shared_data_dir("comma2k19-rav4-seg40"))
        .expect("comma2k19 data must be present in ../shared/data");
    let (b4, aa) = decode_raw_can();
    // processed_log/CAN/speed is the 0xAA wheel mean, frame for frame.
    assert_eq!(raw.can_speed.len(), aa.len());
    for (p, w) in raw.can_speed.iter().zip(&aa) {
        assert_eq!(p.0, w.0);
        assert!((p.1 - w.1).abs() < 1e-9, "{p:?} vs {w:?}");
    }
    let gp = raw.reference_speed();
    let k_wheel = coefficient(&raw.can_speed, &gp, 0.0);
    let k_wheel_lag = coefficient(&raw.can_speed, &gp, 0.12);
    let k_b4 = coefficient(&b4, &gp, 0.0);
    let b4_over_wheel = 1.0 / coefficient(&b4, &aa, 0.0);
    println!(
        "0xB4 frames {}, 0xAA frames {}; k = global_pose / signal: CAN/speed (0xAA mean) {k_wheel:.5} \
         (reference offset 0.12 s: {k_wheel_lag:.5}), 0xB4 {k_b4:.5}; 0xB4 / 0xAA mean {b4_over_wheel:.5}",
        b4.len(),
        aa.len()
    );
    // Measured: 1.00870, 1.00893; 0xB4 0.98768; 0xB4 / wheel mean 1.02128.
    assert!((1.008..1.0095).contains(&k_wheel), "{k_wheel}");
    assert!((1.008..1.0095).contains(&k_wheel_lag), "{k_wheel_lag}");
    assert!((0.985..0.99).contains(&k_b4), "{k_b4}");
    assert!((1.02..1.023).contains(&b4_over_wheel), "{b4_over_wheel}");
}
