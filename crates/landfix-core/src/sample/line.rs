//! The one JSON Lines line parser ([`SampleLineParser`]).
//!
//! Two paths give one answer. The fast path reads a line's fields in one pass into fixed slots
//! (no map, no buffered values, no allocation unless a field is unknown) and assembles the
//! sample by its `sensor` tag; it gives up on anything it is not sure of (a missing or `null`
//! required field, a duplicate key, a tag that is not one of the names, a value of the wrong
//! type). Then the exact path decides: serde's derived `Sample` plus a map of the line's fields,
//! which owns every error message and every odd case. So a line the fast path accepts is one the
//! exact path accepts with the same sample and the same unknown fields (the tests compare them).

use std::borrow::Cow;

mod fast;
mod scan;

use super::{
    FixQuality, FogAngle, GnssDop, GnssFix, HeadingSample, ImuSample, OdometerSpeed, Sample,
    SensorData,
};

/// What one line of a JSON Lines sample log holds ([`SampleLineParser::parse`]).
#[derive(Debug)]
pub enum SampleLine {
    /// Blank or a `#` comment.
    Skip,
    /// A sample.
    Sample(Sample),
    /// Not a sample: why.
    Bad(String),
}

/// The one parser of JSON Lines sample logs (sans-IO: one line of bytes in, a [`SampleLine`]
/// out): blank lines and `#` comments skipped, bytes that are not UTF-8 a bad line (not a fatal
/// error), unknown fields reported once per field name. Callers own the reading and the
/// numbering of lines.
#[derive(Debug, Default)]
pub struct SampleLineParser {
    /// Per sensor, the field names known to be part of the format.
    known: std::collections::HashMap<String, std::collections::HashSet<String>>,
    /// Unknown field names already reported.
    reported: std::collections::HashSet<String>,
}

impl SampleLineParser {
    /// Parse one line (with or without its `\n`). `unknown(field, sensor)` is called the first
    /// time a field name the format does not know is met.
    pub fn parse(&mut self, bytes: &[u8], unknown: impl FnMut(&str, &str)) -> SampleLine {
        match fast::line(bytes) {
            Some(s) => SampleLine::Sample(s),
            None => self.parse_text(bytes, unknown),
        }
    }

    /// The paths behind [`fast::line`]: UTF-8, trim, skip, the scanner or serde, the exact path.
    fn parse_text(&mut self, bytes: &[u8], unknown: impl FnMut(&str, &str)) -> SampleLine {
        let text = match std::str::from_utf8(bytes) {
            Ok(t) => t.trim(),
            Err(e) => return SampleLine::Bad(format!("not valid UTF-8 ({e})")),
        };
        if text.is_empty() || text.starts_with('#') {
            return SampleLine::Skip;
        }
        match self.parse_fast(text, unknown) {
            Ok(s) => SampleLine::Sample(s),
            Err(unknown) => self.parse_exact(text, unknown),
        }
    }

    /// The fast path: the sample with its unknown fields reported, or `unknown` back when the
    /// exact path must decide (nothing reported then).
    fn parse_fast<F: FnMut(&str, &str)>(
        &mut self,
        text: &str,
        mut unknown: F,
    ) -> Result<Sample, F> {
        let line = match scan::line(text) {
            Some(l) => l,
            None => match serde_json::from_str::<FastLine>(text) {
                Ok(l) => l,
                Err(_) => return Err(unknown),
            },
        };
        let Some(s) = line.sample() else {
            return Err(unknown);
        };
        if line.has_unknown() {
            let mut names: Vec<&str> = line.unknown_names().collect();
            names.sort_unstable();
            names.dedup();
            let sensor = line.sensor.map_or("", Tag::name);
            for k in names {
                if !self.reported.contains(k) {
                    self.reported.insert(k.to_string());
                    unknown(k, sensor);
                }
            }
        }
        Ok(s)
    }

    /// The exact path: serde's derived [`Sample`], then the line's fields as a map.
    fn parse_exact(&mut self, text: &str, unknown: impl FnMut(&str, &str)) -> SampleLine {
        let s: Sample = match serde_json::from_str(text) {
            Ok(s) => s,
            Err(e) => return SampleLine::Bad(e.to_string()),
        };
        self.check_fields(text, &s, unknown);
        SampleLine::Sample(s)
    }

