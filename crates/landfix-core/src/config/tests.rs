//! Configuration tests.

use super::*;

#[test]
fn default_file_is_the_default_config() {
    let parsed = Config::from_toml_str(DEFAULT_CONFIG_TOML).unwrap();
    assert_eq!(parsed, Config::default());
}

#[test]
fn default_validates() {
    Config::default().validate().unwrap();
}

#[test]
fn paper_raw_r_normal_is_rejected_naming_the_key() {
    let text = "[speed]\nr_normal = [[0.0031, 0.0029], [0.0029, 0.0027]]\n";
    let err = Config::from_toml_str(text).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("speed.r_normal"), "{msg}");
    assert!(msg.contains("not positive definite"), "{msg}");
}

#[test]
fn paper_raw_r_low_is_rejected_too() {
    // The printed R_l has det = 0.0441·0.0027 − 0.011² = −2.1e-6 < 0 as well.
    let text = "[speed]\nr_low = [[0.0441, 0.011], [0.011, 0.0027]]\n";
    let msg = Config::from_toml_str(text).unwrap_err().to_string();
    assert!(msg.contains("speed.r_low"), "{msg}");
}

#[test]
fn paper_r_high_is_valid() {
    check_spd("speed.r_high", &[[0.070, 0.013], [0.013, 0.0027]]).unwrap();
}

#[test]
fn asymmetric_rejected() {
    let text = "[speed]\nr_high = [[0.07, 0.013], [0.012, 0.0027]]\n";
    let msg = Config::from_toml_str(text).unwrap_err().to_string();
    assert!(
        msg.contains("speed.r_high") && msg.contains("symmetric"),
        "{msg}"
    );
}

#[test]
fn unknown_key_rejected() {
    let msg = Config::from_toml_str("[speed]\nmax_acel = 1.0\n")
        .unwrap_err()
        .to_string();
    assert!(msg.contains("max_acel"), "{msg}");
}

#[test]
fn bad_numbers_name_the_key() {
    for (text, key) in [
        ("[engine]\noutput_rate_hz = 0.0\n", "engine.output_rate_hz"),
        ("[gnss]\nsigma_uere_m = -1.0\n", "gnss.sigma_uere_m"),
        (
            "[speed]\nlow_speed_max_mps = 5.0\nnormal_speed_max_mps = 4.0\n",
            "speed.normal_speed_max_mps",
        ),
        (
            "[position]\nstart_at_datum = true\n",
            "position.start_at_datum",
        ),
        (
            "[position]\nreacquire_fixes = 0\n",
            "position.reacquire_fixes",
        ),
        ("[adaptive]\nmax_scale = 0.5\n", "adaptive.max_scale"),
        (
            "[adaptive]\nmax_accel_scale = 0.0\n",
            "adaptive.max_accel_scale",
        ),
        ("[adaptive]\naccel = 1\n", "accel"),
        (
            "[adaptive]\ntime_constant_s = nan\n",
            "adaptive.time_constant_s",
        ),
    ] {
        let msg = Config::from_toml_str(text).unwrap_err().to_string();
        assert!(msg.contains(key), "{text}: {msg}");
    }
}

#[test]
fn mode_parses() {
    let c = Config::from_toml_str("mode = \"paper\"\n").unwrap();
    assert_eq!(c.mode, Mode::Paper);
}

// ---- the parameter table ----

use params::{Modes, Range, Value, flatten};

/// `Config::default()` as dotted keys, with a datum so that its keys appear too.
fn default_keys() -> std::collections::BTreeMap<String, toml::Value> {
    let mut c = Config::default();
    c.position.datum = Some(DatumConfig {
        lat_deg: 0.0,
        lon_deg: 0.0,
        height_m: 0.0,
    });
    flatten(&toml::Table::try_from(&c).unwrap())
}

#[test]
fn table_declares_every_key_once() {
    let declared: Vec<&str> = CORE_PARAMS.iter().map(|p| p.key).collect();
    let unique: std::collections::BTreeSet<&str> = declared.iter().copied().collect();
    assert_eq!(unique.len(), declared.len(), "a key declared twice");
    let keys = default_keys();
    let actual: std::collections::BTreeSet<&str> = keys.keys().map(String::as_str).collect();
    assert_eq!(unique, actual, "table and Config differ");
    assert_eq!(CORE_PARAMS.len(), 83);
}

#[test]
fn table_defaults_are_the_default_config_and_file_bit_for_bit() {
    let from_config = flatten(&toml::Table::try_from(Config::default()).unwrap());
    let from_file = flatten(&DEFAULT_CONFIG_TOML.parse::<toml::Table>().unwrap());
    for p in CORE_PARAMS {
        assert!(
            p.default.matches(from_config.get(p.key)),
            "{}: Config::default()",
            p.key
        );
        assert!(
            p.default.matches(from_file.get(p.key)),
            "{}: default file",
            p.key
        );
        // Every default lies in its own range.
        if let Some(v) = from_config.get(p.key) {
            p.check(v).unwrap();
        }
    }
}

