use std::collections::{BTreeMap, BTreeSet};

use landfix_core::config::params::flatten;

use super::*;
use crate::scenario::Leg;
use crate::{DEFAULT_SCENARIO_TOML, Scenario};

/// A leg with every key at its default (`kind` is required), as dotted `route.KEY`s.
fn default_leg() -> BTreeMap<String, toml::Value> {
    let leg: Leg = toml::from_str("kind = \"stop\"\n").unwrap();
    flatten(&toml::Table::try_from(leg).unwrap())
        .into_iter()
        .map(|(k, v)| (format!("route.{k}"), v))
        .collect()
}

/// The default file's keys outside the route.
fn default_file() -> BTreeMap<String, toml::Value> {
    let mut flat = flatten(&DEFAULT_SCENARIO_TOML.parse::<toml::Table>().unwrap());
    assert!(flat.remove("route").is_some());
    flat
}

#[test]
fn table_declares_every_key_once() {
    let declared: Vec<&str> = SCENARIO_PARAMS.iter().map(|p| p.key).collect();
    let unique: BTreeSet<&str> = declared.iter().copied().collect();
    assert_eq!(unique.len(), declared.len(), "a key declared twice");
    let mut actual: BTreeSet<String> = default_file().into_keys().collect();
    actual.extend(default_leg().into_keys());
    // Absent from the default file (the model's own σ).
    actual.insert("gnss.reported_sigma_per_pdop_m".into());
    let actual: BTreeSet<&str> = actual.iter().map(String::as_str).collect();
    assert_eq!(unique, actual, "table and Scenario differ");
    assert_eq!(SCENARIO_PARAMS.len(), 76);
}

#[test]
fn table_defaults_are_the_default_scenario_bit_for_bit() {
    let from_file = default_file();
    let mut sc = Scenario::default_scenario();
    // Serialisable as TOML (any u64 seed is valid; the file's is 1).
    assert_eq!(sc.seed, 1);
    let mut from_scenario = flatten(&toml::Table::try_from(&sc).unwrap());
    from_scenario.remove("route");
    let leg = default_leg();
    for p in SCENARIO_PARAMS {
        let (a, b) = if p.key.starts_with("route.") {
            if p.key == "route.kind" {
                assert_eq!(p.default, Value::Unset("required"));
                continue;
            }
            (leg.get(p.key), leg.get(p.key))
        } else {
            (from_file.get(p.key), from_scenario.get(p.key))
        };
        assert!(p.default.matches(a), "{}: default file {a:?}", p.key);
        assert!(p.default.matches(b), "{}: default scenario {b:?}", p.key);
        // Every default lies in its own range.
        if let Some(v) = a {
            p.check(v).unwrap_or_else(|e| panic!("{}: {e}", p.key));
        }
    }
    // The unset σ, when given, is checked too.
    sc.gnss.reported_sigma_per_pdop_m = Some(0.0);
    let e = sc.validate().unwrap_err().to_string();
    assert!(
        e.contains("gnss.reported_sigma_per_pdop_m") && e.contains("(0, 100]"),
        "{e}"
    );
    sc.gnss.reported_sigma_per_pdop_m = Some(0.3);
    sc.validate().unwrap();
    // Any seed.
    sc.seed = u64::MAX;
    sc.validate().unwrap();
}