    fn check_fields(&mut self, text: &str, s: &Sample, mut unknown: impl FnMut(&str, &str)) {
        use std::collections::BTreeMap;
        // The line's fields, without building their values (as strict as parsing them).
        let Ok(keys) = serde_json::from_str::<BTreeMap<String, FieldShape>>(text) else {
            return;
        };
        let sensor = keys
            .get("sensor")
            .and_then(|v| v.text.as_deref())
            .unwrap_or("");
        let mut own: Option<serde_json::Map<String, serde_json::Value>> = None;
        for (k, v) in &keys {
            if v.null || self.known.get(sensor).is_some_and(|f| f.contains(k)) {
                continue;
            }
            let own = own.get_or_insert_with(|| match serde_json::to_value(s) {
                Ok(serde_json::Value::Object(m)) => m,
                _ => serde_json::Map::new(),
            });
            if own.contains_key(k) {
                self.known
                    .entry(sensor.to_string())
                    .or_default()
                    .insert(k.clone());
            } else if self.reported.insert(k.clone()) {
                unknown(k, sensor);
            }
        }
    }
}

/// What [`SampleLineParser`] needs of a field's value: whether it is `null`, and its text when
/// it is a string. Parsed as strictly as a `serde_json::Value` (every nested value is visited),
/// without building it.
#[derive(Debug, Default)]
struct FieldShape {
    null: bool,
    text: Option<String>,
}

impl<'de> serde::Deserialize<'de> for FieldShape {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(FieldShapeVisitor)
    }
}

struct FieldShapeVisitor;

impl<'de> serde::de::Visitor<'de> for FieldShapeVisitor {
    type Value = FieldShape;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("any JSON value")
    }
    fn visit_unit<E>(self) -> Result<FieldShape, E> {
        Ok(FieldShape {
            null: true,
            text: None,
        })
    }
    fn visit_none<E>(self) -> Result<FieldShape, E> {
        Ok(FieldShape {
            null: true,
            text: None,
        })
    }
    fn visit_bool<E>(self, _: bool) -> Result<FieldShape, E> {
        Ok(FieldShape::default())
    }
    fn visit_i64<E>(self, _: i64) -> Result<FieldShape, E> {
        Ok(FieldShape::default())
    }
    fn visit_u64<E>(self, _: u64) -> Result<FieldShape, E> {
        Ok(FieldShape::default())
    }
    fn visit_f64<E>(self, _: f64) -> Result<FieldShape, E> {
        Ok(FieldShape::default())
    }
    fn visit_str<E>(self, v: &str) -> Result<FieldShape, E> {
        Ok(FieldShape {
            null: false,
            text: Some(v.to_string()),
        })
    }
    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut a: A) -> Result<FieldShape, A::Error> {
        while a.next_element::<FieldShape>()?.is_some() {}
        Ok(FieldShape::default())
    }
    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut a: A) -> Result<FieldShape, A::Error> {
        while a.next_entry::<String, FieldShape>()?.is_some() {}
        Ok(FieldShape::default())
    }
}

/// The numeric fields of every sensor, one slot each in [`FastLine::num`].
const NUM_FIELDS: [&str; 23] = [
    "lat_deg",
    "lon_deg",
    "height_m",
    "pdop",
    "sigma_e_m",
    "sigma_n_m",
    "sigma_u_m",
    "speed_mps",
    "course_deg",
    "sigma_speed_mps",
    "vel_up_mps",
    "hdop",
    "angle_rad",
    "accel_fwd_mps2",
    "accel_left_mps2",
    "accel_up_mps2",
    "gyro_fwd_radps",
    "gyro_left_radps",
    "gyro_up_radps",
    "pitch_rad",
    "roll_rad",
    "yaw_rad",
    "sigma_rad",
];
const LAT: usize = 0;
const LON: usize = 1;
const HEIGHT: usize = 2;
const PDOP: usize = 3;
const SIG_E: usize = 4;
const SIG_N: usize = 5;
const SIG_U: usize = 6;
const SPEED: usize = 7;
const COURSE: usize = 8;
const SIG_SPEED: usize = 9;
const VEL_UP: usize = 10;
const HDOP: usize = 11;
const ANGLE: usize = 12;
const ACC_F: usize = 13;
const ACC_L: usize = 14;
const ACC_U: usize = 15;
const GYR_F: usize = 16;
const GYR_L: usize = 17;
const GYR_U: usize = 18;
const PITCH: usize = 19;
const ROLL: usize = 20;
const YAW: usize = 21;
const SIG_YAW: usize = 22;
/// Bits past the numeric slots: `quality` and `num_sats` (GNSS fix fields).
const QUALITY_BIT: u32 = 1 << 23;
const NUM_SATS_BIT: u32 = 1 << 24;

