//! GPS outages: windows of time without GNSS, either natural (found in the samples) or injected.
//!
//! Outage injection turns any dataset into a dead-reckoning test: remove every GNSS sample whose
//! measurement epoch falls inside a window and evaluate how far the solution drifts. Windows are
//! given on the command line relative to the first sample (`--outages 120:30,300:60`) or generated
//! periodically (`--outage-len 30 --outage-every 60`); internally they are absolute epochs on the
//! samples' time axis.

use landfix_core::{Sample, SensorData};

use crate::EvalError;

/// One window without GNSS, absolute epochs on the samples' `t_meas_s` axis.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OutageWindow {
    /// Start, s.
    pub start_s: f64,
    /// Duration, s.
    pub duration_s: f64,
    /// What caused it: `"injected"`, `"garage"`, `"dropout"`, `"gap"`, ...
    pub label: String,
}

impl OutageWindow {
    /// A window with a label.
    pub fn new(start_s: f64, duration_s: f64, label: impl Into<String>) -> Self {
        Self {
            start_s,
            duration_s,
            label: label.into(),
        }
    }

    /// End epoch, s.
    pub fn end_s(&self) -> f64 {
        self.start_s + self.duration_s
    }

    /// True when `t_s` lies in `[start, end)`.
    pub fn contains(&self, t_s: f64) -> bool {
        t_s >= self.start_s && t_s < self.end_s()
    }
}

/// Parse `START:DUR,START:DUR,...` (seconds from `t0_s`, the first sample's epoch).
pub fn parse_outage_spec(spec: &str, t0_s: f64) -> Result<Vec<OutageWindow>, EvalError> {
    let mut out = Vec::new();
    for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let (a, b) = item
            .split_once(':')
            .ok_or_else(|| EvalError::Outage(format!("`{item}` is not START:DURATION")))?;
        let start: f64 = a
            .trim()
            .parse()
            .map_err(|_| EvalError::Outage(format!("bad start `{a}` in `{item}`")))?;
        let dur: f64 = b
            .trim()
            .parse()
            .map_err(|_| EvalError::Outage(format!("bad duration `{b}` in `{item}`")))?;
        if !(start.is_finite() && start >= 0.0 && dur.is_finite() && dur > 0.0) {
            return Err(EvalError::Outage(format!(
                "`{item}`: start must be ≥ 0 and duration > 0 (seconds)"
            )));
        }
        if out.len() == MAX_WINDOWS {
            return Err(EvalError::Outage(format!(
                "more than {MAX_WINDOWS} outage windows in --outages"
            )));
        }
        out.push(OutageWindow::new(t0_s + start, dur, "injected"));
    }
    sort_and_check(&mut out)?;
    Ok(out)
}

/// Most windows a schedule may hold ([`generate_outages`], [`parse_outage_spec`]): 10,000 is a
/// 30 s outage every minute for a week of driving. Every GNSS sample is tested against every
/// window and each window is scored and reported, so a schedule of one window every 0.5 ms
/// (millions) would cost minutes and gigabytes; it is refused instead.
pub const MAX_WINDOWS: usize = 10_000;

/// Periodic windows of `len_s` every `every_s` seconds over `[t0_s, t1_s]`; the first window starts
/// one period after `t0_s` (so the filter has converged), and none runs past `t1_s`.
pub fn generate_outages(
    t0_s: f64,
    t1_s: f64,
    len_s: f64,
    every_s: f64,
) -> Result<Vec<OutageWindow>, EvalError> {
    if !(len_s.is_finite() && every_s.is_finite() && len_s > 0.0 && every_s > len_s) {
        return Err(EvalError::Outage(format!(
            "--outage-len ({len_s}) must be > 0 and smaller than --outage-every ({every_s})"
        )));
    }
    // A hostile time span (1e308 s) would ask for windows without end.
    let n_windows = (t1_s - t0_s) / every_s;
    if !(n_windows.is_finite() && n_windows <= MAX_WINDOWS as f64) {
        return Err(EvalError::Outage(format!(
            "--outage-every {every_s} s over {:.3e} s of samples would give more than \
             {MAX_WINDOWS} windows: choose a longer period",
            t1_s - t0_s
        )));
    }
    let mut out = Vec::new();
    let mut k = 1.0;
    loop {
        let start = t0_s + k * every_s;
        if start + len_s > t1_s {
            break;
        }
        out.push(OutageWindow::new(start, len_s, "injected"));
        k += 1.0;
    }
    Ok(out)
}

fn sort_and_check(w: &mut [OutageWindow]) -> Result<(), EvalError> {
    w.sort_by(|a, b| a.start_s.total_cmp(&b.start_s));
    for p in w.windows(2) {
        if p[1].start_s < p[0].end_s() {
            return Err(EvalError::Outage(format!(
                "outage windows overlap ({}+{} and {}+{})",
                p[0].start_s, p[0].duration_s, p[1].start_s, p[1].duration_s
            )));
        }
    }
    Ok(())
}

/// The samples without the GNSS fixes (and DOP records) whose `t_meas_s` falls in a window.
/// Every other sample is kept, in order.
pub fn inject_outages(samples: &[Sample], windows: &[OutageWindow]) -> Vec<Sample> {
    samples
        .iter()
        .filter(|s| !removed_by_outage(s, windows))
        .copied()
        .collect()
}

