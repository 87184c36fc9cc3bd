//! The one reader of JSON Lines sample logs (`replay`, `eval`, `calibrate`): blank lines and `#`
//! comments skipped, lines read as bytes (binary garbage is a bad line with its number, not a
//! fatal UTF-8 error), unknown fields reported once per field name.

use std::collections::{BTreeMap, HashSet};
use std::io::BufRead;
use std::path::Path;

use anyhow::{Context, Result, bail};
use landfix_core::Sample;

/// What one line holds.
pub enum Line {
    /// Blank or a comment.
    Skip,
    /// A sample.
    Sample(Box<Sample>),
    /// Not a sample: why.
    Bad(String),
}

/// Line parser with the unknown-field memory.
#[derive(Default)]
pub struct SampleLines {
    /// (sensor, field) pairs known to be part of the format.
    known: HashSet<(String, String)>,
    /// Unknown field names already reported.
    reported: HashSet<String>,
}

impl SampleLines {
    /// Parse one line (`where_` names it in warnings, e.g. `file:12`).
    pub fn parse(&mut self, bytes: &[u8], where_: impl Fn() -> String) -> Line {
        let text = match std::str::from_utf8(bytes) {
            Ok(t) => t.trim(),
            Err(e) => return Line::Bad(format!("not valid UTF-8 ({e})")),
        };
        if text.is_empty() || text.starts_with('#') {
            return Line::Skip;
        }
        let s: Sample = match serde_json::from_str(text) {
            Ok(s) => s,
            Err(e) => return Line::Bad(e.to_string()),
        };
        self.check_fields(text, &s, where_);
        Line::Sample(Box::new(s))
    }

    fn check_fields(&mut self, text: &str, s: &Sample, where_: impl Fn() -> String) {
        let Ok(keys) = serde_json::from_str::<BTreeMap<String, serde_json::Value>>(text) else {
            return;
        };
        let sensor = keys
            .get("sensor")
            .and_then(|v| v.as_str())
            .unwrap_or("")
            .to_string();
        let mut own: Option<serde_json::Map<String, serde_json::Value>> = None;
        for (k, v) in &keys {
            if v.is_null() || self.known.contains(&(sensor.clone(), k.clone())) {
                continue;
            }
            let own = own.get_or_insert_with(|| match serde_json::to_value(s) {
                Ok(serde_json::Value::Object(m)) => m,
                _ => serde_json::Map::new(),
            });
            if own.contains_key(k) {
                self.known.insert((sensor.clone(), k.clone()));
            } else if self.reported.insert(k.clone()) {
                eprintln!(
                    "warning: {}: unknown field `{k}` in a `{sensor}` sample, ignored (reported once)",
                    where_()
                );
            }
        }
    }
}

/// Read a whole sample log. `strict`: the first bad line is an error; otherwise bad lines are
/// reported (the first five) and skipped.
pub fn read_file(path: &Path, strict: bool) -> Result<Vec<Sample>> {
    if path.is_dir() {
        bail!("reading {}: is a directory, not a file", path.display());
    }
    let f = std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let mut r = std::io::BufReader::new(f);
    let mut lines = SampleLines::default();
    let (mut out, mut buf, mut n, mut bad) = (Vec::new(), Vec::new(), 0u64, 0u64);
    loop {
        buf.clear();
        if r.read_until(b'\n', &mut buf)
            .with_context(|| format!("reading {}", path.display()))?
            == 0
        {
            break;
        }
        n += 1;
        match lines.parse(&buf, || format!("{}:{n}", path.display())) {
            Line::Skip => {}
            Line::Sample(s) => out.push(*s),
            Line::Bad(e) if strict => bail!("{}:{n}: {e}", path.display()),
            Line::Bad(e) => {
                bad += 1;
                if bad <= 5 {
                    eprintln!("{}:{n}: skipped: {e}", path.display());
                }
            }
        }
    }
    Ok(out)
}