/// The `sensor` tag.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Tag {
    Gnss,
    Dop,
    Fog,
    Imu,
    Odometer,
    Heading,
}

impl Tag {
    fn of(s: &str) -> Option<Tag> {
        Some(match s {
            "gnss" => Tag::Gnss,
            "dop" => Tag::Dop,
            "fog" => Tag::Fog,
            "imu" => Tag::Imu,
            "odometer" => Tag::Odometer,
            "heading" => Tag::Heading,
            _ => return None,
        })
    }

    fn name(self) -> &'static str {
        match self {
            Tag::Gnss => "gnss",
            Tag::Dop => "dop",
            Tag::Fog => "fog",
            Tag::Imu => "imu",
            Tag::Odometer => "odometer",
            Tag::Heading => "heading",
        }
    }

    /// The fields (bits: numeric slots, quality, satellites) this sensor's sample has.
    fn fields(self) -> u32 {
        let bits = |slots: &[usize]| slots.iter().fold(0u32, |m, &i| m | 1 << i);
        match self {
            Tag::Gnss => {
                let slots = [LAT, LON, HEIGHT, PDOP, SIG_E, SIG_N, SIG_U, SPEED, COURSE];
                bits(&slots) | bits(&[SIG_SPEED, VEL_UP]) | QUALITY_BIT | NUM_SATS_BIT
            }
            Tag::Dop => bits(&[PDOP, HDOP]),
            Tag::Fog => bits(&[ANGLE]),
            Tag::Imu => bits(&[ACC_F, ACC_L, ACC_U, GYR_F, GYR_L, GYR_U, PITCH, ROLL]),
            Tag::Odometer => bits(&[SPEED]),
            Tag::Heading => bits(&[YAW, SIG_YAW]),
        }
    }
}

/// One line's fields: `None` absent, `Some(None)` `null`.
#[derive(Debug, Default)]
struct FastLine {
    t_meas_s: Option<f64>,
    t_arrival_s: Option<f64>,
    sensor: Option<Tag>,
    quality: Option<Option<FixQuality>>,
    num_sats: Option<Option<u8>>,
    num: [Option<Option<f64>>; 23],
    /// Bits of the fields present and not `null` (numeric slots, quality, satellites).
    set: u32,
    /// Field names outside [`NUM_FIELDS`] and the common ones whose value is not `null`.
    other: Vec<String>,
}

impl FastLine {
    /// The sample, or `None` when the exact path must decide.
    fn sample(&self) -> Option<Sample> {
        let n = &self.num;
        // A required number; `null` or absent: not sure.
        let req = |i: usize| n[i].flatten();
        // A number with a default; `null`: not sure.
        let def = |i: usize| match n[i] {
            None => Some(0.0),
            Some(v) => v,
        };
        let opt = |i: usize| n[i].flatten();
        let data = match self.sensor? {
            Tag::Gnss => SensorData::Gnss(GnssFix {
                lat_deg: req(LAT)?,
                lon_deg: req(LON)?,
                height_m: req(HEIGHT)?,
                quality: match self.quality {
                    None => FixQuality::default(),
                    Some(q) => q?,
                },
                num_sats: match self.num_sats {
                    None => 0,
                    Some(k) => k?,
                },
                pdop: opt(PDOP),
                sigma_e_m: opt(SIG_E),
                sigma_n_m: opt(SIG_N),
                sigma_u_m: opt(SIG_U),
                speed_mps: opt(SPEED),
                course_deg: opt(COURSE),
                sigma_speed_mps: opt(SIG_SPEED),
                vel_up_mps: opt(VEL_UP),
            }),
            Tag::Dop => SensorData::Dop(GnssDop {
                pdop: req(PDOP)?,
                hdop: opt(HDOP),
            }),
            Tag::Fog => SensorData::Fog(FogAngle {
                angle_rad: req(ANGLE)?,
            }),
            Tag::Imu => SensorData::Imu(ImuSample {
                accel_fwd_mps2: req(ACC_F)?,
                accel_left_mps2: def(ACC_L)?,
                accel_up_mps2: def(ACC_U)?,
                gyro_fwd_radps: def(GYR_F)?,
                gyro_left_radps: def(GYR_L)?,
                gyro_up_radps: def(GYR_U)?,
                pitch_rad: opt(PITCH),
                roll_rad: opt(ROLL),
            }),
            Tag::Odometer => SensorData::Odometer(OdometerSpeed {
                speed_mps: req(SPEED)?,
            }),
            Tag::Heading => SensorData::Heading(HeadingSample {
                yaw_rad: req(YAW)?,
                sigma_rad: opt(SIG_YAW),
            }),
        };
        Some(Sample {
            t_meas_s: self.t_meas_s?,
            t_arrival_s: self.t_arrival_s?,
            data,
        })
    }

