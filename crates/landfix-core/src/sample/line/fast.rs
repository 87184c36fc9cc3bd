//! The first path of [`super::SampleLineParser`]: a line of bytes straight to a [`Sample`] when
//! it is the kind landfix itself writes — all ASCII, one flat object whose fields are all the
//! sample's own (no unknown field, no `null`, no duplicate), names and tags without escapes,
//! and numbers. Keys are matched as one 128-bit word (no string comparisons) and
//! numbers are read in the same pass as their grammar (`number`).
//!
//! It gives up (`None`) on anything else, and then the paths of before decide (UTF-8 check,
//! trim, [`super::scan`], serde), so every answer, warning and error is theirs. What it accepts
//! they accept with the same sample and nothing to report: an all-ASCII line is valid UTF-8,
//! its `str::trim` is the ASCII trim below, its fields are [`super::scan`]'s, and its numbers
//! are correctly rounded as `str::parse::<f64>` rounds them (`number`; the tests compare both
//! paths and the numbers bit for bit).

use super::{
    ACC_F, ACC_L, ACC_U, ANGLE, COURSE, GYR_F, GYR_L, GYR_U, HDOP, HEIGHT, LAT, LON, NUM_SATS_BIT,
    PDOP, PITCH, QUALITY_BIT, ROLL, SIG_E, SIG_N, SIG_SPEED, SIG_U, SIG_YAW, SPEED, VEL_UP, YAW,
};
use super::{
    FixQuality, FogAngle, GnssDop, GnssFix, HeadingSample, ImuSample, OdometerSpeed, Sample,
    SensorData, Tag,
};

/// Bits past [`Tag::fields`]' for the fields every sample has.
const T_MEAS_BIT: u32 = 1 << 25;
const T_ARRIVAL_BIT: u32 = 1 << 26;
const SENSOR_BIT: u32 = 1 << 27;

/// Up to 16 bytes as one little-endian word (the keys and tags compared in one go).
const fn pack(s: &[u8]) -> u128 {
    let mut w = 0u128;
    let mut i = s.len();
    while i > 0 {
        i -= 1;
        w = w << 8 | s[i] as u128;
    }
    w
}

/// A field of a sample line.
#[derive(Clone, Copy)]
enum Field {
    TMeas,
    TArrival,
    Sensor,
    Quality,
    NumSats,
    Num(usize),
}

/// The field of a name's packed bytes (names hold no NUL, so the word fixes the length too).
fn field(w: u128) -> Option<Field> {
    const T_MEAS: u128 = pack(b"t_meas_s");
    const T_ARRIVAL: u128 = pack(b"t_arrival_s");
    const SENSOR: u128 = pack(b"sensor");
    const QUALITY: u128 = pack(b"quality");
    const NUM_SATS: u128 = pack(b"num_sats");
    const NAMES: [(u128, usize); 23] = [
        (pack(b"lat_deg"), LAT),
        (pack(b"lon_deg"), LON),
        (pack(b"height_m"), HEIGHT),
        (pack(b"pdop"), PDOP),
        (pack(b"sigma_e_m"), SIG_E),
        (pack(b"sigma_n_m"), SIG_N),
        (pack(b"sigma_u_m"), SIG_U),
        (pack(b"speed_mps"), SPEED),
        (pack(b"course_deg"), COURSE),
        (pack(b"sigma_speed_mps"), SIG_SPEED),
        (pack(b"vel_up_mps"), VEL_UP),
        (pack(b"hdop"), HDOP),
        (pack(b"angle_rad"), ANGLE),
        (pack(b"accel_fwd_mps2"), ACC_F),
        (pack(b"accel_left_mps2"), ACC_L),
        (pack(b"accel_up_mps2"), ACC_U),
        (pack(b"gyro_fwd_radps"), GYR_F),
        (pack(b"gyro_left_radps"), GYR_L),
        (pack(b"gyro_up_radps"), GYR_U),
        (pack(b"pitch_rad"), PITCH),
        (pack(b"roll_rad"), ROLL),
        (pack(b"yaw_rad"), YAW),
        (pack(b"sigma_rad"), SIG_YAW),
    ];
    Some(match w {
        T_MEAS => Field::TMeas,
        T_ARRIVAL => Field::TArrival,
        SENSOR => Field::Sensor,
        QUALITY => Field::Quality,
        NUM_SATS => Field::NumSats,
        _ => Field::Num(NAMES.iter().find(|(k, _)| *k == w)?.1),
    })
}

