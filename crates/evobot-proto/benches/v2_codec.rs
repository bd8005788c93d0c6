//! Encode and decode throughput of the v2 codec on sensor frames, the bulk
//! of uplink traffic: 1000 frames per iteration, reported both as frames/s
//! (`Throughput::Elements`) and bytes/s (`Throughput::Bytes`).
//!
//! `cargo bench -p evobot-proto --bench v2_codec -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use evobot_proto::message::SensorPacket;
use evobot_proto::v2::{Decoder, Frame, Limits, Message, encode};

const FRAMES: usize = 1000;

/// Sensor frames with varied, realistic values (so varints take their
/// usual widths and f64s are not all zero).
fn sensor_frames() -> Vec<Frame> {
    (0..FRAMES as u32)
        .map(|i| {
            let t = f64::from(i);
            Frame {
                robot_id: 3,
                seq: i,
                robot_time_ms: 80 * i,
                message: Message::Sensor(SensorPacket {
                    time_ms: u64::from(80 * i),
                    current_ma: 250.0 + (t * 0.1).sin() * 20.0,
                    voltage_v: 3.7 - t * 1e-5,
                    ir_mm: [-1, 200 + (i % 300) as i32, 708],
                    imu_disp: [(t * 0.3).cos(), (t * 0.3).sin()],
                    yaw_deg: (t * 0.7) % 360.0 - 180.0,
                    flow_mm: [1.5 + (t * 0.01).sin(), 0.1],
                    flow_yaw_deg: -0.5,
                    encoder: [10 * i as i32, -10 * i as i32],
                    motor: [40, -40],
                }),
            }
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let frames = sensor_frames();
    let mut wire = Vec::new();
    for f in &frames {
        encode(f, &mut wire).expect("sensor frames fit");
    }
    let bytes = wire.len() as u64;
    eprintln!(
        "v2 sensor frame: {:.1} bytes on average ({} frames, {} bytes)",
        bytes as f64 / FRAMES as f64,
        FRAMES,
        bytes
    );

    let throughputs = [
        ("frames", Throughput::Elements(FRAMES as u64)),
        ("bytes", Throughput::Bytes(bytes)),
    ];
    for (unit, throughput) in throughputs {
        let mut group = c.benchmark_group(format!("v2_sensor_{unit}"));
        group.throughput(throughput);
        let mut out = Vec::with_capacity(wire.len());
        group.bench_function(BenchmarkId::new("encode", FRAMES), |b| {
            b.iter(|| {
                out.clear();
                for f in &frames {
                    encode(black_box(f), &mut out).expect("sensor frames fit");
                }
                black_box(out.len())
            })
        });
        // Realistic chunks: what a serial read returns, not the whole batch.
        group.bench_function(BenchmarkId::new("decode", FRAMES), |b| {
            b.iter(|| {
                let mut decoder = Decoder::new(Limits::default());
                let mut n = 0usize;
                for chunk in black_box(&wire).chunks(256) {
                    decoder.feed(chunk);
                    while let Some(frame) = decoder.poll() {
                        black_box(&frame);
                        n += 1;
                    }
                }
                assert_eq!(n, FRAMES);
                n
            })
        });
        group.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
