//! Configuration tests.

use super::*;

#[test]
fn default_file_is_the_default_config() {
    let parsed = Config::from_toml_str(DEFAULT_CONFIG_TOML).unwrap();
    assert_eq!(parsed, Config::default());
}

#[test]
fn default_validates() {
    Config::default().validate().unwrap();
}

#[test]
fn paper_raw_r_normal_is_rejected_naming_the_key() {
    let text = "[speed]\nr_normal = [[0.0031, 0.0029], [0.0029, 0.0027]]\n";
    let err = Config::from_toml_str(text).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("speed.r_normal"), "{msg}");
    assert!(msg.contains("not positive definite"), "{msg}");
}

#[test]
fn paper_raw_r_low_is_rejected_too() {
    // The printed R_l has det = 0.0441·0.0027 − 0.011² = −2.1e-6 < 0 as well.
    let text = "[speed]\nr_low = [[0.0441, 0.011], [0.011, 0.0027]]\n";
    let msg = Config::from_toml_str(text).unwrap_err().to_string();
    assert!(msg.contains("speed.r_low"), "{msg}");
}

#[test]
fn paper_r_high_is_valid() {
    check_spd("speed.r_high", &[[0.070, 0.013], [0.013, 0.0027]]).unwrap();
}

#[test]
fn asymmetric_rejected() {
    let text = "[speed]\nr_high = [[0.07, 0.013], [0.012, 0.0027]]\n";
    let msg = Config::from_toml_str(text).unwrap_err().to_string();
    assert!(
        msg.contains("speed.r_high") && msg.contains("symmetric"),
        "{msg}"
    );
}

#[test]
fn unknown_key_rejected() {
    let msg = Config::from_toml_str("[speed]\nmax_acel = 1.0\n")
        .unwrap_err()
        .to_string();
    assert!(msg.contains("max_acel"), "{msg}");
}

#[test]
fn bad_numbers_name_the_key() {
    for (text, key) in [
        ("[engine]\noutput_rate_hz = 0.0\n", "engine.output_rate_hz"),
        ("[gnss]\nsigma_uere_m = -1.0\n", "gnss.sigma_uere_m"),
        (
            "[speed]\nlow_speed_max_mps = 5.0\nnormal_speed_max_mps = 4.0\n",
            "speed.normal_speed_max_mps",
        ),
        (
            "[position]\nstart_at_datum = true\n",
            "position.start_at_datum",
        ),
        (
            "[position]\nreacquire_fixes = 0\n",
            "position.reacquire_fixes",
        ),
        ("[adaptive]\nmax_scale = 0.5\n", "adaptive.max_scale"),
        (
            "[adaptive]\nmax_accel_scale = 0.0\n",
            "adaptive.max_accel_scale",
        ),
        ("[adaptive]\naccel = 1\n", "accel"),
        (
            "[adaptive]\ntime_constant_s = nan\n",
            "adaptive.time_constant_s",
        ),
    ] {
        let msg = Config::from_toml_str(text).unwrap_err().to_string();
        assert!(msg.contains(key), "{text}: {msg}");
    }
}

#[test]
fn mode_parses() {
    let c = Config::from_toml_str("mode = \"paper\"\n").unwrap();
    assert_eq!(c.mode, Mode::Paper);
}
