//! The live view (`pmc simulate ... --live`): a run's trace served over Foxglove's WebSocket
//! protocol (ws-protocol v1, subprotocol [`SUBPROTOCOL`]) on loopback, at real time times a
//! speed factor, so that Foxglove (*Open connection*, `ws://127.0.0.1:PORT`) shows the robot as
//! it runs.
//!
//! The messages are those of the MCAP trace, from the same builders
//! ([`crate::channels::channels`], [`crate::foxglove::encoded`]) in the same order
//! ([`crate::mcap_out::for_each_message`]): every channel is advertised with its encodings and
//! schema as in the file: protobuf, the `FileDescriptorSet` in base64 (`encoding = "protobuf"`,
//! `schemaEncoding = "protobuf"`), and each message goes to the
//! clients subscribed to its channel as a `messageData` binary frame (opcode 1, the subscription
//! id as u32 and the log time in ns as u64, little-endian, then the message), sent when the
//! wall clock reaches `log time / speed` after the start of the stream.
//!
//! Bounded in time: the server waits at most `wait` seconds for a first client (then stops,
//! having streamed nothing), gives the first client up to [`SUBSCRIBE_WAIT`] to subscribe,
//! streams the run once (`duration / speed`), closes the connections and stops; it stops early
//! when every client has left, and at once on Ctrl-C or SIGTERM ([`pmc_kin::interrupt`]).
//! Bounded in memory: at most [`MAX_CLIENTS`] clients, incoming messages of at most
//! [`MAX_INCOMING`] bytes, and a client whose unsent data passes [`MAX_BACKLOG`] bytes is
//! dropped.
//!
//! The protocol is small enough to speak directly over `tungstenite` (sync, no TLS) and
//! `std::net`, one thread, non-blocking sockets.

use std::io::ErrorKind as IoKind;
use std::net::{Ipv4Addr, SocketAddr, TcpListener, TcpStream};
use std::ops::ControlFlow;
use std::time::{Duration, Instant};

use serde_json::{json, Value};
use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::http::{HeaderValue, StatusCode};
use tungstenite::protocol::WebSocketConfig;
use tungstenite::{Message as WsMessage, WebSocket};

use crate::error::CliError;
use crate::mcap_out::{channel_infos, for_each_message, ChannelInfo};
use crate::pipeline::Report;

/// The WebSocket subprotocol of Foxglove's ws-protocol v1.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// Default port (Foxglove's usual one).
pub const DEFAULT_PORT: u16 = 8765;
/// Default wait for a first client (s).
pub const DEFAULT_WAIT: f64 = 10.0;
/// Longest wait for a first client that the settings accept (s).
pub const MAX_WAIT: f64 = 3600.0;
/// Fastest speed factor the settings accept.
pub const MAX_SPEED: f64 = 1000.0;
/// Slowest speed factor the settings accept (a 0.75 s run then streams for 750 s).
pub const MIN_SPEED: f64 = 0.001;
/// Time the first client has to subscribe before the stream starts.
pub const SUBSCRIBE_WAIT: Duration = Duration::from_secs(2);
/// Most clients at once; more are turned away.
pub const MAX_CLIENTS: usize = 8;
/// Largest incoming WebSocket message (bytes).
pub const MAX_INCOMING: usize = 1 << 20;
/// Largest backlog of unsent data per client (bytes) before the client is dropped.
pub const MAX_BACKLOG: usize = 16 << 20;
/// Time given to a handshake, and to the clients to close at the end.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(2);
/// How often the sockets are serviced (accept, read, flush) while waiting.
const POLL: Duration = Duration::from_millis(5);
/// Opcode of a `messageData` binary frame.
const MESSAGE_DATA: u8 = 1;

