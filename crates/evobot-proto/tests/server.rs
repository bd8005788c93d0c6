//! The server with virtual robots over real links: TCP for v2 and legacy
//! robots, a pseudo-terminal pair (a real tty) for a serial robot, a robot
//! killed and restarted mid-run, commands and the control port.

use evobot_proto::control::{Request, Response};
use evobot_proto::fleet::Protocol;
use evobot_proto::link::{SerialLink, pty_pair};
use evobot_proto::message::Command;
use evobot_proto::robot::run_robot;
use evobot_proto::server::{SerialSpec, Server, ServerConfig};
use tokio::sync::watch;

mod common;
use common::{config, control, robot, spawn_tcp, wait_for};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn v2_and_legacy_robots_over_tcp_stream_answer_and_reconnect() {
    let server = Server::start(config()).await.unwrap();
    let h = server.handle();
    let addr = server.robots_addr().unwrap();
    let control_addr = server.control_addr().unwrap();

    let v2a = spawn_tcp(addr, robot(1, Protocol::V2));
    let v2b = spawn_tcp(addr, robot(2, Protocol::V2));
    let legacy = spawn_tcp(addr, robot(99, Protocol::Legacy));

    wait_for(&h, 10.0, "three robots streaming", |h| {
        let f = h.fleet();
        f.robots()
            .filter(|(_, r)| r.connected && r.counters.sensor_packets >= 5)
            .count()
            == 3
    })
    .await;
    let fleet = h.fleet();
    assert_eq!(fleet.robot(1).unwrap().protocol, Some(Protocol::V2));
    assert_eq!(fleet.robot(2).unwrap().name, "bot2");
    // The legacy robot has no id on the wire: it got one of the legacy TCP
    // ids (each TCP connection reserves one when accepted).
    let legacy_ids: Vec<_> = fleet
        .robots()
        .filter(|(_, r)| r.protocol == Some(Protocol::Legacy))
        .map(|(id, _)| id)
        .collect();
    assert_eq!(legacy_ids.len(), 1);
    assert!(legacy_ids[0] >= config().legacy_tcp_ids);
    for (_, r) in fleet.robots() {
        // 70 ms period in a 20 ms loop: a packet every 80 ms of robot time.
        assert_eq!(r.intervals.min_ms, 80, "{r:#?}");
        assert_eq!(r.intervals.max_ms, 80, "{r:#?}");
        assert_eq!(r.counters.rejected.crc + r.counters.lost, 0);
    }

    // A command to everyone: every robot acknowledges (v2) or echoes
    // (legacy), and starts driving.
    let cmd = Command::SetWheelSpeeds {
        left_mm_s: 80,
        right_mm_s: 80,
        stop_after_ms: 0,
    };
    match control(
        control_addr,
        &Request::Send {
            robot: None,
            command: cmd,
        },
    )
    .await
    {
        Response::Sent { robots } => assert_eq!(robots, 3),
        other => panic!("{other:?}"),
    }
    wait_for(&h, 5.0, "acks and moving wheels", |h| {
        let f = h.fleet();
        f.robots().all(|(_, r)| {
            r.counters.commands_acked == 1
                && r.latest
                    .is_some_and(|l| l.packet.motor[0] > 0 && l.packet.encoder[0] > 0)
        })
    })
    .await;
    for (_, r) in h.fleet().robots() {
        let rtt = r.latency.quantile_us(0.5).unwrap();
        // The firmware acts at its next 20 ms loop tick.
        assert!(rtt < 200_000, "rtt {rtt} us");
    }

    // Kill robot 1 mid-run: the server notices and keeps the others going.
    let report = v2a.kill().await;
    assert!(report.sensor_frames >= 5);
    wait_for(&h, 5.0, "robot 1 disconnected", |h| {
        !h.fleet().robot(1).unwrap().connected
    })
    .await;
    assert!(h.send(1, Command::Stop).is_err());
    let before = h.fleet().robot(1).unwrap().counters.sensor_packets;

    // Restarted, it is picked up again under the same id, counters kept.
    let v2a = spawn_tcp(addr, robot(1, Protocol::V2));
    wait_for(&h, 10.0, "robot 1 back", |h| {
        let f = h.fleet();
        let r = f.robot(1).unwrap();
        r.connected && r.counters.connections == 2 && r.counters.sensor_packets >= before + 3
    })
    .await;
    h.send(1, Command::ReadIr).unwrap();
    wait_for(&h, 5.0, "the IR answer", |h| {
        matches!(
            h.fleet().robot(1).unwrap().last_reply,
            Some(evobot_proto::message::Reply::Ir(_))
        )
    })
    .await;

    match control(control_addr, &Request::Status).await {
        Response::Status(s) => {
            assert_eq!(s.connected, 3);
            assert_eq!(s.robots.len(), 3);
            assert!(s.totals.sensor_packets > 20);
        }
        other => panic!("{other:?}"),
    }
    match control(control_addr, &Request::Latest { robot: 2 }).await {
        Response::Latest {
            latest: Some(l), ..
        } => assert!(l.packet.time_ms > 0),
        other => panic!("{other:?}"),
    }

    // A clean shutdown closes every link: the robots see the peer go.
    server.shutdown().await;
    for r in [v2a, v2b, legacy] {
        let rep = r.ended().await;
        assert!(rep.closed_by_peer);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn robots_on_ptys_are_served_as_serial_ports_legacy_and_v2() {
    // Two pseudo-terminal pairs (real ttys): a legacy robot and a v2 robot,
    // each on the master end; the server opens the slave ends by path.
    let mut robots = Vec::new();
    let mut serial = Vec::new();
    let mut slaves = Vec::new();
    for (id, protocol, port_id) in [(7, Protocol::Legacy, 42), (8, Protocol::V2, 43)] {
        let (master, slave, path) = pty_pair().unwrap();
        let (stop, rx) = watch::channel(false);
        let task = tokio::spawn(async move {
            let link = SerialLink::from_port(Box::new(master), "pty master").unwrap();
            run_robot(link.into_stream(), robot(id, protocol), rx).await
        });
        robots.push((stop, task));
        serial.push(SerialSpec {
            path,
            baud: 115_200,
            robot_id: port_id,
        });
        slaves.push(slave);
    }
    let legacy_path = serial[0].path.clone();
    let server = Server::start(ServerConfig {
        robots_tcp: None,
        control_tcp: None,
        serial,
        ..ServerConfig::default()
    })
    .await
    .unwrap();
    let h = server.handle();
    // The legacy robot is known by its port's id, the v2 one by its hello.
    wait_for(&h, 10.0, "both serial robots streaming", |h| {
        let f = h.fleet();
        [42, 8]
            .iter()
            .all(|id| f.robot(*id).is_some_and(|r| r.counters.sensor_packets >= 5))
    })
    .await;
    let f = h.fleet();
    let legacy = f.robot(42).unwrap();
    assert_eq!(legacy.protocol, Some(Protocol::Legacy));
    assert_eq!(legacy.name, legacy_path);
    // The boot output is not framed: its two lines are framing rejects,
    // every byte of it accounted for, and nothing else is rejected.
    assert_eq!(legacy.counters.rejected.crc, 0);
    assert_eq!(legacy.counters.rejected.framing, 2);
    assert_eq!(
        legacy.counters.rejected.bytes_discarded,
        evobot_proto::robot::BOOT_BANNER.len() as u64
    );
    let v2 = f.robot(8).unwrap();
    assert_eq!(v2.protocol, Some(Protocol::V2));
    assert_eq!(v2.counters.rejected.total() + v2.counters.lost, 0);
    // The port id 43 was only a fallback for a legacy robot.
    assert!(f.robot(43).is_none());

    h.send(42, Command::Connect).unwrap();
    h.send(8, Command::ReadYaw).unwrap();
    wait_for(&h, 5.0, "EBOTDEMO and the yaw", |h| {
        let f = h.fleet();
        matches!(
            f.robot(42).unwrap().last_reply,
            Some(evobot_proto::message::Reply::Connection)
        ) && matches!(
            f.robot(8).unwrap().last_reply,
            Some(evobot_proto::message::Reply::Yaw(_))
        )
    })
    .await;
    for (stop, task) in robots {
        stop.send(true).unwrap();
        let rep = task.await.unwrap().unwrap();
        assert!(rep.sensor_frames >= 5);
    }
    server.shutdown().await;
    drop(slaves);
}
