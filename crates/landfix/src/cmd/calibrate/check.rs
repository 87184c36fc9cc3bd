//! What `calibrate` trusts: implausible samples are reported and left out (the estimator rejects
//! them too), and a snippet is printed only when the configuration it belongs to accepts it.

use anyhow::{Result, bail};
use landfix_core::Sample;
use landfix_core::config::Config;

/// The samples of a log sorted by `t_meas_s`, without those the estimator would reject as
/// non-finite or implausible ([`Sample::is_plausible`]); a warning (stderr) counts them.
pub fn read_samples(p: &std::path::Path) -> Result<Vec<Sample>> {
    let mut out = landfix_io::pipeline::jsonl::JsonlSource::read_all(
        p,
        true,
        Box::new(|w| eprintln!("{w}")),
    )?;
    let n = out.len();
    out.retain(|s| s.is_finite() && s.is_plausible());
    if out.len() < n {
        eprintln!("{}", implausible_warning(p, n - out.len(), n));
    }
    out.sort_by(|a: &Sample, b: &Sample| a.t_meas_s.total_cmp(&b.t_meas_s));
    Ok(out)
}

/// The warning for `bad` of `n` samples left out.
fn implausible_warning(p: &std::path::Path, bad: usize, n: usize) -> String {
    format!(
        "warning: {}: {bad} of {n} samples are outside what a vehicle's sensors report \
         (README \"Sample input format\": plausibility limits) and are left out of the calibration{}",
        p.display(),
        if 2 * bad >= n {
            "; at least half the input is implausible: check the units and the recording"
        } else {
            ""
        }
    )
}

/// `snippet` if the core configuration accepts it (the validation of `landfix config check`:
/// ranges of every key, SPD covariances); else an error naming the refused key, and nothing is
/// printed: a spinning gyro's "drift" or a scale factor of 10⁶ is no calibration.
pub fn validated(snippet: String) -> Result<String> {
    if let Err(e) = Config::from_toml_str(&snippet) {
        bail!(
            "the calibration gave a value the configuration refuses ({e}); no snippet printed \
             (is the input a static recording / a real drive in SI units?)"
        );
    }
    Ok(snippet)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refused_snippets_are_not_printed() {
        // A spinning gyro's "drift" (10 °/s) and a scale factor of 10⁶.
        for bad in [
            "[fog]\nstatic_drift_degps = 10.0\n",
            "[odometer]\nscale_accelerating = 1000000.0\n",
        ] {
            let e = validated(bad.into()).unwrap_err().to_string();
            assert!(e.contains("no snippet printed"), "{e}");
        }
        let ok = "[fog]\nstatic_drift_degps = -0.0049\n";
        assert_eq!(validated(ok.into()).unwrap(), ok);
    }
}