/// The sensor tag of a string's packed bytes.
fn tag(w: u128) -> Option<Tag> {
    const GNSS: u128 = pack(b"gnss");
    const DOP: u128 = pack(b"dop");
    const FOG: u128 = pack(b"fog");
    const IMU: u128 = pack(b"imu");
    const ODOMETER: u128 = pack(b"odometer");
    const HEADING: u128 = pack(b"heading");
    Some(match w {
        FOG => Tag::Fog,
        IMU => Tag::Imu,
        GNSS => Tag::Gnss,
        ODOMETER => Tag::Odometer,
        DOP => Tag::Dop,
        HEADING => Tag::Heading,
        _ => return None,
    })
}

/// `serde(rename_all = "snake_case")` of [`FixQuality`], packed.
fn quality(w: u128) -> Option<FixQuality> {
    const NO_FIX: u128 = pack(b"no_fix");
    const DEAD_RECKONING: u128 = pack(b"dead_reckoning");
    const SINGLE: u128 = pack(b"single");
    const DIFFERENTIAL: u128 = pack(b"differential");
    const RTK_FLOAT: u128 = pack(b"rtk_float");
    const RTK_FIXED: u128 = pack(b"rtk_fixed");
    Some(match w {
        NO_FIX => FixQuality::NoFix,
        DEAD_RECKONING => FixQuality::DeadReckoning,
        SINGLE => FixQuality::Single,
        DIFFERENTIAL => FixQuality::Differential,
        RTK_FLOAT => FixQuality::RtkFloat,
        RTK_FIXED => FixQuality::RtkFixed,
        _ => return None,
    })
}

struct Cursor<'a> {
    b: &'a [u8],
    i: usize,
}

