//! The fastest path of [`super::SampleLineParser`]: a byte scanner for plain lines — one object
//! of `"name": value` pairs whose names have no escapes and whose values are numbers, strings
//! without escapes, `null`, `true` or `false` — straight into a [`FastLine`], without serde.
//!
//! It gives up (`None`) on anything else: nested values, escapes, a number JSON does not allow
//! or that overflows `f64`, a value of the wrong type, a duplicate field, trailing text. Then the
//! serde fast path and the exact path decide as before, so what it accepts it reads as they do:
//! numbers through `str::parse::<f64>` (correctly rounded, as serde_json with `float_roundtrip`,
//! which landfix-io turns on; integers too: serde_json's `u64`/`i64 as f64` rounds the same way,
//! and `-0` is `-0.0` in both), tags, qualities and satellite counts by the same names and ranges.

use super::{FastLine, FixQuality, NUM_SATS_BIT, QUALITY_BIT, Tag};

/// One value of a field.
enum Value<'a> {
    Num(&'a str),
    Str(&'a str),
    Null,
    Bool,
}

struct Cursor<'a> {
    text: &'a str,
    b: &'a [u8],
    i: usize,
}

impl<'a> Cursor<'a> {
    fn ws(&mut self) {
        while let Some(b' ' | b'\t' | b'\n' | b'\r') = self.b.get(self.i) {
            self.i += 1;
        }
    }

    fn peek(&self) -> Option<u8> {
        self.b.get(self.i).copied()
    }

    fn eat(&mut self, c: u8) -> Option<()> {
        (self.peek() == Some(c)).then(|| self.i += 1)
    }

    /// A string without escapes or control characters, without its quotes.
    fn string(&mut self) -> Option<&'a str> {
        self.eat(b'"')?;
        let start = self.i;
        loop {
            match *self.b.get(self.i)? {
                b'"' => break,
                b'\\' | 0..=0x1f => return None,
                _ => self.i += 1,
            }
        }
        // Both ends are at ASCII quotes: char boundaries.
        let s = self.text.get(start..self.i)?;
        self.i += 1;
        Some(s)
    }

    fn digits(&mut self) -> usize {
        let start = self.i;
        while let Some(b'0'..=b'9') = self.peek() {
            self.i += 1;
        }
        self.i - start
    }

    /// A number as JSON writes it: `-? (0 | [1-9][0-9]*) (. [0-9]+)? ([eE] [+-]? [0-9]+)?`.
    fn number(&mut self) -> Option<&'a str> {
        let start = self.i;
        let _ = self.eat(b'-');
        match self.peek()? {
            b'0' => {
                self.i += 1;
                if let Some(b'0'..=b'9') = self.peek() {
                    return None;
                }
            }
            b'1'..=b'9' => {
                self.digits();
            }
            _ => return None,
        }
        if self.eat(b'.').is_some() && self.digits() == 0 {
            return None;
        }
        if let Some(b'e' | b'E') = self.peek() {
            self.i += 1;
            if let Some(b'+' | b'-') = self.peek() {
                self.i += 1;
            }
            if self.digits() == 0 {
                return None;
            }
        }
        self.text.get(start..self.i)
    }

    fn literal(&mut self, word: &[u8]) -> Option<()> {
        let end = self.i + word.len();
        (self.b.get(self.i..end)? == word).then(|| self.i = end)
    }

    fn value(&mut self) -> Option<Value<'a>> {
        Some(match self.peek()? {
            b'"' => Value::Str(self.string()?),
            b'n' => {
                self.literal(b"null")?;
                Value::Null
            }
            b't' => {
                self.literal(b"true")?;
                Value::Bool
            }
            b'f' => {
                self.literal(b"false")?;
                Value::Bool
            }
            _ => Value::Num(self.number()?),
        })
    }
}

/// A finite `f64` (serde_json refuses a number that overflows).
fn float(v: &Value) -> Option<f64> {
    match v {
        Value::Num(s) => s.parse::<f64>().ok().filter(|x| x.is_finite()),
        _ => None,
    }
}

/// `null` or a number, as `Option<f64>`.
fn opt_float(v: &Value) -> Option<Option<f64>> {
    match v {
        Value::Null => Some(None),
        _ => float(v).map(Some),
    }
}

