//! The live view (`pmc simulate ... --live`): a run's trace served over Foxglove's WebSocket
//! protocol (ws-protocol v1, subprotocol [`SUBPROTOCOL`]) on loopback, at real time times a
//! speed factor, so that Foxglove (*Open connection*, `ws://127.0.0.1:PORT`) shows the robot as
//! it runs.
//!
//! The messages are those of the MCAP trace, from the same builders
//! ([`crate::channels::channels`], [`crate::foxglove::encoded`]) in the same order
//! ([`crate::mcap_out::for_each_message`]): every channel that has messages is advertised with
//! its encodings and schema as in the file: protobuf, the `FileDescriptorSet` in base64
//! (`encoding = "protobuf"`, `schemaEncoding = "protobuf"`); a channel without messages (`/log`
//! when nothing is logged) is not advertised. Each message goes to the clients subscribed to its
//! channel as a `messageData` binary frame (opcode 1, the subscription id as u32 and the log time
//! in ns as u64, little-endian, then the message), sent when the wall clock reaches
//! `log time / speed` after the start of the replay. The server declares the `time` capability
//! and, before the messages of each new log time, sends every client a `time` binary frame
//! (opcode 2, the log time in ns as u64): the clients' clock is the trace's, so it goes back to
//! the start when the replay starts again.
//!
//! Clients may connect and leave at any time: the handshake is non-blocking, a client that
//! connects during a replay is greeted (`serverInfo`, `advertise`) and receives the messages from
//! then on. The server waits at most `wait` seconds for a first client (none: without limit;
//! then stops, having streamed nothing), gives the clients up to [`SUBSCRIBE_WAIT`] to subscribe,
//! and replays the run (`duration / speed`). It replays again and again until Ctrl-C or SIGTERM
//! ([`pmc_kin::interrupt`]), waiting without limit for a client whenever every client has left;
//! with `once`, it replays once and stops, early if every client has left. On every stop it sends
//! each client a WebSocket close frame and gives them [`CLOSE_WAIT`] to answer.
//! Bounded in memory: at most [`MAX_CLIENTS`] clients (more are answered HTTP 503), incoming
//! messages of at most [`MAX_INCOMING`] bytes, and a client whose unsent data passes
//! [`MAX_BACKLOG`] bytes is dropped.
//!
//! The protocol is small enough to speak directly over `tungstenite` (sync, no TLS) and
//! `std::net`, one thread, non-blocking sockets.

use std::io::ErrorKind as IoKind;
use std::net::{Ipv4Addr, SocketAddr, TcpListener, TcpStream};
use std::ops::ControlFlow;
use std::time::{Duration, Instant};

use serde_json::{json, Value};
use tungstenite::handshake::server::{ErrorResponse, Request, Response, ServerHandshake};
use tungstenite::handshake::{HandshakeError, MidHandshake};
use tungstenite::http::{HeaderValue, StatusCode};
use tungstenite::protocol::WebSocketConfig;
use tungstenite::{Message as WsMessage, WebSocket};

use crate::channels::Channel;
use crate::error::CliError;
use crate::mcap_out::{channel_infos, for_each_message, ChannelInfo, Encoded};
use crate::pipeline::Report;

/// The WebSocket subprotocol of Foxglove's ws-protocol v1.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// Default port (Foxglove's usual one).
pub const DEFAULT_PORT: u16 = 8765;
/// Default wait for a first client when the replay plays once (s).
pub const DEFAULT_WAIT: f64 = 10.0;
/// Longest wait for a first client that the settings accept (s).
pub const MAX_WAIT: f64 = 3600.0;
/// Fastest speed factor the settings accept.
pub const MAX_SPEED: f64 = 1000.0;
/// Slowest speed factor the settings accept (a 0.75 s run then streams for 750 s).
pub const MIN_SPEED: f64 = 0.001;
/// Time the clients have to subscribe before a replay starts.
pub const SUBSCRIBE_WAIT: Duration = Duration::from_secs(2);
/// Most clients at once; more are answered HTTP 503.
pub const MAX_CLIENTS: usize = 8;
/// Largest incoming WebSocket message (bytes).
pub const MAX_INCOMING: usize = 1 << 20;
/// Largest backlog of unsent data per client (bytes) before the client is dropped.
pub const MAX_BACKLOG: usize = 16 << 20;
/// Time given to the clients to answer the close frame when the server stops.
pub const CLOSE_WAIT: Duration = Duration::from_secs(2);
/// Time given to a handshake.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(2);
/// Most handshakes in progress at once (those of refused clients included); more connections
/// are closed unanswered.
const MAX_HANDSHAKES: usize = 2 * MAX_CLIENTS;
/// How often the sockets are serviced (accept, read, flush) while waiting.
const POLL: Duration = Duration::from_millis(5);
/// Opcode of a `messageData` binary frame.
const MESSAGE_DATA: u8 = 1;
/// Opcode of a `time` binary frame.
const TIME: u8 = 2;

