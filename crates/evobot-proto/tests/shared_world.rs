//! Four virtual robots in one shared world (issue 12), each on its own TCP
//! link to an in-process server: two driven head on through the control
//! port collide, and their packets show it as a real robot's would, the
//! encoders ticking while the optical flow sees no motion. Every wait is
//! bounded.

mod common;

use std::f64::consts::PI;
use std::time::Duration;

use common::{LONG, config, robot, wait_streaming};
use evobot_proto::control_client::ControlClient;
use evobot_proto::fleet::Protocol;
use evobot_proto::link::connect_tcp;
use evobot_proto::message::Command;
use evobot_proto::robot::{SharedWorld, SharedWorldConfig, SharedWorldError, VirtualRobotConfig};
use evobot_proto::server::Server;
use evobot_sim::evobot::kinematics::Pose;
use tokio::sync::watch;
use tokio::time::Instant;

fn at(id: u16, x: f64, y: f64, theta: f64) -> VirtualRobotConfig {
    VirtualRobotConfig {
        start: Some(Pose::new(x, y, theta)),
        ..robot(id, Protocol::V2)
    }
}

/// What one robot's packets showed.
#[derive(Debug, Default)]
struct Seen {
    /// Largest forward flow in one packet while driving free, mm.
    free_flow_mm: f64,
    /// Packets in a row (so far) whose encoders ticked with no flow.
    slipping: u32,
    last: Option<(u64, [i32; 2])>,
}

impl Seen {
    /// Takes a packet (`time_ms`, encoders, forward flow); whether the
    /// robot has now slipped for three packets in a row.
    fn take(&mut self, time_ms: u64, encoder: [i32; 2], flow_mm: f64) -> bool {
        if let Some((t, e)) = self.last {
            if time_ms == t {
                return self.slipping >= 3;
            }
            let ticks = (encoder[0] - e[0]).min(encoder[1] - e[1]);
            self.free_flow_mm = self.free_flow_mm.max(flow_mm);
            // About 10.6 counts/mm: 40 counts is 4 mm of tread in one
            // packet; the flow's noise is well under 1 mm.
            if ticks >= 40 && flow_mm.abs() < 1.0 {
                self.slipping += 1;
            } else {
                self.slipping = 0;
            }
        }
        self.last = Some((time_ms, encoder));
        self.slipping >= 3
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_robots_driven_head_on_collide_and_their_packets_show_the_slip() {
    tokio::time::timeout(Duration::from_secs(60), scenario())
        .await
        .expect("the scenario did not finish in time");
}

async fn scenario() {
    let server = Server::start(config()).await.expect("server");
    let robots_addr = server.robots_addr().expect("robot port");
    let control_addr = server.control_addr().expect("control port");

    // Robots 1 and 2 face each other 600 mm apart (480 mm between their
    // bodies); 3 and 4 stand aside. The firmware's obstacle stop is off so
    // that the two keep pushing.
    let robots = vec![
        at(1, 600.0, 900.0, 0.0),
        at(2, 1200.0, 900.0, PI),
        at(3, 300.0, 300.0, 0.0),
        at(4, 1500.0, 1500.0, PI / 2.0),
    ];
    let mut world_config = SharedWorldConfig::default();
    world_config.swarm.robot.obstacle_stop.enabled = false;
    let world = SharedWorld::new(world_config, robots).expect("shared world");
    let truth = world.world();
    let mut links = Vec::new();
    for _ in 0..4 {
        links.push(
            tokio::time::timeout(LONG, connect_tcp(robots_addr))
                .await
                .expect("connect in time")
                .expect("connect"),
        );
    }
    let (stop_tx, stop) = watch::channel(false);
    let running = tokio::spawn(world.run(links, stop));

    let mut client = ControlClient::connect(control_addr, LONG)
        .await
        .expect("control");
    wait_streaming(&mut client, 1..=4).await;
    let forward = Command::SetWheelSpeeds {
        left_mm_s: 150,
        right_mm_s: 150,
        stop_after_ms: 0,
    };
    client.send(1, forward).await.expect("send to 1");
    client.send(2, forward).await.expect("send to 2");

    // Poll both robots' packets until each has slipped (encoders ticking,
    // flow still) for three packets in a row.
    let mut seen = [Seen::default(), Seen::default()];
    let mut saw_each_other = [false; 2];
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let mut done = true;
        for (k, id) in [1u16, 2].into_iter().enumerate() {
            let (latest, _) = client.latest(id).await.expect("latest");
            let p = latest.expect("packets").packet;
            saw_each_other[k] |= p.ir_mm[1] > 0 && p.ir_mm[1] < 400;
            done &= seen[k].take(p.time_ms, p.encoder, p.flow_mm[1]);
        }
        if done {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "no collision seen in the packets: {seen:?}"
        );
        tokio::time::sleep(Duration::from_millis(30)).await;
    }
    for k in 0..2 {
        assert!(
            seen[k].free_flow_mm > 5.0,
            "robot {} never drove free: {:?}",
            k + 1,
            seen[k]
        );
        assert!(
            saw_each_other[k],
            "robot {}'s IR never saw the other",
            k + 1
        );
    }
    // Ground truth: the bodies touch (2 r = 120 mm) and do not overlap;
    // the bystanders did not move.
    {
        let s = truth.lock().expect("world");
        let p = s.poses();
        let gap = ((p[0].x - p[1].x).powi(2) + (p[0].y - p[1].y).powi(2)).sqrt();
        assert!((120.0..121.0).contains(&gap), "centres {gap} mm apart");
        assert!((p[2].x - 300.0).abs() < 1e-9 && (p[3].y - 1500.0).abs() < 1e-9);
    }

    let _ = stop_tx.send(true);
    let reports = tokio::time::timeout(LONG, running)
        .await
        .expect("the world stops in time")
        .expect("the world task")
        .expect("the world ran");
    assert_eq!(reports.len(), 4);
    for r in reports {
        let r = r.expect("every link ended cleanly");
        assert!(r.sensor_frames > 10, "{r:?}");
        assert_eq!(r.uplink_queue_dropped, 0, "{r:?}");
    }
    drop(client);
    server.shutdown().await;
}

#[test]
fn bad_shared_worlds_are_rejected() {
    let two = || vec![at(1, 600.0, 900.0, 0.0), at(2, 650.0, 900.0, 0.0)];
    // Overlapping starts.
    assert!(matches!(
        SharedWorld::new(SharedWorldConfig::default(), two()),
        Err(SharedWorldError::Swarm(_))
    ));
    // A world step that does not divide the 20 ms loop.
    let step = SharedWorldConfig {
        step_ms: 15,
        ..SharedWorldConfig::default()
    };
    assert!(matches!(
        SharedWorld::new(step, vec![at(1, 600.0, 900.0, 0.0)]),
        Err(SharedWorldError::Step { step_ms: 15, .. })
    ));
    let queue = SharedWorldConfig {
        queue: 0,
        ..SharedWorldConfig::default()
    };
    assert!(matches!(
        SharedWorld::new(queue, vec![]),
        Err(SharedWorldError::Queue)
    ));
    // Many robots at random poses fit; too many for the arena do not.
    let many = |n: u16| {
        (1..=n)
            .map(|id| robot(id, Protocol::V2))
            .collect::<Vec<_>>()
    };
    assert_eq!(
        SharedWorld::new(SharedWorldConfig::default(), many(30))
            .expect("30 robots fit 1.8 m")
            .poses()
            .len(),
        30
    );
    assert!(SharedWorld::new(SharedWorldConfig::default(), many(400)).is_err());
}
