//! The live Foxglove view (`[foxglove] bind`): a small server of the Foxglove WebSocket protocol
//! (v1: subprotocol `foxglove.sdk.v1`, or `foxglove.websocket.v1` as older Foxglove apps ask)
//! on the blocking `tungstenite` crate, with the channels of [`super::CHANNELS`].
//!
//! It is a **listening port** (the only one the daemon opens, and only when configured; the
//! default address is loopback). Protocol subset: the server sends `serverInfo` (no
//! capabilities) and `advertise` on connect; the client sends `subscribe` / `unsubscribe`; each
//! message goes out as a binary frame `0x01, subscription id u32 LE, log time u64 LE, payload`.
//! Anything else a client sends is ignored.
//!
//! The estimator never waits on a viewer: [`WsServer::publish`] offers each solution's messages
//! to a bounded queue per client with `try_send`; a slow client loses messages (counted), a
//! client whose socket stalls for [`WRITE_TIMEOUT`] is dropped.
//!
//! Memory is bounded whatever clients send: at most [`MAX_CLIENTS`] at once (a further
//! connection is closed at once, counted), a client message or frame over [`MAX_CLIENT_MESSAGE`]
//! closes that client (a `subscribe` is a few hundred bytes; unfinished 60 MB messages are not
//! buffered), and a client's unsent output is capped at [`MAX_CLIENT_WRITE_BUFFER`]. The total is
//! [`MAX_CLIENTS`] × ([`MAX_CLIENT_MESSAGE`] + the read buffer + [`MAX_CLIENT_WRITE_BUFFER`] +
//! [`CLIENT_QUEUE`] solutions) ≈ 16 MiB.

use crate::IoError;
use crate::viz::{CHANNELS, VIEWS, View, encode_all, schema_text};
use landfix_core::Solution;
use std::collections::HashMap;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tungstenite::Message;
use tungstenite::handshake::server::{ErrorResponse, Request, Response};

/// Subprotocols we speak, in order of preference.
pub const SUBPROTOCOLS: [&str; 2] = ["foxglove.sdk.v1", "foxglove.websocket.v1"];
/// A client whose socket does not take a frame for this long is dropped.
pub const WRITE_TIMEOUT: Duration = Duration::from_secs(2);
/// Messages queued per client (≈ 2 s of 100 Hz solutions).
pub const CLIENT_QUEUE: usize = 200;
/// Clients served at once; a further connection is closed at once (and counted).
pub const MAX_CLIENTS: usize = 8;
/// Largest message (and frame) a client may send, bytes: its `subscribe` requests are a few
/// hundred bytes; a larger one closes the client instead of being buffered.
pub const MAX_CLIENT_MESSAGE: usize = 64 * 1024;
/// Largest output buffered for one client, bytes (≈ 2 s of every channel at 100 Hz); a client
/// that does not read is closed when it is reached.
pub const MAX_CLIENT_WRITE_BUFFER: usize = 1 << 20;
/// Read buffer per client, bytes.
const READ_BUFFER: usize = 16 * 1024;
/// How often the accept loop and the client loops look at their stop flag and queue.
const POLL: Duration = Duration::from_millis(10);

/// One solution's messages: `(view, payload)` and the log time, shared by every client.
type Batch = Arc<(u64, Vec<(View, Vec<u8>)>)>;

/// Counters of the live view.
#[derive(Debug, Default)]
pub struct WsStats {
    /// Clients accepted.
    pub clients: AtomicU64,
    /// Batches a client's full queue did not take.
    pub dropped: AtomicU64,
    /// Connections closed at once because [`MAX_CLIENTS`] were being served.
    pub refused: AtomicU64,
}

/// A running server; stops (and joins its threads) when dropped.
pub struct WsServer {
    addr: SocketAddr,
    clients: Arc<Mutex<Vec<crossbeam_channel::Sender<Batch>>>>,
    stop: Arc<AtomicBool>,
    accept: Option<std::thread::JoinHandle<()>>,
    /// Live counters.
    pub stats: Arc<WsStats>,
}

