//! The GeoJSON / KML / GPX exports read back with parsers that are not ours (`roxmltree` for the
//! XML, `serde_json` for GeoJSON) and checked against the published rules:
//! - KML: the child order of every element we write against the sequences of the OGC KML 2.2
//!   schema itself (`tests/data/ogckml22.xsd`, parsed here: extension bases, choices,
//!   substitution groups), all `Style`s before the first `Placemark`;
//! - GeoJSON: RFC 7946 geometry rules (LineString of ≥ 2 positions, `[lon, lat, h]`, finite, in
//!   range), tracks without valid points omitted;
//! - GPX 1.1: every `trkpt` has `ele`, `time` (ISO-8601 UTC), `geoidheight` in the order of the
//!   schema's `wptType`, times equal to the run's UTC.
//!
//! `tests/data/ogckml22.xsd` is the OGC KML 2.2.0 schema (`ogckml22.xsd 2008-01-23`, © 2008 Open
//! Geospatial Consortium), as vendored by fastkml (github cleder/fastkml,
//! `fastkml/schema/ogckml22.xsd`, commit be0e01f), unchanged.

use landfix_io::export::{Track, TrackPoint, TrackTime, to_geojson, to_gpx, to_kml};
use std::collections::HashMap;

const KML_NS: &str = "http://www.opengis.net/kml/2.2";
const XSD_NS: &str = "http://www.w3.org/2001/XMLSchema";

/// NGA's EGM96 test point (−0.466744°, 0.0023°): N = 17.329 m (see `landfix_core::geoid`).
const NGA_LAT: f64 = -0.466_744;
const NGA_LON: f64 = 0.002_3;
const NGA_N_M: f64 = 17.329;

fn pt(t_s: f64, lat_deg: f64, lon_deg: f64, height_m: f64) -> TrackPoint {
    TrackPoint {
        t_s,
        lat_deg,
        lon_deg,
        height_m,
    }
}

/// Three tracks: a good one (with a NaN point and an out-of-range point inside), one with no
/// valid point at all, and a second good one.
fn tracks() -> Vec<Track> {
    vec![
        Track {
            name: "fused <extended> & \"paper\"".into(),
            points: vec![
                pt(0.0, NGA_LAT, NGA_LON, 100.0),
                pt(0.5, f64::NAN, NGA_LON, 100.0),
                pt(0.7, 91.0, NGA_LON, 100.0),
                pt(1.5, NGA_LAT + 1e-4, NGA_LON + 2e-4, 101.0),
                pt(2.25, NGA_LAT + 2e-4, NGA_LON + 4e-4, 102.0),
            ],
        },
        Track {
            name: "paper (needs GNSS course)".into(),
            points: vec![pt(0.0, f64::NAN, f64::NAN, f64::NAN)],
        },
        Track {
            name: "reference".into(),
            points: vec![
                pt(0.0, NGA_LAT, NGA_LON, 100.0),
                pt(2.0, NGA_LAT + 2e-4, NGA_LON + 4e-4, 102.0),
            ],
        },
    ]
}

/// 2018-08-02T16:14:48Z, the Unix time of a comma2k19 segment start.
const T0_UNIX_S: f64 = 1_533_226_488.0;

fn utc() -> TrackTime {
    TrackTime::utc(T0_UNIX_S, "test axis; UTC = t0 + t")
}

// ---------------------------------------------------------------------------------------------
// A reader of the XSD's content models: enough of XML Schema for KML 2.2's sequences.

/// One position of a flattened content model: the element names (local, KML namespace) that may
/// stand there (one for a plain element, several for a `choice` or a substitution-group head),
/// and whether the position repeats.
#[derive(Debug, Clone)]
struct Slot {
    refs: Vec<String>,
    repeats: bool,
}

struct Schema {
    /// element name → its type's local name.
    element_type: HashMap<String, String>,
    /// element name → the head of its substitution group.
    subst: HashMap<String, String>,
    /// complexType name → node id in the document.
    types: HashMap<String, roxmltree::NodeId>,
}

