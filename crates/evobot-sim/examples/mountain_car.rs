//! The classic mountain car (Gymnasium's MountainCar-v0, step for step)
//! through rl-core's Gymnasium-shaped `SingleTask`: a hand-written
//! energy-pumping policy (push in the direction of motion) reaches the flag
//! within the 200-step limit from every start of 20 seeded resets.
//! `cargo run --release -p evobot-sim --example mountain_car`
use evobot_sim::mountain_car::{MountainCar, PUSH_LEFT, PUSH_RIGHT};
use rl_core::gym::SingleTask;
use rl_core::seed::Seed;

fn main() -> Result<(), rl_core::RlError> {
    let mut gym = SingleTask::new(MountainCar::v0()?, MountainCar::task());
    let mut steps_to_goal = Vec::new();
    for episode in 0..20 {
        let mut rng = Seed::root(1).child("mountain_car").index(episode).rng();
        let mut s = gym.reset(&mut rng);
        for t in 1..=200 {
            let action = if s.velocity < 0.0 {
                PUSH_LEFT
            } else {
                PUSH_RIGHT
            };
            let out = gym.step(action, &mut rng)?;
            s = out.observation;
            if out.terminated || out.truncated {
                if out.terminated {
                    steps_to_goal.push(t);
                }
                break;
            }
        }
    }
    println!("steps to the flag in 20 episodes: {steps_to_goal:?}");
    if steps_to_goal.len() != 20 {
        eprintln!(
            "FAILED: the pumping policy missed the flag in {} episodes",
            20 - steps_to_goal.len()
        );
        std::process::exit(1);
    }
    Ok(())
}
