//! Track exports for GIS tools: GeoJSON (QGIS), KML (Google Earth) and GPX (any GPS tool).
//!
//! A [`Track`] is a named list of WGS-84 points with times on the run's time axis. Solutions and
//! references both convert into it ([`Track::from_solutions`], [`Track::from_geodetic`]); how
//! that axis maps to UTC is a [`TrackTime`].
//!
//! What each writer guarantees (checked against independent parsers and the published schemas in
//! `tests/exports.rs`):
//! - Only valid points are written: finite, latitude within ±90°, longitude in [−180°, 180°). A track
//!   with fewer than 2 of them is **omitted** from all three files (RFC 7946 §3.1.4: a LineString
//!   has two or more positions) and named in [`Written::omitted`], so the caller can say why.
//! - **GeoJSON** (`geojson` 1.0 crate, RFC 7946): a `FeatureCollection` of `LineString`s,
//!   positions `[lon, lat, ellipsoidal height]` (RFC 7946 §4: heights above the WGS-84
//!   ellipsoid), properties `name`, `points`, `t_start_s`, `t_end_s`, `time_axis`, and
//!   `t_start_utc` / `t_end_utc` when the time is absolute.
//! - **KML** 2.2 (hand-written; element order of `ogckml22.xsd`): the Document's `name` and
//!   `description` (the time axis), then **every** `Style`, then the Placemarks, each with `name`,
//!   `TimeSpan` (absolute time only), `styleUrl` and a tessellated `LineString` clamped to the
//!   ground. KML altitudes are above the EGM96 geoid (KML 2.2 §6.2: its vertical datum), so the
//!   coordinates carry h − N with N from [`landfix_core::geoid`].
//! - **GPX** 1.1 (hand-written; element order of `gpx.xsd`): `metadata` (`desc` = the time axis),
//!   one `trk` per track; every `trkpt` has `ele` (above mean sea level, EGM96, as GPS devices
//!   write it), `time` (ISO-8601 UTC) and `geoidheight` (N, as the GPX schema defines it: "as in
//!   NMEA GGA"). Without absolute time the `time` elements count from 1970-01-01T00:00:00Z
//!   (t = 0 of the run), and `metadata/desc` and each `trk/desc` say so.
//!
//! KML and GPX are written by hand: each is a few fixed XML elements around coordinate lists, so
//! hand-writing is short, with proper escaping and no dependency; the `kml` crate would pull
//! `geo-types` and its own XML stack for that, and `gpx` is stale (thiserror 1, xml-rs, last
//! release 2023).

use landfix_core::Solution;
use landfix_core::geoid;
use landfix_core::gps_time::iso8601_utc;
use landfix_core::solution::Status;
use std::fmt::Write as _;

/// One exported point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackPoint {
    /// Time on the run's axis, s.
    pub t_s: f64,
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// Ellipsoidal height, m.
    pub height_m: f64,
}

impl TrackPoint {
    /// Finite and within the coordinate ranges every format accepts: latitude [−90°, 90°],
    /// longitude [−180°, 180°) (GPX's `longitudeType` excludes 180°).
    pub fn is_valid(&self) -> bool {
        self.t_s.is_finite()
            && self.height_m.is_finite()
            && (-90.0..=90.0).contains(&self.lat_deg)
            && (-180.0..180.0).contains(&self.lon_deg)
    }

    /// Height above mean sea level (EGM96) and the geoid undulation N, m.
    fn msl_and_undulation_m(&self) -> (f64, f64) {
        let n = geoid::undulation_m(self.lat_deg, self.lon_deg).unwrap_or(0.0);
        (self.height_m - n, n)
    }
}

/// A named track.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// Name shown in the GIS tool.
    pub name: String,
    /// Points in time order.
    pub points: Vec<TrackPoint>,
}

/// How the tracks' time axis maps to UTC.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackTime {
    /// Unix time (UTC) of t = 0, s; `None` when the run has no absolute time.
    pub t0_unix_s: Option<f64>,
    /// What the axis is and how it maps, one line (written into each file).
    pub note: String,
}

impl TrackTime {
    /// Absolute time: UTC = `t0_unix_s` + t.
    pub fn utc(t0_unix_s: f64, how: impl Into<String>) -> Self {
        Self {
            t0_unix_s: Some(t0_unix_s),
            note: how.into(),
        }
    }