/// True when [`inject_outages`] removes this sample (a GNSS fix or DOP record inside a window).
pub fn removed_by_outage(s: &Sample, windows: &[OutageWindow]) -> bool {
    matches!(s.data, SensorData::Gnss(_) | SensorData::Dop(_))
        && windows.iter().any(|w| w.contains(s.t_meas_s))
}

/// Natural outages: every gap of at least `min_gap_s` between consecutive *usable* GNSS fixes
/// (by `t_meas_s`), labelled `"gap"`. The window runs from the last fix before the gap to the
/// first fix after it.
pub fn detect_gnss_gaps(samples: &[Sample], min_gap_s: f64) -> Vec<OutageWindow> {
    let t: Vec<f64> = samples
        .iter()
        .filter_map(|s| match s.data {
            SensorData::Gnss(g) if g.quality.is_usable() => Some(s.t_meas_s),
            _ => None,
        })
        .collect();
    gaps_between_fixes(t, min_gap_s)
}

/// [`detect_gnss_gaps`] from the fixes' epochs alone (any order): what a streaming reader keeps,
/// 8 bytes a fix.
pub fn gaps_between_fixes(mut t: Vec<f64>, min_gap_s: f64) -> Vec<OutageWindow> {
    t.sort_by(f64::total_cmp);
    t.windows(2)
        .filter(|p| p[1] - p[0] >= min_gap_s)
        .map(|p| OutageWindow::new(p[0], p[1] - p[0], "gap"))
        .collect()
}

/// Merge two window lists (e.g. natural gaps and injected windows): overlapping windows are joined
/// and keep the label of the longer one.
pub fn merge_outages(mut a: Vec<OutageWindow>, b: Vec<OutageWindow>) -> Vec<OutageWindow> {
    a.extend(b);
    a.sort_by(|x, y| x.start_s.total_cmp(&y.start_s));
    let mut out: Vec<OutageWindow> = Vec::with_capacity(a.len());
    for w in a {
        if let Some(last) = out.last_mut()
            && w.start_s <= last.end_s()
        {
            let end = last.end_s().max(w.end_s());
            if w.duration_s > last.duration_s {
                last.label = w.label.clone();
            }
            last.duration_s = end - last.start_s;
            continue;
        }
        out.push(w);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use landfix_core::{FogAngle, GnssFix};

    #[test]
    fn parse_spec() {
        let w = parse_outage_spec("300:60, 120:30", 1000.0).unwrap();
        assert_eq!(w.len(), 2);
        assert_eq!(w[0].start_s, 1120.0);
        assert_eq!(w[0].duration_s, 30.0);
        assert_eq!(w[1].end_s(), 1360.0);
        assert!(parse_outage_spec("12", 0.0).is_err());
        assert!(parse_outage_spec("1:x", 0.0).is_err());
        assert!(parse_outage_spec("1:-2", 0.0).is_err());
        assert!(parse_outage_spec("10:20,15:5", 0.0).is_err());
    }

    #[test]
    fn generated() {
        let w = generate_outages(0.0, 200.0, 30.0, 60.0).unwrap();
        let starts: Vec<f64> = w.iter().map(|w| w.start_s).collect();
        assert_eq!(starts, vec![60.0, 120.0]);
        assert!(generate_outages(0.0, 200.0, 60.0, 30.0).is_err());
        // One window every 0.5 ms over an hour: 7.2 million, refused at once.
        let e = generate_outages(0.0, 3600.0, 0.0001, 0.0005).unwrap_err();
        assert!(e.to_string().contains("more than 10000 windows"), "{e}");
        // The largest schedule allowed is generated.
        let w = generate_outages(0.0, 10_000.0, 0.5, 1.0).unwrap();
        assert_eq!(w.len(), 9_999);
        let spec: Vec<String> = (0..=MAX_WINDOWS).map(|k| format!("{k}:0.5")).collect();
        assert!(parse_outage_spec(&spec.join(","), 0.0).is_err());
        assert!(parse_outage_spec(&spec[..MAX_WINDOWS].join(","), 0.0).is_ok());
    }

    #[test]
    fn injection_removes_only_gnss_inside() {
        let fix = |t| Sample::at(t, SensorData::Gnss(GnssFix::position(1.0, 2.0, 3.0)));
        let fog = |t| Sample::at(t, SensorData::Fog(FogAngle { angle_rad: 0.0 }));
        let s = vec![fix(0.0), fog(0.5), fix(1.0), fog(1.5), fix(2.0), fix(3.0)];
        let w = vec![OutageWindow::new(1.0, 1.5, "injected")];
        let out = inject_outages(&s, &w);
        let times: Vec<f64> = out.iter().map(|s| s.t_meas_s).collect();
        assert_eq!(times, vec![0.0, 0.5, 1.5, 3.0]);
        let gaps = detect_gnss_gaps(&out, 1.0);
        assert_eq!(gaps, vec![OutageWindow::new(0.0, 3.0, "gap")]);
        let m = merge_outages(gaps, w);
        assert_eq!(m.len(), 1);
        assert_eq!(m[0].label, "gap");
    }
}