fn local(qname: &str) -> (&str, &str) {
    qname.split_once(':').unwrap_or(("", qname))
}

fn xsd_children<'a, 'i>(
    n: roxmltree::Node<'a, 'i>,
) -> impl Iterator<Item = roxmltree::Node<'a, 'i>> {
    n.children()
        .filter(|c| c.is_element() && c.tag_name().namespace() == Some(XSD_NS))
}

impl Schema {
    fn parse(doc: &roxmltree::Document) -> Self {
        let root = doc.root_element();
        let (mut element_type, mut subst, mut types) =
            (HashMap::new(), HashMap::new(), HashMap::new());
        for n in xsd_children(root) {
            let Some(name) = n.attribute("name") else {
                continue;
            };
            match n.tag_name().name() {
                "element" => {
                    if let Some(t) = n.attribute("type") {
                        element_type.insert(name.to_string(), local(t).1.to_string());
                    }
                    if let Some(g) = n.attribute("substitutionGroup") {
                        subst.insert(name.to_string(), local(g).1.to_string());
                    }
                }
                "complexType" => {
                    types.insert(name.to_string(), n.id());
                }
                _ => {}
            }
        }
        Self {
            element_type,
            subst,
            types,
        }
    }

    /// Does element `name` stand for `head` (itself, or a member of its substitution group,
    /// transitively)?
    fn stands_for(&self, name: &str, head: &str) -> bool {
        let mut n = name;
        for _ in 0..16 {
            if n == head {
                return true;
            }
            match self.subst.get(n) {
                Some(h) => n = h,
                None => return false,
            }
        }
        false
    }

    /// The flattened content model of a complex type: the base's slots, then the extension's.
    fn slots(&self, doc: &roxmltree::Document, type_name: &str) -> Vec<Slot> {
        let Some(id) = self.types.get(type_name) else {
            return Vec::new();
        };
        let node = doc.get_node(*id).unwrap();
        let mut out = Vec::new();
        for c in xsd_children(node) {
            match c.tag_name().name() {
                "complexContent" => {
                    for ext in xsd_children(c).filter(|e| e.tag_name().name() == "extension") {
                        out.extend(self.slots(doc, local(ext.attribute("base").unwrap()).1));
                        for g in xsd_children(ext) {
                            collect(g, &mut out);
                        }
                    }
                }
                _ => collect(c, &mut out),
            }
        }
        out
    }
}

/// Append the slots of a `sequence` / `choice` / `element` particle.
fn collect(n: roxmltree::Node, out: &mut Vec<Slot>) {
    let unbounded = |n: roxmltree::Node| n.attribute("maxOccurs") == Some("unbounded");
    match n.tag_name().name() {
        "sequence" => {
            for c in xsd_children(n) {
                collect(c, out);
            }
        }
        "choice" => {
            let mut inner = Vec::new();
            for c in xsd_children(n) {
                collect(c, &mut inner);
            }
            out.push(Slot {
                refs: inner.iter().flat_map(|s| s.refs.clone()).collect(),
                repeats: unbounded(n) || inner.iter().any(|s| s.repeats),
            });
        }
        "element" => {
            // Only KML-namespace references can match our elements (atom:, xal:, gx: cannot).
            let r = n.attribute("ref").map(local);
            out.push(Slot {
                refs: match r {
                    Some(("kml", name)) => vec![name.to_string()],
                    Some(_) => Vec::new(),
                    None => vec![n.attribute("name").unwrap_or_default().to_string()],
                },
                repeats: unbounded(n),
            });
        }
        _ => {}
    }
}

