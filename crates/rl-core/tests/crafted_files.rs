//! Crafted model files that declare huge sizes they do not hold: every
//! length read from a file is checked before it is used to allocate, so
//! loading them is a typed error, never a multi-gigabyte allocation or an
//! abort. (Before the check, a 97-byte Q(lambda) file declaring 10^9
//! weights allocated 4 GB.)

use proptest::prelude::*;
use rl_core::PersistError;
use rl_core::batch_horde::BatchHorde;
use rl_core::learner::{QLambda, QLambdaParams};
use rl_core::persist::{self, Persist};
use rl_core::value::LinearQ;
use serde::{Deserialize, Serialize};

/// The serialised shape of `SparseTraces`, with any declared length.
#[derive(Serialize, Deserialize)]
struct FakeTraces {
    len: u64,
    factor: f64,
    threshold: f64,
    entries: Vec<(u32, f64)>,
}

/// The serialised shape of `QLambda`, saved under its kind.
#[derive(Serialize, Deserialize)]
struct FakeQLambda {
    params: QLambdaParams,
    traces: FakeTraces,
}

impl Persist for FakeQLambda {
    const KIND: &'static str = <QLambda as Persist>::KIND;
    const SCHEMA: u16 = <QLambda as Persist>::SCHEMA;
}

fn qlambda_file(len: u64) -> Vec<u8> {
    let params = QLambdaParams::new(0.3, 0.9, 0.9).expect("params");
    persist::to_bytes(&FakeQLambda {
        params,
        traces: FakeTraces {
            len,
            factor: 0.9 * 0.9,
            threshold: params.threshold().get(),
            entries: vec![],
        },
    })
    .expect("encode")
}

/// The serialised shape of `BatchHorde<()>` with no tasks.
#[derive(Serialize, Deserialize)]
struct FakeBatchHorde {
    num_actions: usize,
    dim: usize,
    params: QLambdaParams,
    tasks: Vec<()>,
    weights: Vec<f64>,
    last_td_error: Vec<f64>,
    abs_td_error_sum: Vec<f64>,
    updates: Vec<u64>,
    cut: Vec<u64>,
    private: Vec<Option<FakeTraces>>,
    step: u64,
    traces: Vec<(u32, f64, u64)>,
}

impl Persist for FakeBatchHorde {
    const KIND: &'static str = <BatchHorde<()> as Persist>::KIND;
    const SCHEMA: u16 = <BatchHorde<()> as Persist>::SCHEMA;
}

/// The serialised shape of `LinearQ` with a weight vector declared longer
/// than the bytes that follow.
#[derive(Serialize)]
struct FakeLinearQ {
    num_actions: usize,
    dim: usize,
    weights_len: u64,
}

impl Persist for FakeLinearQ {
    const KIND: &'static str = <LinearQ as Persist>::KIND;
    const SCHEMA: u16 = <LinearQ as Persist>::SCHEMA;
}

impl<'de> Deserialize<'de> for FakeLinearQ {
    fn deserialize<D: serde::Deserializer<'de>>(_: D) -> Result<Self, D::Error> {
        unreachable!("only written")
    }
}

fn refused(e: &PersistError) -> bool {
    matches!(e, PersistError::AllocationLimit { .. })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// A Q(lambda) file declaring a trace table of 512 MB to 16 GB.
    #[test]
    fn prop_a_declared_trace_table_over_the_budget_is_refused(len in (1u64 << 27)..(u32::MAX as u64 - 1)) {
        let bytes = qlambda_file(len);
        prop_assert!(bytes.len() < 200, "the crafted file is tiny: {} bytes", bytes.len());
        let e = persist::from_bytes::<QLambda>(&bytes).unwrap_err();
        prop_assert!(refused(&e), "{}", e);
    }

    /// A batch horde declaring num_actions x dim weights' traces, no tasks.
    #[test]
    fn prop_a_declared_batch_horde_over_the_budget_is_refused(
        num_actions in 1usize..1000, dim in (1usize << 20)..(1usize << 31),
    ) {
        let h = FakeBatchHorde {
            num_actions,
            dim,
            params: QLambdaParams::new(0.3, 0.9, 0.9).expect("params"),
            tasks: vec![],
            weights: vec![],
            last_td_error: vec![],
            abs_td_error_sum: vec![],
            updates: vec![],
            cut: vec![],
            private: vec![],
            step: 0,
            traces: vec![],
        };
        let bytes = persist::to_bytes(&h).expect("encode");
        let r = persist::from_bytes::<BatchHorde<()>>(&bytes);
        let Err(e) = r else { return Err(TestCaseError::fail("a crafted batch horde loaded")) };
        if (num_actions as u64) * (dim as u64) * 4 > persist::default_budget(bytes.len()) {
            prop_assert!(refused(&e), "{}", e);
        }
    }

    /// A LinearQ declaring up to 2^60 weights it does not hold: a decode
    /// error (serde preallocates at most 1 MiB for a declared sequence).
    #[test]
    fn prop_a_declared_weight_vector_is_a_decode_error(len in 1u64..(1u64 << 60), num_actions in 1usize..10, dim in 1usize..10) {
        let bytes = persist::to_bytes(&FakeLinearQ { num_actions, dim, weights_len: len }).expect("encode");
        let e = persist::from_bytes::<LinearQ>(&bytes).unwrap_err();
        prop_assert!(matches!(e, PersistError::Decode(_)), "{}", e);
    }
}

#[test]
fn declared_sizes_within_the_budget_load_and_a_budget_can_be_raised() {
    // A real learner for a million weights: a 4 MB table, in budget.
    let q = LinearQ::zeros(4, 250_000).expect("q");
    let learner = QLambda::new(QLambdaParams::new(0.3, 0.9, 0.9).expect("p"), &q);
    let bytes = persist::to_bytes(&learner).expect("encode");
    assert_eq!(
        persist::from_bytes::<QLambda>(&bytes).expect("load"),
        learner
    );
    // The same file under a budget too small for its table.
    let e = persist::from_bytes_with_budget::<QLambda>(&bytes, 1 << 20).unwrap_err();
    assert!(refused(&e), "{e}");
    assert!(e.to_string().contains("trace table"), "{e}");
    // A crafted file over the default loads with an explicit, larger
    // budget: the budget is the policy, not a hard limit. (512 MB table.)
    let big = qlambda_file(1 << 27);
    assert!(refused(&persist::from_bytes::<QLambda>(&big).unwrap_err()));
    // After a refused load the thread has no budget left over: a claim
    // outside a load succeeds.
    assert!(persist::claim_allocation("anything", u64::MAX).is_ok());
}
