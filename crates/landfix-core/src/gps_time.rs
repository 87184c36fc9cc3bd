//! GPS time ↔ UTC calendar: the one civil-date implementation of the workspace.
//!
//! GPS time counts seconds from the GPS epoch, 1980-01-06 00:00:00 UTC, without leap seconds, so
//! UTC = GPS − [`GPS_UTC_LEAP_S`]. Unix time counts UTC seconds from 1970-01-01. Dates are
//! proleptic Gregorian, converted with H. Hinnant's `days_from_civil` / `civil_from_days`
//! (exact integer arithmetic for any day count). Pure functions: no clock, no time zone.

/// GPS − UTC, s (leap seconds since 1980; 18 since 2017-01-01, unchanged since).
pub const GPS_UTC_LEAP_S: f64 = 18.0;
/// Seconds per day.
pub const SECONDS_PER_DAY: f64 = 86_400.0;
/// Seconds per GPS week.
pub const SECONDS_PER_WEEK: f64 = 604_800.0;
/// Days from 1970-01-01 (Unix epoch) to 1980-01-06 (GPS epoch).
pub const GPS_EPOCH_UNIX_DAYS: i64 = 3657;

/// A calendar date (proleptic Gregorian).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct CivilDate {
    /// Year (astronomical: year 0 exists).
    pub year: i64,
    /// Month 1–12.
    pub month: u32,
    /// Day 1–31.
    pub day: u32,
}