/// How the live view runs: `pmc simulate --live [--port P] [--speed F] [--live-wait S]
/// [--live-once]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LiveSettings {
    /// TCP port on 127.0.0.1 (0: any free port, printed when listening).
    pub port: u16,
    /// Speed factor: trace time over wall time (1: real time), in
    /// [[`MIN_SPEED`], [`MAX_SPEED`]].
    pub speed: f64,
    /// Longest wait for a first client (s), in [0, [`MAX_WAIT`]]; `None`: without limit.
    pub wait: Option<f64>,
    /// Replay once and stop, instead of replaying until interrupted.
    pub once: bool,
}

impl Default for LiveSettings {
    fn default() -> Self {
        LiveSettings {
            port: DEFAULT_PORT,
            speed: 1.0,
            wait: None,
            once: false,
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
        if let Some(wait) = self.wait {
            if !(0.0..=MAX_WAIT).contains(&wait) {
                return bad(format!(
                    "--live-wait {wait}: must be between 0 and {MAX_WAIT} s"
                ));
            }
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
    /// Replays started.
    pub replays: usize,
    /// Messages of the trace streamed, over every replay (each to every subscribed client).
    pub messages: usize,
    /// `messageData` frames sent, over all clients.
    pub frames: u64,
    /// Wall time from the first replay's start to the stop (s); 0 if no client came.
    pub seconds: f64,
    /// The (single) replay ended early: every client had left.
    pub abandoned: bool,
    /// Stopped by Ctrl-C or SIGTERM.
    pub interrupted: bool,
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
            Err(tungstenite::Error::ConnectionClosed | tungstenite::Error::AlreadyClosed) => {
                self.open = false
            }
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
    fn read(&mut self, advertised: &[bool]) {
        while self.open {
            match self.ws.read() {
                Ok(WsMessage::Text(text)) => self.handle(text.as_str(), advertised),
                Ok(_) => {}
                Err(tungstenite::Error::Io(e)) if e.kind() == IoKind::WouldBlock => return,
                Err(tungstenite::Error::ConnectionClosed | tungstenite::Error::AlreadyClosed) => {
                    self.open = false
                }
                Err(e) => self.drop_with(&e.to_string()),
            }
        }
    }

    /// A client operation: `subscribe` (to an advertised channel) and `unsubscribe` are
    /// followed; others are ignored (the server's only capability is `time`).
    fn handle(&mut self, text: &str, advertised: &[bool]) {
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
                        if advertised.get(ch) == Some(&true) {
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

/// The `serverInfo` and `advertise` operations for the `channels` marked `advertised` (each
/// with its index in `channels` as id).
fn hello(channels: &[ChannelInfo], advertised: &[bool]) -> Result<[String; 2], CliError> {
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
        "capabilities": ["time"],
        "supportedEncodings": [],
        "metadata": {},
        "sessionId": session,
    });
    let advertised: Vec<Value> = channels
        .iter()
        .enumerate()
        .filter(|&(id, _)| advertised[id])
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

/// Which channels of [`channel_infos`] have at least one message (the ones advertised).
fn with_messages(channels: &[Channel], encoded: &[Encoded]) -> Vec<bool> {
    channels
        .iter()
        .map(|c| c.messages().next().is_some())
        .chain(encoded.iter().map(|e| !e.messages.is_empty()))
        .collect()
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

/// A `time` frame: opcode, time (ns).
pub fn time_frame(time: u64) -> Vec<u8> {
    let mut frame = Vec::with_capacity(9);
    frame.push(TIME);
    frame.extend_from_slice(&time.to_le_bytes());
    frame
}

/// The handshake's check of a client's request: [`accept_request`] or [`refuse_full`].
type Check = fn(&Request, Response) -> Result<Response, ErrorResponse>;

/// A handshake in progress on a non-blocking socket.
struct Handshake {
    mid: MidHandshake<ServerHandshake<TcpStream, Check>>,
    peer: SocketAddr,
    deadline: Instant,
}

/// A client that offers [`SUBPROTOCOL`] is accepted with it; any other is refused (400).
fn accept_request(req: &Request, mut resp: Response) -> Result<Response, ErrorResponse> {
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
        let mut refusal = ErrorResponse::new(Some(format!("subprotocol {SUBPROTOCOL} required")));
        *refusal.status_mut() = StatusCode::BAD_REQUEST;
        Err(refusal)
    }
}

/// A client beyond [`MAX_CLIENTS`] is refused (503).
fn refuse_full(_: &Request, _: Response) -> Result<Response, ErrorResponse> {
    let mut refusal = ErrorResponse::new(Some(format!(
        "{MAX_CLIENTS} clients already connected; try again later"
    )));
    *refusal.status_mut() = StatusCode::SERVICE_UNAVAILABLE;
    Err(refusal)
}

/// The server: the listener, the clients, the handshakes in progress, the greeting.
struct Server {
    listener: TcpListener,
    clients: Vec<Client>,
    handshakes: Vec<Handshake>,
    hello: [String; 2],
    /// Per channel of [`channel_infos`]: advertised (it has messages).
    advertised: Vec<bool>,
    connected: usize,
    /// The last `time` sent (ns), sent to a client that connects during a replay.
    time: Option<u64>,
}

impl Server {
    /// Accept waiting connections, advance the handshakes, read every client, flush, and forget
    /// the closed ones.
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
        let now = Instant::now();
        for h in std::mem::take(&mut self.handshakes) {
            if now > h.deadline {
                eprintln!("live view: {}: handshake timed out", h.peer);
                continue;
            }
            let peer = h.peer;
            let deadline = h.deadline;
            self.handshaken(h.mid.handshake(), peer, deadline);
        }
        for c in &mut self.clients {
            c.read(&self.advertised);
            c.flush();
        }
        self.clients.retain(|c| c.open);
    }

    fn accept(&mut self, stream: TcpStream, peer: SocketAddr) {
        if self.handshakes.len() >= MAX_HANDSHAKES {
            eprintln!("live view: {peer} turned away: {MAX_HANDSHAKES} handshakes in progress");
            return;
        }
        let setup = |s: &TcpStream| -> std::io::Result<()> {
            s.set_nonblocking(true)?;
            s.set_nodelay(true)
        };
        if let Err(e) = setup(&stream) {
            eprintln!("live view: {peer}: setting up the connection: {e}");
            return;
        }
        let check: Check = if self.clients.len() + self.handshakes.len() >= MAX_CLIENTS {
            eprintln!("live view: {peer} turned away: {MAX_CLIENTS} clients already");
            refuse_full
        } else {
            accept_request
        };
        let config = WebSocketConfig::default()
            .max_message_size(Some(MAX_INCOMING))
            .max_frame_size(Some(MAX_INCOMING))
            .max_write_buffer_size(MAX_BACKLOG);
        let result = tungstenite::accept_hdr_with_config(stream, check, Some(config));
        self.handshaken(result, peer, Instant::now() + HANDSHAKE_TIMEOUT);
    }

    /// The outcome of a handshake's step: a new client (greeted), a handshake still in
    /// progress, or a refusal or failure (said on stderr).
    fn handshaken(
        &mut self,
        result: Result<WebSocket<TcpStream>, HandshakeError<ServerHandshake<TcpStream, Check>>>,
        peer: SocketAddr,
        deadline: Instant,
    ) {
        match result {
            Ok(ws) => {
                let mut c = Client {
                    ws,
                    peer,
                    subscriptions: vec![None; self.advertised.len()],
                    open: true,
                };
                for text in &self.hello {
                    c.write(WsMessage::text(text.clone()));
                }
                if let Some(time) = self.time {
                    c.write(WsMessage::binary(time_frame(time)));
                }
                c.flush();
                eprintln!("live view: client {peer} connected");
                self.connected += 1;
                self.clients.push(c);
            }
            Err(HandshakeError::Interrupted(mid)) => self.handshakes.push(Handshake {
                mid,
                peer,
                deadline,
            }),
            Err(HandshakeError::Failure(e)) => eprintln!("live view: {peer}: handshake: {e}"),
        }
    }

    /// Wait, servicing the sockets, until `until` (`None`: without limit) or `done` holds; an
    /// interrupt is an error.
    fn wait(
        &mut self,
        until: Option<Instant>,
        done: impl Fn(&Server) -> bool,
    ) -> Result<(), CliError> {
        loop {
            if pmc_kin::interrupt::requested() {
                return Err(CliError::Interrupted);
            }
            self.service();
            let now = Instant::now();
            if done(self) || until.is_some_and(|u| now >= u) {
                return Ok(());
            }
            let poll = until.map_or(POLL, |u| POLL.min(u - now));
            std::thread::sleep(poll);
        }
    }

    /// Send `time` (ns) to every client, if it is not the last time sent.
    fn send_time(&mut self, time: u64) {
        if self.time == Some(time) {
            return;
        }
        self.time = Some(time);
        for c in &mut self.clients {
            c.write(WsMessage::binary(time_frame(time)));
        }
    }

    /// One replay of the trace at `speed`; `Ok(true)` if every client left before its end.
    fn replay(
        &mut self,
        channels: &[Channel],
        encoded: &[Encoded],
        speed: f64,
        summary: &mut LiveSummary,
    ) -> Result<bool, CliError> {
        self.time = None;
        let start = Instant::now();
        let mut serviced = start;
        let mut abandoned = false;
        for_each_message(channels, encoded, |m| {
            let due = start + Duration::from_secs_f64(m.log_time as f64 * 1e-9 / speed);
            if Instant::now() < due {
                self.wait(Some(due), |_| false)?;
                serviced = Instant::now();
            } else if serviced.elapsed() >= POLL {
                // Behind time (many messages at one instant): still read and flush.
                if pmc_kin::interrupt::requested() {
                    return Err(CliError::Interrupted);
                }
                self.service();
                serviced = Instant::now();
            }
            if self.clients.is_empty() {
                abandoned = true;
                return Ok(ControlFlow::Break(()));
            }
            self.send_time(m.log_time);
            for c in &mut self.clients {
                if let Some(sub) = c.subscriptions[m.channel] {
                    c.write(WsMessage::binary(message_data(sub, m.log_time, m.data)));
                    summary.frames += 1;
                }
            }
            summary.messages += 1;
            Ok(ControlFlow::Continue(()))
        })?;
        Ok(abandoned)
    }

    /// Replays as `settings` say, from the wait for a first client to the last replay's end.
    fn run(
        &mut self,
        channels: &[Channel],
        encoded: &[Encoded],
        settings: &LiveSettings,
        summary: &mut LiveSummary,
    ) -> Result<(), CliError> {
        let first = settings
            .wait
            .map(|w| Instant::now() + Duration::from_secs_f64(w));
        self.wait(first, |s| !s.clients.is_empty())?;
        if self.clients.is_empty() {
            return Ok(());
        }
        let start = Instant::now();
        let result = loop {
            if let Err(e) = self.wait(Some(Instant::now() + SUBSCRIBE_WAIT), |s| {
                s.clients.iter().any(Client::subscribed)
            }) {
                break Err(e);
            }
            summary.replays += 1;
            let abandoned = match self.replay(channels, encoded, settings.speed, summary) {
                Ok(abandoned) => abandoned,
                Err(e) => break Err(e),
            };
            if settings.once {
                summary.abandoned = abandoned;
                break Ok(());
            }
            if let Err(e) = self.wait(None, |s| !s.clients.is_empty()) {
                break Err(e);
            }
        };
        summary.seconds = start.elapsed().as_secs_f64();
        result
    }

    /// Send every client a close frame and give them [`CLOSE_WAIT`] to answer; then drop them.
    /// Connections that arrive meanwhile are not accepted.
    fn close(&mut self) {
        self.handshakes.clear();
        for c in &mut self.clients {
            c.write(WsMessage::Close(None));
            c.flush();
        }
        let until = Instant::now() + CLOSE_WAIT;
        while !self.clients.is_empty() && Instant::now() < until {
            for c in &mut self.clients {
                c.read(&self.advertised);
                c.flush();
            }
            self.clients.retain(|c| c.open);
            std::thread::sleep(POLL);
        }
        self.clients.clear();
    }
}

/// Serve `report`'s trace live (see the module documentation). `listening` is told the
/// address once the port is bound (with port 0, the port chosen). Ctrl-C or SIGTERM ends it
/// with [`LiveSummary::interrupted`] set, the clients closed.
pub fn serve(
    report: &Report,
    settings: &LiveSettings,
    listening: &mut dyn FnMut(SocketAddr),
) -> Result<LiveSummary, CliError> {
    settings.validate()?;
    let channels = crate::channels::channels(&report.trace);
    let encoded = crate::foxglove::encoded(report)?;
    let infos = channel_infos(&channels, &encoded);
    let advertised = with_messages(&channels, &encoded);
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
        handshakes: Vec::new(),
        hello: hello(&infos, &advertised)?,
        advertised,
        connected: 0,
        time: None,
    };
    let mut summary = LiveSummary {
        address,
        clients: 0,
        replays: 0,
        messages: 0,
        frames: 0,
        seconds: 0.0,
        abandoned: false,
        interrupted: false,
    };
    let result = server.run(&channels, &encoded, settings, &mut summary);
    server.close();
    summary.clients = server.connected;
    match result {
        Ok(()) => Ok(summary),
        Err(CliError::Interrupted) => {
            summary.interrupted = true;
            Ok(summary)
        }
        Err(e) => Err(e),
    }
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
    fn time_layout() {
        let f = time_frame(0x0102_0304_0506_0708);
        assert_eq!(f.len(), 9);
        assert_eq!(f[0], 2);
        assert_eq!(
            u64::from_le_bytes(f[1..9].try_into().unwrap()),
            0x0102_0304_0506_0708
        );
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
                wait: Some(wait),
                once: false,
            }
            .validate()
            .unwrap_err()
            .to_string();
            assert!(e.contains("--speed") || e.contains("--live-wait"), "{e}");
        }
    }
}