impl Cursor<'_> {
    fn ws(&mut self) {
        while let Some(b' ' | b'\t' | b'\n' | b'\r') = self.b.get(self.i) {
            self.i += 1;
        }
    }

    fn eat(&mut self, c: u8) -> Option<()> {
        (self.b.get(self.i) == Some(&c)).then(|| self.i += 1)
    }

    /// A string without escapes, under 16 bytes, packed: a candidate for a name or a tag,
    /// `None` when it cannot be one. In a 16-byte window only the closing quote (and NUL) is
    /// looked for: a word that equals a name's or a tag's holds only that name's plain ASCII, so an escape,
    /// a control or a non-ASCII byte inside makes it no name and the caller gives up.
    #[inline(always)]
    fn packed_string(&mut self) -> Option<u128> {
        self.eat(b'"')?;
        let start = self.i;
        if let Some(s) = self.b.get(start..start + 16) {
            let w = u128::from_le_bytes(s.try_into().ok()?);
            // The first quote or NUL (a NUL would vanish in the word: `fog\0` packs as `fog`).
            let p = (zero_bytes(w ^ (ONES * 0x22)) | zero_bytes(w)).trailing_zeros() / 8;
            let p = p as usize;
            if p >= 16 || s[p] != b'"' {
                return None;
            }
            self.i = start + p + 1;
            return Some(w & ((1u128 << (8 * p)) - 1));
        }
        loop {
            match *self.b.get(self.i)? {
                b'"' => break,
                b'\\' | 0..=0x1f | 0x80..=0xff => return None,
                _ => self.i += 1,
            }
        }
        let len = self.i - start;
        self.i += 1;
        (len < 16).then(|| pack(&self.b[start..start + len]))
    }

    /// The digits from here on appended to `m` (wrapping: exact while `m` stays under 2^64),
    /// eight at a time where there are eight; how many.
    fn digits(&mut self, m: &mut u64) -> usize {
        let start = self.i;
        while let Some(chunk) = self.b.get(self.i..self.i + 8) {
            let v = u64::from_le_bytes(chunk.try_into().unwrap_or_default());
            if !eight_digits(v) {
                break;
            }
            *m = m
                .wrapping_mul(100_000_000)
                .wrapping_add(eight_digits_value(v));
            self.i += 8;
        }
        while let Some(&d @ b'0'..=b'9') = self.b.get(self.i) {
            *m = m.wrapping_mul(10).wrapping_add(u64::from(d - b'0'));
            self.i += 1;
        }
        self.i - start
    }

    /// A number as JSON writes it (`-? (0 | [1-9][0-9]*) (. [0-9]+)? ([eE] [+-]? [0-9]+)?`),
    /// finite, with its value as `str::parse::<f64>` gives it.
    fn number(&mut self) -> Option<f64> {
        let start = self.i;
        let neg = self.eat(b'-').is_some();
        // The digits as one integer `m`; `sig` of them significant (exact in a u64 up to 19).
        let mut m = 0u64;
        let int_digits = match *self.b.get(self.i)? {
            b'0' => {
                self.i += 1;
                if let Some(b'0'..=b'9') = self.b.get(self.i) {
                    return None;
                }
                0
            }
            b'1'..=b'9' => self.digits(&mut m),
            _ => return None,
        };
        let mut sig = int_digits;
        let mut e10 = 0i64;
        if self.eat(b'.').is_some() {
            let from = self.i;
            if int_digits == 0 {
                // 0.000ddd: the zeros before the first other digit are not significant.
                while let Some(b'0') = self.b.get(self.i) {
                    self.i += 1;
                }
            }
            sig += self.digits(&mut m);
            if self.i == from {
                return None;
            }
            e10 = -((self.i - from) as i64);
        }
        if let Some(b'e' | b'E') = self.b.get(self.i) {
            self.i += 1;
            let eneg = match self.b.get(self.i) {
                Some(b'-') => {
                    self.i += 1;
                    true
                }
                Some(b'+') => {
                    self.i += 1;
                    false
                }
                _ => false,
            };
            let from = self.i;
            let mut x = 0i64;
            while let Some(&d @ b'0'..=b'9') = self.b.get(self.i) {
                x = (x * 10 + i64::from(d - b'0')).min(1 << 40);
                self.i += 1;
            }
            if self.i == from {
                return None;
            }
            e10 += if eneg { -x } else { x };
        }
        let v = if sig <= 19 && (-27..=27).contains(&e10) {
            let mag = exact(m, e10 as i32);
            if neg { -mag } else { mag }
        } else {
            // ASCII digits and signs only: the slice is text.
            let text = std::str::from_utf8(&self.b[start..self.i]).ok()?;
            text.parse::<f64>().ok()?
        };
        v.is_finite().then_some(v)
    }
}

/// 0x01 in each of the 16 bytes.
const ONES: u128 = u128::MAX / 0xff;

/// The high bit of each zero byte of `x` (exact: no borrow between bytes).
fn zero_bytes(x: u128) -> u128 {
    let low = ONES * 0x7f;
    !(((x & low).wrapping_add(low)) | x | low)
}

/// Whether the 8 bytes of `v` are all ASCII digits.
fn eight_digits(v: u64) -> bool {
    const F0: u64 = 0xf0f0_f0f0_f0f0_f0f0;
    (v & F0) | ((v.wrapping_add(0x0606_0606_0606_0606) & F0) >> 4) == 0x3333_3333_3333_3333
}

