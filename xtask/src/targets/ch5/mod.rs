//! The ch. 5 results: the growth bound of the SOM that transfers knowledge
//! between tasks (F5.2).

pub mod f5_2;
