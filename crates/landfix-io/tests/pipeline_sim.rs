//! The pipeline alone (no threads, no ptys): simulated wire bytes in, solutions out.
mod common;

use common::*;
use landfix_core::geodesy::Datum;
use landfix_io::config::DaemonConfig;
use landfix_io::pipeline::Pipeline;
use std::collections::BTreeMap;
use std::path::PathBuf;

fn pipeline() -> Pipeline {
    let paths: Vec<PathBuf> = NAMES
        .iter()
        .map(|n| PathBuf::from(format!("/nonexistent/{n}")))
        .collect();
    let dbc = PathBuf::from("/virtual/speed.dbc");
    let cfg = DaemonConfig::from_toml_str(&config_toml(&paths, &dbc, 9, "")).unwrap();
    let mut dbcs = BTreeMap::new();
    dbcs.insert(dbc.display().to_string(), DBC.to_string());
    Pipeline::new(&cfg, &dbcs).unwrap()
}

#[test]
fn simulated_wire_bytes_track_the_truth() {
    let sim = simulate();
    let events = wire_events(&sim.samples);
    let mut p = pipeline();
    let mut sols = Vec::new();
    for e in &events {
        p.push_read(e.dev, (e.t_s * 1e9).round() as u64, &e.bytes, &mut sols);
    }
    p.finish(&mut sols);
    // Every byte decodes: no checksum failures, no skipped bytes on a clean line.
    for h in p.health() {
        assert_eq!(h.checksum_errors, 0, "{}", h.name);
        assert_eq!(h.bytes_skipped, 0, "{}", h.name);
        assert!(h.samples > 0, "{} produced no samples", h.name);
    }
    let o = &sim.scenario.origin;
    let datum = Datum::new(o.lat_deg, o.lon_deg, o.height_m);
    let mut errs: Vec<f64> = sols
        .iter()
        .filter(|s| usable(s))
        .filter_map(|s| {
            // Solution epochs are on the arrival axis; GPS epochs were mapped onto it with the
            // configured 50 ms minimum latency, so the sim time is the GPS time minus the base.
            let g = p.gps_seconds(s.t_s)?;
            let t_sim = g - (f64::from(GPS_WEEK) * 604_800.0 + GPS_TOW0_S);
            Some(horizontal_error_m(
                &datum, &sim.truth, t_sim, s.lat_deg, s.lon_deg,
            ))
        })
        .collect();
    assert!(errs.len() > 1000, "only {} usable solutions", errs.len());
    errs.sort_by(f64::total_cmp);
    let p50 = errs[errs.len() / 2];
    let p95 = errs[errs.len() * 95 / 100];
    eprintln!(
        "pipeline on sim wire bytes: {} solutions, horizontal error p50 {p50:.3} m, p95 {p95:.3} m",
        errs.len()
    );
    // Open sky, PDOP 1.6, (0.30 white + 0.15 correlated) m per PDOP per axis: the receiver alone
    // has σ ≈ 0.54 m per axis, so its horizontal error p95 is 2.45σ ≈ 1.3 m (Rayleigh). The
    // fused solution must be no worse than the receiver it fuses. Measured: p50 0.38 m,
    // p95 0.51 m.
    assert!(p95 < 1.3, "p95 {p95}");
}

#[test]
fn same_reads_give_bit_identical_solutions() {
    let sim = simulate();
    let events = wire_events(&sim.samples);
    let run = |split: bool| {
        let mut p = pipeline();
        let mut sols = Vec::new();
        for e in &events {
            let t = (e.t_s * 1e9).round() as u64;
            if split && e.bytes.len() > 1 {
                // The same bytes in two reads with the same stamp: framing must not care.
                let (a, b) = e.bytes.split_at(e.bytes.len() / 2);
                p.push_read(e.dev, t, a, &mut sols);
                p.push_read(e.dev, t, b, &mut sols);
            } else {
                p.push_read(e.dev, t, &e.bytes, &mut sols);
            }
        }
        p.finish(&mut sols);
        sols
    };
    let a = run(false);
    let b = run(false);
    let c = run(true);
    assert!(!a.is_empty());
    assert_eq!(a.len(), b.len());
    assert_eq!(a.len(), c.len());
    for ((x, y), z) in a.iter().zip(&b).zip(&c) {
        assert!(landfix_io::mcap_replay::solutions_bit_equal(x, y));
        assert!(landfix_io::mcap_replay::solutions_bit_equal(x, z));
    }
}
