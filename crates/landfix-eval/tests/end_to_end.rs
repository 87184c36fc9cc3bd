//! End to end: simulate, fuse with every estimator and baseline, evaluate, check the issue-3
//! targets.
//!
//! - The targets themselves are asserted where the issue states them: the default scenario with
//!   the default seed (`default_seed_meets_the_issue_targets`, extended mode, the product; the
//!   paper mode's figures are in docs/evaluation.md, "Measured (simulated)"). The CPU target is a
//!   criterion bench (`benches/cascade_vs_ekf.rs`), not a timed test.
//! - The other tests use the short scenario (every feature of the drive in ≈ 5 min, three times
//!   the multipath and drop-outs, a shorter calibration stretch). The NEES and accuracy tests
//!   assert on seeds 1, 2 and 3 (`SEEDS`; seeds 2 and 3 without the 1 kHz EKF, ≈ 4 s each in
//!   release); the rest on seed 1.
//!
//! Figures measured are quoted next to each assertion. A target the estimator misses stays
//! asserted at the target, marked `#[ignore]` with the measured figure.

use std::sync::OnceLock;

use landfix_eval::{Evaluation, Reference, RunAllOptions, RunMetrics};
use landfix_sim::{Scenario, SimOutput};

const SEED: u64 = 1;
/// Seeds the NEES and accuracy targets are asserted on.
const SEEDS: [u64; 3] = [1, 2, 3];

struct Fixture {
    sim: SimOutput,
    ev: Evaluation,
    reference: Reference,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let sim = landfix_sim::simulate(&Scenario::short_scenario(), SEED).expect("simulate");
        let (ev, reference) =
            landfix_eval::simulated::evaluate_simulation(&sim, RunAllOptions::default(), vec![])
                .expect("evaluate");
        Fixture { sim, ev, reference }
    })
}

/// The short scenario's evaluations of seeds 2 and 3 (seed 1 is `fixture`).
fn more_seeds() -> &'static [Evaluation] {
    static F: OnceLock<Vec<Evaluation>> = OnceLock::new();
    F.get_or_init(|| {
        SEEDS[1..]
            .iter()
            .map(|&seed| {
                let sim = landfix_sim::simulate(&Scenario::short_scenario(), seed).expect("sim");
                let opt = RunAllOptions {
                    full_ekf_1khz: false,
                    ..Default::default()
                };
                landfix_eval::simulated::evaluate_simulation(&sim, opt, vec![])
                    .expect("evaluate")
                    .0
            })
            .collect()
    })
}

/// The run `name` of every seed in `SEEDS`, with its seed.
fn run_all_seeds(name: &str) -> Vec<(u64, &'static RunMetrics)> {
    std::iter::once(&fixture().ev)
        .chain(more_seeds())
        .zip(SEEDS)
        .map(|(ev, seed)| {
            let r = ev.report.run(name);
            (seed, r.unwrap_or_else(|| panic!("no run {name}")))
        })
        .collect()
}

fn run(name: &str) -> &'static RunMetrics {
    fixture()
        .ev
        .report
        .run(name)
        .unwrap_or_else(|| panic!("no run {name}"))
}

/// The default scenario, default seed, all runs except the 1 kHz EKF (not needed here).
fn default_run(name: &str) -> &'static RunMetrics {
    static F: OnceLock<Evaluation> = OnceLock::new();
    let ev = F.get_or_init(|| {
        let sim = landfix_sim::simulate(&Scenario::default_scenario(), 1).expect("simulate");
        let opt = RunAllOptions {
            full_ekf_1khz: false,
            ..Default::default()
        };
        landfix_eval::simulated::evaluate_simulation(&sim, opt, vec![])
            .expect("evaluate")
            .0
    });
    ev.report
        .run(name)
        .unwrap_or_else(|| panic!("no run {name}"))
}