impl WsServer {
    /// Listen on `bind` and start the accept thread.
    pub fn start(bind: SocketAddr) -> Result<Self, IoError> {
        let listener = TcpListener::bind(bind)
            .map_err(|e| IoError::Open(format!("[foxglove] bind {bind}"), e))?;
        listener.set_nonblocking(true)?;
        let addr = listener.local_addr()?;
        let clients = Arc::new(Mutex::new(Vec::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let stats = Arc::new(WsStats::default());
        let (c, s, st) = (clients.clone(), stop.clone(), stats.clone());
        let accept = std::thread::Builder::new()
            .name("landfix-foxglove".into())
            .spawn(move || accept_loop(&listener, &c, &s, &st))?;
        Ok(Self {
            addr,
            clients,
            stop,
            accept: Some(accept),
            stats,
        })
    }

    /// The server of a `[foxglove]` table, if there is one (logged with its address).
    pub fn start_configured(
        cfg: Option<&crate::config::FoxgloveConfig>,
    ) -> Result<Option<Self>, IoError> {
        let Some(c) = cfg else { return Ok(None) };
        let server = Self::start(c.bind)?;
        tracing::info!(addr = %server.local_addr(), "foxglove live view listening");
        Ok(Some(server))
    }

    /// The address actually bound (port 0 in `bind` picks a free one).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Offer one solution to every client: `epoch_unix_ns` for the message time stamps,
    /// `log_time_ns` for the frame header.
    pub fn publish(&self, s: &Solution, epoch_unix_ns: u64, log_time_ns: u64) {
        let Ok(mut clients) = self.clients.lock() else {
            return;
        };
        if clients.is_empty() {
            return;
        }
        let batch: Batch = Arc::new((log_time_ns, encode_all(s, epoch_unix_ns)));
        clients.retain(|tx| match tx.try_send(batch.clone()) {
            Ok(()) => true,
            Err(crossbeam_channel::TrySendError::Full(_)) => {
                self.stats.dropped.fetch_add(1, Ordering::Relaxed);
                true
            }
            Err(crossbeam_channel::TrySendError::Disconnected(_)) => false,
        });
    }
}

impl Drop for WsServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Ok(mut c) = self.clients.lock() {
            c.clear(); // client threads see their queue disconnected and close
        }
        if let Some(h) = self.accept.take() {
            let _ = h.join();
        }
    }
}

fn accept_loop(
    listener: &TcpListener,
    clients: &Mutex<Vec<crossbeam_channel::Sender<Batch>>>,
    stop: &AtomicBool,
    stats: &WsStats,
) {
    let mut threads = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((stream, peer)) => {
                threads.retain(|h: &std::thread::JoinHandle<()>| !h.is_finished());
                if threads.len() >= MAX_CLIENTS {
                    stats.refused.fetch_add(1, Ordering::Relaxed);
                    tracing::warn!(%peer, "foxglove client refused: {MAX_CLIENTS} already served");
                    drop(stream);
                    continue;
                }
                let (tx, rx) = crossbeam_channel::bounded(CLIENT_QUEUE);
                match std::thread::Builder::new()
                    .name("landfix-foxglove-client".into())
                    .spawn(move || {
                        if let Err(e) = serve_client(stream, &rx) {
                            tracing::info!(%peer, error = %e, "foxglove client closed");
                        }
                    }) {
                    Ok(h) => {
                        threads.push(h);
                        stats.clients.fetch_add(1, Ordering::Relaxed);
                        if let Ok(mut c) = clients.lock() {
                            c.push(tx);
                        }
                        tracing::info!(%peer, "foxglove client connected");
                    }
                    Err(e) => tracing::warn!(error = %e, "foxglove client thread"),
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => std::thread::sleep(POLL),
            Err(e) => {
                tracing::warn!(error = %e, "foxglove accept");
                std::thread::sleep(POLL);
            }
        }
        threads.retain(|h| !h.is_finished());
    }
    for h in threads {
        let _ = h.join();
    }
}

/// The subprotocol to answer with, from the client's `Sec-WebSocket-Protocol` header.
fn choose_subprotocol(req: &Request) -> Option<&'static str> {
    let offered: Vec<String> = req
        .headers()
        .get_all("sec-websocket-protocol")
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(',').map(|p| p.trim().to_string()))
        .collect();
    SUBPROTOCOLS
        .into_iter()
        .find(|p| offered.iter().any(|o| o == p))
}

