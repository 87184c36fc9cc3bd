//! What `eval` and `demo` share: the estimator configuration and the output files of an
//! evaluation (report, plots, solutions), written through `landfix_io::outfile`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use landfix_core::Solution;
use landfix_core::config::Config;
use landfix_eval::plot_data::PlotData;
use landfix_eval::{OutageWindow, Reference, Report, RunSeries};

/// Load an estimator configuration, or the defaults.
pub fn load_config(path: Option<&Path>) -> Result<Config> {
    match path {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            super::config::warn_ignored(p, &text);
            Config::from_toml_str(&text).with_context(|| format!("in {}", p.display()))
        }
        None => Ok(Config::default()),
    }
}

/// Write report.json, report.md, the plots (when given) and every kept run's solutions as CSV
/// (when `solutions_csv`); returns the files written.
pub fn write_outputs(
    report: &Report,
    plots: Option<(&PlotData, &Reference, &[OutageWindow])>,
    runs: &[RunSeries],
    dir: &Path,
    solutions_csv: bool,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut files = Vec::new();
    let p = dir.join("report.json");
    landfix_io::outfile::write(&p, report.to_json())?;
    files.push(p);
    let p = dir.join("report.md");
    landfix_io::outfile::write(&p, report.to_markdown())?;
    files.push(p);
    if let Some((data, reference, outages)) = plots {
        files.extend(landfix_eval::plots::write_plot_data(
            data, reference, outages, dir,
        )?);
    }
    if solutions_csv {
        for r in runs {
            let p = dir.join(format!("solutions_{}.csv", r.name));
            let mut s = String::from(Solution::CSV_HEADER);
            s.push('\n');
            for sol in &r.solutions {
                sol.write_csv_row(&mut s);
                s.push('\n');
            }
            landfix_io::outfile::write(&p, s)?;
            files.push(p);
        }
    }
    Ok(files)
}
