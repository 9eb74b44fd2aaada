//! `pmc simulate --live` for real: the binary is started on a free port, a WebSocket client on
//! loopback speaks Foxglove's ws-protocol v1 to it (subprotocol, serverInfo, advertise,
//! subscribe, messageData, time, close), and the server stops by itself (`--live-once`) or on
//! SIGINT. Every wait is bounded: a test that would hang fails instead. Loopback only.
#![cfg(feature = "live")]

use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::process::{Child, ChildStderr, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use pmc_cli::protobuf as pb;
use serde_json::Value;
use tungstenite::client::IntoClientRequest;
use tungstenite::http::HeaderValue;
use tungstenite::Message;

const SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// Longest a test waits for anything: the server's address, a message, the exit.
const TIMEOUT: Duration = Duration::from_secs(120);

/// `pmc simulate --live` on a free port (`--port 0`), with its stderr read line by line.
fn start(extra: &[&str]) -> (Child, mpsc::Receiver<String>) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_pmc"))
        .args([
            "simulate",
            "--frequency",
            "2",
            "--controller",
            "pid",
            "--cycles",
            "1",
            "--samples",
            "201",
            "--live",
            "--port",
            "0",
        ])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start pmc");
    let stderr: ChildStderr = child.stderr.take().expect("stderr");
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    (child, rx)
}

/// The `ws://127.0.0.1:PORT` the server printed.
fn address(lines: &mpsc::Receiver<String>) -> String {
    let deadline = Instant::now() + TIMEOUT;
    while let Some(left) = deadline.checked_duration_since(Instant::now()) {
        let line = lines.recv_timeout(left).expect("pmc printed no address");
        if let Some(rest) = line.split("listening on ").nth(1) {
            return rest.split_whitespace().next().unwrap().to_string();
        }
    }
    panic!("no address within {TIMEOUT:?}");
}

