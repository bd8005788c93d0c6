//! Regression tests for issue 15: the server against peers that misbehave
//! on purpose (stop reading, never speak, steal ids, exhaust ids and file
//! descriptors, send bad bytes to the control port). Loopback only; every
//! wait has a timeout.

use std::io::{BufRead, Read, Write};
use std::net::SocketAddr;
use std::time::Duration;

use evobot_proto::control::{Request, Response};
use evobot_proto::fleet::Protocol;
use evobot_proto::message::Command;
use evobot_proto::server::{Server, ServerConfig, ServerError};
use evobot_proto::session::SessionConfig;
use evobot_proto::v2;
use tokio::io::{AsyncBufReadExt, AsyncReadExt, AsyncWriteExt, BufReader};
use tokio::net::TcpStream;

mod common;
use common::{LONG, config, control, control_with, line_of, robot, spawn_tcp, wait_for};

fn hello(id: u16, seq: u32) -> Vec<u8> {
    v2::Frame {
        robot_id: id,
        seq,
        robot_time_ms: 1000 + seq,
        message: v2::Message::Hello(v2::Hello {
            versions: v2::VersionSet::V2,
            name: format!("raw{id}"),
            ..v2::Hello::default()
        }),
    }
    .to_bytes()
    .unwrap()
}

/// Read until end of stream (or `LONG`): the frames the server sent.
async fn frames_until_eof(s: &mut TcpStream) -> Vec<v2::Frame> {
    let mut dec = v2::Decoder::new(v2::Limits::default());
    let mut buf = [0u8; 4096];
    let mut frames = Vec::new();
    loop {
        match tokio::time::timeout(LONG, s.read(&mut buf)).await {
            Ok(Ok(0)) | Ok(Err(_)) => break,
            Ok(Ok(n)) => {
                dec.feed(&buf[..n]);
                while let Some(f) = dec.poll() {
                    frames.push(f);
                }
            }
            Err(_) => panic!("the server did not close the link"),
        }
    }
    frames
}

/// Whether the server closes `s` (end of stream or reset) within `LONG`.
async fn closed_by_server(s: &mut TcpStream) -> bool {
    let mut buf = [0u8; 4096];
    let deadline = tokio::time::Instant::now() + LONG;
    loop {
        match tokio::time::timeout_at(deadline, s.read(&mut buf)).await {
            Ok(Ok(0)) | Ok(Err(_)) => return true,
            Ok(Ok(_)) => {}
            Err(_) => return false,
        }
    }
}

// Item 6 ------------------------------------------------------------------

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn control_port_answers_invalid_utf8_with_an_error_and_stays_open() {
    let server = Server::start(config()).await.unwrap();
    let addr = server.control_addr().unwrap();
    let mut s = TcpStream::connect(addr).await.unwrap();
    s.write_all(b"{\"op\":\"st\xff\xfeatus\"}\n{\"op\":\"status\"}\n")
        .await
        .unwrap();
    let mut r = BufReader::new(s);
    let mut first = String::new();
    let mut second = String::new();
    tokio::time::timeout(LONG, async {
        r.read_line(&mut first).await.unwrap();
        r.read_line(&mut second).await.unwrap();
    })
    .await
    .expect("no answer to a line of invalid UTF-8");
    match serde_json::from_str::<Response>(&first) {
        Ok(Response::Error { message }) => {
            assert!(
                message.starts_with("bad request: invalid UTF-8"),
                "{message}"
            )
        }
        other => panic!("{first:?}: {other:?}"),
    }
    assert!(
        matches!(
            serde_json::from_str::<Response>(&second),
            Ok(Response::Status(_))
        ),
        "the connection must stay open after a bad line: {second:?}"
    );
    server.shutdown().await;
}

// Item 7 ------------------------------------------------------------------

/// The kernel's cap on listen backlogs, if readable.
fn somaxconn() -> Option<usize> {
    std::fs::read_to_string("/proc/sys/net/core/somaxconn")
        .ok()?
        .trim()
        .parse()
        .ok()
}

