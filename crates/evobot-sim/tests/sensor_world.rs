//! The ch. 3 world: layout, sensing, motion.

use evobot_sim::geometry::Vec2;
use evobot_sim::sensor_world::{SensorFeatures, SensorWorld, SensorWorldConfig, fe};
use rl_core::prelude::*;
use std::collections::BTreeSet;

/// The kinds of place (feature vectors with the noise off) `world` senses
/// at the free ones of `points`, facing 8 headings `heading_step` rad apart.
fn kinds_seen(
    world: &SensorWorld,
    points: impl IntoIterator<Item = Vec2>,
    heading_step: f64,
) -> BTreeSet<[u8; 4]> {
    let mut rng = Seed::root(0).rng();
    let mut kinds = BTreeSet::new();
    for p in points {
        if world.layout().is_free(p) {
            for h in 0..8 {
                let f = world.sense(p, f64::from(h) * heading_step, false, &mut rng);
                kinds.insert(f.map(|v| v as u8));
            }
        }
    }
    kinds
}

/// The seven kinds of place of Fig. 3.3 (light, rough, obstacle, target).
fn fig_3_3_kinds() -> BTreeSet<[u8; 4]> {
    [
        [0, 0, 0, 0],
        [1, 0, 0, 0],
        [0, 1, 0, 0],
        [0, 0, 1, 0],
        [1, 0, 1, 0],
        [0, 0, 0, 1],
        [1, 0, 0, 1],
    ]
    .into_iter()
    .collect()
}

#[test]
fn the_layout_has_the_seven_kinds_of_place_of_fig_3_3() {
    // Every 0.25 units from 0.05 on both axes, rows of constant y.
    let steps = |from: f64| std::iter::successors(Some(from), |v| Some(v + 0.25));
    let along = move || steps(0.05).take_while(|&v| v < 30.0);
    let points = along().flat_map(|y| along().map(move |x| Vec2::new(x, y)));
    let kinds = kinds_seen(&SensorWorld::thesis(), points, std::f64::consts::FRAC_PI_4);
    assert_eq!(kinds, fig_3_3_kinds());
}

#[test]
fn the_published_layout_has_its_walls_and_the_seven_kinds_of_place() {
    let w = SensorWorldConfig::author().build().unwrap().0;
    let l = w.layout();
    // The L: x = 13 for y = 1..15 and y = 15 for x = 5..13.
    assert!(!l.is_free(Vec2::new(13.0, 8.0)) && !l.is_free(Vec2::new(7.0, 15.2)));
    assert!(l.is_free(Vec2::new(13.0, 16.0)) && l.is_free(Vec2::new(4.0, 15.0)));
    // MATLAB rounds half away from zero: 12.5 is cell 13.
    assert!(!l.is_free(Vec2::new(12.5, 3.0)) && l.is_free(Vec2::new(12.49, 3.0)));
    assert!(!l.is_free(Vec2::new(29.6, 5.0)) && !l.is_free(Vec2::new(0.9, 5.0)));
    // Every 0.097 units from 1 on both axes, columns of constant x.
    let at = |i: i32| 1.0 + f64::from(i) * 0.097;
    let points = (0..300).flat_map(|i| (0..300).map(move |j| Vec2::new(at(i), at(j))));
    assert_eq!(kinds_seen(&w, points, 0.785), fig_3_3_kinds());
}

#[test]
fn moves_are_1_6_units_and_walls_block() {
    let mut world = SensorWorld::thesis();
    let mut rng = Seed::root(1).rng();
    let s = world.place(Vec2::new(15.0, 5.0), 0.0, &mut rng);
    let step = world.step(0, &mut rng).unwrap(); // east
    assert!((step.state.pos.distance(s.pos) - 1.6).abs() < 1e-12);
    assert!(step.events.is_empty());
    world.place(Vec2::new(29.5, 5.0), 0.0, &mut rng);
    let step = world.step(0, &mut rng).unwrap();
    assert!(step.events.contains(Events::BUMP));
    assert_eq!(step.state.pos, Vec2::new(29.5, 5.0));
    // Into the bar from below.
    world.place(Vec2::new(10.0, 11.3), 0.0, &mut rng);
    let step = world.step(2, &mut rng).unwrap(); // north
    assert!(step.events.contains(Events::BUMP));
    assert_eq!(step.state.fe[fe::OBSTACLE], 1.0); // facing the bar 0.7 units away
    assert!(world.step(9, &mut rng).is_err());
}

#[test]
fn features_are_two_bins_plus_the_active_environment_features() {
    let map = SensorFeatures::thesis();
    assert_eq!(
        FeatureMap::<evobot_sim::sensor_world::SensorState>::dim(&map),
        204
    );
    let mut world = SensorWorld::thesis();
    let mut rng = Seed::root(2).rng();
    let s = world.place(Vec2::new(25.0, 24.0), 0.0, &mut rng);
    let x = map.features(&s).unwrap();
    assert_eq!(x.indices(), &[83, 180, 203]);
}

#[test]
fn noise_flips_features_only_near_boundaries() {
    let world = SensorWorld::thesis();
    let mut rng = Seed::root(3).rng();
    // Deep inside the light: always lit despite noise.
    for _ in 0..1000 {
        assert_eq!(
            world.sense(Vec2::new(7.0, 6.0), 0.0, true, &mut rng)[fe::LIGHT],
            1.0
        );
    }
    // On the target's edge the noisy range sometimes says in, sometimes out.
    let edge = Vec2::new(25.0 + 3.5, 24.0);
    let inside: usize = (0..1000)
        .map(|_| world.sense(edge, 0.0, true, &mut rng)[fe::TARGET] as usize)
        .sum();
    assert!(inside > 300 && inside < 700, "{inside}");
}

#[test]
fn the_whole_lit_disc_is_lit() {
    let world = SensorWorld::thesis();
    let mut rng = Seed::root(4).rng();
    for (x, y) in [(9.0, 6.0), (10.5, 6.0), (7.0, 9.5), (3.5, 6.0), (7.0, 2.5)] {
        let f = world.sense(Vec2::new(x, y), 0.0, false, &mut rng);
        assert_eq!(f[fe::LIGHT], 1.0, "({x}, {y}): {f:?}");
    }
}