/// The issue's targets on the default scenario and seed (extended mode, adaptive noise on).
/// Measured: speed 0.156 × odometer (≤ 0.6), heading 0.030° (≤ 0.2°), garage outage 160.6 s /
/// 437 m with end error 0.30 % (≤ 1 %) and no output gap (0.010 s = one 100 Hz period), NEES in
/// band 0.986 (≥ 0.9). Seeds 2, 3 (`examples/seeds.rs`): NEES 0.993, 0.904; garage 0.05 %,
/// 0.06 %. Earlier figures: docs/decisions.md, "What each extension bought".
#[test]
fn default_seed_meets_the_issue_targets() {
    let r = default_run("extended");
    let speed = r.speed_rmse_mps.unwrap() / r.odometer_speed_rmse_mps.unwrap();
    assert!(speed <= 0.6, "speed RMSE {speed:.3} × odometer");
    let h = r.heading_rmse_deg.unwrap();
    assert!(h <= 0.2, "heading RMSE {h:.3}°");
    let g = r
        .outages
        .iter()
        .find(|o| o.label == "garage")
        .expect("garage outage");
    assert!(g.duration_s >= 90.0);
    let pct = g.end_error_pct.unwrap();
    assert!(
        pct <= 1.0,
        "garage end error {pct:.2} % of {:.0} m",
        g.distance_m
    );
    assert!(
        g.max_output_gap_s <= 0.01 + 1e-6,
        "output gap {:.3} s",
        g.max_output_gap_s
    );
    let nees = r.nees_in_band_fraction.unwrap();
    assert!(nees >= 0.9, "NEES in band {nees:.3}");
    // The paper mode keeps the FOG heading target too (measured 0.133°).
    assert!(default_run("paper").heading_rmse_deg.unwrap() <= 0.2);
}

#[test]
fn every_run_is_reported_with_the_fixed_keys() {
    let json: serde_json::Value = serde_json::from_str(&fixture().ev.report.to_json()).unwrap();
    let runs = json["runs"].as_array().unwrap();
    let names: Vec<&str> = runs.iter().map(|r| r["name"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "gps_only",
            "dead_reckoning",
            "paper",
            "extended",
            "full_ekf",
            "full_ekf_1khz"
        ]
    );
    for r in runs {
        for key in [
            "horizontal_rmse_m",
            "horizontal_p95_m",
            "horizontal_max_m",
            "heading_rmse_deg",
            "speed_rmse_mps",
            "odometer_speed_rmse_mps",
            "nees_in_band_fraction",
            "cpu_s_per_hour_of_data",
            "outages",
        ] {
            assert!(r.get(key).is_some(), "{} lacks {key}", r["name"]);
        }
        for o in r["outages"].as_array().unwrap() {
            for key in [
                "start_s",
                "duration_s",
                "distance_m",
                "end_error_m",
                "end_error_pct",
                "max_error_m",
            ] {
                assert!(o.get(key).is_some(), "outage lacks {key}");
            }
        }
    }
}

/// Heading RMSE ≤ 0.2° with the FOG, in both modes, seeds 1–3. Measured: extended 0.025°,
/// 0.019°, 0.034°; paper 0.149°, 0.141°, 0.143°.
#[test]
fn heading_rmse_with_fog_within_target() {
    for name in ["paper", "extended"] {
        for (seed, r) in run_all_seeds(name) {
            let h = r.heading_rmse_deg.unwrap();
            assert!(h <= 0.2, "{name} seed {seed}: heading RMSE {h:.3}° > 0.2°");
        }
    }
    // GPS alone (course over ground) is far worse: measured 0.63°, so the FOG is what matters.
    assert!(
        run("gps_only").heading_rmse_deg.unwrap() > 3.0 * run("extended").heading_rmse_deg.unwrap()
    );
}

/// The garage: ≥ 90 s without GNSS; extended-mode error at its end ≤ 1 % of the distance driven in
/// it, and no output gap (100 Hz solutions throughout: longest gap = one period, 0.01 s), on
/// seeds 1–3 (end error 0.14 %, 0.25 %, 0.10 %).
/// Measured seed 1 (100.8 s, 275 m): 0.14 %, gap 0.010 s (seeds 2, 3: 0.25 %, 0.10 %); GPS only
/// 152 m = 55 %.
#[test]
fn garage_outage_end_error_within_target_and_no_gap() {
    for (seed, r) in run_all_seeds("extended") {
        let g = r
            .outages
            .iter()
            .find(|o| o.label == "garage")
            .expect("garage outage");
        let pct = g.end_error_pct.unwrap();
        assert!(pct <= 1.0, "seed {seed}: garage end error {pct:.2} %");
        assert!(g.max_output_gap_s <= 0.01 + 1e-6, "seed {seed}: output gap");
    }
    let g = run("extended")
        .outages
        .iter()
        .find(|o| o.label == "garage")
        .expect("garage outage");
    assert!(
        g.duration_s >= 90.0,
        "garage outage only {:.1} s",
        g.duration_s
    );
    let pct = g.end_error_pct.unwrap();
    assert!(
        pct <= 1.0,
        "garage end error {pct:.2} % of {:.0} m",
        g.distance_m
    );
    assert!(
        g.max_output_gap_s <= 0.01 + 1e-6,
        "output gap {:.3} s in the garage",
        g.max_output_gap_s
    );
    // Without fusion the same stretch is much worse: GPS only holds its last fix (at the garage
    // entry), so its end error is the straight-line distance from entry to exit, 55 % of the
    // distance driven (the garage loop comes back towards its entrance, hence not 100 %).
    let gps = run("gps_only")
        .outages
        .iter()
        .find(|o| o.label == "garage")
        .unwrap();
    assert!(gps.end_error_pct.unwrap() > 10.0, "{gps:?}");
}