#[test]
fn listen_backlog_holds_a_burst_of_connections_before_any_accept() {
    const BURST: usize = 600;
    if somaxconn().is_some_and(|m| m < BURST) {
        eprintln!("skipped: net.core.somaxconn is below {BURST}");
        return;
    }
    // A current-thread runtime runs the server's tasks only while it is
    // driven: after `start` returns nothing accepts, so every connection of
    // the burst has to wait in the listen backlog. With a backlog of 128
    // the kernel drops the SYNs beyond it and those connects time out.
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let server = rt
        .block_on(Server::start(ServerConfig {
            listen_backlog: 1024,
            ..config()
        }))
        .unwrap();
    let addr = server.robots_addr().unwrap();
    let mut clients = Vec::with_capacity(BURST);
    for i in 0..BURST {
        match std::net::TcpStream::connect_timeout(&addr, Duration::from_secs(3)) {
            Ok(c) => clients.push(c),
            Err(e) => panic!("connection {i} of the burst failed: {e}"),
        }
    }
    drop(clients);
    rt.block_on(async {
        tokio::time::timeout(LONG, server.shutdown())
            .await
            .expect("shutdown took too long")
    });
}

// Item 3 ------------------------------------------------------------------

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn legacy_ids_never_wrap_into_live_v2_ids_and_run_out_cleanly() {
    let server = Server::start(ServerConfig {
        legacy_tcp_ids: 0xFFFD,
        session: SessionConfig {
            negotiation_timeout: Duration::from_millis(200),
            idle_timeout: Duration::from_secs(60),
            ..SessionConfig::default()
        },
        ..config()
    })
    .await
    .unwrap();
    let h = server.handle();
    let addr = server.robots_addr().unwrap();
    // A v2 robot with id 0, the id a wrapping counter gives the third
    // silent link (robot 0's own link reserves 0xFFFD).
    let bot0 = spawn_tcp(addr, robot(0, Protocol::V2));
    wait_for(&h, LONG.as_secs_f64(), "robot 0 streaming", |h| {
        h.fleet()
            .robot(0)
            .is_some_and(|r| r.connected && r.counters.sensor_packets >= 3)
    })
    .await;
    // Three silent links: the first two become legacy robots 0xFFFE and
    // 0xFFFF; no id is left for the third.
    let mut silent = Vec::new();
    for _ in 0..3 {
        silent.push(TcpStream::connect(addr).await.unwrap());
    }
    wait_for(&h, LONG.as_secs_f64(), "two legacy robots", |h| {
        let f = h.fleet();
        [0xFFFE, 0xFFFF]
            .iter()
            .all(|id| f.robot(*id).is_some_and(|r| r.connected))
    })
    .await;
    assert!(
        closed_by_server(&mut silent[2]).await,
        "the link without an id must be closed"
    );
    assert_eq!(h.server_counters().legacy_ids_exhausted, 1);
    let f = h.fleet();
    let r0 = f.robot(0).unwrap();
    assert_eq!(r0.protocol, Some(Protocol::V2), "{r0:#?}");
    assert_eq!(r0.name, "bot0");
    assert_eq!(r0.counters.connections, 1);
    assert_eq!(f.len(), 3);

    // Robot 0 still gets its own commands.
    let acked = r0.counters.commands_acked;
    h.send(0, Command::ReadIr).unwrap();
    wait_for(&h, LONG.as_secs_f64(), "robot 0's ack", |h| {
        h.fleet().robot(0).unwrap().counters.commands_acked == acked + 1
    })
    .await;

    // An id is not reused while its robot is known: after robot 0xFFFE
    // leaves, its record keeps the id taken.
    drop(silent.remove(0));
    wait_for(&h, LONG.as_secs_f64(), "robot 0xFFFE gone", |h| {
        !h.fleet().robot(0xFFFE).unwrap().connected
    })
    .await;
    let mut late = TcpStream::connect(addr).await.unwrap();
    assert!(closed_by_server(&mut late).await);
    assert_eq!(h.server_counters().legacy_ids_exhausted, 2);
    bot0.stop().await;
    tokio::time::timeout(LONG, server.shutdown()).await.unwrap();
}