/// `serde(rename_all = "snake_case")` of [`FixQuality`].
fn quality(s: &str) -> Option<FixQuality> {
    Some(match s {
        "no_fix" => FixQuality::NoFix,
        "dead_reckoning" => FixQuality::DeadReckoning,
        "single" => FixQuality::Single,
        "differential" => FixQuality::Differential,
        "rtk_float" => FixQuality::RtkFloat,
        "rtk_fixed" => FixQuality::RtkFixed,
        _ => return None,
    })
}

/// An integer literal 0..=255, as serde reads a `u8`.
fn sats(s: &str) -> Option<u8> {
    if !s.bytes().all(|b| b.is_ascii_digit()) || s.len() > 3 {
        return None;
    }
    s.parse().ok()
}

/// Store `v` in an empty slot; a second value: give up.
fn put<T>(slot: &mut Option<T>, v: T) -> Option<()> {
    slot.is_none().then(|| *slot = Some(v))
}

/// The line's fields, or `None` when the serde paths must decide.
pub(super) fn line(text: &str) -> Option<FastLine> {
    let mut c = Cursor {
        text,
        b: text.as_bytes(),
        i: 0,
    };
    let mut l = FastLine::default();
    c.ws();
    c.eat(b'{')?;
    c.ws();
    if c.eat(b'}').is_none() {
        loop {
            let key = c.string()?;
            c.ws();
            c.eat(b':')?;
            c.ws();
            let v = c.value()?;
            field(&mut l, key, &v)?;
            c.ws();
            if c.eat(b',').is_some() {
                c.ws();
                continue;
            }
            c.eat(b'}')?;
            break;
        }
    }
    c.ws();
    (c.i == c.b.len()).then_some(l)
}

/// The slot of a numeric field name (`NUM_FIELDS`; one `match`, not a search).
fn slot(key: &str) -> Option<usize> {
    use super::{
        ACC_F, ACC_L, ACC_U, ANGLE, COURSE, GYR_F, GYR_L, GYR_U, HDOP, HEIGHT, LAT, LON, PDOP,
        PITCH, ROLL, SIG_E, SIG_N, SIG_SPEED, SIG_U, SIG_YAW, SPEED, VEL_UP, YAW,
    };
    Some(match key {
        "lat_deg" => LAT,
        "lon_deg" => LON,
        "height_m" => HEIGHT,
        "pdop" => PDOP,
        "sigma_e_m" => SIG_E,
        "sigma_n_m" => SIG_N,
        "sigma_u_m" => SIG_U,
        "speed_mps" => SPEED,
        "course_deg" => COURSE,
        "sigma_speed_mps" => SIG_SPEED,
        "vel_up_mps" => VEL_UP,
        "hdop" => HDOP,
        "angle_rad" => ANGLE,
        "accel_fwd_mps2" => ACC_F,
        "accel_left_mps2" => ACC_L,
        "accel_up_mps2" => ACC_U,
        "gyro_fwd_radps" => GYR_F,
        "gyro_left_radps" => GYR_L,
        "gyro_up_radps" => GYR_U,
        "pitch_rad" => PITCH,
        "roll_rad" => ROLL,
        "yaw_rad" => YAW,
        "sigma_rad" => SIG_YAW,
        _ => return None,
    })
}

fn field(l: &mut FastLine, key: &str, v: &Value) -> Option<()> {
    match key {
        "t_meas_s" => put(&mut l.t_meas_s, float(v)?),
        "t_arrival_s" => put(&mut l.t_arrival_s, float(v)?),
        "sensor" => match v {
            Value::Str(s) => put(&mut l.sensor, Tag::of(s)?),
            _ => None,
        },
        "quality" => {
            let q = match v {
                Value::Null => None,
                Value::Str(s) => Some(quality(s)?),
                _ => return None,
            };
            l.set |= if q.is_some() { QUALITY_BIT } else { 0 };
            put(&mut l.quality, q)
        }
        "num_sats" => {
            let k = match v {
                Value::Null => None,
                Value::Num(s) => Some(sats(s)?),
                _ => return None,
            };
            l.set |= if k.is_some() { NUM_SATS_BIT } else { 0 };
            put(&mut l.num_sats, k)
        }
        _ => match slot(key) {
            Some(i) => {
                let x = opt_float(v)?;
                l.set |= if x.is_some() { 1 << i } else { 0 };
                put(&mut l.num[i], x)
            }
            None => {
                // serde_json refuses a number that overflows wherever it stands.
                if l.other.iter().any(|o| o == key)
                    || matches!(v, Value::Num(_)) && float(v).is_none()
                {
                    return None;
                }
                if !matches!(v, Value::Null) {
                    l.other.push(key.to_string());
                }
                Some(())
            }
        },
    }
}