    /// Whether [`FastLine::unknown_names`] has any.
    fn has_unknown(&self) -> bool {
        self.set & !self.sensor.map_or(0, Tag::fields) != 0 || !self.other.is_empty()
    }

    /// The fields, not `null`, that this line's sensor does not have (unsorted, maybe repeated).
    fn unknown_names(&self) -> impl Iterator<Item = &str> {
        let foreign = self.set & !self.sensor.map_or(0, Tag::fields);
        let numeric = NUM_FIELDS
            .iter()
            .enumerate()
            .filter(move |(i, _)| foreign & 1 << i != 0)
            .map(|(_, name)| *name);
        let fix = [(QUALITY_BIT, "quality"), (NUM_SATS_BIT, "num_sats")]
            .into_iter()
            .filter(move |(bit, _)| foreign & bit != 0)
            .map(|(_, name)| name);
        numeric
            .chain(fix)
            .chain(self.other.iter().map(String::as_str))
    }
}

/// A field name of a line.
enum Key {
    TMeas,
    TArrival,
    Sensor,
    Quality,
    NumSats,
    Num(usize),
    Other(String),
}

impl<'de> serde::Deserialize<'de> for Key {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Key;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a field name")
            }
            fn visit_str<E>(self, s: &str) -> Result<Key, E> {
                Ok(match s {
                    "t_meas_s" => Key::TMeas,
                    "t_arrival_s" => Key::TArrival,
                    "sensor" => Key::Sensor,
                    "quality" => Key::Quality,
                    "num_sats" => Key::NumSats,
                    _ => match NUM_FIELDS.iter().position(|n| *n == s) {
                        Some(i) => Key::Num(i),
                        None => Key::Other(s.to_string()),
                    },
                })
            }
        }
        d.deserialize_identifier(V)
    }
}

/// The `sensor` value: one of the tag names, else not sure.
struct TagValue(Tag);

impl<'de> serde::Deserialize<'de> for TagValue {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = Cow::<'de, str>::deserialize(d)?;
        Tag::of(&s)
            .map(TagValue)
            .ok_or_else(|| serde::de::Error::custom("not a sensor name"))
    }
}

impl<'de> serde::Deserialize<'de> for FastLine {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_map(FastLineVisitor)
    }
}

struct FastLineVisitor;

/// A second value for a field already read: the exact path decides.
fn duplicate<E: serde::de::Error>() -> E {
    E::custom("duplicate field")
}

/// Store `v` in an empty slot.
fn put<T, E: serde::de::Error>(slot: &mut Option<T>, v: T) -> Result<(), E> {
    match slot {
        Some(_) => Err(duplicate()),
        None => {
            *slot = Some(v);
            Ok(())
        }
    }
}

