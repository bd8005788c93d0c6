//! The ch. 6 results: evolution by self-replication (Algorithm 8) on the
//! primes and OneMax problems (F6.1), the primes headline (H6.2), and
//! evolved priors for a learner (B6.3, beyond the thesis).

pub mod b6_3;
pub mod f6_1;
pub mod h6_2;
pub mod series;
