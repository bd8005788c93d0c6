//! Crafted replay files that declare sizes they do not hold (a priority
//! buffer for 2^40 transitions, a tabular matcher for 2^50 states): loading
//! them is a typed error, never an allocation of the declared size.

use proptest::prelude::*;
use replay::{PrioritizedParams, PrioritizedReplay, TabularState};
use rl_core::PersistError;
use rl_core::persist::{self, Persist};
use serde::{Deserialize, Serialize};

/// The serialised shape of `PrioritizedParams`.
#[derive(Serialize, Deserialize)]
struct FakeParams {
    capacity: usize,
    batch_size: usize,
    alpha: f64,
    beta: f64,
    eps: f64,
}

/// The serialised shape of an empty `PrioritizedReplay<()>`.
#[derive(Serialize, Deserialize)]
struct FakePrioritized {
    params: FakeParams,
    slots: Vec<()>,
    generations: Vec<u64>,
    masses: Vec<f64>,
    next: usize,
    max_priority: f64,
}

impl Persist for FakePrioritized {
    const KIND: &'static str = <PrioritizedReplay<()> as Persist>::KIND;
    const SCHEMA: u16 = <PrioritizedReplay<()> as Persist>::SCHEMA;
}

/// A model holding only a tabular matcher.
#[derive(Debug, Serialize, Deserialize)]
struct Holder {
    matcher: TabularState,
}

impl Persist for Holder {
    const KIND: &'static str = "test/Holder";
    const SCHEMA: u16 = 1;
}

/// The same shape with any declared state count.
#[derive(Serialize, Deserialize)]
struct FakeHolder {
    matcher: u64,
}

impl Persist for FakeHolder {
    const KIND: &'static str = "test/Holder";
    const SCHEMA: u16 = 1;
}

fn prioritized_file(capacity: usize) -> Vec<u8> {
    persist::to_bytes(&FakePrioritized {
        params: FakeParams {
            capacity,
            batch_size: 32,
            alpha: 1.0,
            beta: 0.4,
            eps: 1e-6,
        },
        slots: vec![],
        generations: vec![],
        masses: vec![],
        next: 0,
        max_priority: 1.0,
    })
    .expect("encode")
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// Trees for 2^23 .. 2^44 slots (256 MiB .. 512 TiB) from a file of a
    /// few dozen bytes.
    #[test]
    fn prop_a_declared_priority_buffer_over_the_budget_is_refused(capacity in (1usize << 23)..(1usize << 44)) {
        let bytes = prioritized_file(capacity);
        prop_assert!(bytes.len() < 100);
        let e = persist::from_bytes::<PrioritizedReplay<()>>(&bytes).unwrap_err();
        prop_assert!(matches!(e, PersistError::AllocationLimit { .. }), "{}", e);
    }

    /// A tabular matcher over more than 2^24 states is refused on load.
    #[test]
    fn prop_a_declared_state_table_is_refused(n in ((1u64 << 24) + 1)..(1u64 << 62)) {
        let bytes = persist::to_bytes(&FakeHolder { matcher: n }).expect("encode");
        prop_assert!(persist::from_bytes::<Holder>(&bytes).is_err());
    }
}

#[test]
fn real_buffers_within_the_budget_load() {
    let per =
        PrioritizedReplay::<()>::new(PrioritizedParams::new(100_000).expect("p")).expect("per");
    let bytes = persist::to_bytes(&per).expect("encode");
    let back: PrioritizedReplay<()> = persist::from_bytes(&bytes).expect("load");
    assert_eq!(back.params(), per.params());
    // The same declared capacity from a crafted file also loads (6 MB of
    // trees, in budget), and a budget too small refuses it.
    let crafted = prioritized_file(100_000);
    assert!(persist::from_bytes::<PrioritizedReplay<()>>(&crafted).is_ok());
    let e =
        persist::from_bytes_with_budget::<PrioritizedReplay<()>>(&crafted, 1 << 20).unwrap_err();
    assert!(matches!(e, PersistError::AllocationLimit { .. }), "{e}");
    let held = persist::to_bytes(&Holder {
        matcher: TabularState::new(1000).expect("matcher"),
    })
    .expect("encode");
    assert!(persist::from_bytes::<Holder>(&held).is_ok());
    assert!(TabularState::new(TabularState::MAX_STATES + 1).is_err());
}
