//! The Foxglove and ROS 2 channels of a recording, checked with readers and texts we did not
//! write: the vendored schemas are the published files (git blob ids), the ROS 2 schema text is
//! rosbag2's concatenation of those files, the CDR decodes with the independent `cdr` crate into
//! serde structs written from the published `.msg` files, the JSON messages satisfy the
//! published Foxglove JSON schemas, and the file reads back with the `mcap` crate's reader.

use landfix_core::{Solution, Status};
use landfix_io::record::{McapRecorder, RecItem};
use landfix_io::viz::{self, CHANNELS, View, ros2_schema};
use serde_json::Value;
use std::collections::BTreeMap;

mod ros2_msgs;
use ros2_msgs::{NavSatFix, Odometry, TfMessage, solution};

const CRATE: &str = env!("CARGO_MANIFEST_DIR");

/// Git's blob id of a file: SHA-1 of `blob LEN\0` + bytes.
fn git_blob_id(bytes: &[u8]) -> String {
    use sha1::Digest;
    let mut h = sha1::Sha1::new();
    h.update(format!("blob {}\0", bytes.len()).as_bytes());
    h.update(bytes);
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// `(path under schemas/, upstream blob id)` from the tables of `schemas/PROVENANCE.md`.
fn provenance() -> Vec<(String, String)> {
    let text = std::fs::read_to_string(format!("{CRATE}/schemas/PROVENANCE.md")).unwrap();
    text.lines()
        .filter_map(|l| {
            let cells: Vec<&str> = l.split('|').map(|c| c.trim().trim_matches('`')).collect();
            (cells.len() == 4 && cells[2].len() == 40).then(|| (cells[1].into(), cells[2].into()))
        })
        .collect()
}

#[test]
fn vendored_schemas_are_the_published_files() {
    let listed = provenance();
    assert_eq!(listed.len(), 18, "{listed:?}");
    for (path, id) in &listed {
        let bytes = std::fs::read(format!("{CRATE}/schemas/{path}")).unwrap();
        assert_eq!(
            &git_blob_id(&bytes),
            id,
            "{path} differs from the published file"
        );
    }
    // Every vendored file is listed (nothing unaccounted for under foxglove/ and ros2/).
    let mut on_disk = Vec::new();
    let mut stack = vec![
        format!("{CRATE}/schemas/foxglove"),
        format!("{CRATE}/schemas/ros2"),
    ];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p.display().to_string());
            } else {
                let rel = p.strip_prefix(format!("{CRATE}/schemas/")).unwrap();
                on_disk.push(rel.display().to_string());
            }
        }
    }
    for f in &on_disk {
        assert!(
            listed.iter().any(|(p, _)| p == f),
            "{f} not in PROVENANCE.md"
        );
    }
    // The schemas the channels carry are these files, byte for byte.
    assert_eq!(
        viz::schema_text(View::LocationFix),
        read("foxglove/LocationFix.json")
    );
    assert_eq!(
        viz::schema_text(View::PoseInFrame),
        read("foxglove/PoseInFrame.json")
    );
    assert_eq!(
        viz::schema_text(View::FrameTransform),
        read("foxglove/FrameTransform.json")
    );
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(format!("{CRATE}/schemas/{rel}")).unwrap()
}

/// The vendored `.msg` text of `pkg/Type`.
fn msg_file(name: &str) -> String {
    let (pkg, ty) = name.split_once('/').unwrap();
    read(&format!("ros2/{pkg}/msg/{ty}.msg"))
}