// Item 1 ------------------------------------------------------------------

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_robot_that_stops_reading_gets_commands_refused_and_its_link_ends() {
    // No retransmission gives up before the link times out (2 s), so the
    // in-flight window stays full: the bound below holds however slowly
    // the flood goes through.
    let server = Server::start(ServerConfig {
        session: SessionConfig {
            ack_timeout: Duration::from_secs(60),
            ..SessionConfig::default()
        },
        ..config()
    })
    .await
    .unwrap();
    let h = server.handle();
    let control_addr = server.control_addr().unwrap();
    // A robot with a small receive buffer that says Hello and never reads
    // (nor sends anything more).
    let socket = tokio::net::TcpSocket::new_v4().unwrap();
    socket.set_recv_buffer_size(4096).unwrap();
    let mut stuck = socket.connect(server.robots_addr().unwrap()).await.unwrap();
    stuck.write_all(&hello(5, 0)).await.unwrap();
    wait_for(&h, LONG.as_secs_f64(), "robot 5 identified", |h| {
        h.connected() == [5]
    })
    .await;

    // A flood of commands through the control port, pipelined.
    const N: usize = 3000;
    let c = TcpStream::connect(control_addr).await.unwrap();
    let (r, mut w) = c.into_split();
    let req = line_of(
        &Request::Send {
            robot: Some(5),
            command: Command::ReadIr,
        },
        None,
    );
    let writer = tokio::spawn(async move {
        let all = req.repeat(N);
        w.write_all(all.as_bytes()).await.unwrap();
        w
    });
    // `gone`: answers after the link timed out (only on a very slow run).
    let (mut sent, mut refused, mut gone) = (0u64, 0u64, 0u64);
    let mut lines = BufReader::new(r).lines();
    tokio::time::timeout(LONG, async {
        for _ in 0..N {
            let line = lines.next_line().await.unwrap().unwrap();
            match serde_json::from_str::<Response>(&line).unwrap() {
                Response::Sent { robots: 1 } => sent += 1,
                Response::Error { message } if message.contains("command queue full") => {
                    refused += 1
                }
                Response::Error { message } if message.contains("not connected") => gone += 1,
                other => panic!("{other:?}"),
            }
        }
    })
    .await
    .expect("the control port stopped answering");
    drop(writer.await.unwrap());
    // At most the in-flight window and the queue were taken; the rest was
    // refused, and counted.
    let cfg = ServerConfig::default();
    assert!(
        sent <= (cfg.command_queue + cfg.session.max_in_flight) as u64,
        "sent {sent}"
    );
    assert!(refused > 0);
    assert_eq!(sent + refused + gone, N as u64);
    let counters = h.fleet().robot(5).unwrap().counters;
    assert_eq!(counters.commands_queue_full, refused);
    // The link's timers still run: the silent robot's link times out after
    // 2 s (generous bound: 10 s), and it is shown disconnected.
    wait_for(&h, LONG.as_secs_f64(), "the stuck link to end", |h| {
        h.connected().is_empty() && !h.fleet().robot(5).unwrap().connected
    })
    .await;
    let c = h.fleet().robot(5).unwrap().counters;
    assert_eq!(
        c.commands_sent,
        c.commands_acked + c.commands_refused + c.commands_unanswered + c.commands_superseded
    );
    assert_eq!(sent, c.commands_sent + c.commands_dropped);
    tokio::time::timeout(LONG, server.shutdown())
        .await
        .expect("shutdown must not wait for a peer that does not read");
    drop(stuck);
}

// Item 4 ------------------------------------------------------------------

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_second_hello_with_a_live_robots_id_is_refused_and_the_robot_stays_reachable() {
    let server = Server::start(config()).await.unwrap();
    let h = server.handle();
    let addr = server.robots_addr().unwrap();
    let bot = spawn_tcp(addr, robot(7, Protocol::V2));
    wait_for(&h, LONG.as_secs_f64(), "robot 7 streaming", |h| {
        h.fleet()
            .robot(7)
            .is_some_and(|r| r.connected && r.counters.sensor_packets >= 3)
    })
    .await;

    // An impostor says Hello as robot 7: no HelloAck, a Bye(Other), closed.
    let mut impostor = TcpStream::connect(addr).await.unwrap();
    impostor.write_all(&hello(7, 0)).await.unwrap();
    let frames = frames_until_eof(&mut impostor).await;
    assert_eq!(frames.len(), 1, "{frames:?}");
    assert_eq!(frames[0].robot_id, 7);
    assert_eq!(
        frames[0].message,
        v2::Message::Bye(v2::ByeReason::Other),
        "{frames:?}"
    );
    drop(impostor);
    assert_eq!(h.server_counters().id_conflicts, 1);

    // The real robot is still connected, reachable, and its record is its
    // own.
    tokio::time::sleep(Duration::from_millis(100)).await;
    let r = h.fleet().robot(7).unwrap().clone();
    assert!(r.connected);
    assert_eq!(r.name, "bot7");
    assert_eq!(r.counters.connections, 1);
    assert_eq!(r.counters.id_conflicts, 1);
    h.send(7, Command::ReadIr).unwrap();
    wait_for(&h, LONG.as_secs_f64(), "robot 7's ack", |h| {
        h.fleet().robot(7).unwrap().counters.commands_acked == r.counters.commands_acked + 1
    })
    .await;
    bot.stop().await;
    tokio::time::timeout(LONG, server.shutdown()).await.unwrap();
}

