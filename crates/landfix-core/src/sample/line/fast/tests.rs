use super::super::SampleLine;
use super::super::SampleLineParser;
use super::*;
use proptest::prelude::*;

/// The paths behind the byte scanner on a fresh parser: the sample (or error) as text, and the
/// unknown fields reported.
fn behind(bytes: &[u8]) -> (String, Vec<String>) {
    let mut seen = Vec::new();
    let answer = match SampleLineParser::default()
        .parse_text(bytes, |k: &str, s: &str| seen.push(format!("{s}.{k}")))
    {
        SampleLine::Sample(s) => format!("{s:?}"),
        SampleLine::Bad(e) => format!("bad: {e}"),
        SampleLine::Skip => "skip".to_string(),
    };
    (answer, seen)
}

/// When the byte scanner answers, the paths behind it answer the same sample and report nothing.
fn agrees(bytes: &[u8]) -> Result<bool, TestCaseError> {
    let Some(s) = line(bytes) else {
        return Ok(false);
    };
    let text = String::from_utf8_lossy(bytes);
    prop_assert_eq!(behind(bytes), (format!("{s:?}"), Vec::new()), "{}", text);
    // The bits too (Debug prints the shortest text: equal text is equal bits, but be plain).
    let trimmed = std::str::from_utf8(bytes).map(str::trim).unwrap_or("");
    let Ok(exact) = serde_json::from_str::<Sample>(trimmed) else {
        return Err(TestCaseError::fail(format!("serde refused {text}")));
    };
    prop_assert_eq!(s.t_meas_s.to_bits(), exact.t_meas_s.to_bits());
    prop_assert_eq!(s.t_arrival_s.to_bits(), exact.t_arrival_s.to_bits());
    Ok(true)
}

#[test]
fn the_lines_landfix_writes_are_read_here_as_behind() {
    let lines = [
        r#"{"t_meas_s":0.004,"t_arrival_s":0.0045000000000000005,"sensor":"fog","angle_rad":2.3721836932582603}"#,
        r#"{"t_meas_s":0.02,"t_arrival_s":0.023,"sensor":"imu","accel_fwd_mps2":-0.026073043790692887,"accel_left_mps2":-0.0940523800665534,"accel_up_mps2":9.882706258485625,"gyro_fwd_radps":0.0000807767795408021,"gyro_left_radps":0.0012306152543222675,"gyro_up_radps":-0.0003419709162132572,"pitch_rad":0.0008162947517913562,"roll_rad":-0.0011882321201690603}"#,
        r#"{"t_meas_s":1.8,"t_arrival_s":1.8509267905380618,"sensor":"gnss","lat_deg":39.99900002116691,"lon_deg":116.32599909725039,"height_m":48.368575032845115,"quality":"single","num_sats":14,"pdop":1.7757861817267164,"sigma_e_m":0.5956167923768599,"sigma_n_m":0.5956167923768599,"sigma_u_m":0.9529868678029759,"speed_mps":0.008969231690037814,"course_deg":255.25515593516064,"sigma_speed_mps":0.05327358545180149,"vel_up_mps":0.04812440567176747}"#,
        r#"{"t_meas_s":0.0,"t_arrival_s":0.018086296208342248,"sensor":"odometer","speed_mps":0.0}"#,
        "\x0c {\"t_meas_s\" : -0 ,\"t_arrival_s\":1E+2,\"sensor\":\"dop\",\"pdop\":2}\r\n",
        r#"{"t_meas_s":1,"t_arrival_s":1,"sensor":"heading","yaw_rad":5e-1,"sigma_rad":0.1}"#,
        r#"{"sensor":"gnss","lat_deg":1,"lon_deg":2,"height_m":3,"num_sats":0,"quality":"rtk_fixed","t_meas_s":1e30,"t_arrival_s":123456789012345678901234567890}"#,
        r#"{"t_meas_s":1,"t_arrival_s":1,"sensor":"imu","accel_fwd_mps2":0.2}"#,
    ];
    for l in lines {
        assert!(agrees(l.as_bytes()).unwrap(), "not read here: {l}");
    }
}

