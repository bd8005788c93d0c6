//! Reading a fleet's latest packets over the control port: one `latest`
//! request per robot against one batched `latest_many`, side by side on
//! the same in-process server with the same streaming virtual robots
//! (loopback TCP). The ratio is what a controller of a large fleet saves
//! per tick (`evobot_drive::ServerBackend` uses the batched form).
//!
//! `cargo bench -p evobot-proto --bench control`

use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use evobot_proto::control_client::ControlClient;
use evobot_proto::fleet::{Protocol, RobotId};
use evobot_proto::robot::{VirtualRobotConfig, run_tcp_robot};
use evobot_proto::server::{Server, ServerConfig};
use tokio::runtime::Runtime;
use tokio::sync::watch;

const T: Duration = Duration::from_secs(10);

fn bench(c: &mut Criterion) {
    let rt = Runtime::new().expect("runtime");
    let mut group = c.benchmark_group("control_latest");
    for robots in [16usize, 128] {
        let (server, mut client, stop) = rt.block_on(async {
            let loopback = std::net::SocketAddr::from(([127, 0, 0, 1], 0));
            let server = Server::start(ServerConfig {
                robots_tcp: Some(loopback),
                control_tcp: Some(loopback),
                ..ServerConfig::default()
            })
            .await
            .expect("server");
            let (stop, rx) = watch::channel(false);
            for id in 1..=robots as u16 {
                let cfg = VirtualRobotConfig {
                    robot_id: id,
                    name: format!("bench{id}"),
                    protocol: Protocol::V2,
                    seed: u64::from(id),
                    ..VirtualRobotConfig::default()
                };
                tokio::spawn(run_tcp_robot(
                    server.robots_addr().expect("port"),
                    cfg,
                    rx.clone(),
                ));
            }
            let mut client = ControlClient::connect(server.control_addr().expect("port"), T)
                .await
                .expect("control");
            for id in 1..=robots as u16 {
                client
                    .wait_for(id, T, Duration::from_millis(10), "a packet", |_| true)
                    .await
                    .expect("every robot streams");
            }
            (server, client, stop)
        });
        let ids: Vec<RobotId> = (1..=robots as u16).collect();
        group.throughput(Throughput::Elements(robots as u64));
        group.bench_with_input(
            BenchmarkId::new("one_request_per_robot", robots),
            &ids,
            |b, ids| {
                b.iter(|| {
                    rt.block_on(async {
                        for &id in ids {
                            client.latest(id).await.expect("latest");
                        }
                    })
                })
            },
        );
        group.bench_with_input(BenchmarkId::new("latest_many", robots), &ids, |b, ids| {
            b.iter(|| rt.block_on(async { client.latest_many(ids).await.expect("latest_many") }))
        });
        let _ = stop.send(true);
        drop(client);
        rt.block_on(server.shutdown());
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(20)
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_secs(1));
    targets = bench
}
criterion_main!(benches);