// Item 2 ------------------------------------------------------------------

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn connection_caps_refuse_and_count_and_the_control_port_still_answers() {
    let server = Server::start(ServerConfig {
        max_robot_links: 2,
        max_controllers: 2,
        ..config()
    })
    .await
    .unwrap();
    let h = server.handle();
    let addr = server.robots_addr().unwrap();
    let control_addr = server.control_addr().unwrap();
    let mut robots = Vec::new();
    for _ in 0..5 {
        robots.push(TcpStream::connect(addr).await.unwrap());
    }
    wait_for(&h, LONG.as_secs_f64(), "three refused robot links", |h| {
        h.server_counters().robot_links_refused == 3
    })
    .await;
    for r in robots.iter_mut().skip(2) {
        assert!(closed_by_server(r).await);
    }

    // Two idle controllers fill the control port; a third is closed.
    let idle_a = TcpStream::connect(control_addr).await.unwrap();
    let idle_b = TcpStream::connect(control_addr).await.unwrap();
    wait_for(&h, LONG.as_secs_f64(), "a refused controller", |h| {
        // Keep knocking until one is refused (the idle two are accepted in
        // order before it).
        let _ = std::net::TcpStream::connect(control_addr);
        h.server_counters().controllers_refused >= 1
    })
    .await;
    drop(idle_a);
    // Once one idle controller left, the port answers again.
    let deadline = tokio::time::Instant::now() + LONG;
    let status = loop {
        if let Some(Response::Status(s)) = control_with(control_addr, &Request::Status, None).await
        {
            break s;
        }
        assert!(tokio::time::Instant::now() < deadline);
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    assert_eq!(status.server.robot_links_refused, 3);
    assert!(status.server.controllers_refused >= 1);
    drop(idle_b);
    tokio::time::timeout(LONG, server.shutdown()).await.unwrap();
}

/// `evobot-server` as a child under a lowered open-file limit.
struct Child {
    child: std::process::Child,
    stderr: std::sync::mpsc::Receiver<String>,
    robots: SocketAddr,
    control: SocketAddr,
}

impl Child {
    fn start(nofile: u32, extra: &[&str]) -> Self {
        let mut child = std::process::Command::new("sh")
            .arg("-c")
            .arg(format!("ulimit -n {nofile} && exec \"$0\" \"$@\""))
            .arg(env!("CARGO_BIN_EXE_evobot-server"))
            .args([
                "--listen",
                "127.0.0.1:0",
                "--control",
                "127.0.0.1:0",
                "--status-every",
                "0",
                "--final-json",
            ])
            .args(extra)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let stderr = child.stderr.take().unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stderr).lines() {
                let Ok(line) = line else { break };
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let addr_in = |line: &str| -> Option<SocketAddr> {
            line.split_whitespace().find_map(|w| w.parse().ok())
        };
        let (mut robots, mut control) = (None, None);
        while robots.is_none() || control.is_none() {
            let line = rx.recv_timeout(LONG).expect("the server did not start");
            if line.contains("robots on tcp") {
                robots = addr_in(&line);
            } else if line.contains("control on tcp") {
                control = addr_in(&line);
            }
        }
        Self {
            child,
            stderr: rx,
            robots: robots.unwrap(),
            control: control.unwrap(),
        }
    }

    /// Stop it with Ctrl-C and return its final status.
    fn stop(mut self) -> serde_json::Value {
        let pid = self.child.id().to_string();
        let _ = std::process::Command::new("kill")
            .args(["-INT", &pid])
            .status();
        let mut out = String::new();
        let mut stdout = self.child.stdout.take().unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let _ = stdout.read_to_string(&mut out);
            let _ = tx.send(out);
        });
        let out = match rx.recv_timeout(LONG) {
            Ok(out) => out,
            Err(_) => {
                let _ = self.child.kill();
                panic!("the server did not stop on SIGINT");
            }
        };
        let exit = self.child.wait();
        serde_json::from_str(out.trim()).unwrap_or_else(|e| {
            let err: Vec<String> = self.stderr.try_iter().collect();
            panic!("{e}: {out:?}, exit {exit:?}, stderr {err:#?}")
        })
    }
}

