//! Algorithm 1 alone: adaptive online clustering of a stream of vectors
//! whose number of clusters is not known in advance.
//!
//! What it shows: 3000 two-dimensional observations drawn around three
//! centres, (0, 0), (5, 0) and (0, 5), uniformly within +-0.5 on each axis,
//! arriving one at a time in random order. [`AdaptiveClustering`] assigns
//! each to its nearest centroid if every element lies within n = 2
//! standard deviations of that centroid's element (eq. 3.4), and seeds a
//! new cluster otherwise; centroids and variances are running estimates
//! (eq. 3.1-3.3). With the assignment history on, it also reports how the
//! number of clusters grew.
//!
//! It exits with status 1 unless it finds the three centres: three clusters
//! holding at least 95 % of the observations, each centroid within 0.1 of
//! a true centre.
//!
//! Run it with:
//!
//! ```text
//! cargo run --release -p cluster --example adaptive_clustering
//! ```

use cluster::adaptive::{AdaptiveClustering, ClusterParams};
use rand::RngExt;
use rl_core::seed::Seed;

const CENTRES: [[f64; 2]; 3] = [[0.0, 0.0], [5.0, 0.0], [0.0, 5.0]];
const OBSERVATIONS: usize = 3000;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut rng = Seed::root(2019).child("example/adaptive_clustering").rng();
    // Tolerance n = 2 standard deviations; a new cluster starts with
    // variance 1 per element, which shrinks as members arrive.
    let mut clustering = AdaptiveClustering::new(2, ClusterParams::new(2.0, 1.0)?)?.with_history();
    for _ in 0..OBSERVATIONS {
        let c = CENTRES[rng.random_range(0..CENTRES.len())];
        let x = [
            c[0] + rng.random_range(-0.5..0.5),
            c[1] + rng.random_range(-0.5..0.5),
        ];
        clustering.observe(&x)?;
    }

    let growth = clustering.clusters_over_time().ok_or("history is on")?;
    println!(
        "{OBSERVATIONS} observations -> {} clusters; clusters after 1, 10, 100, 1000, 3000 observations: {:?}",
        clustering.len(),
        [1, 10, 100, 1000, 3000].map(|t| growth[t - 1])
    );
    println!("cluster  centroid          std dev          members  seeded at");
    for (i, c) in clustering.clusters().iter().enumerate() {
        let sd: Vec<f64> = c.variances().iter().map(|v| v.sqrt()).collect();
        println!(
            "{i:>7}  ({:>5.2}, {:>5.2})    ({:.2}, {:.2})    {:>7}  {:>9}",
            c.mean()[0],
            c.mean()[1],
            sd[0],
            sd[1],
            c.members(),
            c.created_at()
        );
    }

    // The check: the three largest clusters are the three centres.
    let mut by_size: Vec<_> = clustering.clusters().iter().collect();
    by_size.sort_by_key(|c| std::cmp::Reverse(c.members()));
    let top = &by_size[..by_size.len().min(3)];
    let held: u64 = top.iter().map(|c| c.members()).sum();
    let found = CENTRES.iter().all(|centre| {
        top.iter().any(|c| {
            let d = c.mean().iter().zip(centre).map(|(m, t)| (m - t).powi(2));
            d.sum::<f64>().sqrt() < 0.1
        })
    });
    let share = held as f64 / OBSERVATIONS as f64;
    println!(
        "the three largest clusters hold {:.1} % of the observations",
        100.0 * share
    );
    if !(found && share >= 0.95) {
        eprintln!("FAILED: the three centres were not found");
        std::process::exit(1);
    }
    Ok(())
}