/// Every declared range is enforced: just outside it (and NaN, ∞, an open bound itself) the
/// error names the key (a leg's: `route[0]` and the key) and the range.
#[test]
fn every_declared_range_is_enforced_naming_key_and_range() {
    let base = DEFAULT_SCENARIO_TOML.parse::<toml::Table>().unwrap();
    let mut checked = 0;
    for p in SCENARIO_PARAMS {
        let bad: Vec<toml::Value> = match p.range {
            Range::Real {
                min, min_open, max, ..
            } => {
                let mut v = vec![
                    f64::NAN,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    min - 1.0 - min.abs(),
                    max + 1.0 + max.abs(),
                ];
                if min_open {
                    v.push(min);
                }
                v.into_iter().map(toml::Value::from).collect()
            }
            Range::OneOf(_) => vec!["neither".into()],
            _ => continue,
        };
        for b in bad {
            let mut t = base.clone();
            let (path, leaf) = p.key.rsplit_once('.').unwrap_or(("", p.key));
            let at = match path {
                "" => &mut t,
                "route" => t["route"].as_array_mut().unwrap()[0]
                    .as_table_mut()
                    .unwrap(),
                section => t[section].as_table_mut().unwrap(),
            };
            at.insert(leaf.into(), b.clone());
            let msg = Scenario::from_toml_str(&toml::to_string(&t).unwrap())
                .unwrap_err()
                .to_string();
            if let Range::Real { .. } = p.range {
                let key = if path == "route" {
                    format!("route[0] (Stop): {leaf} ")
                } else {
                    format!("{} ", p.key)
                };
                assert!(msg.contains(&key), "{} = {b}: {msg}", p.key);
                assert!(msg.contains(&p.range_doc()), "{} = {b}: {msg}", p.key);
            } else {
                // Enumerations are refused by the parser, naming the value.
                assert!(msg.contains("neither"), "{} = {b}: {msg}", p.key);
            }
            checked += 1;
        }
    }
    assert!(checked > 350, "{checked}");
}

/// The cross-key rules keep their texts.
#[test]
fn cross_key_rules_are_code() {
    let mut sc = Scenario::default_scenario();
    sc.gnss.latency_max_s = 0.01;
    let e = sc.validate().unwrap_err().to_string();
    assert!(
        e.contains("gnss.latency_max_s must be in [latency_min_s, 1]"),
        "{e}"
    );
    let mut sc = Scenario::default_scenario();
    sc.imu.rate_hz = 300.0;
    let e = sc.validate().unwrap_err().to_string();
    assert!(
        e.contains("imu.rate_hz = 300 must divide the 1000 Hz simulation step"),
        "{e}"
    );
    let mut sc = Scenario::default_scenario();
    sc.gnss.urban_pdop_max = 1.5;
    let e = sc.validate().unwrap_err().to_string();
    assert!(e.contains("≤ urban_pdop_max"), "{e}");
    let mut sc = Scenario::default_scenario();
    sc.route[1].length_m = 0.0;
    let e = sc.validate().unwrap_err().to_string();
    assert!(e.contains("route[1] (Straight): needs length_m > 0"), "{e}");
}

#[test]
fn scenario_doc_is_committed() {
    let checked = landfix_core::config::params::check_committed_doc(
        "config-scenario.md",
        &scenario_doc(),
        REGENERATE,
    );
    assert!(checked.is_ok(), "{}", checked.unwrap_err());
}

/// What the docs say of absent keys: every key outside the route but the reported σ is required;
/// a leg needs only its `kind`.
#[test]
fn absent_keys_are_refused_except_the_optional_ones() {
    let base = DEFAULT_SCENARIO_TOML.parse::<toml::Table>().unwrap();
    for p in SCENARIO_PARAMS {
        let mut t = base.clone();
        let (path, leaf) = p.key.rsplit_once('.').unwrap_or(("", p.key));
        let at = match path {
            "" => &mut t,
            "route" => t["route"].as_array_mut().unwrap()[1]
                .as_table_mut()
                .unwrap(),
            section => t[section].as_table_mut().unwrap(),
        };
        at.remove(leaf);
        let r = Scenario::from_toml_str(&toml::to_string(&t).unwrap());
        let optional = p.key == "gnss.reported_sigma_per_pdop_m"
            || (path == "route" && !matches!(leaf, "kind" | "length_m" | "speed_mps"));
        match r {
            Ok(_) => assert!(optional, "{} may be absent", p.key),
            // Required by the parser, or (a straight's length and speed) by its kind's rule.
            Err(e) => assert!(!optional && e.to_string().contains(leaf), "{}: {e}", p.key),
        }
    }
}
