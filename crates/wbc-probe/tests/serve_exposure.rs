//! `serve` is safe to leave running: a client without the token learns nothing, idle or
//! excess connections cannot exhaust it, a client asking for the URDF in a loop does not
//! grow it, an accept error (out of descriptors) is survived, and an address off this
//! machine needs to be asked for. Against the real binary, on private prefixes.

use std::io::{BufRead, BufReader, Read};
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

const BIN: &str = env!("CARGO_BIN_EXE_wbc-probe");
const MODEL: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../models/iCubGenova04/model.urdf"
);

/// A running `wbc-probe serve` and where it listens.
struct Served {
    child: Child,
    port: u16,
    token: String,
}

impl Served {
    /// Starts `serve` with `args`, through `sh -c` when `shell_prefix` is given (a
    /// `ulimit`), and reads the URL it prints.
    fn start(test: &str, args: &[&str], shell_prefix: Option<&str>) -> Self {
        let prefix = format!("/serve-exposure-{test}-{}", std::process::id());
        let controller = format!("{prefix}-ctrl");
        let mut all: Vec<String> = vec![
            "serve".into(),
            "--bind".into(),
            "127.0.0.1:0".into(),
            "--prefix".into(),
            prefix,
            "--controller-prefix".into(),
            controller,
            "--duration".into(),
            "60".into(),
        ];
        all.extend(args.iter().map(|s| s.to_string()));
        let mut cmd = match shell_prefix {
            Some(p) => {
                let quoted: Vec<String> = all.iter().map(|a| format!("'{a}'")).collect();
                let mut c = Command::new("sh");
                c.arg("-c")
                    .arg(format!("{p} && exec '{BIN}' {}", quoted.join(" ")));
                c
            }
            None => {
                let mut c = Command::new(BIN);
                c.args(&all);
                c
            }
        };
        let mut child = cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("serve starts");
        let mut out = BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        while !line.starts_with("serving on ") {
            line.clear();
            assert!(
                out.read_line(&mut line).unwrap() > 0,
                "serve exited before serving"
            );
        }
        // serving on ws://127.0.0.1:PORT/?token=TOKEN (…)
        let url = line.split_whitespace().nth(2).unwrap();
        let rest = url.strip_prefix("ws://127.0.0.1:").unwrap();
        let (port, token) = rest.split_once("/?token=").unwrap();
        // Keep draining stdout so the summary can be written at exit.
        std::thread::spawn(move || {
            let mut sink = String::new();
            let _ = out.read_to_string(&mut sink);
        });
        Served {
            child,
            port: port.parse().unwrap(),
            token: token.to_string(),
        }
    }

    fn rss_kb(&self) -> u64 {
        let status = std::fs::read_to_string(format!("/proc/{}/status", self.child.id())).unwrap();
        let line = status.lines().find(|l| l.starts_with("VmRSS:")).unwrap();
        line.split_whitespace().nth(1).unwrap().parse().unwrap()
    }

    /// SIGTERM, then its stderr.
    fn stop(mut self) -> String {
        unsafe { libc::kill(self.child.id() as i32, libc::SIGTERM) };
        let status = self.child.wait().unwrap();
        let mut err = String::new();
        self.child
            .stderr
            .take()
            .unwrap()
            .read_to_string(&mut err)
            .unwrap();
        assert!(status.success(), "serve exited with {status}: {err}");
        err
    }
}

