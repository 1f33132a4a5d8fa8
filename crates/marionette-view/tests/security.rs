//! What the server serves and how it answers bad input, over real sockets: raw HTTP
//! requests (so no client normalizes `..` or escapes) and a WebSocket client.
//!
//! The asset is a copy of AnimatedCube (glTF + .bin + PNG) in a scratch folder, with a file
//! beside it that it does not name, a file outside the folder, and one image URI pointing
//! at a symlink that leads outside.

use marionette_view::server::router;
use marionette_view::session::POSE_MAGIC;
use marionette_view::ViewAsset;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;
use tokio_tungstenite::tungstenite::{self, Message};

fn assets() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets")
}

/// A scratch site: `site/Scene.gltf` (+ its files), `site/unlisted.txt`, `outside.txt`,
/// `site/linked.png -> ../outside.txt` named by the glTF.
fn site(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("view-security-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    let site = dir.join("site");
    std::fs::create_dir_all(&site).unwrap();
    let cube = assets().join("gltf/AnimatedCube");
    for f in ["AnimatedCube.bin", "AnimatedCube_BaseColor.png"] {
        std::fs::copy(cube.join(f), site.join(f)).unwrap();
    }
    let gltf = std::fs::read_to_string(cube.join("AnimatedCube.gltf"))
        .unwrap()
        .replace("AnimatedCube_MetallicRoughness.png", "linked.png");
    std::fs::write(site.join("Scene.gltf"), gltf).unwrap();
    std::fs::write(site.join("unlisted.txt"), "not named by the asset").unwrap();
    std::fs::write(dir.join("outside.txt"), "secret").unwrap();
    #[cfg(unix)]
    std::os::unix::fs::symlink("../outside.txt", site.join("linked.png")).unwrap();
    site
}

/// Serves `file` on a free loopback port from a background thread.
fn serve(file: PathBuf) -> SocketAddr {
    let asset = ViewAsset::open(&file, None, &[]).expect("open the asset");
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .enable_all()
            .build()
            .unwrap();
        rt.block_on(async move {
            let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
            tx.send(listener.local_addr().unwrap()).unwrap();
            axum::serve(listener, router(Arc::new(asset)))
                .await
                .unwrap();
        });
    });
    rx.recv_timeout(Duration::from_secs(10)).unwrap()
}

/// Sends `request` as raw bytes; the status code (0 when the server closed without one)
/// and the body.
fn raw(addr: SocketAddr, request: &[u8]) -> (u16, Vec<u8>) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    s.write_all(request).unwrap();
    // Read until the server closes, or the response (headers + Content-Length) is complete
    // (a 400 to a WebSocket upgrade keeps the connection open).
    let mut out = Vec::new();
    let mut chunk = [0u8; 8192];
    loop {
        match s.read(&mut chunk) {
            Ok(0) | Err(_) => break,
            Ok(n) => out.extend_from_slice(&chunk[..n]),
        }
        if let Some(i) = out.windows(4).position(|w| w == b"\r\n\r\n") {
            let head = String::from_utf8_lossy(&out[..i]).to_ascii_lowercase();
            let length = head
                .lines()
                .find_map(|l| l.strip_prefix("content-length:"))
                .and_then(|v| v.trim().parse::<usize>().ok());
            if length.is_some_and(|n| out.len() >= i + 4 + n) {
                break;
            }
        }
    }
    let text = String::from_utf8_lossy(&out);
    let status = text
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let body = match out.windows(4).position(|w| w == b"\r\n\r\n") {
        Some(i) => out[i + 4..].to_vec(),
        None => Vec::new(),
    };
    (status, body)
}

fn get(addr: SocketAddr, path: &str) -> (u16, Vec<u8>) {
    raw(
        addr,
        format!("GET {path} HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n\r\n").as_bytes(),
    )
}

#[test]
fn only_the_opened_file_and_its_own_files_are_served() {
    let site = site("files");
    let addr = serve(site.join("Scene.gltf"));
    for name in [
        "Scene.gltf",
        "AnimatedCube.bin",
        "AnimatedCube_BaseColor.png",
    ] {
        let (status, body) = get(addr, &format!("/files/{name}"));
        assert_eq!(status, 200, "{name}");
        assert_eq!(body, std::fs::read(site.join(name)).unwrap(), "{name}");
    }
    let refused = [
        "/files/unlisted.txt",
        "/files/linked.png",
        "/files/../outside.txt",
        "/files/./Scene.gltf",
        "/files/%2e%2e/outside.txt",
        "/files/%2E%2E%2Foutside.txt",
        "/files/..%2foutside.txt",
        "/files/..%5coutside.txt",
        "/files/%252e%252e%252foutside.txt",
        "/files//etc/passwd",
        "/files/%2fetc%2fpasswd",
        "/files/%2Fetc/passwd",
        "/files/Scene.gltf%00",
        "/files/%ff",
        "/files/%zz",
        "/files/",
        "/files",
        "/../outside.txt",
        "/%2e%2e/outside.txt",
        "/api/image/1",
        "/api/image/99999999999999999999",
        "/api/image/-1",
        "/api/image/%2e%2e",
        "/nothing",
    ];
    for path in refused {
        let (status, body) = get(addr, path);
        assert_eq!(status, 404, "{path}: {}", String::from_utf8_lossy(&body));
        assert!(!String::from_utf8_lossy(&body).contains("secret"), "{path}");
    }
    assert_eq!(get(addr, "/api/image/0").0, 200);
}

