//! The parameter table's `modes` column is true: a key declared extended-only does not change a
//! paper-mode run by one bit when it moves inside its range (and a paper-only key an
//! extended-mode run), on drives with turns, a stop, a GNSS outage, with and without a FOG.
//! This is what `Config::ignored_keys` warns about.

mod common;

use common::*;
use landfix_core::config::params::{Modes, Param, Range, Value};
use landfix_core::config::{CORE_PARAMS, Config};
use landfix_core::engine::run;

/// A value inside `p`'s range other than its default.
fn moved(p: &Param) -> toml::Value {
    match (p.default, p.range) {
        (Value::Bool(b), _) => (!b).into(),
        (Value::Int(d), Range::Int { max, .. }) => (if d < max { d + 1 } else { d - 1 }).into(),
        (Value::Real(d), Range::Real { min, max, .. }) => {
            let x = [d * 2.0, d / 2.0, 0.5 * (min + max), max]
                .into_iter()
                .find(|&x| x != d && p.check_real(x).is_ok())
                .expect("a value in range");
            x.into()
        }
        other => panic!("{}: {other:?}", p.key),
    }
}

fn with_key(base: &Config, key: &str, v: toml::Value) -> Config {
    let mut t = toml::Table::try_from(base).unwrap();
    let (path, leaf) = key.rsplit_once('.').unwrap();
    let mut at = &mut t;
    for part in path.split('.') {
        at = at.get_mut(part).unwrap().as_table_mut().unwrap();
    }
    at.insert(leaf.into(), v);
    let c: Config = t.try_into().unwrap();
    c.validate().unwrap();
    c
}

fn drives() -> Vec<Vec<landfix_core::Sample>> {
    let tr = truth(
        &[
            seg(5.0, 10.0, 0.0),
            seg(15.0, 10.0, 0.05),
            seg(4.0, 0.0, 0.0),
            seg(4.0, 0.0, 0.0),
            seg(12.0, 8.0, -0.04),
        ],
        0.7,
    );
    let outage = |t: f64| (22.0..30.0).contains(&t);
    let mut no_fog = Noise::realistic();
    no_fog.with_fog = false;
    vec![
        samples(&tr, &Noise::realistic(), 3, outage),
        samples(&tr, &no_fog, 4, outage),
    ]
}

fn check(mode: &str, unread: Modes) {
    let base: Config = toml::from_str(&format!("mode = \"{mode}\"\n")).unwrap();
    let drives = drives();
    let reference: Vec<String> = drives
        .iter()
        .map(|d| format!("{:?}", run(&base, d.clone()).unwrap()))
        .collect();
    let mut n = 0;
    for p in CORE_PARAMS.iter().filter(|p| p.modes == unread) {
        let c = with_key(&base, p.key, moved(p));
        for (d, r) in drives.iter().zip(&reference) {
            let out = format!("{:?}", run(&c, d.clone()).unwrap());
            assert!(
                &out == r,
                "{}: declared {:?} but changes a {mode} run",
                p.key,
                unread
            );
        }
        n += 1;
    }
    assert!(n > 0);
    // The drives are sensitive: many keys read in both modes do change the run.
    let mut changed = Vec::new();
    for p in CORE_PARAMS.iter().filter(|p| p.modes == Modes::Both) {
        if matches!(
            p.default,
            Value::Unset(_) | Value::Str(_) | Value::Matrix(_)
        ) || p.key == "position.start_at_datum"
        {
            continue;
        }
        let c = with_key(&base, p.key, moved(p));
        let same = drives
            .iter()
            .zip(&reference)
            .all(|(d, r)| &format!("{:?}", run(&c, d.clone()).unwrap()) == r);
        if !same {
            changed.push(p.key);
        }
    }
    assert!(
        changed.len() >= 15,
        "{mode}: only {changed:?} change the run"
    );
}

#[test]
fn extended_only_keys_leave_a_paper_run_bit_identical() {
    check("paper", Modes::Extended);
}

#[test]
fn paper_only_keys_leave_an_extended_run_bit_identical() {
    check("extended", Modes::Paper);
}