/// The speed target on the short scenario too, seeds 1–3. Measured: extended 0.152 ×, 0.156 ×,
/// 0.225 × (earlier figures: docs/decisions.md, "What each extension bought").
#[test]
fn fused_speed_beats_odometer_by_target_ratio() {
    for (seed, r) in run_all_seeds("extended") {
        let ratio = r.speed_rmse_mps.unwrap() / r.odometer_speed_rmse_mps.unwrap();
        assert!(
            ratio <= 0.6,
            "seed {seed}: speed RMSE {ratio:.3} × odometer"
        );
    }
}

/// The extended mode's fused speed is at least better than the raw odometer (measured 0.16 ×;
/// the margin to 1 is the odometer's systematic scale error, which fusion with GNSS removes).
#[test]
fn fused_speed_better_than_odometer() {
    let r = run("extended");
    let ratio = r.speed_rmse_mps.unwrap() / r.odometer_speed_rmse_mps.unwrap();
    assert!(ratio < 0.8, "extended speed RMSE {ratio:.3} × odometer");
}

/// The NEES target on the short scenario too (three times the multipath), seeds 1–3. Measured:
/// extended 0.962, 0.979, 0.985 (adaptive noise on, the default).
#[test]
fn nees_in_band_for_90_percent_of_epochs() {
    for (seed, r) in run_all_seeds("extended") {
        let f = r.nees_in_band_fraction.unwrap();
        assert!(f >= 0.9, "extended seed {seed}: NEES in band {f:.3}");
    }
}

/// Fusion beats every single source, seeds 1–3. Measured horizontal RMSE: extended 0.43, 0.41,
/// 0.46 m; full EKF 0.85, 0.73, 1.48 m; seed 1: GPS only 7.1 m (multipath outliers pass
/// unfiltered, no output in outages), dead reckoning 13.5 m (drift).
#[test]
fn fusion_beats_single_sources() {
    let rmse = |name: &str| {
        run_all_seeds(name)
            .into_iter()
            .map(|(s, r)| (s, r.horizontal_rmse_m.unwrap()))
    };
    for ((seed, ext), ((_, gps), ((_, dr), (_, ekf)))) in
        rmse("extended").zip(rmse("gps_only").zip(rmse("dead_reckoning").zip(rmse("full_ekf"))))
    {
        assert!(ext < 0.5 * gps, "seed {seed}: {ext} vs GPS only {gps}");
        assert!(ext < 0.5 * dr, "seed {seed}: {ext} vs dead reckoning {dr}");
        // The full-state EKF baseline is a working estimator (measured 0.50 m), so the CPU
        // comparison is against a fair competitor.
        assert!(ekf < 2.0, "seed {seed}: full EKF {ekf}");
    }
}

/// Same seed → identical samples, solutions (CSV bytes) and accuracy figures; only CPU timings
/// may differ.
#[test]
fn deterministic_for_a_seed() {
    let f = fixture();
    let sim2 = landfix_sim::simulate(&Scenario::short_scenario(), SEED).unwrap();
    assert_eq!(f.sim.samples.len(), sim2.samples.len());
    assert!(f.sim.samples == sim2.samples, "samples differ");
    let (ev2, _) =
        landfix_eval::simulated::evaluate_simulation(&sim2, RunAllOptions::default(), vec![])
            .unwrap();
    for (a, b) in f.ev.runs.iter().zip(&ev2.runs) {
        let csv = |r: &landfix_eval::RunSeries| {
            let mut s = String::new();
            for x in &r.solutions {
                x.write_csv_row(&mut s);
                s.push('\n');
            }
            s
        };
        assert_eq!(a.name, b.name);
        assert!(csv(a) == csv(b), "{}: solution bytes differ", a.name);
    }
    assert_eq!(
        f.ev.report.without_cpu().to_json(),
        ev2.report.without_cpu().to_json()
    );
    // A different seed gives different noise.
    let sim3 = landfix_sim::simulate(&Scenario::short_scenario(), SEED + 1).unwrap();
    assert!(f.sim.samples != sim3.samples);
}