/// The value of 8 ASCII digits (the first byte the most significant), in three multiplications.
fn eight_digits_value(v: u64) -> u64 {
    const MASK: u64 = 0x0000_00ff_0000_00ff;
    const MUL1: u64 = 100 + (1_000_000 << 32);
    const MUL2: u64 = 1 + (10_000 << 32);
    let v = v.wrapping_sub(0x3030_3030_3030_3030);
    let v = v.wrapping_mul(10).wrapping_add(v >> 8);
    (v & MASK)
        .wrapping_mul(MUL1)
        .wrapping_add(((v >> 16) & MASK).wrapping_mul(MUL2))
        >> 32
}

/// 2^k for a normal exponent.
fn pow2(k: i32) -> f64 {
    f64::from_bits(((k + 1023) as u64) << 52)
}

/// `m · 10^e10`, correctly rounded (to nearest, ties to even: the rounding of `str::parse`),
/// for `|e10| ≤ 27` (`5^27 < 2^63`). `m ≤ 2^53` with `|e10| ≤ 22`: one IEEE multiplication or
/// division of two exact operands (Clinger's fast path). Else in integers: `m · 5^e10` exactly
/// (< 2^127), or `m · 2^64 / 5^-e10` (m shifted up to 64 bits) with its remainder as the sticky
/// bit; then rounded to 53 bits once.
fn exact(m: u64, e10: i32) -> f64 {
    const POW10: [f64; 23] = [
        1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
        1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
    ];
    if m == 0 {
        return 0.0;
    }
    if m <= 1 << 53 && (-22..=22).contains(&e10) {
        let p = POW10[e10.unsigned_abs() as usize];
        return if e10 >= 0 { m as f64 * p } else { m as f64 / p };
    }
    let five = 5u128.pow(e10.unsigned_abs());
    let (x, b, sticky) = if e10 >= 0 {
        (u128::from(m) * five, e10, false)
    } else {
        let lz = m.leading_zeros();
        let n = u128::from(m << lz) << 64;
        (n / five, -64 - lz as i32 + e10, n % five != 0)
    };
    round(x, b, sticky)
}

/// `x · 2^b` (plus a little when `sticky`) to the nearest `f64`, ties to even; `x > 0`, the
/// result normal.
fn round(x: u128, b: i32, sticky: bool) -> f64 {
    let n = 128 - x.leading_zeros();
    if n <= 53 {
        // Only a product comes here (a quotient has at least 65 bits): exact.
        return x as u64 as f64 * pow2(b);
    }
    let mut sh = n - 53;
    let mut mant = (x >> sh) as u64;
    let rest = x & ((1u128 << sh) - 1);
    let half = 1u128 << (sh - 1);
    if rest > half || rest == half && (sticky || mant & 1 == 1) {
        mant += 1;
        if mant == 1 << 53 {
            mant >>= 1;
            sh += 1;
        }
    }
    mant as f64 * pow2(b + sh as i32)
}

/// The bytes `str::trim` removes from an all-ASCII line.
fn is_trimmed(b: u8) -> bool {
    matches!(b, b'\t' | b'\n' | 0x0b | 0x0c | b'\r' | b' ')
}