    /// No absolute time; `axis` says what t is.
    pub fn relative(axis: impl Into<String>) -> Self {
        Self {
            t0_unix_s: None,
            note: format!(
                "{}; no absolute time: GPX <time> counts from 1970-01-01T00:00:00Z = t 0",
                axis.into()
            ),
        }
    }

    /// The `<time>` text of t (ISO-8601 UTC).
    fn iso(&self, t_s: f64) -> String {
        iso8601_utc(self.t0_unix_s.unwrap_or(0.0) + t_s)
    }
}

impl Track {
    /// Solutions as a track, skipping invalid ones and thinning to at most `max_rate_hz`
    /// (a 100 Hz solution stream would make multi-megabyte KML for no visible gain).
    pub fn from_solutions(name: impl Into<String>, sols: &[Solution], max_rate_hz: f64) -> Self {
        let min_dt = if max_rate_hz > 0.0 {
            1.0 / max_rate_hz
        } else {
            0.0
        };
        let mut points: Vec<TrackPoint> = Vec::new();
        for s in sols {
            let p = TrackPoint {
                t_s: s.t_s,
                lat_deg: s.lat_deg,
                lon_deg: s.lon_deg,
                height_m: s.height_m,
            };
            if s.status == Status::Invalid || !p.is_valid() {
                continue;
            }
            if points.last().is_some_and(|q| s.t_s - q.t_s < min_dt - 1e-9) {
                continue;
            }
            points.push(p);
        }
        Self {
            name: name.into(),
            points,
        }
    }

    /// A reference track from its geodetic points `(t_s, lat_deg, lon_deg, height_m)` (e.g.
    /// `landfix_eval::Reference::geodetic`).
    pub fn from_geodetic(
        name: impl Into<String>,
        geodetic: impl IntoIterator<Item = (f64, f64, f64, f64)>,
    ) -> Self {
        Self {
            name: name.into(),
            points: geodetic
                .into_iter()
                .map(|(t_s, lat_deg, lon_deg, height_m)| TrackPoint {
                    t_s,
                    lat_deg,
                    lon_deg,
                    height_m,
                })
                .collect(),
        }
    }
}

/// The tracks worth writing: each with its valid points only, those with ≥ 2 of them; and the
/// names of the omitted ones.
fn writable(tracks: &[Track]) -> (Vec<Track>, Vec<String>) {
    let (mut keep, mut omitted) = (Vec::new(), Vec::new());
    for t in tracks {
        let points: Vec<TrackPoint> = t.points.iter().copied().filter(|p| p.is_valid()).collect();
        if points.len() >= 2 {
            keep.push(Track {
                name: t.name.clone(),
                points,
            });
        } else {
            omitted.push(t.name.clone());
        }
    }
    (keep, omitted)
}

/// GeoJSON FeatureCollection, one LineString per track with ≥ 2 valid points.
pub fn to_geojson(tracks: &[Track], time: &TrackTime) -> String {
    use geojson::{Feature, FeatureCollection, Geometry};
    let (tracks, _) = writable(tracks);
    let features = tracks.iter().map(|t| {
        let geom =
            Geometry::new_line_string(t.points.iter().map(|p| [p.lon_deg, p.lat_deg, p.height_m]));
        let mut f = Feature::from(geom);
        f.set_property("name", t.name.clone());
        f.set_property("points", t.points.len());
        if let (Some(a), Some(b)) = (t.points.first(), t.points.last()) {
            f.set_property("t_start_s", a.t_s);
            f.set_property("t_end_s", b.t_s);
            if time.t0_unix_s.is_some() {
                f.set_property("t_start_utc", time.iso(a.t_s));
                f.set_property("t_end_utc", time.iso(b.t_s));
            }
        }
        f.set_property("time_axis", time.note.clone());
        f
    });
    FeatureCollection::new(features).to_string()
}

/// Escape text for XML content and attributes.
pub fn xml_escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c if (c as u32) < 0x20 && !matches!(c, '\n' | '\t' | '\r') => {}
            c => o.push(c),
        }
    }
    o
}