/// Wait for the process to exit by itself (bounded; killed and failed otherwise).
fn exits_by_itself(child: &mut Child, within: Duration) -> std::process::ExitStatus {
    let deadline = Instant::now() + within;
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("pmc --live did not stop by itself within {within:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn text(m: Message) -> Value {
    match m {
        Message::Text(t) => serde_json::from_str(t.as_str()).unwrap(),
        other => panic!("expected a text message, got {other:?}"),
    }
}

#[test]
fn a_client_subscribes_to_tf_and_receives_increasing_frames() {
    let (mut child, lines) = start(&["--speed", "0.5", "--live-wait", "60", "--live-once"]);
    let url = address(&lines);
    let host = url.trim_start_matches("ws://");
    let stream = TcpStream::connect(host).unwrap();
    stream.set_read_timeout(Some(TIMEOUT)).unwrap();
    let mut request = url.as_str().into_client_request().unwrap();
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        HeaderValue::from_static(SUBPROTOCOL),
    );
    let (mut ws, response) = tungstenite::client(request, stream).expect("handshake");
    assert_eq!(
        response.headers()["sec-websocket-protocol"],
        SUBPROTOCOL,
        "the server speaks the subprotocol"
    );
    let info = text(ws.read().unwrap());
    assert_eq!(info["op"], "serverInfo");
    assert!(info["name"].as_str().unwrap().starts_with("pmc "));
    let advertise = text(ws.read().unwrap());
    assert_eq!(advertise["op"], "advertise");
    let channels = advertise["channels"].as_array().unwrap();
    let topics: Vec<&str> = channels
        .iter()
        .map(|c| c["topic"].as_str().unwrap())
        .collect();
    for t in ["/tf", "/scene", "/sim/tf", "/sim/state", "/reference/pose"] {
        assert!(topics.contains(&t), "{t} not advertised: {topics:?}");
    }
    let tf = channels.iter().find(|c| c["topic"] == "/tf").unwrap();
    // Every channel is protobuf, its FileDescriptorSet in base64.
    assert_eq!(tf["encoding"], "protobuf");
    assert_eq!(tf["schemaName"], "foxglove.FrameTransforms");
    assert_eq!(tf["schemaEncoding"], "protobuf");
    assert_eq!(
        tf["schema"].as_str().unwrap(),
        pmc_cli::live::base64(pb::FRAME_TRANSFORMS.data)
    );
    let state = channels
        .iter()
        .find(|c| c["topic"] == "/sim/state")
        .unwrap();
    assert_eq!(state["encoding"], "protobuf");
    assert_eq!(state["schemaEncoding"], "protobuf");
    assert_eq!(state["schemaName"], "pmc.SimState");
    let schema = unbase64(state["schema"].as_str().unwrap());
    let flat = pb::flat_fields(&schema).unwrap();
    assert_eq!(flat[0], (2, "t".to_string()));
    assert!(
        flat.iter().any(|(_, name)| name == "psi_ref_2R"),
        "{flat:?}"
    );
    let channel_id = tf["id"].as_u64().unwrap();
    let subscription = 42u32;
    ws.send(Message::text(
        serde_json::json!({"op": "subscribe", "subscriptions": [{"id": subscription, "channelId": channel_id}]})
            .to_string(),
    ))
    .unwrap();
    // 60 frames: 0.3 s of the 200/s /tf at half speed.
    let mut last = None;
    let mut received = 0;
    while received < 60 {
        let data = match ws.read().unwrap() {
            // The clock (`time`, opcode 2) comes before the messages of each new log time.
            Message::Binary(b) if b[0] == 2 => continue,
            Message::Binary(b) => b,
            Message::Text(t) => panic!("unexpected text during the stream: {t}"),
            _ => continue,
        };
        assert_eq!(data[0], 1, "opcode messageData");
        assert_eq!(
            u32::from_le_bytes(data[1..5].try_into().unwrap()),
            subscription
        );
        let ns = u64::from_le_bytes(data[5..13].try_into().unwrap());
        // foxglove.FrameTransforms: transforms = 1, each timestamp = 1 (seconds = 1,
        // nanos = 2), parent_frame_id = 2, child_frame_id = 3.
        let message = pb::fields(&data[13..]).unwrap();
        let transforms = pb::repeated(&message, 1);
        assert_eq!(transforms.len(), 15);
        let mut collar_parent = None;
        for tr in transforms {
            let tr = pb::fields(tr).unwrap();
            let ts = pb::fields(pb::get_bytes(&tr, 1)).unwrap();
            let inner = pb::get_uint(&ts, 1) * 1_000_000_000 + pb::get_uint(&ts, 2);
            assert_eq!(inner, ns, "the frame's timestamp is the message's");
            if pb::get_bytes(&tr, 3) == b"collar_1" {
                collar_parent = Some(pb::get_bytes(&tr, 2).to_vec());
            }
        }
        assert_eq!(collar_parent.as_deref(), Some(&b"forearm_1"[..]));
        if let Some(prev) = last {
            assert!(ns > prev, "timestamps increase: {prev} then {ns}");
        }
        last = Some(ns);
        received += 1;
    }
    ws.close(None).unwrap();
    // Drain until the server has closed (bounded by the read timeout).
    while ws.read().is_ok() {}
    let status = exits_by_itself(&mut child, TIMEOUT);
    assert!(status.success(), "{status:?}");
    let rest: Vec<String> = lines.try_iter().collect();
    assert!(
        rest.iter().any(|l| l.contains("live view: streamed")),
        "{rest:?}"
    );
}

#[test]
fn without_a_client_it_stops_after_the_wait() {
    let (mut child, lines) = start(&["--live-wait", "0.5"]);
    let _ = address(&lines);
    let status = exits_by_itself(&mut child, TIMEOUT);
    assert!(status.success(), "{status:?}");
    let rest: Vec<String> = lines.iter().collect();
    assert!(
        rest.iter().any(|l| l.contains("no client within 0.5 s")),
        "{rest:?}"
    );
}

#[test]
fn a_client_without_the_subprotocol_is_refused() {
    let (mut child, lines) = start(&["--live-wait", "5"]);
    let url = address(&lines);
    let stream = TcpStream::connect(url.trim_start_matches("ws://")).unwrap();
    stream.set_read_timeout(Some(TIMEOUT)).unwrap();
    let e = tungstenite::client(url.as_str(), stream).unwrap_err();
    assert!(e.to_string().contains("400"), "{e}");
    let status = exits_by_itself(&mut child, TIMEOUT);
    assert!(status.success(), "{status:?}");
}

