//! [`PROFILE_PARAMS`]: every key of an `eval-dataset` profile, declared once (default, range,
//! unit, doc) in the core's parameter vocabulary ([`landfix_core::config::params`]).
//! `Profile::from_toml_str` checks each key's range from here ([`check_keys`]; the error names
//! the key, the range and the value); the format version and the comparison figures stay code.
//! `docs/config-profile.md` is [`profile_doc`] (compared by a test). `comparison.NAME` stands
//! for every key of the `[comparison]` table. Profiles have no estimator modes: every key is
//! `both`, and the docs table has no modes column.

use std::collections::BTreeMap;

use landfix_core::config::params::{
    Modes::Both, Param, Range, Value, markdown_table_without_modes, real, rule,
};

const TEXT: &str = "any text";
/// Absent `[expectation]` table: the keys come together.
const NO_EXPECTATION: &str = "no expectation; with the table, every key of it is required";

/// The profile file's keys (`Profile`).
#[rustfmt::skip]
pub const PROFILE_PARAMS: &[Param] = &[
    rule("version", Value::Unset("required"), "1 (`PROFILE_VERSION`, the format this landfix reads)", Both, "profile format version"),
    Param { key: "dataset", default: Value::Unset("required"), range: Range::OneOf(&["comma2k19", "husky", "smartloc"]), unit: "", modes: Both, doc: "the dataset the profile is for (`eval-dataset` refuses a profile of another)" },
    rule("provenance.data", Value::Unset("required"), TEXT, Both, "which data (source, licence, what the recording holds)"),
    rule("provenance.procedure", Value::Unset("required"), TEXT, Both, "which procedure (windows, calibration, labels)"),
    rule("outages.windows", Value::Unset("none"), "`START:DUR,...` (s; parsed when the evaluation uses it)", Both, "default GNSS outage windows, s from the start, each scored as its own run set (`--outages` replaces them)"),
    rule("outages.every", Value::Unset("none"), "`LEN:EVERY` (s; parsed when the evaluation uses it)", Both, "default generated outages: LEN s every EVERY s (`--outage-every` replaces them)"),
    real("cross_validation.margin_s", 2.0, (0.0, 60.0), "s", Both, "data left out on each side of a scored window by the cross-validated calibration; a minute is the whole of a comma2k19 segment"),
    rule("files.bag", Value::Unset("none; the Husky evaluation needs it"), "a file name inside the dataset folder", Both, "the bag inside the folder (Husky)"),
    rule("expectation.source", Value::Unset(NO_EXPECTATION), TEXT, Both, "where a peer's pass criterion for this recording is published"),
    real("expectation.final_xy_m", 0.0, (-1e7, 1e7), "m", Both, "the criterion's end point (x east, y north) in the local frame: two numbers, each in the range (the size of the Earth)").unset(NO_EXPECTATION),
    real("expectation.tolerance_m", 0.0, (0.0, 1e4), "m", Both, "the criterion's tolerance on that end point; beyond 10 km it tests nothing").open_min().unset(NO_EXPECTATION),
    rule("comparison.NAME", Value::Unset("none"), "a finite number", Both, "a published figure of another system on this recording (name and unit in the key), a comparison column of the report"),
];

/// The declaration a flattened key falls under (`comparison.X` → `comparison.NAME`).
fn declaration(key: &str) -> Option<&'static Param> {
    let key = if key.starts_with("comparison.") {
        "comparison.NAME"
    } else {
        key
    };
    PROFILE_PARAMS.iter().find(|p| p.key == key)
}

/// Check every key of `flat` (a flattened profile) against its declared range, in table order;
/// an array's elements each. `Err` is `(key, why)`.
pub(super) fn check_keys(flat: &BTreeMap<String, toml::Value>) -> Result<(), (String, String)> {
    for p in PROFILE_PARAMS {
        for (key, v) in flat.iter().filter(|(k, _)| declaration(k) == Some(p)) {
            let r = match v {
                toml::Value::Array(a) => a.iter().try_for_each(|x| p.check(x)),
                v => p.check(v),
            };
            r.map_err(|why| (key.clone(), why))?;
        }
    }
    Ok(())
}

/// The command that rewrites `docs/config-profile.md`.
pub const REGENERATE: &str =
    "LANDFIX_REGENERATE_DOCS=1 cargo test --release -p landfix-datasets profile_doc";