/// rosbag2 order, derived by hand from `get_full_text` (depth first; dependencies of each
/// definition in sorted order; each type once).
#[test]
fn ros2_schema_texts_are_rosbag2_concatenations_of_the_published_msg_files() {
    let cases = [
        (
            "nav_msgs/msg/Odometry",
            "nav_msgs/Odometry",
            vec![
                "geometry_msgs/PoseWithCovariance",
                "geometry_msgs/Pose",
                "geometry_msgs/Point",
                "geometry_msgs/Quaternion",
                "geometry_msgs/TwistWithCovariance",
                "geometry_msgs/Twist",
                "geometry_msgs/Vector3",
                "std_msgs/Header",
                "builtin_interfaces/Time",
            ],
        ),
        (
            "sensor_msgs/msg/NavSatFix",
            "sensor_msgs/NavSatFix",
            vec![
                "sensor_msgs/NavSatStatus",
                "std_msgs/Header",
                "builtin_interfaces/Time",
            ],
        ),
        (
            // TFMessage's one field names its type qualified; TransformStamped's `Transform` is
            // qualified with geometry_msgs; sorted: geometry_msgs/Transform < std_msgs/Header.
            "tf2_msgs/msg/TFMessage",
            "tf2_msgs/TFMessage",
            vec![
                "geometry_msgs/TransformStamped",
                "geometry_msgs/Transform",
                "geometry_msgs/Quaternion",
                "geometry_msgs/Vector3",
                "std_msgs/Header",
                "builtin_interfaces/Time",
            ],
        ),
    ];
    for (root, root_file, deps) in cases {
        let text = ros2_schema::full_text(root);
        let sep = format!("\n{}", ros2_schema::DELIMITER);
        assert_eq!(ros2_schema::DELIMITER.len(), 81);
        let mut parts = text.split(sep.as_str());
        assert_eq!(parts.next().unwrap(), msg_file(root_file), "{root}: main");
        let mut seen = Vec::new();
        for part in parts {
            let (head, body) = part.split_once('\n').unwrap();
            let name = head.strip_prefix("MSG: ").expect(head);
            assert_eq!(body, msg_file(name), "{root}: section {name}");
            seen.push(name.to_string());
        }
        assert_eq!(seen, deps, "{root}");
    }
}

const UNIX_NS: u64 = 1_765_000_000_123_456_789;

#[test]
fn cdr_decodes_with_an_independent_decoder() {
    let s = solution();
    let frames = viz::Frames::DEFAULT;
    let odo: Odometry = cdr::deserialize(&viz::cdr::odometry(&s, UNIX_NS, frames)).unwrap();
    assert_eq!(
        (odo.header.stamp.sec, odo.header.stamp.nanosec),
        (1_765_000_000, 123_456_789)
    );
    assert_eq!(odo.header.frame_id, "map");
    assert_eq!(odo.child_frame_id, "base_link");
    let p = &odo.pose.pose.position;
    assert_eq!((p.x, p.y, p.z), (s.east_m, s.north_m, s.up_m));
    let q = &odo.pose.pose.orientation;
    // Rotation about Up by yaw: the base's forward axis (1,0,0) maps to (cos yaw, sin yaw, 0).
    let fwd_x = 1.0 - 2.0 * (q.y * q.y + q.z * q.z);
    let fwd_y = 2.0 * (q.x * q.y + q.w * q.z);
    assert!((fwd_x - s.yaw_rad.cos()).abs() < 1e-12 && (fwd_y - s.yaw_rad.sin()).abs() < 1e-12);
    let c = &odo.pose.covariance;
    let (ee, nn, uu) = (0.8 * 0.8, 0.6 * 0.6, 1.2 * 1.2); // σ² as the encoder squares them
    assert_eq!(
        [c[0][0], c[0][1], c[1][0], c[1][1], c[2][2]],
        [ee, 0.12, 0.12, nn, uu]
    );
    assert!((c[5][5] - 0.0004).abs() < 1e-15);
    assert_eq!(odo.twist.twist.linear.x, 6.0);
    assert_eq!(odo.twist.twist.angular.z, 0.05);
    assert!((odo.twist.covariance[0][0] - 0.01).abs() < 1e-15);

    let fix: NavSatFix = cdr::deserialize(&viz::cdr::nav_sat_fix(&s, UNIX_NS, frames)).unwrap();
    assert_eq!(fix.header.frame_id, "base_link");
    assert_eq!((fix.status.status, fix.status.service), (0, 0));
    assert_eq!(
        (fix.latitude, fix.longitude, fix.altitude),
        (s.lat_deg, s.lon_deg, 35.0)
    );
    assert_eq!(
        fix.position_covariance,
        [ee, 0.12, 0.0, 0.12, nn, 0.0, 0.0, 0.0, uu]
    );
    assert_eq!(fix.position_covariance_type, 3);

    // Other frame ids land where the .msg files put them.
    let other = viz::Frames {
        map: "odom",
        base: "base_footprint",
    };
    let tf: TfMessage = cdr::deserialize(&viz::cdr::tf_message(&s, UNIX_NS, other)).unwrap();
    assert_eq!(tf.transforms.len(), 1);
    let t = &tf.transforms[0];
    assert_eq!(
        (t.header.stamp.sec, t.header.stamp.nanosec),
        (1_765_000_000, 123_456_789)
    );
    assert_eq!(
        (t.header.frame_id.as_str(), t.child_frame_id.as_str()),
        ("odom", "base_footprint")
    );
    let p = &t.transform.translation;
    assert_eq!((p.x, p.y, p.z), (s.east_m, s.north_m, s.up_m));
    let q = &t.transform.rotation;
    assert_eq!((q.x, q.y), (0.0, 0.0));
    assert!((q.z - 1.0f64.sin()).abs() < 1e-15 && (q.w - 1.0f64.cos()).abs() < 1e-15); // yaw 2 rad
    let odo: Odometry = cdr::deserialize(&viz::cdr::odometry(&s, UNIX_NS, other)).unwrap();
    assert_eq!(
        (odo.header.frame_id.as_str(), odo.child_frame_id.as_str()),
        ("odom", "base_footprint")
    );
}

