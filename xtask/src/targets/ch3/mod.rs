//! The ch. 3 experiments: Algorithm 2 in the sensor world of Fig. 3.2.

pub mod f3_3;
pub mod run;
pub mod t3_1;
pub mod t3_2;
