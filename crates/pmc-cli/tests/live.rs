//! `pmc simulate --live` for real: the binary is started on a free port, a WebSocket client on
//! loopback speaks Foxglove's ws-protocol v1 to it (subprotocol, serverInfo, advertise,
//! subscribe, messageData), and the server stops by itself. Every wait is bounded: a test that
//! would hang fails instead.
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
    let (mut child, lines) = start(&["--speed", "0.5", "--live-wait", "60"]);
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
