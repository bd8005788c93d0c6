//! Property tests of Algorithm 1 (names start with `prop_`).

use cluster::adaptive::{AdaptiveClustering, ClusterParams};
use proptest::prelude::*;

proptest! {
    /// Eq. 3.2 unrolled (DESIGN.md open point 3): after n members with seed
    /// variance v0, each element's variance is v0/n plus the population
    /// variance of the members, and the centroid is their mean.
    #[test]
    fn prop_moments_match_eq_3_2_unrolled(
        members in proptest::collection::vec(proptest::collection::vec(-5.0..5.0f64, 3), 1..60),
        v0 in 0.0..100.0f64,
    ) {
        // A huge tolerance: everything joins the first cluster.
        let mut c = AdaptiveClustering::new(3, ClusterParams::new(1e12, v0).unwrap()).unwrap();
        for m in &members {
            c.observe(m).unwrap();
        }
        // With v0 = 0 and identical members sigma can be 0, and then a
        // different value seeds; only check the single-cluster case.
        prop_assume!(c.len() == 1);
        let cl = &c.clusters()[0];
        let n = members.len() as f64;
        prop_assert_eq!(cl.members(), members.len() as u64);
        for j in 0..3 {
            let mean = members.iter().map(|m| m[j]).sum::<f64>() / n;
            let pop = members.iter().map(|m| (m[j] - mean).powi(2)).sum::<f64>() / n;
            prop_assert!((cl.mean()[j] - mean).abs() <= 1e-9 * (1.0 + mean.abs()));
            let expected = v0 / n + pop;
            prop_assert!((cl.variance(j) - expected).abs() <= 1e-9 * (1.0 + expected), "{} vs {}", cl.variance(j), expected);
        }
    }

    /// Variances never go negative and nothing becomes NaN, for any finite
    /// input stream and any valid parameters.
    #[test]
    fn prop_no_negative_variance_and_no_nan(
        stream in proptest::collection::vec(proptest::collection::vec(prop_oneof![-1e150..1e150f64, -1.0..1.0f64, Just(0.0), Just(1.0)], 4), 1..200),
        n in 0.01..5.0f64,
        v0 in 0.0..1e3f64,
    ) {
        let mut c = AdaptiveClustering::new(4, ClusterParams::new(n, v0).unwrap()).unwrap();
        for x in &stream {
            let a = c.observe(x).unwrap();
            prop_assert!(a.cluster < c.len());
        }
        for cl in c.clusters() {
            for j in 0..4 {
                let v = cl.variance(j);
                prop_assert!(v >= 0.0 && !v.is_nan(), "variance {}", v);
                prop_assert!(!cl.mean()[j].is_nan());
            }
        }
        prop_assert!(c.len() <= stream.len());
    }

    /// An input identical to a centroid never seeds a new cluster while
    /// that cluster's variance is positive (and it joins that cluster or an
    /// identical one).
    #[test]
    fn prop_a_centroid_never_seeds(
        stream in proptest::collection::vec(proptest::collection::vec(0.0..1.0f64, 2), 1..80),
        n in 0.1..3.0f64,
        v0 in 0.001..10.0f64,
        pick in any::<prop::sample::Index>(),
    ) {
        let mut c = AdaptiveClustering::new(2, ClusterParams::new(n, v0).unwrap()).unwrap();
        for x in &stream {
            c.observe(x).unwrap();
        }
        let k = pick.index(c.len());
        let centroid = c.clusters()[k].mean().to_vec();
        let before = c.len();
        let a = c.observe(&centroid).unwrap();
        prop_assert!(!a.seeded);
        prop_assert_eq!(c.len(), before);
    }

    /// Bad input is a typed error and changes nothing.
    #[test]
    fn prop_bad_input_is_rejected(len in 0usize..8, bad in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)]) {
        let mut c = AdaptiveClustering::new(3, ClusterParams::new(1.0, 0.1).unwrap()).unwrap();
        c.observe(&[0.0, 0.0, 0.0]).unwrap();
        let before = c.clone();
        if len != 3 {
            prop_assert!(c.observe(&vec![0.0; len]).is_err());
        }
        prop_assert!(c.observe(&[0.0, bad, 0.0]).is_err());
        prop_assert_eq!(c, before);
    }
}