/// `docs/config-profile.md`.
pub fn profile_doc() -> String {
    format!(
        "# Dataset profile keys (`landfix eval-dataset … --profile FILE`)\n\n\
         Generated from `landfix_datasets::profile::PROFILE_PARAMS`; do not edit: change the table\n\
         and run `{REGENERATE}`.\n\n\
         A profile holds one dataset's evaluation settings and their provenance; the built-in ones\n\
         are `crates/landfix-datasets/profiles/*.toml` (docs/datasets.md). Unknown keys are\n\
         rejected. Ranges: `[a, b]` closed, `(a, b]` open at `a`; numbers are finite.\n\n{}",
        markdown_table_without_modes(PROFILE_PARAMS)
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::profile::{CrossValidation, Expectation, Files, Outages, Profile, Provenance};
    use landfix_core::config::params::flatten;

    const BUILTIN: [&str; 3] = [
        include_str!("../../profiles/comma2k19.toml"),
        include_str!("../../profiles/husky.toml"),
        include_str!("../../profiles/smartloc.toml"),
    ];

    /// `flat`'s keys as declared (`comparison.X` → `comparison.NAME`).
    fn declared_keys(flat: &BTreeMap<String, toml::Value>) -> std::collections::BTreeSet<String> {
        flat.keys()
            .map(|k| declaration(k).map_or(k.clone(), |p| p.key.to_string()))
            .collect()
    }

    /// A profile with every key set (a new field of `Profile` must be added here).
    fn full_profile() -> Profile {
        Profile {
            version: 1,
            dataset: "husky".into(),
            provenance: Provenance {
                data: "d".into(),
                procedure: "p".into(),
            },
            outages: Outages {
                windows: Some("1:2".into()),
                every: Some("3:4".into()),
            },
            cross_validation: CrossValidation { margin_s: 1.0 },
            files: Files {
                bag: Some("b.bag".into()),
            },
            expectation: Some(Expectation {
                source: "s".into(),
                final_xy_m: [1.0, 2.0],
                tolerance_m: 1.0,
            }),
            comparison: [("x_m".to_string(), 1.0)].into(),
        }
    }

    #[test]
    fn table_declares_every_key_once() {
        let declared: Vec<String> = PROFILE_PARAMS.iter().map(|p| p.key.to_string()).collect();
        let unique: std::collections::BTreeSet<String> = declared.iter().cloned().collect();
        assert_eq!(unique.len(), declared.len(), "a key declared twice");
        let full = flatten(&toml::Table::try_from(full_profile()).unwrap());
        assert_eq!(declared_keys(&full), unique, "table and Profile differ");
        // The built-in profiles use every key between them, each declared.
        let mut used = std::collections::BTreeSet::new();
        for text in BUILTIN {
            used.extend(declared_keys(&flatten(&text.parse().unwrap())));
        }
        assert_eq!(used, unique);
        assert_eq!(PROFILE_PARAMS.len(), 12);
    }

    /// The defaults are the code's, bit for bit: a profile giving only the required keys.
    #[test]
    fn table_defaults_are_the_codes_bit_for_bit() {
        let text =
            "version = 1\ndataset = \"husky\"\n[provenance]\ndata = \"d\"\nprocedure = \"p\"\n";
        let p = Profile::from_toml_str(text, "minimal").unwrap();
        let flat = flatten(&toml::Table::try_from(&p).unwrap());
        for param in PROFILE_PARAMS {
            if param.default == Value::Unset("required") {
                assert!(flat.contains_key(param.key), "{}", param.key);
                continue;
            }
            let v = flat.get(param.key);
            assert!(param.default.matches(v), "{}: {v:?}", param.key);
            if let Some(v) = v {
                param.check(v).unwrap();
            }
        }
        assert!(flat.keys().all(|k| !k.starts_with("comparison.")));
    }

    /// Every declared range is enforced on the husky profile: outside it (and NaN, ∞) the
    /// error names the key and the range.
    #[test]
    fn every_declared_range_is_enforced_naming_key_and_range() {
        let base: toml::Table = BUILTIN[1].parse().unwrap();
        let mut checked = 0;
        for p in PROFILE_PARAMS {
            let bad: Vec<toml::Value> = match p.range {
                Range::Real {
                    min, min_open, max, ..
                } => {
                    let mut v = vec![
                        f64::NAN,
                        f64::INFINITY,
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
                    section => t
                        .entry(section)
                        .or_insert_with(|| toml::Table::new().into())
                        .as_table_mut()
                        .unwrap(),
                };
                let v = if leaf == "final_xy_m" {
                    toml::Value::Array(vec![0.0.into(), b.clone()])
                } else {
                    b.clone()
                };
                at.insert(leaf.into(), v);
                let e = Profile::from_toml_str(&toml::to_string(&t).unwrap(), "p")
                    .unwrap_err()
                    .to_string();
                assert!(
                    e.contains(&format!("p: {} ", p.key)),
                    "{} = {b}: {e}",
                    p.key
                );
                assert!(e.contains(&p.range_doc()), "{} = {b}: {e}", p.key);
                checked += 1;
            }
        }
        assert_eq!(checked, 4 + 4 + 5 + 1, "{checked}");
    }

    #[test]
    fn profile_doc_is_committed() {
        let checked = landfix_core::config::params::check_committed_doc(
            "config-profile.md",
            &profile_doc(),
            REGENERATE,
        );
        assert!(checked.is_ok(), "{}", checked.unwrap_err());
    }
}
