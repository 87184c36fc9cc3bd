//! The parameter table's vocabulary: one [`Param`] per configuration key, declaring its default,
//! valid range, unit, the modes that read it and a one-line doc (after PX4's `params_*.yaml`).
//!
//! The estimator's own table is [`CORE_PARAMS`](super::table::CORE_PARAMS); the daemon's lives in
//! landfix-io and uses the same types. From a table come: the range checks of the validation
//! ([`Param::check`], over the keys of a [`flatten`]ed TOML value), the docs table
//! ([`markdown_table`], committed as `docs/config.md` and compared by a test), the check of the
//! default file's values and comment ranges, and the warnings for keys the chosen mode ignores
//! (`Config::ignored_keys`). Structure-level rules (SPD covariances, cross-key bounds) stay code;
//! their key's [`Range`] says so.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use super::Matrix2;

/// Which estimator modes read a key.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Modes {
    /// Read in paper and extended mode (and by the daemon, for its own keys).
    Both,
    /// Read only in paper mode.
    Paper,
    /// Read only in extended mode.
    Extended,
}

impl Modes {
    /// The docs' spelling.
    pub fn label(self) -> &'static str {
        match self {
            Modes::Both => "both",
            Modes::Paper => "paper",
            Modes::Extended => "extended",
        }
    }

    /// True when a run in `mode` (`"paper"` / `"extended"`) reads the key.
    pub fn reads_in(self, mode: &str) -> bool {
        match self {
            Modes::Both => true,
            Modes::Paper => mode == "paper",
            Modes::Extended => mode == "extended",
        }
    }
}