#[test]
fn what_the_paths_behind_must_decide_is_left_to_them() {
    let lines = [
        // Unknown or foreign fields, null, duplicates: reported or decided behind.
        r#"{"t_meas_s":1,"t_arrival_s":1,"sensor":"fog","angle_rad":1,"x":1}"#,
        r#"{"t_meas_s":1,"t_arrival_s":1,"sensor":"fog","angle_rad":1,"pdop":1}"#,
        r#"{"t_meas_s":1,"t_arrival_s":1,"sensor":"imu","accel_fwd_mps2":1,"pitch_rad":null}"#,
        r#"{"t_meas_s":1,"t_meas_s":1,"t_arrival_s":1,"sensor":"fog","angle_rad":1}"#,
        r#"{"t_meas_s":1,"t_arrival_s":1,"sensor":"fog","sensor":"fog","angle_rad":1}"#,
        r#"{"t_meas_s":1,"t_arrival_s":1,"sensor":"fog"}"#,
        r#"{"t_arrival_s":1,"sensor":"fog","angle_rad":1}"#,
        // Not plain JSON, or not ASCII (str::trim removes more than ASCII whitespace).
        "{\"t_meas_s\":1,\"t_arrival_s\":1,\"sensor\":\"fog\",\"angle_rad\":1}\u{a0}",
        "{\"t_meas_s\":1,\"t_arrival_s\":1,\"sensor\":\"fog\",\"angle_rad\":1,\"é\":1}",
        r#"{"t_meas_s":01,"t_arrival_s":1,"sensor":"fog","angle_rad":1}"#,
        r#"{"t_meas_s":1.,"t_arrival_s":1,"sensor":"fog","angle_rad":1}"#,
        r#"{"t_meas_s":1e400,"t_arrival_s":1,"sensor":"fog","angle_rad":1}"#,
        r#"{"t_meas_s":1,"t_arrival_s":1,"sensor":"f\u006fg","angle_rad":1}"#,
        r#"{"t_meas_s":1,"t_arrival_s":1,"sensor":"gnss","lat_deg":1,"lon_deg":2,"height_m":3,"num_sats":256}"#,
        r#"{"t_meas_s":1,"t_arrival_s":1,"sensor":"gnss","lat_deg":1,"lon_deg":2,"height_m":3,"num_sats":1.0}"#,
        r#"{"t_meas_s":1,"t_arrival_s":1,"sensor":"fog","angle_rad":1,}"#,
        "{\"t_meas_s\":1,\"t_arrival_s\":1,\"sensor\":\"fog\",\"angle_rad\":1}\x0b{}",
        "# {\"t_meas_s\":1}",
        "{\"t_meas_s\":1,\"t_arrival_s\":1,\"sensor\":\"fog\0\",\"angle_rad\":1}",
        "{\"t_meas_s\":1,\"t_arrival_s\":1,\"sensor\":\"fog\",\"angle_rad\0\":1,\"x\":0}",
        "{\"t_meas_s\":1,\"t_arrival_s\":1,\"sensor\":\"f\\og\",\"angle_rad\":1}",
        "{\"t_meas_s\":1,\"t_arrival_s\":1,\"sensor\":\"fog\\\",\"angle_rad\":1}",
        "{\"t_meas_s\":1,\"t_arrival_s\":1,\"sensor\":\"fog\",\"angle_rad\":1,\"é\":1}",
        "{\"t_meas_s\":1,\"t_arrival_s\":1,\"sensor\":\"fog\",\"angle_rad\":1,\"a\tb\":1}",
        r#"{"t_meas_s":1,"t_arrival_s":1,"sensor":"fog","angle_rad":1,"sigma_speed_mpsx":1}"#,
        r#"{"t_meas_s":1,"t_arrival_s":1,"sensor":"fog","angle_radangle_rad":1}"#,
        "  \n",
    ];
    for l in lines {
        assert!(line(l.as_bytes()).is_none(), "read here: {l:?}");
    }
}

/// The decimal `m·10^e10` in a form JSON allows (`form` picks the layout).
fn decimal(neg: bool, m: u64, e10: i32, form: u8) -> String {
    let sign = if neg { "-" } else { "" };
    let digits = m.to_string();
    match form % 3 {
        0 => format!("{sign}{digits}e{e10}"),
        1 => {
            // With a decimal point: `digits` split at e10 (zeros added where needed).
            let point = digits.len() as i32 + e10;
            if m == 0 {
                format!("{sign}0")
            } else if e10 >= 0 {
                format!("{sign}{digits}{}", "0".repeat(e10 as usize))
            } else if point > 0 {
                let (a, b) = digits.split_at(point as usize);
                format!("{sign}{a}.{b}")
            } else {
                format!("{sign}0.{}{digits}", "0".repeat((-point) as usize))
            }
        }
        _ => format!("{sign}{digits}.000E{e10:+}"),
    }
}