/// Ranges written in the default file's comments (`lo–hi` on a key's line) are the table's.
#[test]
fn default_file_comment_ranges_are_the_tables() {
    let mut table = String::new();
    let mut seen = 0;
    for line in DEFAULT_CONFIG_TOML.lines() {
        let (code, comment) = line.split_once('#').unwrap_or((line, ""));
        let code = code.trim();
        if code.starts_with('[') {
            table = code.trim_matches(|c| c == '[' || c == ']').to_string();
            continue;
        }
        let Some((key, _)) = code.split_once('=') else {
            continue;
        };
        let key = format!("{table}.{}", key.trim());
        for word in comment.split([' ', ',', ':', '(', ')']) {
            let Some((lo, hi)) = word.split_once('–') else {
                continue;
            };
            let (Ok(lo), Ok(hi)) = (lo.parse::<f64>(), hi.parse::<f64>()) else {
                continue;
            };
            let p = params::find(CORE_PARAMS, &key).unwrap_or_else(|| panic!("{key}"));
            let Range::Real { min, max, .. } = p.range else {
                panic!("{key}: a comment range on a non-real key");
            };
            assert_eq!((lo, hi), (min, max), "{key}: comment says {word}");
            seen += 1;
        }
    }
    assert!(seen >= 2, "{seen}");
}

/// Every declared range is enforced: just outside it (and NaN) the error names the key and the
/// range; the default passes.
#[test]
fn every_declared_range_is_enforced_naming_key_and_range() {
    let base = toml::Table::try_from(Config::default()).unwrap();
    let mut checked = 0;
    for p in CORE_PARAMS {
        let bad: Vec<toml::Value> = match p.range {
            Range::Real { min, max, .. } => vec![
                f64::NAN.into(),
                f64::INFINITY.into(),
                (min - 1.0 - min.abs()).into(),
                (max + 1.0 + max.abs()).into(),
            ],
            Range::Int { min, max } => [min - 1, max + 1]
                .into_iter()
                .filter(|&v| (0..=i64::from(u32::MAX)).contains(&v))
                .map(toml::Value::from)
                .collect(),
            Range::OneOf(_) => vec!["neither".into()],
            _ => continue,
        };
        for b in bad {
            let mut t = base.clone();
            let (path, leaf) = p.key.rsplit_once('.').unwrap_or(("", p.key));
            let mut at = &mut t;
            for part in path.split('.').filter(|s| !s.is_empty()) {
                at = at
                    .entry(part)
                    .or_insert_with(|| {
                        let mut d = toml::Table::new();
                        for k in ["lat_deg", "lon_deg", "height_m"] {
                            d.insert(k.into(), 0.0.into());
                        }
                        d.into()
                    })
                    .as_table_mut()
                    .unwrap();
            }
            at.insert(leaf.into(), b.clone());
            let msg = match t.try_into::<Config>() {
                Ok(c) => c.validate().unwrap_err().to_string(),
                Err(e) => e.to_string(),
            };
            assert!(
                msg.contains(p.key) || msg.contains(leaf),
                "{} = {b}: {msg}",
                p.key
            );
            if matches!(p.range, Range::Real { .. }) && p.key != "speed.normal_speed_max_mps" {
                assert!(msg.contains(&p.range_doc()), "{} = {b}: {msg}", p.key);
            }
            checked += 1;
        }
    }
    assert!(checked > 250, "{checked}");
}

#[test]
fn keys_the_mode_ignores_are_named() {
    // The default file is extended: every key it sets is read, except the paper-only ones.
    let paper_only: Vec<&str> = CORE_PARAMS
        .iter()
        .filter(|p| p.modes == Modes::Paper)
        .map(|p| p.key)
        .collect();
    assert_eq!(Config::ignored_keys(DEFAULT_CONFIG_TOML), paper_only);
    assert_eq!(
        paper_only,
        ["heading.paper_error_random_walk_rad_per_sqrt_s"]
    );
    // In paper mode the default file's extended-only keys are all named.
    let paper = DEFAULT_CONFIG_TOML.replace("mode = \"extended\"", "mode = \"paper\"");
    let ext_only: Vec<&str> = CORE_PARAMS
        .iter()
        .filter(|p| p.modes == Modes::Extended)
        .map(|p| p.key)
        .collect();
    assert_eq!(Config::ignored_keys(&paper), ext_only);
    // A small file: only what it sets.
    let text = "mode = \"paper\"\n[heading]\ngate_chi2 = 9.0\nmin_speed_for_course_mps = 1.0\n\
                [adaptive]\nenabled = false\n";
    assert_eq!(
        Config::ignored_keys(text),
        ["heading.gate_chi2", "adaptive.enabled"]
    );
    let w = Config::ignored_key_warnings(text);
    assert_eq!(w.len(), 2);
    assert!(
        w[0].contains("`heading.gate_chi2`") && w[0].contains("paper mode"),
        "{}",
        w[0]
    );
    let text = "[heading]\npaper_error_random_walk_rad_per_sqrt_s = 1e-4\n";
    assert_eq!(
        Config::ignored_keys(text),
        ["heading.paper_error_random_walk_rad_per_sqrt_s"]
    );
    assert!(Config::ignored_keys("mode = \"paper\"\n").is_empty());
    assert!(Config::ignored_keys("not toml [").is_empty());
    // Unset is a value: the datum's keys are read in both modes.
    assert!(matches!(
        params::find(CORE_PARAMS, "position.datum.lat_deg")
            .unwrap()
            .default,
        Value::Unset(_)
    ));
}
