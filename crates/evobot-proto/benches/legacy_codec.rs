//! Throughput of the legacy codec on the firmware's sensor packet frame:
//! encoding 1000 packets, and decoding the resulting stream (fed in 4 KiB
//! reads, as from a serial port) back into messages.
//!
//! Run: `cargo bench -p evobot-proto --bench legacy_codec`.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use evobot_proto::legacy::{UplinkDecoder, encode_uplink};
use evobot_proto::message::{SensorPacket, Uplink};

const FRAMES: usize = 1000;

/// Plausible packets: a ~96 ms clock, a battery, IR echoes, encoders counting.
fn packets() -> Vec<Uplink> {
    (0..FRAMES)
        .map(|i| {
            let t = i as f64;
            Uplink::Sensor(SensorPacket {
                time_ms: 5_000 + 96 * i as u64,
                current_ma: 180.0 + (t * 0.37).sin() * 40.0,
                voltage_v: 3.7 - t * 1e-4,
                ir_mm: [
                    -1,
                    170 + (i % 500) as i32,
                    if i % 3 == 0 { -1 } else { 420 },
                ],
                imu_disp: [(t * 0.1).cos(), (t * 0.1).sin()],
                yaw_deg: ((t * 1.7) % 360.0) - 180.0,
                flow_mm: [10.2 + (t * 0.05).sin(), -0.4],
                flow_yaw_deg: 0.3,
                encoder: [106 * i as i32, 104 * i as i32],
                motor: [55, 53],
            })
        })
        .collect()
}

fn encode_all(msgs: &[Uplink], out: &mut Vec<u8>) {
    out.clear();
    for m in msgs {
        // The packets are finite and short: encoding cannot fail.
        let _ = encode_uplink(m, out);
    }
}

fn decode_all(wire: &[u8]) -> usize {
    let mut dec = UplinkDecoder::default();
    let mut n = 0;
    for chunk in wire.chunks(4096) {
        dec.feed(chunk);
        while let Some(m) = dec.poll() {
            black_box(&m);
            n += 1;
        }
    }
    n
}

fn bench(c: &mut Criterion) {
    let msgs = packets();
    let mut wire = Vec::new();
    encode_all(&msgs, &mut wire);
    assert_eq!(decode_all(&wire), FRAMES);
    let bytes = wire.len() as u64;

    let mut group = c.benchmark_group("legacy_sensor_frames");
    for (unit, throughput) in [
        ("bytes", Throughput::Bytes(bytes)),
        ("frames", Throughput::Elements(FRAMES as u64)),
    ] {
        group.throughput(throughput);
        let mut out = Vec::with_capacity(wire.len());
        group.bench_function(format!("encode_1000/{unit}"), |b| {
            b.iter(|| {
                encode_all(black_box(&msgs), &mut out);
                out.len()
            })
        });
        group.bench_function(format!("decode_1000/{unit}"), |b| {
            b.iter(|| decode_all(black_box(&wire)))
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
