//! A large swarm on the reduced-fidelity model ([`Fidelity::Lean`]):
//! 1000 EvoBots in a 6 m x 6 m arena with a post in the middle, the
//! benchmark's reactive controller (spin away from what the IR sees within
//! 300 mm), IR rays cast at packet times (the firmware's sampling) and
//! collisions on, for 60 simulated seconds at dt = 50 ms. It prints the
//! wall-clock rate (robot-steps/s and times real time), how many robots
//! were blocked in the last step, and checks that no two bodies overlap
//! and every body is in the free space at the end.
//!
//! ```text
//! cargo run --release -p evobot-sim --example swarm_lean -- \
//!     [--robots N] [--steps S] [--firmware] [--ir-every-step]
//! ```
//!
//! `--firmware` runs the full model on the same swarm for comparison;
//! the flags also make this the workload profiled for
//! docs/performance.md (callgrind counts instructions per robot-step).

use evobot_sim::geometry::Vec2;
use evobot_sim::swarm::scenario::{self, IrReflex};
use evobot_sim::swarm::{Fidelity, IrSampling, Swarm, SwarmParams};
use std::process::ExitCode;
use std::time::Instant;

/// The first overlap or body outside the free space, if any (a grid
/// would be faster; this runs once).
fn check(s: &Swarm) -> Option<String> {
    let r = s.params().robot.body_radius_mm;
    let p = s.poses();
    for (i, a) in p.iter().enumerate() {
        let c = Vec2::new(a.x, a.y);
        if !s.arena().body_is_free(c, r) {
            return Some(format!("robot {i} left the free space at {c:?}"));
        }
        // Touching is allowed (the simulator's test is on the squared
        // distance; `hypot` may round a touching pair a hair below 2r).
        for (j, b) in p.iter().enumerate().skip(i + 1) {
            let (dx, dy) = (c.x - b.x, c.y - b.y);
            let d2 = dx * dx + dy * dy;
            if d2 < 4.0 * r * r {
                return Some(format!(
                    "robots {i} and {j} overlap ({} mm apart)",
                    d2.sqrt()
                ));
            }
        }
    }
    None
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let mut robots = 1000usize;
    let mut steps = 1200usize;
    let mut fidelity = Fidelity::lean();
    let mut sampling = IrSampling::AtPackets;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--robots" => robots = args.next().ok_or("--robots needs a count")?.parse()?,
            "--steps" => steps = args.next().ok_or("--steps needs a count")?.parse()?,
            "--firmware" => fidelity = Fidelity::Firmware,
            "--ir-every-step" => sampling = IrSampling::EveryStep,
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    let params = SwarmParams {
        fidelity,
        ir_sampling: sampling,
        ..SwarmParams::default()
    };
    // The benchmark's swarm and controller (`benches/swarm.rs`).
    let mut s = scenario::open_arena_swarm(params, robots, 12)?;
    let reflex = IrReflex::default();
    let dt = 0.05;
    let start = Instant::now();
    let mut packets = 0usize;
    for _ in 0..steps {
        reflex.command(&mut s)?;
        s.step(dt)?;
        packets += s.packets().len();
    }
    let wall = start.elapsed().as_secs_f64();
    let blocked = (0..s.len())
        .filter(|&i| s.is_blocked(i).unwrap_or(false))
        .count();
    let rate = (robots * steps) as f64 / wall;
    println!(
        "{robots} robots, {steps} steps of {dt} s, {:?}, IR {:?}: {:.3} s wall, \
         {:.0} robot-steps/s, {:.1}x real time; {packets} packets, {blocked} robots blocked \
         in the last step",
        if fidelity.is_lean() {
            "Lean"
        } else {
            "Firmware"
        },
        sampling,
        wall,
        rate,
        steps as f64 * dt / wall,
    );
    if let Some(e) = check(&s) {
        return Err(e.into());
    }
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("swarm_lean: {e}");
            ExitCode::FAILURE
        }
    }
}