/// Check every element of `node`'s subtree against the schema: each child must fit a slot of
/// its parent's content model, slots in order, a slot used twice only if it repeats. Returns
/// the number of elements checked.
fn check_order(schema: &Schema, xsd: &roxmltree::Document, node: roxmltree::Node) -> usize {
    let name = node.tag_name().name();
    let mut checked = 1;
    let kids: Vec<_> = node.children().filter(|c| c.is_element()).collect();
    if !kids.is_empty() {
        let ty = schema
            .element_type
            .get(name)
            .unwrap_or_else(|| panic!("<{name}> is not a KML 2.2 element"));
        let slots = schema.slots(xsd, ty);
        let mut at = 0usize;
        let mut used_at: Option<usize> = None;
        for k in &kids {
            let kn = k.tag_name().name();
            assert_eq!(k.tag_name().namespace(), Some(KML_NS), "<{kn}> namespace");
            let fits = |s: &Slot| s.refs.iter().any(|r| schema.stands_for(kn, r));
            let i = (at..slots.len())
                .find(|&i| fits(&slots[i]))
                .unwrap_or_else(|| {
                    panic!("<{kn}> inside <{name}> ({ty}) is out of the schema's order or not allowed there")
                });
            if used_at == Some(i) {
                assert!(slots[i].repeats, "<{kn}> repeated inside <{name}>");
            }
            used_at = Some(i);
            at = i;
        }
    }
    for k in kids {
        checked += check_order(schema, xsd, k);
    }
    checked
}

fn xsd_text() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/ogckml22.xsd"
    ))
    .unwrap()
}

#[test]
fn kml_follows_the_kml22_schema_order() {
    let xsd_src = xsd_text();
    let xsd = roxmltree::Document::parse(&xsd_src).unwrap();
    let schema = Schema::parse(&xsd);
    // The reader itself: the Document's model has its features after the style selectors.
    let doc_slots = schema.slots(&xsd, "DocumentType");
    let pos = |e: &str| {
        doc_slots
            .iter()
            .position(|s| s.refs.iter().any(|r| schema.stands_for(e, r)))
            .unwrap()
    };
    assert!(pos("name") < pos("description"));
    assert!(pos("Style") < pos("Placemark"), "{doc_slots:?}");

    // The checker has teeth: the old layout (each Style just before its own Placemark) fails.
    let old = format!(
        "<kml xmlns=\"{KML_NS}\"><Document><Style id=\"a\"/><Placemark><name>a</name></Placemark>\
         <Style id=\"b\"/><Placemark><name>b</name></Placemark></Document></kml>"
    );
    let old_doc = roxmltree::Document::parse(&old).unwrap();
    let caught = std::panic::catch_unwind(|| check_order(&schema, &xsd, old_doc.root_element()));
    assert!(
        caught.is_err(),
        "a Style after a Placemark must be rejected"
    );

    for time in [utc(), TrackTime::relative("test axis")] {
        let text = to_kml(&tracks(), &time);
        let doc = roxmltree::Document::parse(&text).expect("well-formed KML");
        let root = doc.root_element();
        assert_eq!(root.tag_name().name(), "kml");
        assert_eq!(root.tag_name().namespace(), Some(KML_NS));
        let n = check_order(&schema, &xsd, root);
        assert!(n > 20, "{n} elements checked");

        let document = root.first_element_child().unwrap();
        let names: Vec<&str> = document
            .children()
            .filter(|c| c.is_element())
            .map(|c| c.tag_name().name())
            .collect();
        let first_pm = names.iter().position(|n| *n == "Placemark").unwrap();
        let last_style = names.iter().rposition(|n| *n == "Style").unwrap();
        assert!(last_style < first_pm, "{names:?}");
        // The track without valid points is omitted, the others kept with escaped names.
        let pms: Vec<_> = document
            .children()
            .filter(|c| c.has_tag_name((KML_NS, "Placemark")))
            .collect();
        let pm_names: Vec<&str> = pms
            .iter()
            .map(|p| p.first_element_child().unwrap().text().unwrap())
            .collect();
        assert_eq!(pm_names, ["fused <extended> & \"paper\"", "reference"]);
        // Coordinates: lon,lat,alt with alt above the geoid (h − N, N = 17.329 m at the NGA
        // point; the bound is the 15′ grid's 6 cm at that point + the 1 mm print).
        let coords = pms[0]
            .descendants()
            .find(|d| d.has_tag_name((KML_NS, "coordinates")))
            .unwrap()
            .text()
            .unwrap();
        let tuples: Vec<Vec<f64>> = coords
            .split_whitespace()
            .map(|t| t.split(',').map(|v| v.parse().unwrap()).collect())
            .collect();
        assert_eq!(tuples.len(), 3, "NaN and out-of-range points dropped");
        assert!((tuples[0][0] - NGA_LON).abs() < 1e-8 && (tuples[0][1] - NGA_LAT).abs() < 1e-8);
        assert!(
            (100.0 - tuples[0][2] - NGA_N_M).abs() < 0.07,
            "{}",
            tuples[0][2]
        );
        // TimeSpan only with absolute time, and then the run's UTC.
        let span = pms[0]
            .descendants()
            .find(|d| d.has_tag_name((KML_NS, "begin")));
        match time.t0_unix_s {
            Some(t0) => {
                let begin = parse_iso8601_utc(span.unwrap().text().unwrap());
                assert_eq!(begin, t0);
            }
            None => assert!(span.is_none()),
        }
    }
}

