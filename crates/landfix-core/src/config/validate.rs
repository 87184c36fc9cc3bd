//! [`Config::validate`]: every key's range is checked from its declaration in
//! [`CORE_PARAMS`](super::table::CORE_PARAMS) (the error names the key, the range and the value);
//! the structure-level rules stay here: covariances symmetric positive definite, cross-key
//! bounds (`engine.max_output_gap_s` ≥ 2 output periods, `speed.normal_speed_max_mps` above
//! `speed.low_speed_max_mps`, `position.start_at_datum` needs `position.datum`). The ranges,
//! and why, are in `docs/config.md` (generated from the table).
//!
//! [`Config::ignored_keys`]: the keys a configuration text sets that its mode does not read.

use super::params::{Range, flatten, matrix_of};
use super::table::CORE_PARAMS;
use super::{Config, ConfigError, Matrix2};

fn invalid(key: &'static str, why: impl Into<String>) -> ConfigError {
    ConfigError::Invalid {
        key,
        why: why.into(),
    }
}

/// Check that `m` is a symmetric positive definite covariance.
pub fn check_spd(key: &'static str, m: &Matrix2) -> Result<(), ConfigError> {
    let [[a, b], [c, d]] = *m;
    if ![a, b, c, d].iter().all(|v| v.is_finite()) {
        return Err(invalid(key, "has a non-finite entry"));
    }
    if (b - c).abs() > 1e-12 * (1.0 + b.abs().max(c.abs())) {
        return Err(invalid(key, format!("is not symmetric ({b} ≠ {c})")));
    }
    let det = a * d - b * c;
    if a <= 0.0 || det <= 0.0 {
        return Err(invalid(
            key,
            format!(
                "is not positive definite (diagonal {a}, {d}; determinant {det:.3e}): \
                 |off-diagonal| must be below √(a·d) = {:.6}",
                (a.max(0.0) * d.max(0.0)).sqrt()
            ),
        ));
    }
    if a > MAX_R_DIAGONAL || d > MAX_R_DIAGONAL {
        return Err(invalid(
            key,
            format!("diagonal ({a}, {d}) above {MAX_R_DIAGONAL}: not a sensor noise"),
        ));
    }
    Ok(())
}

/// Largest diagonal entry of a speed-filter R: (100 m/s)², (100 m/s²)².
const MAX_R_DIAGONAL: f64 = 1e4;

/// A finite number in [lo, hi]; `why` says what the range stands for.
fn in_range(key: &'static str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("must be a finite number in [{lo}, {hi}] (physical range), got {v}"),
        ))
    }
}

impl Config {
    /// Check every value; the error names the first offending key (table order, then the
    /// structure-level rules).
    pub fn validate(&self) -> Result<(), ConfigError> {
        let value = toml::Table::try_from(self).map_err(|e| ConfigError::Parse(e.to_string()))?;
        let flat = flatten(&value);
        for p in CORE_PARAMS {
            let Some(v) = flat.get(p.key) else {
                continue;
            };
            p.check(v).map_err(|why| invalid(p.key, why))?;
            if p.range == Range::Spd {
                let m = matrix_of(v).ok_or_else(|| invalid(p.key, "is not a 2×2 matrix"))?;
                check_spd(p.key, &m)?;
            }
        }
        self.validate_rules()
    }

    /// The cross-key rules.
    fn validate_rules(&self) -> Result<(), ConfigError> {
        let e = &self.engine;
        in_range(
            "engine.max_output_gap_s",
            e.max_output_gap_s,
            2.0 / e.output_rate_hz,
            3600.0,
        )?;
        let s = &self.speed;
        if !(s.normal_speed_max_mps.is_finite()
            && s.normal_speed_max_mps > s.low_speed_max_mps
            && s.normal_speed_max_mps <= 150.0)
        {
            return Err(invalid(
                "speed.normal_speed_max_mps",
                format!(
                    "must exceed speed.low_speed_max_mps ({}) and be ≤ 150, got {}",
                    s.low_speed_max_mps, s.normal_speed_max_mps
                ),
            ));
        }
        if self.position.datum.is_none() && self.position.start_at_datum {
            return Err(invalid(
                "position.start_at_datum",
                "needs position.datum to be set",
            ));
        }
        Ok(())
    }

    /// The keys `toml_text` sets that the mode it chooses (default extended) does not read, in
    /// table order. Empty when the text does not parse (parsing reports that).
    pub fn ignored_keys(toml_text: &str) -> Vec<String> {
        let Ok(table) = toml_text.parse::<toml::Table>() else {
            return Vec::new();
        };
        let mode = table
            .get("mode")
            .and_then(toml::Value::as_str)
            .unwrap_or("extended");
        let flat = flatten(&table);
        CORE_PARAMS
            .iter()
            .filter(|p| flat.contains_key(p.key) && !p.modes.reads_in(mode))
            .map(|p| p.key.to_string())
            .collect()
    }

    /// One warning per [`Config::ignored_keys`] key, naming it and the mode.
    pub fn ignored_key_warnings(toml_text: &str) -> Vec<String> {
        let mode = toml_text
            .parse::<toml::Table>()
            .ok()
            .and_then(|t| t.get("mode").and_then(|m| m.as_str().map(String::from)))
            .unwrap_or_else(|| "extended".into());
        Self::ignored_keys(toml_text)
            .into_iter()
            .map(|k| {
                format!(
                    "config key `{k}` is set but {mode} mode ignores it: remove it or change `mode`"
                )
            })
            .collect()
    }
}