/// A key's default value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    /// A real number.
    Real(f64),
    /// An integer.
    Int(i64),
    /// A switch.
    Bool(bool),
    /// A string (enumerations, names, topics).
    Str(&'static str),
    /// A 2×2 matrix.
    Matrix(Matrix2),
    /// Absent unless given; the text says what absence means (shown in the docs).
    Unset(&'static str),
    /// A default written as in TOML (lists: `[]`).
    Text(&'static str),
}

impl Value {
    /// True when `v` (a parsed or serialised TOML value) is exactly this default, bit for bit.
    pub fn matches(&self, v: Option<&toml::Value>) -> bool {
        match (self, v) {
            (Value::Real(d), Some(toml::Value::Float(x))) => d.to_bits() == x.to_bits(),
            (Value::Int(d), Some(toml::Value::Integer(x))) => d == x,
            (Value::Bool(d), Some(toml::Value::Boolean(x))) => d == x,
            (Value::Str(d), Some(toml::Value::String(x))) => d == x,
            (Value::Matrix(m), Some(v)) => matrix_of(v).is_some_and(|x| {
                x.iter()
                    .flatten()
                    .map(|e| e.to_bits())
                    .eq(m.iter().flatten().map(|e| e.to_bits()))
            }),
            (Value::Unset(_), None) => true,
            (Value::Text(t), Some(v)) => v.to_string() == *t,
            _ => false,
        }
    }

    fn doc(&self) -> String {
        match self {
            Value::Real(x) => format!("{x}"),
            Value::Int(x) => format!("{x}"),
            Value::Bool(x) => format!("{x}"),
            Value::Str(s) => format!("`\"{s}\"`"),
            Value::Matrix([[a, b], [c, d]]) => format!("[[{a}, {b}], [{c}, {d}]]"),
            Value::Unset(why) => format!("unset ({why})"),
            Value::Text(t) => format!("`{t}`"),
        }
    }
}

/// A key's valid values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Range {
    /// A finite real number between two bounds, each closed or open.
    Real {
        /// Lower bound.
        min: f64,
        /// The lower bound itself is excluded.
        min_open: bool,
        /// Upper bound.
        max: f64,
        /// The upper bound itself is excluded.
        max_open: bool,
    },
    /// An integer in [min, max].
    Int {
        /// Smallest value.
        min: i64,
        /// Largest value.
        max: i64,
    },
    /// One of these real numbers, exactly.
    RealOneOf(&'static [f64]),
    /// One of these strings.
    OneOf(&'static [&'static str]),
    /// `true` or `false`.
    Bool,
    /// A symmetric positive definite 2×2 covariance, diagonal ≤ 1e4 (`check_spd`, in code).
    Spd,
    /// Checked in code by the rule the text states (names, addresses, paths, cross-key rules).
    Rule(&'static str),
}

/// One configuration key, declared once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Param {
    /// Dotted key, e.g. `speed.r_normal` (`serial.timeout_s` for a key of every `[[serial]]`).
    pub key: &'static str,
    /// Default value.
    pub default: Value,
    /// Valid values.
    pub range: Range,
    /// Unit (also in the key's name), empty when dimensionless.
    pub unit: &'static str,
    /// The modes that read it.
    pub modes: Modes,
    /// One-line description; for a derived bound, why it is where it is.
    pub doc: &'static str,
}

/// A real key in the closed interval [min, max].
pub const fn real(
    key: &'static str,
    default: f64,
    (min, max): (f64, f64),
    unit: &'static str,
    modes: Modes,
    doc: &'static str,
) -> Param {
    Param {
        key,
        default: Value::Real(default),
        range: Range::Real {
            min,
            min_open: false,
            max,
            max_open: false,
        },
        unit,
        modes,
        doc,
    }
}

/// An integer key in [min, max].
pub const fn int(
    key: &'static str,
    default: i64,
    (min, max): (i64, i64),
    modes: Modes,
    doc: &'static str,
) -> Param {
    Param {
        key,
        default: Value::Int(default),
        range: Range::Int { min, max },
        unit: "",
        modes,
        doc,
    }
}

/// A boolean key.
pub const fn switch(key: &'static str, default: bool, modes: Modes, doc: &'static str) -> Param {
    Param {
        key,
        default: Value::Bool(default),
        range: Range::Bool,
        unit: "",
        modes,
        doc,
    }
}

/// A key whose validity is a rule checked in code.
pub const fn rule(
    key: &'static str,
    default: Value,
    rule: &'static str,
    modes: Modes,
    doc: &'static str,
) -> Param {
    Param {
        key,
        default,
        range: Range::Rule(rule),
        unit: "",
        modes,
        doc,
    }
}

impl Param {
    /// The same key with an open lower bound (`(min, max]`).
    pub const fn open_min(mut self) -> Self {
        if let Range::Real { min_open, .. } = &mut self.range {
            *min_open = true;
        }
        self
    }

    /// The same key, absent by default (`why`: what absence means).
    pub const fn unset(mut self, why: &'static str) -> Self {
        self.default = Value::Unset(why);
        self
    }

    /// The same key with an open upper bound.
    pub const fn open_max(mut self) -> Self {
        if let Range::Real { max_open, .. } = &mut self.range {
            *max_open = true;
        }
        self
    }

    /// Check a value against the range. `Err` is the reason, without the key; `Spd` and `Rule`
    /// ranges pass here (their checks are code).
    pub fn check(&self, v: &toml::Value) -> Result<(), String> {
        match (self.range, v) {
            (Range::Real { .. }, toml::Value::Float(x)) => self.check_real(*x),
            (Range::Real { .. }, toml::Value::Integer(x)) => self.check_real(*x as f64),
            (Range::Int { min, max }, toml::Value::Integer(x)) => {
                if (min..=max).contains(x) {
                    Ok(())
                } else {
                    Err(format!("must lie in [{min}, {max}], got {x}"))
                }
            }
            (Range::RealOneOf(allowed), toml::Value::Float(x)) => {
                if allowed.contains(x) {
                    Ok(())
                } else {
                    Err(format!("must be one of {}, got {x}", self.range_doc()))
                }
            }
            (Range::OneOf(allowed), toml::Value::String(s)) => {
                if allowed.contains(&s.as_str()) {
                    Ok(())
                } else {
                    Err(format!("must be one of {}, got {s:?}", self.range_doc()))
                }
            }
            (Range::Spd | Range::Rule(_) | Range::Bool, _) => Ok(()),
            (_, other) => Err(format!("has the wrong type: {other}")),
        }
    }

    /// A finite real inside the bounds.
    pub fn check_real(&self, x: f64) -> Result<(), String> {
        let Range::Real {
            min,
            min_open,
            max,
            max_open,
        } = self.range
        else {
            return Ok(());
        };
        let above = if min_open { x > min } else { x >= min };
        let below = if max_open { x < max } else { x <= max };
        if x.is_finite() && above && below {
            Ok(())
        } else {
            Err(format!(
                "must be a finite number in {} (physical range), got {x}",
                self.range_doc()
            ))
        }
    }

    /// The range as the docs and the error messages print it.
    pub fn range_doc(&self) -> String {
        match self.range {
            Range::Real {
                min,
                min_open,
                max,
                max_open,
            } => format!(
                "{}{min}, {max}{}",
                if min_open { '(' } else { '[' },
                if max_open { ')' } else { ']' }
            ),
            Range::Int { min, max } => format!("[{min}, {max}]"),
            Range::RealOneOf(v) => {
                let v: Vec<String> = v.iter().map(|x| x.to_string()).collect();
                format!("{{{}}}", v.join(", "))
            }
            Range::OneOf(v) => {
                let v: Vec<String> = v.iter().map(|x| format!("\"{x}\"")).collect();
                format!("{{{}}}", v.join(", "))
            }
            Range::Bool => "true / false".into(),
            Range::Spd => "symmetric positive definite, diagonal ≤ 1e4".into(),
            Range::Rule(r) => r.into(),
        }
    }
}

/// A TOML matrix `[[a, b], [c, d]]` of floats.
pub(super) fn matrix_of(v: &toml::Value) -> Option<Matrix2> {
    let rows = v.as_array()?;
    let row = |i: usize| -> Option<[f64; 2]> {
        let r = rows.get(i)?.as_array()?;
        Some([r.first()?.as_float()?, r.get(1)?.as_float()?])
    };
    (rows.len() == 2).then_some([row(0)?, row(1)?])
}

/// Every leaf of a TOML table by its dotted key (sub-tables descended, arrays kept whole).
pub fn flatten(table: &toml::Table) -> BTreeMap<String, toml::Value> {
    let mut out = BTreeMap::new();
    flatten_into("", table, &mut out);
    out
}

fn flatten_into(prefix: &str, table: &toml::Table, out: &mut BTreeMap<String, toml::Value>) {
    for (k, v) in table {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) => flatten_into(&key, t, out),
            other => {
                out.insert(key, other.clone());
            }
        }
    }
}