// ---------------------------------------------------------------------------------------------

/// Days from 1970-01-01 of a civil date (Howard Hinnant's algorithm, written out here so the test
/// does not use the crate's own calendar code).
fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// `YYYY-MM-DDThh:mm:ss[.fff]Z` → Unix seconds; panics on anything else (UTC only).
fn parse_iso8601_utc(s: &str) -> f64 {
    let b = s.as_bytes();
    assert!(b.len() >= 20 && s.ends_with('Z'), "not ISO-8601 UTC: {s}");
    assert_eq!(
        (b[4], b[7], b[10], b[13], b[16]),
        (b'-', b'-', b'T', b':', b':'),
        "{s}"
    );
    let num = |r: std::ops::Range<usize>| -> i64 { s[r].parse().unwrap() };
    let (mo, d, h, mi) = (num(5..7), num(8..10), num(11..13), num(14..16));
    assert!(
        (1..=12).contains(&mo) && (1..=31).contains(&d) && h < 24 && mi < 60,
        "{s}"
    );
    let sec: f64 = s[17..s.len() - 1].parse().unwrap();
    assert!((0.0..60.0).contains(&sec), "{s}");
    (days_from_civil(num(0..4), mo, d) * 86_400 + h * 3600 + mi * 60) as f64 + sec
}

#[test]
fn iso8601_reader_agrees_with_a_known_date() {
    // 2018-08-02 is 17745 days after 1970-01-01 (365·48 + 12 leap days + 213 days into 2018).
    assert_eq!(days_from_civil(2018, 8, 2), 17_745);
    assert_eq!(parse_iso8601_utc("1970-01-01T00:00:00.000Z"), 0.0);
    assert_eq!(parse_iso8601_utc("2018-08-02T16:14:48.000Z"), T0_UNIX_S);
}