impl Drop for Served {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

type Ws = WebSocket<tungstenite::stream::MaybeTlsStream<TcpStream>>;

/// Connects with `token` (none: no query) and the Foxglove subprotocol.
fn connect(port: u16, token: Option<&str>) -> Result<Ws, tungstenite::Error> {
    let url = match token {
        Some(t) => format!("ws://127.0.0.1:{port}/?token={t}"),
        None => format!("ws://127.0.0.1:{port}/"),
    };
    let mut req = url.into_client_request().unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    tungstenite::connect(req).map(|(ws, _)| ws)
}

fn http_status(r: Result<Ws, tungstenite::Error>) -> Option<u16> {
    match r {
        Err(tungstenite::Error::Http(resp)) => Some(resp.status().as_u16()),
        _ => None,
    }
}

/// The first text message: the server's `serverInfo`.
fn first_op(ws: &mut Ws) -> String {
    loop {
        if let Message::Text(t) = ws.read().unwrap() {
            let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
            return v["op"].as_str().unwrap().to_string();
        }
    }
}

#[test]
fn a_client_without_the_token_is_refused_before_it_learns_anything() {
    let s = Served::start("token", &["--urdf", MODEL, "--accept-push"], None);
    assert_eq!(http_status(connect(s.port, None)), Some(401));
    assert_eq!(
        http_status(connect(s.port, Some("0123456789abcdef0123456789abcdef"))),
        Some(401)
    );
    let short = &s.token[..s.token.len() - 1];
    assert_eq!(http_status(connect(s.port, Some(short))), Some(401));
    // The right token, but no Foxglove subprotocol.
    let req = format!("ws://127.0.0.1:{}/?token={}", s.port, s.token);
    assert_eq!(
        http_status(tungstenite::connect(req).map(|(ws, _)| ws)),
        Some(400)
    );
    let mut ws = connect(s.port, Some(&s.token)).expect("the token opens it");
    assert_eq!(first_op(&mut ws), "serverInfo");
    drop(ws);
    let err = s.stop();
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn a_token_file_must_be_private() {
    let dir = std::env::temp_dir().join(format!("wbc-serve-token-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("token");
    std::fs::write(&file, "a-token-of-enough-length-42\n").unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&file, std::fs::Permissions::from_mode(0o644)).unwrap();
    let out = Command::new(BIN)
        .args([
            "serve",
            "--bind",
            "127.0.0.1:0",
            "--duration",
            "1",
            "--token-file",
        ])
        .arg(&file)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("readable by other users (mode 644)"), "{err}");
    std::fs::set_permissions(&file, std::fs::Permissions::from_mode(0o600)).unwrap();
    let s = Served::start("tokenfile", &["--token-file", file.to_str().unwrap()], None);
    assert_eq!(s.token, "TOKEN", "a token from a file is not printed");
    let mut ws = connect(s.port, Some("a-token-of-enough-length-42")).expect("the file's token opens it");
    assert_eq!(first_op(&mut ws), "serverInfo");
    drop(ws);
    s.stop();
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_address_off_this_machine_must_be_asked_for() {
    let out = Command::new(BIN)
        .args(["serve", "--bind", "0.0.0.0:0", "--duration", "1"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("not a loopback address") && err.contains("--allow-remote"),
        "{err}"
    );
    for bad in ["0", "65", "x"] {
        let out = Command::new(BIN)
            .args(["serve", "--max-clients", bad, "--duration", "1"])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "--max-clients {bad}");
    }
}

/// Idle connections hold a slot only until their handshake times out or they close; one
/// beyond `--max-clients` is answered 503 at once.
#[test]
fn connections_are_bounded_and_slots_come_back() {
    let s = Served::start("bounded", &["--max-clients", "2"], None);
    let idle: Vec<TcpStream> = (0..2)
        .map(|_| TcpStream::connect(("127.0.0.1", s.port)).unwrap())
        .collect();
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(http_status(connect(s.port, Some(&s.token))), Some(503));
    drop(idle);
    let t0 = Instant::now();
    let mut ws = loop {
        match connect(s.port, Some(&s.token)) {
            Ok(ws) => break ws,
            Err(_) if t0.elapsed() < Duration::from_secs(3) => std::thread::sleep(Duration::from_millis(50)),
            Err(e) => panic!("no slot came back after the idle connections closed: {e}"),
        }
    };
    assert_eq!(first_op(&mut ws), "serverInfo");
    // Connections that never finish their handshake time out and free their slot too.
    let _second = connect(s.port, Some(&s.token)).unwrap();
    let _stuck = TcpStream::connect(("127.0.0.1", s.port)).unwrap();
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(http_status(connect(s.port, Some(&s.token))), Some(503));
    drop(ws);
    std::thread::sleep(Duration::from_millis(200));
    let _third = connect(s.port, Some(&s.token)).expect("the closed client's slot is free");
    s.stop();
}

/// Four clients asking for the 140 kB URDF a thousand times each, without reading the
/// answers, grew the old server (the foxglove crate's) to 879 MiB; here each answer is
/// written before the next request is read, and a client that stops reading is dropped.
#[test]
fn parameter_requests_in_a_loop_do_not_grow_the_server() {
    let s = Served::start("params", &["--urdf", MODEL], None);
    let before = s.rss_kb();
    let request =
        serde_json::json!({"op": "getParameters", "parameterNames": ["/robot_description"], "id": "x"})
            .to_string();
    let clients: Vec<_> = (0..4)
        .map(|_| {
            let mut ws = connect(s.port, Some(&s.token)).unwrap();
            let request = request.clone();
            std::thread::spawn(move || {
                for _ in 0..1000 {
                    if ws.send(Message::text(request.clone())).is_err() {
                        break; // dropped by the server: it stopped waiting for us
                    }
                }
                std::thread::sleep(Duration::from_secs(3));
                ws
            })
        })
        .collect();
    let mut peak = before;
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(3) {
        peak = peak.max(s.rss_kb());
        std::thread::sleep(Duration::from_millis(50));
    }
    let clients: Vec<Ws> = clients.into_iter().map(|h| h.join().unwrap()).collect();
    peak = peak.max(s.rss_kb());
    assert!(
        peak < before + 64 * 1024,
        "serve grew from {before} kB to {peak} kB under 4 × 1000 parameter requests"
    );
    drop(clients);
    // It still serves.
    let mut ws = connect(s.port, Some(&s.token)).unwrap();
    assert_eq!(first_op(&mut ws), "serverInfo");
    s.stop();
}

/// Out of file descriptors (`ulimit -n 50`, connections beyond it), `accept` fails; the
/// old server stopped accepting for good. This one logs, retries, and serves again once
/// the connections are gone.
#[test]
fn running_out_of_descriptors_is_survived() {
    let s = Served::start("fds", &["--max-clients", "64"], Some("ulimit -n 50"));
    let mut idle = Vec::new();
    for _ in 0..40 {
        if let Ok(c) = TcpStream::connect(("127.0.0.1", s.port)) {
            idle.push(c);
        }
    }
    std::thread::sleep(Duration::from_millis(1500));
    drop(idle);
    let t0 = Instant::now();
    let mut ws = loop {
        match connect(s.port, Some(&s.token)) {
            Ok(ws) => break ws,
            Err(_) if t0.elapsed() < Duration::from_secs(10) => {
                std::thread::sleep(Duration::from_millis(100))
            }
            Err(e) => panic!("serve did not recover from running out of descriptors: {e}"),
        }
    };
    assert_eq!(first_op(&mut ws), "serverInfo");
    drop(ws);
    let err = s.stop();
    assert!(
        err.contains("accepting a connection failed"),
        "no accept error was met: {err}"
    );
}
