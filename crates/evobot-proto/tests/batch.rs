//! The batched control requests (`latest_many`, `send_many`): one round
//! trip reads or commands many robots, rows come back in the order asked,
//! unknown robots and refused commands are reported per robot, and a batch
//! over [`MAX_BATCH`] is refused whole by the server while the client splits
//! long lists itself. Every wait is bounded.

mod common;

use std::time::Duration;

use common::{LONG, config, control, robot, spawn_tcp, wait_streaming};
use evobot_proto::control::{Addressed, MAX_BATCH, Request, Response};
use evobot_proto::control_client::ControlClient;
use evobot_proto::fleet::Protocol;
use evobot_proto::message::Command;
use evobot_proto::server::Server;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn batched_reads_and_commands_answer_per_robot_in_order() {
    tokio::time::timeout(Duration::from_secs(60), scenario())
        .await
        .expect("the scenario did not finish in time");
}

async fn scenario() {
    let server = Server::start(config()).await.expect("server");
    let robots_addr = server.robots_addr().expect("robot port");
    let control_addr = server.control_addr().expect("control port");
    let running: Vec<_> = [1, 2, 3]
        .into_iter()
        .map(|id| spawn_tcp(robots_addr, robot(id, Protocol::V2)))
        .collect();
    let mut client = ControlClient::connect(control_addr, LONG)
        .await
        .expect("control");
    wait_streaming(&mut client, 1..=3).await;

    // Rows in the order asked; a robot the server never saw has no packet.
    let rows = client
        .latest_many(&[3, 99, 1, 2])
        .await
        .expect("latest_many");
    let ids: Vec<u16> = rows.iter().map(|r| r.robot).collect();
    assert_eq!(ids, [3, 99, 1, 2]);
    assert!(rows[1].latest.is_none());
    for k in [0, 2, 3] {
        let l = rows[k].latest.as_ref().expect("a packet");
        // The same packet (or a newer one) as the single-robot request sees.
        let (single, _) = client.latest(rows[k].robot).await.expect("latest");
        assert!(single.expect("a packet").count >= l.count);
    }

    // A list longer than one batch is split by the client: every row comes
    // back, in order.
    let many: Vec<u16> = (0..(2 * MAX_BATCH + 7) as u16).map(|i| i % 5).collect();
    let rows = client.latest_many(&many).await.expect("split latest_many");
    assert_eq!(rows.len(), many.len());
    assert!(rows.iter().zip(&many).all(|(r, id)| r.robot == *id));

    // Commands: queued for robots with a link, refused per robot otherwise.
    let go = Command::SetWheelSpeeds {
        left_mm_s: 120,
        right_mm_s: 120,
        stop_after_ms: 0,
    };
    let refused = client
        .send_many(&[(1, go), (42, go), (2, go)])
        .await
        .expect("send_many");
    assert_eq!(refused.len(), 1, "{refused:?}");
    assert_eq!(refused[0].robot, 42);
    // The queued commands reach the robots: both encoders tick forward.
    for id in [1u16, 2] {
        client
            .wait_for(
                id,
                LONG,
                Duration::from_millis(20),
                "the wheels turning",
                |l| l.packet.encoder.iter().all(|&e| e > 200),
            )
            .await
            .expect("the command took effect");
    }

    // One batch over the bound is refused whole by the server.
    let over = Request::LatestMany {
        robots: vec![1; MAX_BATCH + 1],
    };
    assert!(matches!(
        control(control_addr, &over).await,
        Response::Error { .. }
    ));
    let over = Request::SendMany {
        commands: vec![
            Addressed {
                robot: 1,
                command: Command::Stop,
            };
            MAX_BATCH + 1
        ],
    };
    assert!(matches!(
        control(control_addr, &over).await,
        Response::Error { .. }
    ));

    let stop: Vec<(u16, Command)> = (1..=3).map(|id| (id, Command::Stop)).collect();
    assert!(client.send_many(&stop).await.expect("stop").is_empty());
    drop(client);
    for r in running {
        r.kill().await;
    }
    server.shutdown().await;
}