#[test]
fn gpx_points_all_carry_utc_time_in_schema_order() {
    // gpx.xsd 1.1, wptType: ele, time, magvar, geoidheight, name, cmt, desc, ... (in this order).
    const WPT_ORDER: [&str; 5] = ["ele", "time", "magvar", "geoidheight", "name"];
    for time in [utc(), TrackTime::relative("test axis")] {
        let text = to_gpx(&tracks(), &time);
        let doc = roxmltree::Document::parse(&text).expect("well-formed GPX");
        let gpx = doc.root_element();
        assert_eq!(gpx.attribute("version"), Some("1.1"));
        let first = gpx.first_element_child().unwrap();
        assert_eq!(first.tag_name().name(), "metadata", "metadata comes first");
        let desc = first.first_element_child().unwrap().text().unwrap();
        assert_eq!(desc.contains("no absolute time"), time.t0_unix_s.is_none());
        let trks: Vec<_> = gpx.children().filter(|c| c.has_tag_name("trk")).collect();
        assert_eq!(trks.len(), 2, "the track without valid points is omitted");
        // (t, ellipsoidal height) of the valid points of each kept track.
        let expect = [
            [(0.0, 100.0), (1.5, 101.0), (2.25, 102.0)].as_slice(),
            &[(0.0, 100.0), (2.0, 102.0)],
        ];
        for (trk, ts) in trks.iter().zip(expect) {
            let pts: Vec<_> = trk
                .descendants()
                .filter(|d| d.has_tag_name("trkpt"))
                .collect();
            assert_eq!(pts.len(), ts.len());
            for (p, &(t, h)) in pts.iter().zip(ts) {
                let kids: Vec<&str> = p
                    .children()
                    .filter(|c| c.is_element())
                    .map(|c| c.tag_name().name())
                    .collect();
                assert_eq!(kids, ["ele", "time", "geoidheight"]);
                let order: Vec<usize> = kids
                    .iter()
                    .map(|k| WPT_ORDER.iter().position(|w| w == k).unwrap())
                    .collect();
                assert!(order.windows(2).all(|w| w[0] < w[1]));
                let txt = |n: &str| {
                    p.children()
                        .find(|c| c.has_tag_name(n))
                        .unwrap()
                        .text()
                        .unwrap()
                };
                let got = parse_iso8601_utc(txt("time"));
                assert!((got - (time.t0_unix_s.unwrap_or(0.0) + t)).abs() < 1e-6);
                let lat: f64 = p.attribute("lat").unwrap().parse().unwrap();
                let ele: f64 = txt("ele").parse().unwrap();
                let n: f64 = txt("geoidheight").parse().unwrap();
                assert!((-90.0..=90.0).contains(&lat));
                // ele + geoidheight is the ellipsoidal height, to the print: 0.5 mm + 5 mm.
                assert!((ele + n - h).abs() < 0.006, "{ele} + {n} vs {h}");
                assert!((n - NGA_N_M).abs() < 0.1, "{n}");
            }
        }
    }
}

#[test]
fn geojson_follows_rfc7946_geometry_rules() {
    let text = to_geojson(&tracks(), &utc());
    // serde_json, not the geojson crate that wrote it.
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["type"], "FeatureCollection");
    let feats = v["features"].as_array().unwrap();
    let names: Vec<&str> = feats
        .iter()
        .map(|f| f["properties"]["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["fused <extended> & \"paper\"", "reference"]);
    for f in feats {
        assert_eq!(f["type"], "Feature");
        assert_eq!(f["geometry"]["type"], "LineString");
        let c = f["geometry"]["coordinates"].as_array().unwrap();
        assert!(c.len() >= 2, "RFC 7946 3.1.4: two or more positions");
        for p in c {
            let p: Vec<f64> = p
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().expect("a JSON number (no NaN)"))
                .collect();
            assert!(p.len() == 2 || p.len() == 3);
            assert!((-180.0..=180.0).contains(&p[0]) && (-90.0..=90.0).contains(&p[1]));
        }
        // Longitude first (RFC 7946 §3.1.1), ellipsoidal height third (§4).
        assert_eq!(c[0][0].as_f64(), Some(NGA_LON));
        assert_eq!(c[0][1].as_f64(), Some(NGA_LAT));
        assert_eq!(c[0][2].as_f64(), Some(100.0));
        let start = f["properties"]["t_start_utc"].as_str().unwrap();
        assert_eq!(parse_iso8601_utc(start), T0_UNIX_S);
    }
    // No valid track at all: an empty collection, still valid.
    let empty = to_geojson(&tracks()[1..2], &utc());
    let v: serde_json::Value = serde_json::from_str(&empty).unwrap();
    assert_eq!(v["features"].as_array().map(Vec::len), Some(0));
}