/// A JSON-schema check of the keywords the published Foxglove schemas use (type, properties,
/// required, items, min/maxItems, minimum, maximum, oneOf of consts). Returns the first problem.
fn check(schema: &Value, v: &Value, at: &str) -> Result<(), String> {
    if let Some(alts) = schema["oneOf"].as_array() {
        return alts
            .iter()
            .any(|a| &a["const"] == v)
            .then_some(())
            .ok_or(format!("{at}: {v} not one of the consts"));
    }
    let ty = schema["type"].as_str().unwrap_or("");
    let ok = match ty {
        "object" => v.is_object(),
        "array" => v.is_array(),
        "number" => v.is_number(),
        "integer" => v.is_u64() || v.is_i64(),
        "string" => v.is_string(),
        other => return Err(format!("{at}: schema type {other:?} not handled")),
    };
    if !ok {
        return Err(format!("{at}: {v} is not {ty}"));
    }
    if let Some(min) = schema["minimum"].as_f64()
        && v.as_f64().unwrap() < min
    {
        return Err(format!("{at}: below minimum"));
    }
    if let Some(max) = schema["maximum"].as_f64()
        && v.as_f64().unwrap() > max
    {
        return Err(format!("{at}: above maximum"));
    }
    if ty == "array" {
        let a = v.as_array().unwrap();
        let n = a.len() as u64;
        if schema["minItems"].as_u64().is_some_and(|m| n < m)
            || schema["maxItems"].as_u64().is_some_and(|m| n > m)
        {
            return Err(format!("{at}: {n} items"));
        }
        for (i, x) in a.iter().enumerate() {
            check(&schema["items"], x, &format!("{at}[{i}]"))?;
        }
    }
    if ty == "object" {
        let props = schema["properties"].as_object().unwrap();
        for r in schema["required"].as_array().into_iter().flatten() {
            if v.get(r.as_str().unwrap()).is_none() {
                return Err(format!("{at}: missing required {r}"));
            }
        }
        for (k, x) in v.as_object().unwrap() {
            let sub = props.get(k).ok_or(format!("{at}.{k}: not in the schema"))?;
            check(sub, x, &format!("{at}.{k}"))?;
        }
    }
    Ok(())
}

#[test]
fn json_messages_satisfy_the_published_schemas() {
    let s = solution();
    let cases = [
        (View::LocationFix, viz::location_fix(&s, UNIX_NS)),
        (View::PoseInFrame, viz::pose_in_frame(&s, UNIX_NS)),
        (View::FrameTransform, viz::frame_transform(&s, UNIX_NS)),
        (View::Solution, serde_json::to_vec(&s).unwrap()),
    ];
    for (view, bytes) in cases {
        let schema: Value = serde_json::from_str(&viz::schema_text(view)).unwrap();
        let msg: Value = serde_json::from_slice(&bytes).unwrap();
        check(&schema, &msg, CHANNELS[view as usize].schema_name).unwrap();
    }
    // The checker is not vacuous: a missing field, a wrong type and a bad covariance type fail.
    let schema: Value = serde_json::from_str(&viz::schema_text(View::LocationFix)).unwrap();
    let good: Value = serde_json::from_slice(&viz::location_fix(&s, UNIX_NS)).unwrap();
    for (key, bad) in [
        ("latitude", Value::Null),
        ("position_covariance", serde_json::json!([1.0, 2.0])),
        ("position_covariance_type", serde_json::json!(7)),
        ("frame_id", serde_json::json!(3)),
    ] {
        let mut m = good.clone();
        m[key] = bad;
        assert!(check(&schema, &m, "x").is_err(), "{key}");
    }
    let mut m = good.clone();
    m.as_object_mut().unwrap().remove("altitude");
    assert!(check(&schema, &m, "x").is_err());
    // Solution schema lists exactly the fields serde writes (adding a field to Solution without
    // the schema fails here).
    let sol_schema: Value = serde_json::from_str(viz::SOLUTION_SCHEMA).unwrap();
    let sol: Value = serde_json::to_value(s).unwrap();
    let keys = |v: &Value| {
        let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
        k.sort();
        k
    };
    assert_eq!(keys(&sol_schema["properties"]), keys(&sol));
    assert_eq!(
        keys(&sol_schema["properties"]["rejected"]["properties"]),
        keys(&sol["rejected"])
    );
    // The LocationFix content: ENU covariance, heading clockwise from North in radians.
    assert_eq!(good["timestamp"]["sec"], 1_765_000_000u64);
    assert_eq!(good["timestamp"]["nsec"], 123_456_789u64);
    assert!((good["heading"].as_f64().unwrap() - s.heading_deg.to_radians()).abs() < 1e-12);
    assert_eq!(good["position_covariance"][1], 0.12);
}