fn status_of(addr: SocketAddr) -> Option<serde_json::Value> {
    let mut s = std::net::TcpStream::connect_timeout(&addr, Duration::from_secs(2)).ok()?;
    s.set_read_timeout(Some(Duration::from_secs(5))).ok()?;
    s.write_all(b"{\"op\":\"status\"}\n").ok()?;
    let mut line = String::new();
    std::io::BufReader::new(s).read_line(&mut line).ok()?;
    serde_json::from_str(&line).ok()
}

#[test]
fn at_the_open_file_limit_the_control_port_answers_and_accepts_back_off() {
    // The issue's case: `ulimit -n 256`, 300 robot connections, default
    // options. The default cap keeps the robot links under the limit, so
    // the control port still answers and the extra links are counted.
    let server = Child::start(256, &[]);
    let clients: Vec<_> = (0..300)
        .filter_map(|_| std::net::TcpStream::connect(server.robots).ok())
        .collect();
    assert_eq!(clients.len(), 300);
    let deadline = std::time::Instant::now() + LONG;
    loop {
        let status = status_of(server.control).expect("the control port must answer");
        let refused = status["server"]["robot_links_refused"].as_u64().unwrap();
        if refused >= 100 {
            assert_eq!(status["server"]["accept_errors"].as_u64(), Some(0));
            break;
        }
        assert!(std::time::Instant::now() < deadline, "{status}");
        std::thread::sleep(Duration::from_millis(50));
    }
    drop(clients);
    server.stop();

    // With the cap set above the limit the descriptors do run out: accept
    // then fails, and must back off instead of spinning (a spinning loop
    // fails millions of times in the second measured here; with back-off
    // it is a few dozen at most).
    let server = Child::start(256, &["--max-robots", "1000"]);
    let clients: Vec<_> = (0..300)
        .filter_map(|_| std::net::TcpStream::connect(server.robots).ok())
        .collect();
    std::thread::sleep(Duration::from_secs(1));
    let status = server.stop();
    drop(clients);
    let errors = status["server"]["accept_errors"].as_u64().unwrap();
    assert!((1..200).contains(&errors), "accept errors {errors}");
}