fn read(text: &str) -> Option<f64> {
    let mut c = Cursor {
        b: text.as_bytes(),
        i: 0,
    };
    let v = c.number()?;
    (c.i == text.len()).then_some(v)
}

/// Every decimal exponent the integer paths take, with mantissas of every length (and the
/// 53/54-bit boundaries, where Clinger's path ends and ties live): bit for bit `str::parse`.
#[test]
fn every_exponent_of_the_exact_paths_reads_as_str_parse() {
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    let mut n = 0u32;
    for e10 in -30..=30 {
        for i in 0..4000u32 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let m = match i % 4 {
                0 => x >> (x % 64),
                1 => (1u64 << 53) + (x % 5) - 2,
                2 => ((x >> 10) | 1) << 1 | 1, // odd, 54-55 bits: halfway cases when exact
                _ => x % 10_000_000_000_000_000_000,
            };
            let text = decimal(i % 5 == 0, m, e10, (i / 4) as u8);
            let want = text.parse::<f64>().unwrap();
            assert_eq!(
                read(&text).map(f64::to_bits),
                Some(want.to_bits()),
                "{text}"
            );
            n += 1;
        }
    }
    assert_eq!(n, 61 * 4000);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(20_000))]
    /// Any finite f64 in std's and serde's layouts, any integer: read as `str::parse` reads it,
    /// and refused where it overflows.
    #[test]
    fn numbers_read_as_str_parse(bits in any::<u64>(), form in 0u8..6, int in any::<i64>()) {
        let v = f64::from_bits(bits);
        let text = match form {
            0 => format!("{v}"),
            1 => format!("{v:e}"),
            2 => format!("{v:E}").replace('E', "E+"),
            3 => format!("{int}"),
            4 => format!("{}0", int.unsigned_abs()),
            _ => format!("{v:.3}"),
        };
        // serde_json (float_roundtrip) reads JSON numbers as str::parse does and refuses the
        // rest (`00`, overflow): both are the oracle.
        let want = serde_json::from_str::<f64>(&text).ok();
        if let Some(w) = want {
            prop_assert_eq!(Some(w.to_bits()), text.parse::<f64>().ok().map(f64::to_bits));
        }
        prop_assert_eq!(read(&text).map(f64::to_bits), want.map(f64::to_bits), "{}", text);
    }

    /// Short decimals (the sensors' resolutions) at every exponent the integer paths take.
    #[test]
    fn short_decimals_read_as_str_parse(m in 0u64..100_000_000, e10 in -27i32..=27, neg: bool, form in 0u8..3) {
        let text = decimal(neg, m, e10, form);
        prop_assert_eq!(read(&text).map(f64::to_bits), text.parse::<f64>().ok().map(f64::to_bits), "{}", text);
    }

    /// Lines of every sensor with their fields in any order, some foreign, repeated or null,
    /// numbers of any kind: what the byte scanner reads, the paths behind read the same.
    #[test]
    fn the_byte_scanner_agrees_with_the_paths_behind(
        sensor in prop::sample::select(vec!["gnss", "dop", "fog", "imu", "odometer", "heading", "bogus"]),
        fields in prop::collection::vec((0usize..28, 0usize..8, any::<u64>()), 0..14),
        ws in prop::sample::select(vec!["", " ", "\t", "\r\n", "\x0c"]),
    ) {
        let names: Vec<&str> = super::super::NUM_FIELDS
            .iter()
            .copied()
            .chain(["t_meas_s", "t_arrival_s", "quality", "num_sats", "x"])
            .collect();
        let mut parts = vec![format!("\"sensor\":\"{sensor}\"")];
        for &(k, kind, bits) in &fields {
            let v = f64::from_bits(bits);
            let value = match kind {
                0 if v.is_finite() => format!("{v}"),
                1 => format!("{}", (bits % 100_000) as f64 / 1000.0),
                2 => format!("{}", bits % 300),
                3 => "null".to_string(),
                4 => "\"single\"".to_string(),
                5 => format!("{:e}", (bits % 1000) as f64),
                _ => format!("{}", (bits >> 12) as f64 * 1e-9),
            };
            parts.push(format!("\"{}\"{ws}:{ws}{value}", names[k]));
        }
        // The common fields most of the time, so that many lines are samples.
        if fields.len() % 4 != 3 {
            parts.insert(0, "\"t_meas_s\":1.25".to_string());
            parts.push("\"t_arrival_s\":1.5".to_string());
        }
        let text = format!("{ws}{{{}}}{ws}", parts.join(&format!(",{ws}")));
        agrees(text.as_bytes())?;
    }
}