/// Days since 1970-01-01 of a date.
pub fn days_from_civil(year: i64, month: u32, day: u32) -> i64 {
    let y = if month <= 2 { year - 1 } else { year };
    let era = y.div_euclid(400);
    let yoe = y.rem_euclid(400);
    let mp = i64::from((month + 9) % 12);
    let doy = (153 * mp + 2) / 5 + i64::from(day) - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// The date `days` days after 1970-01-01 (negative: before).
pub fn civil_from_days(days: i64) -> CivilDate {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let month = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    CivilDate {
        year: if month <= 2 { y + 1 } else { y },
        month,
        day,
    }
}

/// GPS seconds since the GPS epoch of a UTC day (days since 1970-01-01) and UTC seconds of day.
pub fn gps_of_utc(unix_days: i64, utc_sod_s: f64) -> f64 {
    (unix_days - GPS_EPOCH_UNIX_DAYS) as f64 * SECONDS_PER_DAY + utc_sod_s + GPS_UTC_LEAP_S
}

/// GPS seconds since the GPS epoch → (UTC date, UTC seconds of day).
pub fn utc_of_gps(gps_s: f64) -> (CivilDate, f64) {
    let utc = gps_s - GPS_UTC_LEAP_S;
    let days = (utc / SECONDS_PER_DAY).floor();
    let sod = utc - days * SECONDS_PER_DAY;
    (civil_from_days(days as i64 + GPS_EPOCH_UNIX_DAYS), sod)
}

/// GPS seconds since the GPS epoch → (GPS week, time of week in s); `None` before the epoch, for
/// NaN, or past week 65 535.
pub fn gps_week_tow(gps_s: f64) -> Option<(u16, f64)> {
    if gps_s.is_nan() || gps_s < 0.0 {
        return None;
    }
    let week = (gps_s / SECONDS_PER_WEEK).floor();
    let tow = gps_s - week * SECONDS_PER_WEEK;
    u16::try_from(week as i64).ok().map(|w| (w, tow))
}

/// ISO 8601 UTC time of Unix seconds, millisecond precision: `2000-02-29T00:00:00.000Z`.
pub fn iso8601_utc(unix_s: f64) -> String {
    let ms_total = (unix_s * 1000.0).round() as i64;
    let (days, ms_day) = (
        ms_total.div_euclid(86_400_000),
        ms_total.rem_euclid(86_400_000),
    );
    let CivilDate {
        year: y,
        month: m,
        day: d,
    } = civil_from_days(days);
    let (h, mi, sec, ms) = (
        ms_day / 3_600_000,
        ms_day / 60_000 % 60,
        ms_day / 1000 % 60,
        ms_day % 1000,
    );
    format!("{y:04}-{m:02}-{d:02}T{h:02}:{mi:02}:{sec:02}.{ms:03}Z")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn date(year: i64, month: u32, day: u32) -> CivilDate {
        CivilDate { year, month, day }
    }

    #[test]
    fn epochs_and_leap_years() {
        assert_eq!(days_from_civil(1970, 1, 1), 0);
        assert_eq!(days_from_civil(1980, 1, 6), GPS_EPOCH_UNIX_DAYS);
        assert_eq!(days_from_civil(2000, 3, 1), 11_017);
        assert_eq!(civil_from_days(-1), date(1969, 12, 31));
        // 2000 is a leap year (divisible by 400), 1900 and 2100 are not, 2024 is.
        assert_eq!(
            civil_from_days(days_from_civil(2000, 3, 1) - 1),
            date(2000, 2, 29)
        );
        assert_eq!(
            civil_from_days(days_from_civil(1900, 3, 1) - 1),
            date(1900, 2, 28)
        );
        assert_eq!(
            civil_from_days(days_from_civil(2100, 3, 1) - 1),
            date(2100, 2, 28)
        );
        assert_eq!(
            civil_from_days(days_from_civil(2024, 3, 1) - 1),
            date(2024, 2, 29)
        );
        assert_eq!(
            days_from_civil(2025, 1, 1) - days_from_civil(2024, 1, 1),
            366
        );
        // Every day of four centuries round-trips.
        for z in days_from_civil(1900, 1, 1)..days_from_civil(2300, 1, 1) {
            let d = civil_from_days(z);
            assert_eq!(days_from_civil(d.year, d.month, d.day), z);
        }
    }

    #[test]
    fn gps_week_examples() {
        // GPS 0 = 1980-01-06 00:00:00 GPS = 1980-01-05 23:59:42 UTC (leap offset applied).
        let (d, sod) = utc_of_gps(0.0);
        assert_eq!(d, date(1980, 1, 5));
        assert!((sod - (86_400.0 - 18.0)).abs() < 1e-9);
        // Week 2209, TOW 511 740 (a NovAtel PSRDOP2 example) = 2022-05-13 22:08:42 UTC.
        let (d, sod) = utc_of_gps(2209.0 * SECONDS_PER_WEEK + 511_740.0);
        assert_eq!(d, date(2022, 5, 13));
        assert!(
            (sod - (22.0 * 3600.0 + 8.0 * 60.0 + 42.0)).abs() < 1e-6,
            "{sod}"
        );
        // The first week rollover: week 1024 began 1999-08-22 00:00:00 GPS.
        let g = gps_of_utc(days_from_civil(1999, 8, 22), 0.0) - GPS_UTC_LEAP_S;
        assert_eq!(gps_week_tow(g), Some((1024, 0.0)));
        assert_eq!(gps_week_tow(-1.0), None);
        assert_eq!(gps_week_tow(f64::NAN), None);
        // UTC → GPS → UTC.
        let (d, sod) = utc_of_gps(gps_of_utc(days_from_civil(2026, 12, 13), 3600.0));
        assert_eq!((d, sod), (date(2026, 12, 13), 3600.0));
    }

    #[test]
    fn iso8601() {
        assert_eq!(iso8601_utc(0.0), "1970-01-01T00:00:00.000Z");
        assert_eq!(iso8601_utc(951_782_400.0), "2000-02-29T00:00:00.000Z");
        assert_eq!(iso8601_utc(1_432_235_498.039), "2015-05-21T19:11:38.039Z");
        assert_eq!(iso8601_utc(-0.001), "1969-12-31T23:59:59.999Z");
        assert_eq!(iso8601_utc(86_399.999_6), "1970-01-02T00:00:00.000Z");
    }
}