/// How the live view runs: `pmc simulate --live [--port P] [--speed F] [--live-wait S]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LiveSettings {
    /// TCP port on 127.0.0.1 (0: any free port, printed when listening).
    pub port: u16,
    /// Speed factor: trace time over wall time (1: real time), in
    /// [[`MIN_SPEED`], [`MAX_SPEED`]].
    pub speed: f64,
    /// Longest wait for a first client (s), in [0, [`MAX_WAIT`]].
    pub wait: f64,
}

impl Default for LiveSettings {
    fn default() -> Self {
        LiveSettings {
            port: DEFAULT_PORT,
            speed: 1.0,
            wait: DEFAULT_WAIT,
        }
    }
}

impl LiveSettings {
    /// Check the speed and the wait; the error names the flag.
    pub fn validate(&self) -> Result<(), CliError> {
        let bad = |m: String| Err(CliError::scenario("pmc simulate --live", m));
        if !(self.speed >= MIN_SPEED && self.speed <= MAX_SPEED) {
            return bad(format!(
                "--speed {}: must be between {MIN_SPEED} and {MAX_SPEED}",
                self.speed
            ));
        }
        if !(self.wait >= 0.0 && self.wait <= MAX_WAIT) {
            return bad(format!(
                "--live-wait {}: must be between 0 and {MAX_WAIT} s",
                self.wait
            ));
        }
        Ok(())
    }
}

/// What a live view did.
#[derive(Clone, Debug, PartialEq)]
pub struct LiveSummary {
    /// Where it listened.
    pub address: SocketAddr,
    /// Clients that connected (handshake done).
    pub clients: usize,
    /// Messages of the trace streamed (each to every subscribed client).
    pub messages: usize,
    /// `messageData` frames sent, over all clients.
    pub frames: u64,
    /// Wall time of the stream (s); 0 if no client came.
    pub seconds: f64,
    /// The stream ended early: every client had left.
    pub abandoned: bool,
}

fn live_error(
    what: impl Into<String>,
    e: impl std::error::Error + Send + Sync + 'static,
) -> CliError {
    CliError::Live {
        what: what.into(),
        source: Box::new(e),
    }
}

/// One connected client and its subscriptions.
struct Client {
    ws: WebSocket<TcpStream>,
    peer: SocketAddr,
    /// Subscription id per channel (index of [`channel_infos`]), if subscribed.
    subscriptions: Vec<Option<u32>>,
    /// Still connected.
    open: bool,
}

impl Client {
    fn subscribed(&self) -> bool {
        self.subscriptions.iter().any(Option::is_some)
    }

    /// Queue a message; a failed or over-full connection closes the client.
    fn write(&mut self, m: WsMessage) {
        if !self.open {
            return;
        }
        match self.ws.write(m) {
            Ok(()) => {}
            Err(tungstenite::Error::Io(e)) if e.kind() == IoKind::WouldBlock => {}
            Err(e) => self.drop_with(&e.to_string()),
        }
    }

    fn flush(&mut self) {
        if !self.open {
            return;
        }
        match self.ws.flush() {
            Ok(()) => {}
            Err(tungstenite::Error::Io(e)) if e.kind() == IoKind::WouldBlock => {}
            Err(tungstenite::Error::ConnectionClosed | tungstenite::Error::AlreadyClosed) => {
                self.open = false
            }
            Err(e) => self.drop_with(&e.to_string()),
        }
    }

    fn drop_with(&mut self, why: &str) {
        if self.open {
            eprintln!("live view: client {} dropped: {why}", self.peer);
        }
        self.open = false;
    }

    /// Read what the client sent (subscribe, unsubscribe, close) without blocking.
    fn read(&mut self, channels: usize) {
        while self.open {
            match self.ws.read() {
                Ok(WsMessage::Text(text)) => self.handle(text.as_str(), channels),
                Ok(WsMessage::Close(_)) => {}
                Ok(_) => {}
                Err(tungstenite::Error::Io(e)) if e.kind() == IoKind::WouldBlock => return,
                Err(tungstenite::Error::ConnectionClosed | tungstenite::Error::AlreadyClosed) => {
                    self.open = false
                }
                Err(e) => self.drop_with(&e.to_string()),
            }
        }
    }