/// Solutions of a simulated drive through the engine (`landfix-sim` short scenario).
fn drive_solutions() -> Vec<Solution> {
    let sim = landfix_sim::simulate(&landfix_sim::Scenario::short_scenario(), 7).unwrap();
    landfix_core::engine::run(&landfix_core::config::Config::default(), &sim.samples).unwrap()
}

#[test]
fn recording_reads_back_with_the_mcap_reader() {
    let sols = drive_solutions();
    let with_pose = sols.iter().filter(|s| viz::has_pose(s)).count();
    assert!(with_pose > 100, "{with_pose} of {}", sols.len());
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("views.mcap");
    let origin = 1_765_000_000_000_000_000u64;
    let f = std::fs::File::create(&path).unwrap();
    let mut rec = McapRecorder::with_writer(std::io::BufWriter::new(f), None, &[], origin).unwrap();
    for s in &sols {
        let t_ns = (s.t_s * 1e9).round() as u64 + 2_000_000; // produced 2 ms after its epoch
        rec.write(&RecItem::Solution {
            t_ns,
            solution: Box::new(*s),
        })
        .unwrap();
    }
    let (w, n) = rec.finish_into_inner().unwrap();
    drop(w.into_inner().unwrap());
    assert_eq!(n as usize, sols.len() + 6 * with_pose);

    let bytes = std::fs::read(&path).unwrap();
    // Summary, indexes and CRCs (mcap's own checks).
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let stats = summary.stats.unwrap();
    assert_eq!(stats.message_count, n);
    assert_eq!(summary.channels.len(), 7);
    for ch in summary.channels.values() {
        let spec = CHANNELS.iter().find(|c| c.topic == ch.topic).unwrap();
        assert_eq!(ch.message_encoding, spec.message_encoding);
        let schema = ch.schema.as_ref().unwrap();
        assert_eq!(schema.name, spec.schema_name);
        assert_eq!(schema.encoding, spec.schema_encoding);
    }
    let mut per_topic: BTreeMap<String, u64> = BTreeMap::new();
    let mut last_fix = None;
    let mut first_log = None;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        *per_topic.entry(m.channel.topic.clone()).or_default() += 1;
        first_log.get_or_insert(m.log_time);
        // log_time = Unix origin + publish_time (monotonic), the message stamps the epoch.
        assert_eq!(m.log_time, origin + m.publish_time);
        if m.channel.topic == "/landfix/fix" {
            let fix: NavSatFix = cdr::deserialize(&m.data).unwrap();
            let stamp =
                fix.header.stamp.sec as u64 * 1_000_000_000 + u64::from(fix.header.stamp.nanosec);
            assert_eq!(
                m.log_time - stamp,
                2_000_000,
                "stamp = epoch, log = epoch + 2 ms"
            );
            last_fix = Some(fix);
        }
        if m.channel.topic == "/landfix/odom" {
            let _: Odometry = cdr::deserialize(&m.data).unwrap();
        }
        if m.channel.topic == "/tf" {
            let tf: TfMessage = cdr::deserialize(&m.data).unwrap();
            assert_eq!(tf.transforms.len(), 1);
        }
    }
    assert_eq!(per_topic["/landfix/solution"], sols.len() as u64);
    for t in [
        "/landfix/location",
        "/landfix/pose",
        "/landfix/tf",
        "/landfix/odom",
        "/landfix/fix",
        "/tf",
    ] {
        assert_eq!(per_topic[t], with_pose as u64, "{t}");
    }
    // The timeline reads the real date (2025-12-06), not 1970.
    assert!(first_log.unwrap() >= origin);
    let last = sols.iter().rev().find(|s| viz::has_pose(s)).unwrap();
    let fix = last_fix.unwrap();
    assert_eq!((fix.latitude, fix.longitude), (last.lat_deg, last.lon_deg));
}