/// The docs table of `params`: one markdown row per key.
pub fn markdown_table(params: &[Param]) -> String {
    table_of(params, true)
}

/// The docs table of a file without estimator modes (scenarios, dataset profiles): as
/// [`markdown_table`] without the modes column.
pub fn markdown_table_without_modes(params: &[Param]) -> String {
    table_of(params, false)
}

fn table_of(params: &[Param], with_modes: bool) -> String {
    let mut s = if with_modes {
        String::from(
            "| key | default | range | unit | modes | description |\n|---|---|---|---|---|---|\n",
        )
    } else {
        String::from("| key | default | range | unit | description |\n|---|---|---|---|---|\n")
    };
    for p in params {
        let modes = if with_modes {
            format!(" {} |", p.modes.label())
        } else {
            String::new()
        };
        let _ = writeln!(
            s,
            "| `{}` | {} | {} | {} |{modes} {} |",
            p.key,
            p.default.doc(),
            p.range_doc().replace('|', "\\|"),
            p.unit,
            p.doc.replace('|', "\\|")
        );
    }
    s
}

/// `params`' declaration of `key`.
pub fn find<'a>(params: &'a [Param], key: &str) -> Option<&'a Param> {
    params.iter().find(|p| p.key == key)
}

/// Test support (feature `test-support`, dev-dependencies only; core itself does no I/O): the
/// committed docs page `docs/NAME` of the workspace must equal `want`, the text generated from a
/// parameter table. With `LANDFIX_REGENERATE_DOCS` set the page is rewritten instead. The error
/// names the page and the command (`regenerate`) that rewrites it.
#[cfg(feature = "test-support")]
pub fn check_committed_doc(name: &str, want: &str, regenerate: &str) -> Result<(), String> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../docs")
        .join(name);
    if std::env::var_os("LANDFIX_REGENERATE_DOCS").is_some() {
        return std::fs::write(&path, want).map_err(|e| format!("writing {}: {e}", path.display()));
    }
    let have = std::fs::read_to_string(&path).unwrap_or_default();
    if have == want {
        Ok(())
    } else {
        Err(format!(
            "docs/{name} differs from its parameter table; regenerate it with\n    {regenerate}"
        ))
    }
}