    /// A client operation: `subscribe` and `unsubscribe` are followed; others are ignored
    /// (the server advertises no capabilities).
    fn handle(&mut self, text: &str, channels: usize) {
        let Ok(v) = serde_json::from_str::<Value>(text) else {
            return;
        };
        let id = |v: &Value, k: &str| v.get(k).and_then(Value::as_u64);
        match v.get("op").and_then(Value::as_str) {
            Some("subscribe") => {
                for s in v["subscriptions"].as_array().into_iter().flatten() {
                    if let (Some(sub), Some(ch)) = (id(s, "id"), id(s, "channelId")) {
                        let (Ok(sub), Ok(ch)) = (u32::try_from(sub), usize::try_from(ch)) else {
                            continue;
                        };
                        if ch < channels {
                            self.subscriptions[ch] = Some(sub);
                        }
                    }
                }
            }
            Some("unsubscribe") => {
                for sub in v["subscriptionIds"].as_array().into_iter().flatten() {
                    let sub = sub.as_u64();
                    for s in &mut self.subscriptions {
                        if s.map(u64::from) == sub {
                            *s = None;
                        }
                    }
                }
            }
            _ => {}
        }
    }
}

/// The `serverInfo` and `advertise` operations for `channels`.
fn hello(channels: &[ChannelInfo]) -> Result<[String; 2], CliError> {
    let session = format!(
        "{}-{}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_millis())
    );
    let info = json!({
        "op": "serverInfo",
        "name": format!("pmc {}", crate::VERSION),
        "capabilities": [],
        "supportedEncodings": [],
        "metadata": {},
        "sessionId": session,
    });
    let advertised: Vec<Value> = channels
        .iter()
        .enumerate()
        .map(|(id, c)| {
            // ws-protocol: a text schema as is, a binary one (protobuf) in base64.
            let schema = if c.schema_encoding == "protobuf" {
                base64(&c.schema)
            } else {
                String::from_utf8_lossy(&c.schema).into_owned()
            };
            json!({
                "id": id,
                "topic": c.topic,
                "encoding": c.message_encoding,
                "schemaName": c.schema_name,
                "schema": schema,
                "schemaEncoding": c.schema_encoding,
            })
        })
        .collect();
    let advertise = json!({"op": "advertise", "channels": advertised});
    Ok([
        serde_json::to_string(&info)?,
        serde_json::to_string(&advertise)?,
    ])
}

