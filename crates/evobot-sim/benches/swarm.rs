//! Swarm throughput (issue 12): robot-steps per second at 1, 100, 1000 and
//! 10,000 robots, dt = 50 ms (the firmware's speed loop), IR rays cast for
//! every robot every step and collisions on. The arena grows with the
//! swarm at the density of Enki's anchor run (1000 robots in 6 m x 6 m);
//! `benches/enki_peer.py` runs Enki on the same sizes and counts.
//!
//! Each iteration is one step of the whole swarm plus a reactive
//! controller (turn away from what the IR sees), so criterion's
//! "elements/s" is robot-steps/s. Every row runs for both fidelities:
//! `firmware_*` is the full model ([`Fidelity::Firmware`], the default;
//! the rows kept their old names without the prefix), `lean_*` the
//! reduced kinematic model ([`Fidelity::Lean`]) on the same swarm.
//!
//! ```text
//! cargo bench -p evobot-sim --bench swarm
//! /usr/bin/python3 crates/evobot-sim/benches/enki_peer.py
//! ```

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use evobot_sim::swarm::scenario::{self, IrReflex};
use evobot_sim::swarm::{Fidelity, IrSampling, Swarm, SwarmParams};
use std::hint::black_box;
use std::time::Duration;

fn swarm(n: usize, sampling: IrSampling, fidelity: Fidelity) -> Swarm {
    let params = SwarmParams {
        ir_sampling: sampling,
        fidelity,
        ..SwarmParams::default()
    };
    scenario::open_arena_swarm(params, n, 12).expect("swarm")
}

/// The controller: spin away from anything the IR sees within 300 mm,
/// otherwise drive on a gentle curve ([`IrReflex`]'s defaults).
fn control(s: &mut Swarm) {
    IrReflex::default().command(s).expect("robot");
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("swarm_step");
    g.warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4))
        .sample_size(20);
    let rows = [
        (1, IrSampling::EveryStep, "ir_every_step"),
        (100, IrSampling::EveryStep, "ir_every_step"),
        (1000, IrSampling::EveryStep, "ir_every_step"),
        (10_000, IrSampling::EveryStep, "ir_every_step"),
        (1000, IrSampling::AtPackets, "ir_at_packets"),
        (10_000, IrSampling::AtPackets, "ir_at_packets"),
    ];
    let fidelities = [("", Fidelity::Firmware), ("lean_", Fidelity::lean())];
    for ((n, sampling, label), (prefix, fidelity)) in rows
        .iter()
        .flat_map(|r| fidelities.iter().map(move |f| (*r, *f)))
    {
        let label = format!("{prefix}{label}");
        let mut s = swarm(n, sampling, fidelity);
        // Let the swarm spread into its steady state of bumps first.
        for _ in 0..40 {
            control(&mut s);
            s.step(0.05).expect("step");
        }
        g.throughput(Throughput::Elements(n as u64));
        g.bench_function(BenchmarkId::new(label, n), |b| {
            b.iter(|| {
                control(&mut s);
                s.step(black_box(0.05)).expect("step");
            })
        });
    }
    // The same 1000-robot swarm on one thread, for the parallel speed-up.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    for (prefix, fidelity) in fidelities {
        let mut s = swarm(1000, IrSampling::EveryStep, fidelity);
        for _ in 0..40 {
            control(&mut s);
            s.step(0.05).expect("step");
        }
        g.throughput(Throughput::Elements(1000));
        let label = format!("{prefix}ir_every_step_1_thread");
        g.bench_function(BenchmarkId::new(label, 1000), |b| {
            b.iter(|| {
                pool.install(|| {
                    control(&mut s);
                    s.step(black_box(0.05)).expect("step");
                })
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
