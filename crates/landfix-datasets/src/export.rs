//! Track exports for GIS tools: GeoJSON (QGIS), KML (Google Earth) and GPX (any GPS tool).
//!
//! A [`Track`] is a named list of WGS-84 points with times on the dataset axis. Solutions and
//! references both convert into it ([`Track::from_solutions`], [`Track::from_reference`]).
//!
//! - **GeoJSON** uses the `geojson` 1.0 crate (RFC 7946: a `FeatureCollection` of `LineString`s,
//!   positions `[lon, lat, height]`, with the track name, point count and time span as properties).
//! - **KML** and **GPX** are written by hand: each is a few fixed XML elements around coordinate
//!   lists, so hand-writing is ~40 lines with proper escaping and no dependency; the `kml` crate
//!   would pull `geo-types` and its own XML stack for that, and `gpx` is stale (thiserror 1,
//!   xml-rs, last release 2023). Both outputs are checked in tests for well-formedness and values.
//!
//! GPX `<time>` needs an absolute UTC time; it is written only when the caller knows the Unix time
//! of the dataset's t = 0 (`t0_unix_s`), otherwise the relative time goes into `<desc>`.

use crate::ReferenceTrack;
use landfix_core::Solution;
use landfix_core::gps_time::iso8601_utc;
use landfix_core::solution::Status;
use std::fmt::Write as _;

/// One exported point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackPoint {
    /// Time on the dataset axis, s.
    pub t_s: f64,
    /// Latitude, degrees.
    pub lat_deg: f64,
    /// Longitude, degrees.
    pub lon_deg: f64,
    /// Ellipsoidal height, m.
    pub height_m: f64,
}

