//! Per-dataset settings of `eval-dataset`, out of the code: versioned TOML profiles with their
//! provenance (which data, which procedure). The built-in ones are `profiles/*.toml` in this
//! crate; `landfix eval-dataset … --profile FILE` reads another. The library holds no dataset's
//! constants (outage windows, file names, a peer's test expectations): they come from here.
//! Every key is declared once, with its default, range, unit and doc, in [`PROFILE_PARAMS`]
//! ([`params`]; rendered as `docs/config-profile.md`), and the ranges are checked from there.

use crate::DatasetError;
use landfix_core::config::params::flatten;
use serde::{Deserialize, Serialize};
use std::path::Path;

pub mod params;

pub use params::PROFILE_PARAMS;

/// The profile format version this code reads.
pub const PROFILE_VERSION: u32 = 1;

/// One dataset's evaluation settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Profile {
    /// Format version ([`PROFILE_VERSION`]).
    pub version: u32,
    /// `comma2k19`, `husky` or `smartloc`.
    pub dataset: String,
    /// Where the data and the procedure come from.
    pub provenance: Provenance,
    /// Default GNSS outages.
    #[serde(default)]
    pub outages: Outages,
    /// Cross-validation settings.
    #[serde(default)]
    pub cross_validation: CrossValidation,
    /// File names inside the dataset folder.
    #[serde(default)]
    pub files: Files,
    /// A peer's pass criterion for this recording (robot_localization's for the Husky bag).
    pub expectation: Option<Expectation>,
    /// Published figures of other systems on this recording, for comparison columns.
    #[serde(default)]
    pub comparison: std::collections::BTreeMap<String, f64>,
}

/// Provenance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// Which data.
    pub data: String,
    /// Which procedure (windows, calibration, labels).
    pub procedure: String,
}

/// Default outages.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Outages {
    /// Windows `START:DUR,...`, s from the start (each scored as its own run set).
    pub windows: Option<String>,
    /// Generated outages `LEN:EVERY`, s.
    pub every: Option<String>,
}

/// Cross-validation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrossValidation {
    /// Data left out on each side of a scored window, s.
    pub margin_s: f64,
}

impl Default for CrossValidation {
    fn default() -> Self {
        Self { margin_s: 2.0 }
    }
}

/// File names.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Files {
    /// The bag inside the folder (Husky).
    pub bag: Option<String>,
}

/// A peer's pass criterion: an end point in the local frame and its tolerance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Expectation {
    /// Where the criterion is published.
    pub source: String,
    /// End point (x east, y north), m.
    pub final_xy_m: [f64; 2],
    /// Tolerance, m.
    pub tolerance_m: f64,
}

impl Profile {
    /// The built-in profile of `dataset` (`comma2k19`, `husky`, `smartloc`).
    pub fn builtin(dataset: &str) -> Result<Self, DatasetError> {
        let text = match dataset {
            "comma2k19" => include_str!("../profiles/comma2k19.toml"),
            "husky" => include_str!("../profiles/husky.toml"),
            "smartloc" => include_str!("../profiles/smartloc.toml"),
            other => {
                return Err(DatasetError::Format(format!(
                    "no built-in profile for dataset '{other}'"
                )));
            }
        };
        Self::from_toml_str(text, &format!("built-in {dataset} profile"))
    }

    /// Read a profile file.
    pub fn read(path: &Path) -> Result<Self, DatasetError> {
        let text = std::fs::read_to_string(path).map_err(|e| DatasetError::io(path, e))?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Parse and check: the version, then every key's range from [`PROFILE_PARAMS`] (the error
    /// names the key, the range and the value), then the comparison figures (finite).
    pub fn from_toml_str(text: &str, what: &str) -> Result<Self, DatasetError> {
        let p: Profile = toml::from_str(text)
            .map_err(|e| DatasetError::Format(format!("{what}: {}", e.message())))?;
        let bad = |key: &str, why: &str| DatasetError::Format(format!("{what}: {key} {why}"));
        if p.version != PROFILE_VERSION {
            return Err(bad(
                "version",
                &format!("is {}, this landfix reads {PROFILE_VERSION}", p.version),
            ));
        }
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            DatasetError::Format(format!("{what}: {}", e.message()))
        })?;
        params::check_keys(&flatten(&table)).map_err(|(key, why)| bad(&key, &why))?;
        if let Some((k, _)) = p.comparison.iter().find(|(_, v)| !v.is_finite()) {
            return Err(bad(&format!("comparison.{k}"), "must be finite"));
        }
        Ok(p)
    }

    /// Check that the profile is for `dataset`.
    pub fn expect_dataset(&self, dataset: &str) -> Result<(), DatasetError> {
        if self.dataset == dataset {
            Ok(())
        } else {
            Err(DatasetError::Format(format!(
                "the profile is for dataset '{}', not '{dataset}'",
                self.dataset
            )))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_profiles_parse_and_name_their_dataset() {
        for d in ["comma2k19", "husky", "smartloc"] {
            let p = Profile::builtin(d).unwrap();
            assert_eq!(p.dataset, d);
            assert!(!p.provenance.data.is_empty() && !p.provenance.procedure.is_empty());
        }
        assert!(Profile::builtin("husky").unwrap().expectation.is_some());
    }

    #[test]
    fn bad_profiles_name_the_key() {
        let base = include_str!("../profiles/husky.toml");
        let e = Profile::from_toml_str(&base.replace("version = 1", "version = 7"), "p")
            .unwrap_err()
            .to_string();
        assert!(e.contains("version"), "{e}");
        let e = Profile::from_toml_str(
            &base.replace("tolerance_m = 1.0452", "tolerance_m = -1"),
            "p",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("expectation"), "{e}");
        let e = Profile::from_toml_str(&format!("{base}\nbogus = 1\n"), "p")
            .unwrap_err()
            .to_string();
        assert!(e.contains("bogus"), "{e}");
    }
}