#[test]
fn malformed_requests_get_an_error_and_the_server_keeps_serving() {
    let addr = serve(assets().join("gltf/Fox.glb"));
    let bad: [&[u8]; 6] = [
        b"GARBAGE\r\n\r\n",
        b"GET\r\n\r\n",
        b"GET /files/Fox.glb HTTP/9.9\r\n\r\n",
        b"\x00\x01\x02\x03\r\n\r\n",
        b"GET /ws HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\r\n",
        b"POST /api/asset HTTP/1.1\r\nHost: x\r\nContent-Length: 5\r\nConnection: close\r\n\r\nhello",
    ];
    for request in bad {
        let (status, _) = raw(addr, request);
        assert!(
            status == 0 || (400..500).contains(&status),
            "{:?} answered {status}",
            String::from_utf8_lossy(request)
        );
    }
    let (status, body) = get(addr, "/api/asset");
    assert_eq!(status, 200);
    assert!(String::from_utf8_lossy(&body).contains("\"Run\""));
}

fn text_reply(
    ws: &mut tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<TcpStream>>,
) -> serde_json::Value {
    loop {
        match ws.read().unwrap() {
            Message::Text(t) => return serde_json::from_str(t.as_str()).unwrap(),
            Message::Binary(_) => panic!("a pose frame where a text reply was expected"),
            _ => continue,
        }
    }
}

#[test]
fn malformed_websocket_messages_get_an_error_reply_and_change_nothing() {
    let addr = serve(assets().join("gltf/Fox.glb"));
    let (mut ws, _) = tungstenite::connect(format!("ws://{addr}/ws")).unwrap();
    let bad = [
        "not json",
        "{}",
        "[1,2,3]",
        r#"{"op":"frobnicate"}"#,
        r#"{"op":"pose"}"#,
        r#"{"op":"pose","t":"soon"}"#,
        r#"{"op":"pose","t":1e300}"#,
        r#"{"op":"pose","t":0.5,"extra":1}"#,
        r#"{"op":"configure","clip":99}"#,
        r#"{"op":"configure","clip":2,"rate":1e9}"#,
        r#"{"op":"configure","clip":2,"loop":"sideways"}"#,
        r#"{"op":"configure","clip":2,"blend":{"clip":1,"weight":-2}}"#,
        r#"{"op":"configure","clip":2,"fade":{"clip":1,"at_secs":-1,"secs":0.3}}"#,
        r#"{"op":"configure","clip":2,"fade":{"clip":1,"at_secs":1,"secs":-0.3}}"#,
        r#"{"op":"configure","clip":2,"root_motion":4000000000}"#,
        r#"{"op":"frame","yaw_deg":1e40,"pitch_deg":0}"#,
        r#"{"op":"param","name":"speed","value":1,"t":0}"#,
        r#"{"op":"param","name":"speed","value":[1],"t":"now"}"#,
    ];
    for message in bad {
        ws.send(Message::text(message)).unwrap();
        let reply = text_reply(&mut ws);
        assert_eq!(reply["type"], "error", "{message} → {reply}");
        let text = reply["message"].as_str().unwrap();
        assert!(
            !text.is_empty() && !text.contains('\n'),
            "{message} → {text:?}"
        );
    }
    ws.send(Message::binary(vec![1u8, 2, 3])).unwrap();
    assert_eq!(text_reply(&mut ws)["type"], "error");
    // Still working: configure Run and ask for a pose.
    ws.send(Message::text(r#"{"op":"configure","clip":2}"#))
        .unwrap();
    let reply = text_reply(&mut ws);
    assert_eq!(reply["type"], "configured", "{reply}");
    ws.send(Message::text(r#"{"op":"pose","t":0.5}"#)).unwrap();
    match ws.read().unwrap() {
        Message::Binary(b) => {
            assert_eq!(u32::from_le_bytes([b[0], b[1], b[2], b[3]]), POSE_MAGIC);
            let t = f64::from_le_bytes(b[16..24].try_into().unwrap());
            assert_eq!(t, 0.5);
        }
        other => panic!("expected a pose frame, got {other:?}"),
    }
    // A message over the size limit closes that connection only.
    let huge = format!(r#"{{"op":"pose","t":0.5,"pad":"{}"}}"#, "x".repeat(200_000));
    let _ = ws.send(Message::text(huge));
    let closed = (0..4).any(|_| matches!(ws.read(), Err(_) | Ok(Message::Close(_))));
    assert!(closed, "an oversized message left the connection open");
    let (mut again, _) = tungstenite::connect(format!("ws://{addr}/ws")).unwrap();
    again
        .send(Message::text(r#"{"op":"configure","clip":0}"#))
        .unwrap();
    assert_eq!(text_reply(&mut again)["type"], "configured");
}

#[test]
fn the_server_listens_on_loopback_unless_told_otherwise() {
    let options = marionette_view::ViewOptions::new(PathBuf::from("x.glb"));
    assert!(options.bind.is_loopback());
    assert_eq!(
        marionette_view::url_of("127.0.0.1:8080".parse().unwrap()),
        "http://127.0.0.1:8080/"
    );
    assert_eq!(
        marionette_view::url_of("[::1]:80".parse().unwrap()),
        "http://[::1]:80/"
    );
}