// Item 5 ------------------------------------------------------------------

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn silent_links_are_closed_after_the_idle_timeout_and_leave_no_record() {
    let server = Server::start(ServerConfig {
        session: SessionConfig {
            negotiation_timeout: Duration::from_millis(100),
            idle_timeout: Duration::from_millis(300),
            ..SessionConfig::default()
        },
        ..config()
    })
    .await
    .unwrap();
    let h = server.handle();
    let addr = server.robots_addr().unwrap();
    let mut silent = Vec::new();
    for _ in 0..20 {
        silent.push(TcpStream::connect(addr).await.unwrap());
    }
    // One more that sends only garbage (no valid frame either).
    let mut noisy = TcpStream::connect(addr).await.unwrap();
    noisy.write_all(&[0xEB; 64]).await.unwrap();
    for s in &mut silent {
        assert!(closed_by_server(s).await, "a silent link stayed open");
    }
    assert!(closed_by_server(&mut noisy).await);
    wait_for(&h, LONG.as_secs_f64(), "21 idle links closed", |h| {
        h.server_counters().idle_links_closed == 21
    })
    .await;
    let status = h.status();
    assert_eq!(status.robots_total, 0, "{status:#?}");
    assert!(status.robots.is_empty());
    tokio::time::timeout(LONG, server.shutdown()).await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn departed_records_are_bounded_and_the_status_rows_come_in_pages() {
    let server = Server::start(ServerConfig {
        max_departed_records: 3,
        ..config()
    })
    .await
    .unwrap();
    let h = server.handle();
    let addr = server.robots_addr().unwrap();
    // Six robots say Hello and leave, one after the other.
    for id in 1..=6u16 {
        let mut s = TcpStream::connect(addr).await.unwrap();
        s.write_all(&hello(id, 0)).await.unwrap();
        wait_for(&h, LONG.as_secs_f64(), "identified", |h| {
            h.connected() == [id]
        })
        .await;
        drop(s);
        wait_for(&h, LONG.as_secs_f64(), "gone", |h| h.connected().is_empty()).await;
    }
    let status = h.status();
    assert_eq!(status.robots_total, 3);
    assert_eq!(status.server.records_expired, 3);
    // The ones heard from last are kept.
    let ids: Vec<u16> = status.robots.iter().map(|r| r.id).collect();
    assert_eq!(ids, [4, 5, 6]);

    // Pages of two rows.
    let page = |after| match h.handle_request(Request::Robots { after, limit: 2 }) {
        Response::Robots { robots, next } => {
            (robots.iter().map(|r| r.id).collect::<Vec<_>>(), next)
        }
        other => panic!("{other:?}"),
    };
    assert_eq!(page(None), (vec![4, 5], Some(5)));
    assert_eq!(page(Some(5)), (vec![6], None));
    let line = r#"{"op":"robots","after":4}"#;
    let req: Request = serde_json::from_str(line).unwrap();
    assert_eq!(
        req,
        Request::Robots {
            after: Some(4),
            limit: evobot_proto::control::MAX_STATUS_ROWS
        }
    );
    tokio::time::timeout(LONG, server.shutdown()).await.unwrap();
}

// Item 8 ------------------------------------------------------------------

#[test]
fn a_control_port_off_loopback_needs_a_token_or_insecure() {
    // Checked before anything is bound: no socket is opened here.
    let off = |addr: &str| ServerConfig {
        robots_tcp: None,
        control_tcp: Some(addr.parse().unwrap()),
        ..ServerConfig::default()
    };
    for addr in ["0.0.0.0:7071", "192.0.2.1:7071", "[::]:7071"] {
        assert!(matches!(
            off(addr).check_control(),
            Err(ServerError::InsecureControl(_))
        ));
        let with_token = ServerConfig {
            control_token: Some("t".into()),
            ..off(addr)
        };
        assert!(with_token.check_control().is_ok());
        let insecure = ServerConfig {
            insecure_control: true,
            ..off(addr)
        };
        assert!(insecure.check_control().is_ok());
    }
    for addr in ["127.0.0.1:7071", "[::1]:7071"] {
        assert!(off(addr).check_control().is_ok());
    }
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    match rt.block_on(Server::start(off("0.0.0.0:0"))) {
        Err(ServerError::InsecureControl(_)) => {}
        other => panic!("{other:?}"),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_a_control_token_every_request_must_carry_it() {
    let server = Server::start(ServerConfig {
        control_token: Some("s3cret-token".into()),
        ..config()
    })
    .await
    .unwrap();
    let h = server.handle();
    let addr = server.control_addr().unwrap();
    for token in [None, Some("wrong"), Some("s3cret-toke"), Some("")] {
        match control_with(addr, &Request::Shutdown, token).await {
            Some(Response::Error { message }) => {
                assert!(message.starts_with("unauthorized"), "{message}")
            }
            other => panic!("{token:?}: {other:?}"),
        }
    }
    assert!(!h.is_shutting_down());
    assert_eq!(h.server_counters().control_unauthorized, 4);
    assert!(matches!(
        control_with(addr, &Request::Status, Some("s3cret-token")).await,
        Some(Response::Status(_))
    ));
    assert!(matches!(
        control(addr, &Request::Latest { robot: 1 }).await,
        Response::Error { .. }
    ));
    assert!(matches!(
        control_with(addr, &Request::Shutdown, Some("s3cret-token")).await,
        Some(Response::ShuttingDown)
    ));
    tokio::time::timeout(LONG, server.shutdown()).await.unwrap();
}