/// Pixels of one colour in a PNG.
fn count_color(path: &std::path::Path, rgb: [u8; 3]) -> usize {
    let dec = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let ch = info.color_type.samples();
    buf[..info.buffer_size()]
        .chunks(ch)
        .filter(|p| p[..3] == rgb)
        .count()
}

/// The four PNGs are written and show the fused series: each has thousands of pixels of the
/// fused run's colour (a 2-px line across a 1200-px chart is > 2000 pixels; an empty chart has 0).
#[test]
fn plots_are_produced_and_not_empty() {
    let f = fixture();
    let dir = std::env::temp_dir().join(format!("landfix-eval-plots-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let files =
        landfix_eval::plots::write_plots(&f.ev, &f.reference, &f.sim.samples, "extended", &dir)
            .unwrap();
    let names: Vec<String> = files
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "fig3_speed_error.png",
            "fig5_heading.png",
            "fig7_trajectory.png",
            "horizontal_error.png"
        ]
    );
    let empty = dir.join("empty.png");
    landfix_eval::plots::xy_chart(&empty, "empty", "x", "y", &[], None, &[], "").unwrap();
    let fused_rgb = [31, 119, 180];
    assert_eq!(count_color(&empty, fused_rgb), 0);
    for p in &files {
        let bytes = std::fs::read(p).unwrap();
        assert_eq!(
            &bytes[..8],
            b"\x89PNG\r\n\x1a\n",
            "{} is not a PNG",
            p.display()
        );
        let n = count_color(p, fused_rgb);
        assert!(
            n > 2000,
            "{}: only {n} pixels of the fused series",
            p.display()
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Pixels within ±40 of `rgb` in each channel (anti-aliased edges included) inside the box
/// `rows` × `cols`.
fn count_near(
    path: &std::path::Path,
    rgb: [u8; 3],
    rows: std::ops::Range<usize>,
    cols: std::ops::Range<usize>,
) -> usize {
    let dec = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let ch = info.color_type.samples();
    let w = info.width as usize;
    buf[..info.buffer_size()]
        .chunks(ch * w)
        .enumerate()
        .filter(|(y, _)| rows.contains(y))
        .map(|(_, row)| {
            row.chunks(ch)
                .enumerate()
                .filter(|(x, p)| cols.contains(x) && (0..3).all(|i| p[i].abs_diff(rgb[i]) <= 40))
                .count()
        })
        .sum()
}

/// Lines stay inside the plotting area: a noisy zigzag (sharp turns every sample), a spike far
/// beyond the y range and a NaN draw nothing in the title band (rows 0–40 of a 700-px chart: the
/// 26-px caption and the margin) nor below the x tick labels (rows > 660). Before clipping and
/// segment-wise drawing, the zigzag's miter joins threw a line through the title (issue 13).
/// Also: a chart without points says "no data" (dark text pixels in the middle rows).
#[test]
fn lines_never_leave_the_plotting_area() {
    use landfix_eval::plots::{Series, Style, xy_chart};
    use plotters::style::RGBColor;
    let dir = std::env::temp_dir().join(format!("landfix-eval-clip-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("clip.png");
    let mut pts: Vec<(f64, f64)> = (0..4000)
        .map(|i| (f64::from(i) * 0.01, if i % 2 == 0 { 0.95 } else { -0.95 }))
        .collect();
    pts[2000].1 = 500.0;
    pts[3000].1 = f64::NAN;
    let rgb = [200, 30, 200];
    let s = Series {
        label: "zigzag".into(),
        color: RGBColor(rgb[0], rgb[1], rgb[2]),
        points: pts,
        style: Style::Line,
        width: 2,
    };
    xy_chart(&p, "clip", "x", "y", &[s], Some((-1.0, 1.0)), &[], "").unwrap();
    let all = 0..2000;
    let inside = count_near(&p, rgb, 60..600, all.clone());
    assert!(inside > 10_000, "the zigzag is drawn: {inside} px");
    let title = count_near(&p, rgb, 0..40, all.clone());
    let below = count_near(&p, rgb, 660..700, all);
    assert_eq!((title, below), (0, 0), "pixels outside the plotting area");

    let empty = dir.join("nodata.png");
    xy_chart(&empty, "e", "x", "y", &[], None, &[], "no reference speed").unwrap();
    // The middle of the plotting area, clear of the tick labels at the left.
    let text = count_near(&empty, [90, 90, 90], 300..400, 300..900);
    assert!(text > 200, "\"no data\" text: {text} px");
    std::fs::remove_dir_all(&dir).ok();
}