/// Standard base64 (RFC 4648, with `=` padding) of `data`.
pub fn base64(data: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(data.len().div_ceil(3) * 4);
    for chunk in data.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = u32::from(b[0]) << 16 | u32::from(b[1]) << 8 | u32::from(b[2]);
        for (i, shift) in [18, 12, 6, 0].into_iter().enumerate() {
            if i <= chunk.len() {
                out.push(ALPHABET[(n >> shift & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// A `messageData` frame: opcode, subscription id, log time (ns), message.
pub fn message_data(subscription: u32, log_time: u64, data: &[u8]) -> Vec<u8> {
    let mut frame = Vec::with_capacity(13 + data.len());
    frame.push(MESSAGE_DATA);
    frame.extend_from_slice(&subscription.to_le_bytes());
    frame.extend_from_slice(&log_time.to_le_bytes());
    frame.extend_from_slice(data);
    frame
}

/// The server: the listener, the clients, the greeting.
struct Server {
    listener: TcpListener,
    clients: Vec<Client>,
    hello: [String; 2],
    channels: usize,
    connected: usize,
}

impl Server {
    /// Accept waiting connections (handshake with the subprotocol, greeting), read every
    /// client, flush, and forget the closed ones.
    fn service(&mut self) {
        loop {
            match self.listener.accept() {
                Ok((stream, peer)) => self.accept(stream, peer),
                Err(e) if e.kind() == IoKind::WouldBlock => break,
                Err(e) => {
                    eprintln!("live view: accept: {e}");
                    break;
                }
            }
        }
        for c in &mut self.clients {
            c.read(self.channels);
            c.flush();
        }
        self.clients.retain(|c| c.open);
    }

    fn accept(&mut self, stream: TcpStream, peer: SocketAddr) {
        if self.clients.len() >= MAX_CLIENTS {
            eprintln!("live view: {peer} turned away: {MAX_CLIENTS} clients already");
            return;
        }
        match handshake(stream) {
            Ok(ws) => {
                let mut c = Client {
                    ws,
                    peer,
                    subscriptions: vec![None; self.channels],
                    open: true,
                };
                for text in &self.hello {
                    c.write(WsMessage::text(text.clone()));
                }
                c.flush();
                eprintln!("live view: client {peer} connected");
                self.connected += 1;
                self.clients.push(c);
            }
            Err(e) => eprintln!("live view: {peer}: {e}"),
        }
    }

    /// Wait, servicing the sockets, until `until` or `done` holds; an interrupt is an error.
    fn wait(&mut self, until: Instant, done: impl Fn(&Server) -> bool) -> Result<(), CliError> {
        loop {
            if pmc_kin::interrupt::requested() {
                return Err(CliError::Interrupted);
            }
            self.service();
            let now = Instant::now();
            if done(self) || now >= until {
                return Ok(());
            }
            std::thread::sleep(POLL.min(until - now));
        }
    }
}

/// The server side of the WebSocket handshake, blocking with a timeout, then non-blocking.
/// A client that does not offer [`SUBPROTOCOL`] is refused (400).
fn handshake(stream: TcpStream) -> Result<WebSocket<TcpStream>, CliError> {
    let setup = |s: &TcpStream| -> std::io::Result<()> {
        s.set_nonblocking(false)?;
        s.set_read_timeout(Some(HANDSHAKE_TIMEOUT))?;
        s.set_write_timeout(Some(HANDSHAKE_TIMEOUT))?;
        s.set_nodelay(true)
    };
    setup(&stream).map_err(|e| live_error("setting up a connection", e))?;
    let check = |req: &Request, mut resp: Response| -> Result<Response, ErrorResponse> {
        let offered = req
            .headers()
            .get_all("sec-websocket-protocol")
            .iter()
            .filter_map(|v| v.to_str().ok())
            .flat_map(|v| v.split(','))
            .any(|p| p.trim() == SUBPROTOCOL);
        if offered {
            resp.headers_mut().insert(
                "sec-websocket-protocol",
                HeaderValue::from_static(SUBPROTOCOL),
            );
            Ok(resp)
        } else {
            let mut refusal =
                ErrorResponse::new(Some(format!("subprotocol {SUBPROTOCOL} required")));
            *refusal.status_mut() = StatusCode::BAD_REQUEST;
            Err(refusal)
        }
    };
    let config = WebSocketConfig::default()
        .max_message_size(Some(MAX_INCOMING))
        .max_frame_size(Some(MAX_INCOMING))
        .max_write_buffer_size(MAX_BACKLOG);
    let ws = tungstenite::accept_hdr_with_config(stream, check, Some(config)).map_err(|e| {
        CliError::Live {
            what: "handshake".into(),
            source: e.to_string().into(),
        }
    })?;
    ws.get_ref()
        .set_nonblocking(true)
        .map_err(|e| live_error("setting up a connection", e))?;
    Ok(ws)
}

/// Serve `report`'s trace live (see the module documentation). `listening` is told the
/// address once the port is bound (with port 0, the port chosen).
pub fn serve(
    report: &Report,
    settings: &LiveSettings,
    listening: &mut dyn FnMut(SocketAddr),
) -> Result<LiveSummary, CliError> {
    settings.validate()?;
    let channels = crate::channels::channels(&report.trace);
    let encoded = crate::foxglove::encoded(report)?;
    let infos = channel_infos(&channels, &encoded);
    let address = SocketAddr::from((Ipv4Addr::LOCALHOST, settings.port));
    let listener =
        TcpListener::bind(address).map_err(|e| live_error(format!("binding {address}"), e))?;
    let address = listener
        .local_addr()
        .map_err(|e| live_error("reading the bound address", e))?;
    listener
        .set_nonblocking(true)
        .map_err(|e| live_error(format!("listening on {address}"), e))?;
    listening(address);
    let mut server = Server {
        listener,
        clients: Vec::new(),
        hello: hello(&infos)?,
        channels: infos.len(),
        connected: 0,
    };
    let mut summary = LiveSummary {
        address,
        clients: 0,
        messages: 0,
        frames: 0,
        seconds: 0.0,
        abandoned: false,
    };
    let wait = Duration::from_secs_f64(settings.wait);
    server.wait(Instant::now() + wait, |s| !s.clients.is_empty())?;
    if server.clients.is_empty() {
        summary.clients = server.connected;
        return Ok(summary);
    }
    server.wait(Instant::now() + SUBSCRIBE_WAIT, |s| {
        s.clients.iter().any(Client::subscribed)
    })?;
    let start = Instant::now();
    let mut serviced = start;
    let speed = settings.speed;
    for_each_message(&channels, &encoded, |m| {
        let due = start + Duration::from_secs_f64(m.log_time as f64 * 1e-9 / speed);
        if Instant::now() < due {
            server.wait(due, |_| false)?;
            serviced = Instant::now();
        } else if serviced.elapsed() >= POLL {
            // Behind time (many messages at one instant): still read and flush.
            if pmc_kin::interrupt::requested() {
                return Err(CliError::Interrupted);
            }
            server.service();
            serviced = Instant::now();
        }
        if server.clients.is_empty() {
            summary.abandoned = true;
            return Ok(ControlFlow::Break(()));
        }
        for c in &mut server.clients {
            if let Some(sub) = c.subscriptions[m.channel] {
                c.write(WsMessage::binary(message_data(sub, m.log_time, m.data)));
                summary.frames += 1;
            }
        }
        summary.messages += 1;
        Ok(ControlFlow::Continue(()))
    })?;
    summary.seconds = start.elapsed().as_secs_f64();
    for c in &mut server.clients {
        c.write(WsMessage::Close(None));
        c.flush();
    }
    // Let the clients answer the close (bounded), then drop what is left.
    server.wait(Instant::now() + HANDSHAKE_TIMEOUT, |s| s.clients.is_empty())?;
    summary.clients = server.connected;
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn message_data_layout() {
        let f = message_data(7, 0x0102_0304_0506_0708, b"{}");
        assert_eq!(f[0], 1);
        assert_eq!(u32::from_le_bytes(f[1..5].try_into().unwrap()), 7);
        assert_eq!(
            u64::from_le_bytes(f[5..13].try_into().unwrap()),
            0x0102_0304_0506_0708
        );
        assert_eq!(&f[13..], b"{}");
    }

    #[test]
    fn base64_is_rfc_4648() {
        // RFC 4648, section 10.
        for (data, want) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(data.as_bytes()), want, "{data}");
        }
        assert_eq!(base64(&[0xfb, 0xff, 0xbf]), "+/+/");
    }

    #[test]
    fn settings_are_checked() {
        assert!(LiveSettings::default().validate().is_ok());
        for (speed, wait) in [
            (0.0, 1.0),
            (f64::NAN, 1.0),
            (2e3, 1.0),
            (1.0, -1.0),
            (1.0, f64::INFINITY),
        ] {
            let e = LiveSettings {
                port: 0,
                speed,
                wait,
            }
            .validate()
            .unwrap_err()
            .to_string();
            assert!(e.contains("--speed") || e.contains("--live-wait"), "{e}");
        }
    }
}
