//! The ch. 4 experiments: replaying transition sequences for a secondary
//! task learned off policy.

pub mod f4_4;
pub mod nav;