/// The sample of a plain line, or `None` when the other paths must decide.
pub(super) fn line(bytes: &[u8]) -> Option<Sample> {
    let end = bytes.iter().rposition(|&b| !is_trimmed(b))? + 1;
    let start = bytes.iter().position(|&b| !is_trimmed(b))?;
    let mut c = Cursor {
        b: &bytes[..end],
        i: start,
    };
    c.eat(b'{')?;
    c.ws();
    let (mut set, mut num) = (0u32, [0.0f64; 23]);
    let (mut t_meas_s, mut t_arrival_s, mut sensor) = (0.0, 0.0, Tag::Fog);
    let (mut fix_quality, mut num_sats) = (FixQuality::default(), 0u8);
    if c.eat(b'}').is_none() {
        loop {
            let f = field(c.packed_string()?)?;
            c.ws();
            c.eat(b':')?;
            c.ws();
            let bit = match f {
                Field::TMeas => {
                    t_meas_s = c.number()?;
                    T_MEAS_BIT
                }
                Field::TArrival => {
                    t_arrival_s = c.number()?;
                    T_ARRIVAL_BIT
                }
                Field::Sensor => {
                    sensor = tag(c.packed_string()?)?;
                    SENSOR_BIT
                }
                Field::Quality => {
                    fix_quality = quality(c.packed_string()?)?;
                    QUALITY_BIT
                }
                Field::NumSats => {
                    num_sats = c.sats()?;
                    NUM_SATS_BIT
                }
                Field::Num(i) => {
                    num[i] = c.number()?;
                    1 << i
                }
            };
            if set & bit != 0 {
                return None;
            }
            set |= bit;
            c.ws();
            if c.eat(b',').is_some() {
                c.ws();
                continue;
            }
            c.eat(b'}')?;
            break;
        }
    }
    if c.i != c.b.len() {
        return None;
    }
    let common = T_MEAS_BIT | T_ARRIVAL_BIT | SENSOR_BIT;
    if set & common != common || set & !(common | sensor.fields()) != 0 {
        return None;
    }
    let has = |i: usize| set & 1 << i != 0;
    let req = |i: usize| has(i).then(|| num[i]);
    let def = |i: usize| if has(i) { num[i] } else { 0.0 };
    let data = match sensor {
        Tag::Gnss => SensorData::Gnss(GnssFix {
            lat_deg: req(LAT)?,
            lon_deg: req(LON)?,
            height_m: req(HEIGHT)?,
            quality: fix_quality,
            num_sats,
            pdop: req(PDOP),
            sigma_e_m: req(SIG_E),
            sigma_n_m: req(SIG_N),
            sigma_u_m: req(SIG_U),
            speed_mps: req(SPEED),
            course_deg: req(COURSE),
            sigma_speed_mps: req(SIG_SPEED),
            vel_up_mps: req(VEL_UP),
        }),
        Tag::Dop => SensorData::Dop(GnssDop {
            pdop: req(PDOP)?,
            hdop: req(HDOP),
        }),
        Tag::Fog => SensorData::Fog(FogAngle {
            angle_rad: req(ANGLE)?,
        }),
        Tag::Imu => SensorData::Imu(ImuSample {
            accel_fwd_mps2: req(ACC_F)?,
            accel_left_mps2: def(ACC_L),
            accel_up_mps2: def(ACC_U),
            gyro_fwd_radps: def(GYR_F),
            gyro_left_radps: def(GYR_L),
            gyro_up_radps: def(GYR_U),
            pitch_rad: req(PITCH),
            roll_rad: req(ROLL),
        }),
        Tag::Odometer => SensorData::Odometer(OdometerSpeed {
            speed_mps: req(SPEED)?,
        }),
        Tag::Heading => SensorData::Heading(HeadingSample {
            yaw_rad: req(YAW)?,
            sigma_rad: req(SIG_YAW),
        }),
    };
    Some(Sample {
        t_meas_s,
        t_arrival_s,
        data,
    })
}

impl Cursor<'_> {
    /// A satellite count as serde reads a `u8` from a JSON integer: 0..=255, digits only.
    fn sats(&mut self) -> Option<u8> {
        let start = self.i;
        match *self.b.get(self.i)? {
            b'0' => self.i += 1,
            b'1'..=b'9' => {
                while let Some(b'0'..=b'9') = self.b.get(self.i) {
                    self.i += 1;
                }
            }
            _ => return None,
        }
        // A fraction or an exponent: not an integer (the serde paths decide).
        if let Some(b'0'..=b'9' | b'.' | b'e' | b'E') = self.b.get(self.i) {
            return None;
        }
        let digits = &self.b[start..self.i];
        if digits.len() > 3 {
            return None;
        }
        let v = digits
            .iter()
            .fold(0u32, |v, &d| v * 10 + u32::from(d - b'0'));
        u8::try_from(v).ok()
    }
}

#[cfg(test)]
mod tests;