/// A named track.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// Name shown in the GIS tool.
    pub name: String,
    /// Points in time order.
    pub points: Vec<TrackPoint>,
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
            if s.status == Status::Invalid
                || !(s.lat_deg.is_finite() && s.lon_deg.is_finite() && s.height_m.is_finite())
            {
                continue;
            }
            if points.last().is_some_and(|p| s.t_s - p.t_s < min_dt - 1e-9) {
                continue;
            }
            points.push(TrackPoint {
                t_s: s.t_s,
                lat_deg: s.lat_deg,
                lon_deg: s.lon_deg,
                height_m: s.height_m,
            });
        }
        Self {
            name: name.into(),
            points,
        }
    }

    /// A reference track.
    pub fn from_reference(name: impl Into<String>, r: &ReferenceTrack) -> Self {
        Self {
            name: name.into(),
            points: r
                .geodetic()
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

/// GeoJSON FeatureCollection, one LineString per track.
pub fn to_geojson(tracks: &[Track]) -> String {
    use geojson::{Feature, FeatureCollection, Geometry};
    let features = tracks.iter().map(|t| {
        let geom =
            Geometry::new_line_string(t.points.iter().map(|p| [p.lon_deg, p.lat_deg, p.height_m]));
        let mut f = Feature::from(geom);
        f.set_property("name", t.name.clone());
        f.set_property("points", t.points.len());
        if let (Some(a), Some(b)) = (t.points.first(), t.points.last()) {
            f.set_property("t_start_s", a.t_s);
            f.set_property("t_end_s", b.t_s);
        }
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

/// KML 2.2 document, one Placemark/LineString per track. Altitude mode is `clampToGround`: our
/// heights are ellipsoidal and Google Earth reads altitudes as above mean sea level (tens of metres
/// apart), so the track is draped on the terrain; the heights stay in the coordinates.
pub fn to_kml(tracks: &[Track]) -> String {
    const COLORS: [&str; 6] = [
        "ff0000ff", "ffff0000", "ff00aa00", "ff00ffff", "ffff00ff", "ff888888",
    ];
    let mut s = String::from(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<kml xmlns=\"http://www.opengis.net/kml/2.2\">\n<Document>\n",
    );
    for (i, t) in tracks.iter().enumerate() {
        let _ = write!(
            s,
            "<Style id=\"s{i}\"><LineStyle><color>{}</color><width>2</width></LineStyle></Style>\n<Placemark>\n<name>{}</name>\n<styleUrl>#s{i}</styleUrl>\n<LineString>\n<altitudeMode>clampToGround</altitudeMode>\n<coordinates>\n",
            COLORS[i % COLORS.len()],
            xml_escape(&t.name)
        );
        for p in &t.points {
            let _ = writeln!(s, "{:.8},{:.8},{:.3}", p.lon_deg, p.lat_deg, p.height_m);
        }
        s.push_str("</coordinates>\n</LineString>\n</Placemark>\n");
    }
    s.push_str("</Document>\n</kml>\n");
    s
}

/// GPX 1.1, one `<trk>` per track. `t0_unix_s`: Unix time of t = 0, for `<time>` elements.
pub fn to_gpx(tracks: &[Track], t0_unix_s: Option<f64>) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<gpx version=\"1.1\" creator=\"landfix\" xmlns=\"http://www.topografix.com/GPX/1/1\">\n",
    );
    for t in tracks {
        let _ = write!(s, "<trk>\n<name>{}</name>\n<trkseg>\n", xml_escape(&t.name));
        for p in &t.points {
            let _ = write!(
                s,
                "<trkpt lat=\"{:.8}\" lon=\"{:.8}\"><ele>{:.3}</ele>",
                p.lat_deg, p.lon_deg, p.height_m
            );
            match t0_unix_s {
                Some(t0) => {
                    let _ = write!(s, "<time>{}</time>", iso8601_utc(t0 + p.t_s));
                }
                None => {
                    let _ = write!(s, "<desc>t={:.3}s</desc>", p.t_s);
                }
            }
            s.push_str("</trkpt>\n");
        }
        s.push_str("</trkseg>\n</trk>\n");
    }
    s.push_str("</gpx>\n");
    s
}

/// Write `STEM.geojson`, `STEM.kml` and `STEM.gpx` into `dir` (created if missing).
pub fn write_all(
    dir: &std::path::Path,
    stem: &str,
    tracks: &[Track],
    t0_unix_s: Option<f64>,
) -> std::io::Result<Vec<std::path::PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let files = [
        (format!("{stem}.geojson"), to_geojson(tracks)),
        (format!("{stem}.kml"), to_kml(tracks)),
        (format!("{stem}.gpx"), to_gpx(tracks, t0_unix_s)),
    ];
    let mut out = Vec::new();
    for (name, text) in files {
        let p = dir.join(name);
        std::fs::write(&p, text)?;
        out.push(p);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn track() -> Track {
        Track {
            name: "fused <extended> & \"paper\"".into(),
            points: vec![
                TrackPoint {
                    t_s: 0.0,
                    lat_deg: 52.5,
                    lon_deg: 13.37,
                    height_m: 40.0,
                },
                TrackPoint {
                    t_s: 1.5,
                    lat_deg: 52.5001,
                    lon_deg: 13.3702,
                    height_m: 41.0,
                },
            ],
        }
    }

    #[test]
    fn geojson_round_trips_through_the_crate() {
        let text = to_geojson(&[track()]);
        let fc: geojson::FeatureCollection = text.parse().unwrap();
        assert_eq!(fc.features.len(), 1);
        let f = &fc.features[0];
        assert_eq!(
            f.property("name").and_then(|v| v.as_str()),
            Some("fused <extended> & \"paper\"")
        );
        match &f.geometry.as_ref().unwrap().value {
            geojson::GeometryValue::LineString { coordinates } => {
                assert_eq!(coordinates.len(), 2);
                assert_eq!(coordinates[1].as_slice(), &[13.3702, 52.5001, 41.0]);
            }
            other => panic!("not a LineString: {other:?}"),
        }
    }

    #[test]
    fn kml_and_gpx_are_escaped_and_carry_coordinates() {
        let k = to_kml(&[track()]);
        assert!(k.contains("<name>fused &lt;extended&gt; &amp; &quot;paper&quot;</name>"));
        assert!(k.contains("13.37020000,52.50010000,41.000"));
        assert_eq!(
            k.matches("<Placemark>").count(),
            k.matches("</Placemark>").count()
        );
        let g = to_gpx(&[track()], Some(1_533_226_488.0));
        assert!(g.contains("<trkpt lat=\"52.50010000\" lon=\"13.37020000\"><ele>41.000</ele><time>2018-08-02T16:14:49.500Z</time></trkpt>"));
        let g2 = to_gpx(&[track()], None);
        assert!(g2.contains("<desc>t=1.500s</desc>"));
    }
}