/// The `advertise` message of every channel (channel id = index + 1).
pub fn advertise_json() -> String {
    let channels: Vec<serde_json::Value> = VIEWS
        .iter()
        .map(|v| {
            let c = CHANNELS[*v as usize];
            serde_json::json!({
                "id": *v as u64 + 1,
                "topic": c.topic,
                "encoding": c.message_encoding,
                "schemaName": c.schema_name,
                "schemaEncoding": c.schema_encoding,
                "schema": schema_text(*v),
            })
        })
        .collect();
    serde_json::json!({"op": "advertise", "channels": channels}).to_string()
}

fn serve_client(
    stream: TcpStream,
    rx: &crossbeam_channel::Receiver<Batch>,
) -> Result<(), tungstenite::Error> {
    stream.set_nonblocking(false)?;
    stream.set_write_timeout(Some(WRITE_TIMEOUT))?;
    stream.set_read_timeout(Some(WRITE_TIMEOUT))?;
    let callback = |req: &Request, mut res: Response| -> Result<Response, ErrorResponse> {
        match choose_subprotocol(req) {
            Some(p) => {
                res.headers_mut().insert(
                    "sec-websocket-protocol",
                    tungstenite::http::HeaderValue::from_static(p),
                );
                Ok(res)
            }
            None => {
                let mut r = ErrorResponse::new(Some(format!(
                    "expected Sec-WebSocket-Protocol {}",
                    SUBPROTOCOLS.join(" or ")
                )));
                *r.status_mut() = tungstenite::http::StatusCode::BAD_REQUEST;
                Err(r)
            }
        }
    };
    let config = tungstenite::protocol::WebSocketConfig::default()
        .read_buffer_size(READ_BUFFER)
        .write_buffer_size(64 * 1024)
        .max_message_size(Some(MAX_CLIENT_MESSAGE))
        .max_frame_size(Some(MAX_CLIENT_MESSAGE))
        .max_write_buffer_size(MAX_CLIENT_WRITE_BUFFER);
    let mut ws = tungstenite::accept_hdr_with_config(stream, callback, Some(config)).map_err(
        |e| match e {
            tungstenite::HandshakeError::Failure(e) => e,
            tungstenite::HandshakeError::Interrupted(_) => {
                tungstenite::Error::Io(std::io::ErrorKind::TimedOut.into())
            }
        },
    )?;
    ws.get_ref().set_read_timeout(Some(POLL))?;
    let info = serde_json::json!({
        "op": "serverInfo",
        "name": concat!("landfix ", env!("CARGO_PKG_VERSION")),
        "capabilities": [],
    });
    ws.send(Message::text(info.to_string()))?;
    ws.send(Message::text(advertise_json()))?;
    // channel id → subscription id
    let mut subs: HashMap<u64, u32> = HashMap::new();
    loop {
        match ws.read() {
            Ok(Message::Text(t)) => on_client_text(t.as_str(), &mut subs),
            Ok(Message::Close(_)) => return Ok(()),
            Ok(_) => {}
            Err(e) if is_read_timeout(&e) => {}
            Err(e) => return Err(e),
        }
        loop {
            let batch = match rx.try_recv() {
                Ok(b) => b,
                Err(crossbeam_channel::TryRecvError::Empty) => break,
                Err(crossbeam_channel::TryRecvError::Disconnected) => {
                    let _ = ws.close(None);
                    let _ = ws.flush();
                    return Ok(());
                }
            };
            let (log_time, msgs) = &*batch;
            for (view, data) in msgs {
                if let Some(sub) = subs.get(&(*view as u64 + 1)) {
                    let mut frame = Vec::with_capacity(13 + data.len());
                    frame.push(0x01);
                    frame.extend_from_slice(&sub.to_le_bytes());
                    frame.extend_from_slice(&log_time.to_le_bytes());
                    frame.extend_from_slice(data);
                    ws.write(Message::binary(frame))?;
                }
            }
        }
        ws.flush()?;
    }
}