#[test]
fn bad_speed_is_a_one_line_error() {
    let out = Command::new(env!("CARGO_BIN_EXE_pmc"))
        .args(["simulate", "--frequency", "2", "--live", "--speed", "0"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--speed 0"), "{err}");
}

/// A client connected to `url` with the subprotocol, its reads bounded by [`TIMEOUT`].
fn connect(url: &str) -> tungstenite::WebSocket<TcpStream> {
    let stream = TcpStream::connect(url.trim_start_matches("ws://")).unwrap();
    stream.set_read_timeout(Some(TIMEOUT)).unwrap();
    let mut request = url.into_client_request().unwrap();
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        HeaderValue::from_static(SUBPROTOCOL),
    );
    tungstenite::client(request, stream).expect("handshake").0
}

/// The greeting: `serverInfo` then `advertise`.
fn greeting(ws: &mut tungstenite::WebSocket<TcpStream>) -> (Value, Vec<Value>) {
    let info = text(ws.read().unwrap());
    assert_eq!(info["op"], "serverInfo");
    let advertise = text(ws.read().unwrap());
    assert_eq!(advertise["op"], "advertise");
    (info, advertise["channels"].as_array().unwrap().clone())
}

/// Subscribe to every channel of `channels`, subscription id = channel id.
fn subscribe_all(ws: &mut tungstenite::WebSocket<TcpStream>, channels: &[Value]) {
    let subscriptions: Vec<Value> = channels
        .iter()
        .map(|c| serde_json::json!({"id": c["id"], "channelId": c["id"]}))
        .collect();
    ws.send(Message::text(
        serde_json::json!({"op": "subscribe", "subscriptions": subscriptions}).to_string(),
    ))
    .unwrap();
}

/// The frames a client receives: `messageData` (subscription, time) and `time`, up to the
/// server's close frame (`true`) or the end of the connection without one (`false`).
#[derive(Default)]
struct Received {
    data: Vec<(u32, u64)>,
    times: Vec<u64>,
    closed_by_server: bool,
}

/// Read frames until `enough` holds (then return, the connection open) or the server closes.
fn receive(
    ws: &mut tungstenite::WebSocket<TcpStream>,
    enough: impl Fn(&Received) -> bool,
) -> Received {
    let mut r = Received::default();
    let deadline = Instant::now() + TIMEOUT;
    while Instant::now() < deadline {
        match ws.read() {
            Ok(Message::Binary(b)) => match b[0] {
                1 => r.data.push((
                    u32::from_le_bytes(b[1..5].try_into().unwrap()),
                    u64::from_le_bytes(b[5..13].try_into().unwrap()),
                )),
                2 => {
                    assert_eq!(b.len(), 9, "a time frame is opcode and u64");
                    r.times
                        .push(u64::from_le_bytes(b[1..9].try_into().unwrap()));
                }
                op => panic!("unexpected binary opcode {op}"),
            },
            Ok(Message::Close(_)) => {
                r.closed_by_server = true;
                // Let tungstenite answer the close; the next read ends the connection.
                while ws.read().is_ok() {}
                return r;
            }
            Ok(Message::Text(t)) => panic!("unexpected text during the stream: {t}"),
            Ok(_) => {}
            Err(_) => return r,
        }
        if enough(&r) {
            return r;
        }
    }
    panic!("no end of the stream within {TIMEOUT:?}");
}

/// Send SIGINT to the child, as Ctrl-C does.
fn interrupt(child: &Child) {
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
}

#[test]
fn a_client_that_connects_during_the_replay_is_served_and_closed_on_ctrl_c() {
    // Replays of 0.5 s at speed 0.5 (1 s each), again and again.
    let (mut child, lines) = start(&["--speed", "0.5"]);
    let url = address(&lines);
    let mut first = connect(&url);
    let (_, channels) = greeting(&mut first);
    subscribe_all(&mut first, &channels);
    // The replay has begun: the first client receives messages.
    let got = receive(&mut first, |r| r.data.len() >= 20);
    assert!(got.data.len() >= 20 && !got.closed_by_server);
    std::thread::sleep(Duration::from_millis(300));
    let mut late = connect(&url);
    let (info, late_channels) = greeting(&mut late);
    assert_eq!(info["capabilities"], serde_json::json!(["time"]));
    assert_eq!(late_channels, channels, "the same advertisement");
    let tf = channels.iter().find(|c| c["topic"] == "/tf").unwrap();
    let tf_id = tf["id"].as_u64().unwrap() as u32;
    subscribe_all(&mut late, &channels);
    // More than one replay's worth of /tf (200/s over 0.5 s): the replay starts again.
    let late_got = receive(&mut late, |r| {
        r.data.iter().filter(|(s, _)| *s == tf_id).count() > 150
    });
    assert!(!late_got.closed_by_server);
    let tf_times: Vec<u64> = late_got
        .data
        .iter()
        .filter(|(s, _)| *s == tf_id)
        .map(|&(_, t)| t)
        .collect();
    assert!(
        tf_times.windows(2).any(|w| w[1] < w[0]),
        "the replay loops: {:?}",
        &tf_times[..5]
    );
    // Every message's time was announced by a time frame before it.
    assert!(!late_got.times.is_empty());
    for (_, t) in &late_got.data {
        assert!(late_got.times.contains(t), "no time frame for {t}");
    }
    interrupt(&child);
    for ws in [&mut first, &mut late] {
        let rest = receive(ws, |_| false);
        assert!(rest.closed_by_server, "the server sent a close frame");
    }
    let status = exits_by_itself(&mut child, TIMEOUT);
    assert_eq!(status.code(), Some(130), "{status:?}");
    let rest: Vec<String> = lines.try_iter().collect();
    assert!(
        rest.iter()
            .any(|l| l.contains("2 client(s)") && l.contains("interrupted")),
        "{rest:?}"
    );
}

#[test]
fn every_advertised_channel_has_messages_and_the_end_is_a_close_frame() {
    let (mut child, lines) = start(&["--speed", "5", "--live-once", "--live-wait", "60"]);
    let url = address(&lines);
    let mut ws = connect(&url);
    let (info, channels) = greeting(&mut ws);
    assert!(
        info["capabilities"]
            .as_array()
            .unwrap()
            .contains(&Value::from("time")),
        "{info}"
    );
    subscribe_all(&mut ws, &channels);
    let got = receive(&mut ws, |_| false);
    assert!(got.closed_by_server, "the server sent a close frame");
    for c in &channels {
        let id = c["id"].as_u64().unwrap() as u32;
        assert!(
            got.data.iter().any(|(s, _)| *s == id),
            "{} advertised without messages",
            c["topic"]
        );
    }
    let status = exits_by_itself(&mut child, TIMEOUT);
    assert!(status.success(), "{status:?}");
}

#[test]
fn a_client_beyond_the_limit_gets_an_http_answer() {
    let (mut child, lines) = start(&["--speed", "0.1"]);
    let url = address(&lines);
    let mut clients: Vec<_> = (0..pmc_cli::live::MAX_CLIENTS)
        .map(|_| connect(&url))
        .collect();
    for ws in &mut clients {
        greeting(ws);
    }
    let stream = TcpStream::connect(url.trim_start_matches("ws://")).unwrap();
    stream.set_read_timeout(Some(TIMEOUT)).unwrap();
    let mut request = url.as_str().into_client_request().unwrap();
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        HeaderValue::from_static(SUBPROTOCOL),
    );
    let e = tungstenite::client(request, stream).unwrap_err();
    assert!(e.to_string().contains("503"), "{e}");
    interrupt(&child);
    for ws in &mut clients {
        assert!(receive(ws, |_| false).closed_by_server);
    }
    let status = exits_by_itself(&mut child, TIMEOUT);
    assert_eq!(status.code(), Some(130), "{status:?}");
}

/// RFC 4648 base64 (with padding) decoded.
fn unbase64(text: &str) -> Vec<u8> {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let sextet = |c: u8| ALPHABET.iter().position(|&a| a == c).unwrap() as u32;
    let mut out = Vec::new();
    for chunk in text.as_bytes().chunks(4) {
        let data: Vec<u8> = chunk.iter().copied().filter(|&c| c != b'=').collect();
        let v = data.iter().fold(0u32, |v, &c| v << 6 | sextet(c)) << (6 * (4 - data.len()));
        out.extend_from_slice(&v.to_be_bytes()[1..data.len()]);
    }
    out
}