/// KML 2.2 document: all Styles first, then one Placemark/LineString per track with ≥ 2 valid
/// points. Altitude mode `clampToGround` (the fused height is too noisy to fly above the
/// terrain); the coordinates still carry the height above the geoid.
pub fn to_kml(tracks: &[Track], time: &TrackTime) -> String {
    const COLORS: [&str; 6] = [
        "ff0000ff", "ffff0000", "ff00aa00", "ff00ffff", "ffff00ff", "ff888888",
    ];
    let (tracks, _) = writable(tracks);
    let mut s = String::from(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<kml xmlns=\"http://www.opengis.net/kml/2.2\">\n<Document>\n<name>landfix</name>\n",
    );
    let _ = writeln!(s, "<description>{}</description>", xml_escape(&time.note));
    // AbstractFeatureType's sequence puts StyleSelectors before the Document's features.
    for i in 0..tracks.len() {
        let _ = writeln!(
            s,
            "<Style id=\"s{i}\"><LineStyle><color>{}</color><width>2</width></LineStyle></Style>",
            COLORS[i % COLORS.len()]
        );
    }
    for (i, t) in tracks.iter().enumerate() {
        let _ = writeln!(s, "<Placemark>\n<name>{}</name>", xml_escape(&t.name));
        if let (Some(_), Some(a), Some(b)) = (time.t0_unix_s, t.points.first(), t.points.last()) {
            let _ = writeln!(
                s,
                "<TimeSpan><begin>{}</begin><end>{}</end></TimeSpan>",
                time.iso(a.t_s),
                time.iso(b.t_s)
            );
        }
        let _ = write!(
            s,
            "<styleUrl>#s{i}</styleUrl>\n<LineString>\n<tessellate>1</tessellate>\n<altitudeMode>clampToGround</altitudeMode>\n<coordinates>\n"
        );
        for p in &t.points {
            let (msl, _) = p.msl_and_undulation_m();
            let _ = writeln!(s, "{:.8},{:.8},{:.3}", p.lon_deg, p.lat_deg, msl);
        }
        s.push_str("</coordinates>\n</LineString>\n</Placemark>\n");
    }
    s.push_str("</Document>\n</kml>\n");
    s
}

/// GPX 1.1, one `<trk>` per track with ≥ 2 valid points; every `<trkpt>` has `<ele>`, `<time>`
/// and `<geoidheight>`.
pub fn to_gpx(tracks: &[Track], time: &TrackTime) -> String {
    let (tracks, _) = writable(tracks);
    let mut s = String::from(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<gpx version=\"1.1\" creator=\"landfix\" xmlns=\"http://www.topografix.com/GPX/1/1\">\n",
    );
    let note = xml_escape(&time.note);
    let _ = writeln!(s, "<metadata><desc>{note}</desc></metadata>");
    for t in &tracks {
        let _ = write!(
            s,
            "<trk>\n<name>{}</name>\n<desc>{note}</desc>\n<trkseg>\n",
            xml_escape(&t.name)
        );
        for p in &t.points {
            let (msl, n) = p.msl_and_undulation_m();
            let _ = writeln!(
                s,
                "<trkpt lat=\"{:.8}\" lon=\"{:.8}\"><ele>{msl:.3}</ele><time>{}</time><geoidheight>{n:.2}</geoidheight></trkpt>",
                p.lat_deg,
                p.lon_deg,
                time.iso(p.t_s)
            );
        }
        s.push_str("</trkseg>\n</trk>\n");
    }
    s.push_str("</gpx>\n");
    s
}

/// What [`write_all`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Written {
    /// The files.
    pub files: Vec<std::path::PathBuf>,
    /// Tracks left out for having fewer than 2 valid points.
    pub omitted: Vec<String>,
}

/// Write `STEM.geojson`, `STEM.kml` and `STEM.gpx` into `dir` (created if missing).
pub fn write_all(
    dir: &std::path::Path,
    stem: &str,
    tracks: &[Track],
    time: &TrackTime,
) -> std::io::Result<Written> {
    std::fs::create_dir_all(dir)?;
    let files = [
        (format!("{stem}.geojson"), to_geojson(tracks, time)),
        (format!("{stem}.kml"), to_kml(tracks, time)),
        (format!("{stem}.gpx"), to_gpx(tracks, time)),
    ];
    let mut out = Vec::new();
    for (name, text) in files {
        let p = dir.join(name);
        std::fs::write(&p, text)?;
        out.push(p);
    }
    Ok(Written {
        files: out,
        omitted: writable(tracks).1,
    })
}
