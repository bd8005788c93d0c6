//! Stores five tasks in a growing SOM knowledge base, one task at a time
//! (section 5.3.1, the author's settings), prints the map coloured by each
//! node's most similar task (as Fig. 5.4 does), and checks that the map
//! grew as a square, that every task is still represented (a node of
//! cosine > 0.8) after the later ones were added, that the distant tasks 2
//! and 3 own nodes of their own, and that the map survives save/load.
//! Exits non-zero if a check fails.
//!
//! `cargo run --release -p som-transfer --example knowledge_base`

use rl_core::persist;
use rl_core::seed::{RlRng, Seed};
use som_transfer::{KnowledgeBase, SmallMap, SomParams, UScaling};
use std::process::ExitCode;

const DIM: usize = 64;

/// A value-function-like weight vector: a bump of positive weights around
/// `goal` over a 1-D feature layout, plus a little noise.
fn task(goal: f64, rng: &mut RlRng) -> Vec<f64> {
    use rand::RngExt;
    (0..DIM)
        .map(|j| {
            let d = (j as f64 - goal) / 6.0;
            100.0 * (-d * d).exp() - 10.0 + rng.random_range(-1.0..1.0)
        })
        .collect()
}

fn main() -> ExitCode {
    let seed = Seed::root(2019).child("som-example");
    let mut rng = seed.child("tasks").rng();
    // Tasks 1, 4 and 5 have nearby goals, tasks 2 and 3 distant ones (as in
    // Fig. 5.3).
    let goals = [50.0, 10.0, 30.0, 54.0, 47.0];
    let tasks: Vec<Vec<f64>> = goals.iter().map(|&g| task(g, &mut rng)).collect();

    let mut train_rng = seed.child("som").rng();
    let mut kb = match KnowledgeBase::new(
        DIM,
        2,
        SomParams::author(),
        SmallMap::Reinitialise,
        &mut train_rng,
    ) {
        Ok(kb) => kb,
        Err(e) => {
            eprintln!("cannot build the knowledge base: {e}");
            return ExitCode::FAILURE;
        }
    };
    let mut ok = true;
    for (t, w) in tasks.iter().enumerate() {
        let report = kb.add_task(w, &mut train_rng).expect("valid task");
        println!(
            "task {}: {} -> {} nodes ({} growth events), total error {:.3}",
            t + 1,
            report.nodes_before,
            report.nodes_after,
            report.growth_events,
            report.total_error
        );
    }
    let som = kb.som();
    let labels = som.most_similar_task(&tasks).expect("same dimension");
    let (r0, c0, r1, c1) = som.bounds();
    println!("\nmost similar task (cosine) per node:");
    for r in r0..=r1 {
        let row: Vec<String> = (c0..=c1)
            .map(|c| match som.node_at((r, c)) {
                Some(i) => format!("{}:{:.2}", labels[i].0 + 1, labels[i].1),
                None => "   .   ".into(),
            })
            .collect();
        println!("  {}", row.join("  "));
    }
    let per_task = som.nodes_per_task(&tasks).expect("same dimension");
    println!("nodes per task: {per_task:?}");
    println!(
        "quantization error (1 - cos): {:.4}, topographic error: {:.2}",
        som.quantization_error(&tasks).expect("valid"),
        som.topographic_error(&tasks).expect("at least two nodes")
    );
    let u = som.u_matrix(UScaling::Mean);
    println!(
        "U-matrix range: {:.3} .. {:.3}",
        u.iter().copied().fold(1.0, f64::min),
        1.0
    );

    for (t, w) in tasks.iter().enumerate() {
        let (node, cos) = kb.most_similar_node(w).expect("same dimension");
        println!(
            "task {}: best node {node} at {:?}, cos {cos:.4}",
            t + 1,
            som.coord(node)
        );
        if cos < 0.8 {
            eprintln!(
                "FAIL: task {} is no longer represented (cos {cos:.4} < 0.8)",
                t + 1
            );
            ok = false;
        }
    }
    if som.len() <= 4 || som.is_full_square().is_none() {
        eprintln!(
            "FAIL: the map did not grow as a square ({} nodes)",
            som.len()
        );
        ok = false;
    }
    if per_task[1] == 0 || per_task[2] == 0 {
        eprintln!("FAIL: the distant tasks 2 and 3 own no nodes: {per_task:?}");
        ok = false;
    }
    let bytes = persist::to_bytes(&kb).expect("encodes");
    match persist::from_bytes::<KnowledgeBase>(&bytes) {
        Ok(back) if back == kb => println!("save/load: {} bytes, round trip exact", bytes.len()),
        _ => {
            eprintln!("FAIL: save/load did not round-trip");
            ok = false;
        }
    }
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
