//! A golden trace of the swarm (issue 12): the optimised step must give,
//! bit for bit, the trajectories, counts and packets that the first,
//! unoptimised step gave. The digests below were taken from that first
//! version (commit 1b59d1e) on x86-64 Linux with glibc's libm; another libm
//! may round `sin`, `cos` or `exp` differently, so the test is ignored by
//! default: run it with `cargo test -p evobot-sim --test swarm_golden --
//! --ignored` after changing the step.

mod common;

use evobot_sim::swarm::SwarmParams;

#[test]
#[ignore = "pinned to x86-64 glibc libm; run after changing the step"]
fn the_step_gives_the_golden_trace() {
    // The runs are `common::golden_runs`: the benchmark's scenario
    // (`evobot_sim::swarm::scenario`) and two pushing crowds.
    let got = common::golden_runs(SwarmParams::default());
    println!("{got:#x?}");
    assert_eq!(got, GOLDEN);
}

/// Taken from the first version of the step (commit 1b59d1e).
const GOLDEN: [u64; 5] = [
    0x691f_968e_52ae_5af4,
    0xa11e_99cc_ccd1_d153,
    0xc1c1_7521_7b0f_e78d,
    0x70be_902a_9c93_2258,
    0x0b30_096f_154a_fbf6,
];