/// `subscribe` / `unsubscribe` from a client (others ignored).
fn on_client_text(text: &str, subs: &mut HashMap<u64, u32>) {
    let Ok(v) = serde_json::from_str::<serde_json::Value>(text) else {
        return;
    };
    match v["op"].as_str() {
        Some("subscribe") => {
            for s in v["subscriptions"].as_array().into_iter().flatten() {
                if let (Some(id), Some(ch)) = (s["id"].as_u64(), s["channelId"].as_u64())
                    && let Ok(id) = u32::try_from(id)
                    && (1..=VIEWS.len() as u64).contains(&ch)
                {
                    subs.insert(ch, id);
                }
            }
        }
        Some("unsubscribe") => {
            for id in v["subscriptionIds"].as_array().into_iter().flatten() {
                if let Some(id) = id.as_u64() {
                    subs.retain(|_, s| u64::from(*s) != id);
                }
            }
        }
        _ => {}
    }
}

/// A blocking read that only timed out (`set_read_timeout`): not an error, read again.
pub fn is_read_timeout(e: &tungstenite::Error) -> bool {
    matches!(e, tungstenite::Error::Io(io) if matches!(
        io.kind(),
        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{Read, Write};
    use std::time::Instant;

    /// Read until the server closes (EOF or reset) within `limit`; false on a time-out.
    fn closed_within(s: &mut TcpStream, limit: Duration) -> bool {
        let t0 = Instant::now();
        let mut buf = [0u8; 4096];
        while t0.elapsed() < limit {
            match s.read(&mut buf) {
                Ok(0) => return true,
                Ok(_) => {}
                Err(e) if is_timeout(&e) => {}
                Err(_) => return true,
            }
        }
        false
    }

    fn is_timeout(e: &std::io::Error) -> bool {
        matches!(
            e.kind(),
            std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
        )
    }

    /// The WebSocket upgrade by hand; true when the server answered 101.
    fn handshake(s: &mut TcpStream) -> bool {
        let req = "GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
                   Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\
                   Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n";
        if s.write_all(req.as_bytes()).is_err() {
            return false;
        }
        let mut got = Vec::new();
        let mut b = [0u8; 1];
        let t0 = Instant::now();
        while !got.ends_with(b"\r\n\r\n") && got.len() < 4096 {
            match s.read(&mut b) {
                Ok(1) => got.push(b[0]),
                Err(e) if is_timeout(&e) && t0.elapsed() < Duration::from_secs(5) => {}
                _ => return false,
            }
        }
        got.starts_with(b"HTTP/1.1 101")
    }

    /// 20 clients: 8 are served, 12 closed at once; each served one announcing a 60 MB binary
    /// message (and sending 256 KiB of it) is closed instead of buffered.
    #[test]
    fn twenty_clients_with_unfinished_60_mb_messages_are_bounded() {
        let server = WsServer::start("127.0.0.1:0".parse().unwrap()).unwrap();
        let mut served = Vec::new();
        for _ in 0..20 {
            let mut s = TcpStream::connect(server.local_addr()).unwrap();
            s.set_read_timeout(Some(Duration::from_millis(200)))
                .unwrap();
            if handshake(&mut s) {
                served.push(s);
            } else {
                assert!(
                    closed_within(&mut s, Duration::from_secs(3)),
                    "refused: closed"
                );
            }
        }
        assert_eq!(served.len(), MAX_CLIENTS);
        assert_eq!(
            server.stats.clients.load(Ordering::Relaxed),
            MAX_CLIENTS as u64
        );
        assert_eq!(
            server.stats.refused.load(Ordering::Relaxed),
            20 - MAX_CLIENTS as u64
        );
        for s in &mut served {
            // FIN + binary, masked, 64-bit length 60,000,000, mask, then 256 KiB of payload.
            let mut frame = vec![0x82, 0x80 | 127];
            frame.extend_from_slice(&60_000_000u64.to_be_bytes());
            frame.extend_from_slice(&[1, 2, 3, 4]);
            let _ = s.write_all(&frame);
            let _ = s.write_all(&vec![0u8; 256 * 1024]);
            assert!(
                closed_within(s, Duration::from_secs(3)),
                "a 60 MB message closes its client"
            );
        }
    }
}