#[test]
fn unix_time_of_an_epoch() {
    assert_eq!(
        viz::unix_ns_at(1_000_000_000_000_000_000, 1.5),
        1_000_000_001_500_000_000
    );
    assert_eq!(viz::unix_ns_at(5, -1.0), 0);
    assert_eq!(viz::unix_ns_at(7, f64::NAN), 7);
    // An invalid solution has no pose views, only its JSON.
    let mut s = solution();
    s.status = Status::Invalid;
    assert_eq!(viz::encode_all(&s, 0).len(), 1);
    s.status = Status::DeadReckoning;
    s.lat_deg = f64::NAN;
    assert_eq!(viz::encode_all(&s, 0).len(), 1);
}

/// The live view over loopback: connect with the Foxglove subprotocol, read `serverInfo` and
/// `advertise`, subscribe to the LocationFix channel, receive one message and check it. Bounded
/// in time by the socket's read time-out and a 10 s deadline.
#[test]
fn foxglove_websocket_serves_a_location_fix() {
    use tungstenite::client::IntoClientRequest;
    let server = viz::ws::WsServer::start("127.0.0.1:0".parse().unwrap()).unwrap();
    let addr = server.local_addr();
    assert!(addr.ip().is_loopback());
    let stream = std::net::TcpStream::connect(addr).unwrap();
    stream
        .set_read_timeout(Some(std::time::Duration::from_millis(100)))
        .unwrap();
    let mut req = format!("ws://{addr}").into_client_request().unwrap();
    req.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        "foxglove.websocket.v1".parse().unwrap(),
    );
    let (mut ws, resp) = tungstenite::client(req, stream).unwrap();
    assert_eq!(
        resp.headers()["sec-websocket-protocol"],
        "foxglove.websocket.v1"
    );
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
    let next_text = |ws: &mut tungstenite::WebSocket<std::net::TcpStream>| loop {
        assert!(std::time::Instant::now() < deadline, "timed out");
        match ws.read() {
            Ok(tungstenite::Message::Text(t)) => {
                return serde_json::from_str::<Value>(t.as_str()).unwrap();
            }
            Ok(_) => {}
            Err(e) if landfix_io::viz::ws::is_read_timeout(&e) => {}
            Err(e) => panic!("{e}"),
        }
    };
    let info = next_text(&mut ws);
    assert_eq!(info["op"], "serverInfo");
    let adv = next_text(&mut ws);
    assert_eq!(adv["op"], "advertise");
    let channels = adv["channels"].as_array().unwrap();
    assert_eq!(channels.len(), 7);
    let loc = channels
        .iter()
        .find(|c| c["schemaName"] == "foxglove.LocationFix")
        .unwrap();
    assert_eq!(loc["encoding"], "json");
    assert_eq!(loc["schemaEncoding"], "jsonschema");
    assert_eq!(loc["schema"].as_str().unwrap(), viz::LOCATION_FIX_SCHEMA);
    let odom = channels
        .iter()
        .find(|c| c["topic"] == "/landfix/odom")
        .unwrap();
    assert_eq!(
        (odom["encoding"].as_str(), odom["schemaEncoding"].as_str()),
        (Some("cdr"), Some("ros2msg"))
    );
    let sub = serde_json::json!({"op": "subscribe", "subscriptions": [{"id": 42, "channelId": loc["id"]}]});
    ws.send(tungstenite::Message::text(sub.to_string()))
        .unwrap();
    let s = solution();
    let frame = loop {
        assert!(std::time::Instant::now() < deadline, "no message");
        // The subscription is processed asynchronously: publish until a frame arrives.
        server.publish(&s, UNIX_NS, UNIX_NS + 2_000_000);
        match ws.read() {
            Ok(tungstenite::Message::Binary(b)) => break b,
            Ok(_) => {}
            Err(e) if landfix_io::viz::ws::is_read_timeout(&e) => {}
            Err(e) => panic!("{e}"),
        }
    };
    assert_eq!(frame[0], 0x01, "message data opcode");
    assert_eq!(u32::from_le_bytes(frame[1..5].try_into().unwrap()), 42);
    assert_eq!(
        u64::from_le_bytes(frame[5..13].try_into().unwrap()),
        UNIX_NS + 2_000_000
    );
    let msg: Value = serde_json::from_slice(&frame[13..]).unwrap();
    let schema: Value = serde_json::from_str(viz::LOCATION_FIX_SCHEMA).unwrap();
    check(&schema, &msg, "LocationFix").unwrap();
    assert_eq!(
        (msg["latitude"].as_f64(), msg["longitude"].as_f64()),
        (Some(s.lat_deg), Some(s.lon_deg))
    );
    let _ = ws.close(None);
    drop(server); // joins the accept and client threads
}