impl<'de> serde::de::Visitor<'de> for FastLineVisitor {
    type Value = FastLine;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a sample object")
    }

    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut a: A) -> Result<FastLine, A::Error> {
        let mut l = FastLine::default();
        while let Some(k) = a.next_key::<Key>()? {
            match k {
                Key::TMeas => put(&mut l.t_meas_s, a.next_value()?)?,
                Key::TArrival => put(&mut l.t_arrival_s, a.next_value()?)?,
                Key::Sensor => put(&mut l.sensor, a.next_value::<TagValue>()?.0)?,
                Key::Quality => {
                    let q: Option<FixQuality> = a.next_value()?;
                    l.set |= if q.is_some() { QUALITY_BIT } else { 0 };
                    put(&mut l.quality, q)?;
                }
                Key::NumSats => {
                    let k: Option<u8> = a.next_value()?;
                    l.set |= if k.is_some() { NUM_SATS_BIT } else { 0 };
                    put(&mut l.num_sats, k)?;
                }
                Key::Num(i) => {
                    let v: Option<f64> = a.next_value()?;
                    l.set |= if v.is_some() { 1 << i } else { 0 };
                    put(&mut l.num[i], v)?;
                }
                Key::Other(name) => {
                    if l.other.contains(&name) {
                        return Err(duplicate());
                    }
                    if !a.next_value::<FieldShape>()?.null {
                        l.other.push(name);
                    }
                }
            }
        }
        Ok(l)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A path's answer: the sample (or error) as text, and the unknown fields it reported.
    type Answer = (String, Vec<String>);

    /// Both paths on fresh parsers: the fast one's answer (if it gives one) and the exact one's,
    /// each with the unknown fields it reported.
    fn both(text: &str) -> (Option<Answer>, Answer) {
        let mut seen = Vec::new();
        let fast = SampleLineParser::default()
            .parse_fast(text, |k: &str, s: &str| seen.push(format!("{s}.{k}")))
            .ok()
            .map(|s| (format!("{s:?}"), seen));
        let mut seen = Vec::new();
        let exact = match SampleLineParser::default()
            .parse_exact(text, |k: &str, s: &str| seen.push(format!("{s}.{k}")))
        {
            SampleLine::Sample(s) => format!("{s:?}"),
            SampleLine::Bad(e) => format!("bad: {e}"),
            SampleLine::Skip => "skip".to_string(),
        };
        (fast, (exact, seen))
    }

    #[test]
    fn the_fast_path_reads_the_documented_lines_as_the_exact_path_does() {
        let lines = [
            r#"{"t_meas_s":12.30,"t_arrival_s":12.50,"sensor":"gnss","lat_deg":52.5,"lon_deg":13.37,"height_m":40.0,"quality":"single","pdop":1.8}"#,
            r#"{"t_meas_s":12.301,"t_arrival_s":12.301,"sensor":"fog","angle_rad":0.1234}"#,
            r#"{"t_meas_s":12.31,"t_arrival_s":12.31,"sensor":"imu","accel_fwd_mps2":0.2,"accel_left_mps2":0.0,"accel_up_mps2":9.81,"gyro_up_radps":0.01}"#,
            r#"{"t_meas_s":12.4,"t_arrival_s":12.41,"sensor":"odometer","speed_mps":8.3}"#,
            r#"{"sensor":"dop","pdop":2,"hdop":null,"t_meas_s":-0,"t_arrival_s":1e3}"#,
            r#"{"t_meas_s":1,"t_arrival_s":1,"sensor":"heading","yaw_rad":0.5,"sigma_rad":0.1,"z":[1,{"a":null}],"lat_deg":3}"#,
            r#"{"t_meas_s":1,"t_arrival_s":1,"sensor":"gnss","lat_deg":1,"lon_deg":2,"height_m":3,"num_sats":9,"quality":"rtk_fixed","angle_rad":null}"#,
        ];
        for l in lines {
            let (fast, exact) = both(l);
            assert_eq!(fast.as_ref(), Some(&exact), "{l}");
        }
    }

    /// A value of any shape a line might hold.
    fn value() -> impl Strategy<Value = &'static str> {
        prop::sample::select(vec![
            "1.25",
            "-0",
            "7",
            "300",
            "-1",
            "1e400",
            "null",
            "\"single\"",
            "\"rtk_float\"",
            "\"fog\"",
            "\"x\"",
            "\"\\ud800\"",
            "true",
            "[1,null]",
            "{\"a\":null}",
            "0.1",
        ])
    }

    fn name() -> impl Strategy<Value = &'static str> {
        let mut names: Vec<&'static str> = NUM_FIELDS.to_vec();
        names.extend(["t_meas_s", "t_arrival_s", "quality", "num_sats", "sensor"]);
        names.extend(["x", "y", "angle\\u005frad", "Sensor"]);
        prop::sample::select(names)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(4000))]
        /// Whatever a line holds, when the fast path answers it answers as the exact path does.
        #[test]
        fn the_fast_path_agrees_with_the_exact_path(
            sensor in prop::sample::select(vec![
                "\"gnss\"", "\"dop\"", "\"fog\"", "\"imu\"", "\"odometer\"", "\"heading\"",
                "\"bogus\"", "0", "null",
            ]),
            fields in prop::collection::vec((name(), value()), 0..12),
            times in prop::sample::select(vec![0u8, 1, 2, 3]),
        ) {
            let mut parts = Vec::new();
            if times & 1 != 0 { parts.push("\"t_meas_s\":1.5".to_string()); }
            parts.push(format!("\"sensor\":{sensor}"));
            if times & 2 != 0 { parts.push("\"t_arrival_s\":2".to_string()); }
            for (k, v) in &fields {
                parts.push(format!("\"{k}\":{v}"));
            }
            let text = format!("{{{}}}", parts.join(","));
            let (fast, exact) = both(&text);
            if let Some(fast) = fast {
                prop_assert_eq!(fast, exact, "{}", text);
            }
            if let Some(scanned) = scan::line(&text) {
                let serde = serde_json::from_str::<FastLine>(&text);
                prop_assert!(serde.is_ok(), "{}", text);
                prop_assert_eq!(format!("{:?}", Some(scanned)), format!("{:?}", serde.ok()), "{}", text);
            }
        }

        /// Numbers in every form JSON allows (and some it does not): the scanner reads what
        /// serde_json reads, bit for bit, and gives up where serde_json refuses.
        #[test]
        fn the_scanner_reads_numbers_as_serde_json(
            bits in any::<u64>(),
            form in 0u8..6,
            int in any::<i64>(),
        ) {
            let v = f64::from_bits(bits);
            let text = match form {
                0 => format!("{v}"),
                1 => format!("{v:e}"),
                2 => format!("{v:E}").replace('E', "E+"),
                3 => format!("{int}"),
                4 => format!("{}0", int.unsigned_abs()),
                _ => format!("{v:.3}"),
            };
            let line = format!(r#"{{"t_meas_s":{text},"t_arrival_s":0,"sensor":"fog","angle_rad":1}}"#);
            let scanned = scan::line(&line).and_then(|l| l.t_meas_s);
            let serde = serde_json::from_str::<f64>(&text).ok();
            prop_assert_eq!(scanned.map(f64::to_bits), serde.map(f64::to_bits), "{}", text);
        }
    }

    #[test]
    fn the_scanner_gives_up_on_what_it_does_not_read() {
        let lines = [
            r#"{"t_meas_s":01,"t_arrival_s":1,"sensor":"fog","angle_rad":1}"#,
            r#"{"t_meas_s":1.,"t_arrival_s":1,"sensor":"fog","angle_rad":1}"#,
            r#"{"t_meas_s":.5,"t_arrival_s":1,"sensor":"fog","angle_rad":1}"#,
            r#"{"t_meas_s":1e400,"t_arrival_s":1,"sensor":"fog","angle_rad":1}"#,
            r#"{"t_meas_s":1,"t_meas_s":1,"t_arrival_s":1,"sensor":"fog","angle_rad":1}"#,
            r#"{"t_meas_s":1,"t_arrival_s":1,"sensor":"fog","angle_rad":1} x"#,
            r#"{"t_meas_s":1,"t_arrival_s":1,"sensor":"f\u006fg","angle_rad":1}"#,
            r#"{"t_meas_s":1,"t_arrival_s":1,"sensor":"fog","angle_rad":[1]}"#,
            r#"{"t_meas_s":1,"t_arrival_s":1,"sensor":"gnss","num_sats":256}"#,
            r#"{"t_meas_s":1,"t_arrival_s":1,"sensor":"gnss","quality":"Single"}"#,
            r#"{"t_meas_s":1,"t_arrival_s":1,"sensor":"fog","angle_rad":1,}"#,
            r#"{"t_meas_s":NaN,"t_arrival_s":1,"sensor":"fog","angle_rad":1}"#,
        ];
        for l in lines {
            assert!(scan::line(l).is_none(), "{l}");
        }
        let plain = r#" { "t_meas_s" : -0 , "t_arrival_s":1E+2,"sensor":"gnss","num_sats":255,"quality":null,"x":true,"y":null} "#;
        let l = scan::line(plain).expect("a plain line");
        assert_eq!(l.t_meas_s.map(f64::to_bits), Some((-0.0f64).to_bits()));
        assert_eq!(
            (l.t_arrival_s, l.num_sats, l.quality),
            (Some(100.0), Some(Some(255)), Some(None))
        );
        assert_eq!(l.other, vec!["x".to_string()]);
    }
}
