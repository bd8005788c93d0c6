//! The ch. 5 results: the growth bound of the SOM that transfers knowledge
//! between tasks (F5.2) and, under the thesis's reading and the author's,
//! the knowledge bases (F5.4), SOM-advised learning against epsilon-greedy
//! (F5.5-F5.7, and why F5.7's thesis-reading eps-greedy diverges) and policy reuse (F5.8), and the map's growth with the
//! number of tasks (F5.9). [`setup`] binds the world, learners and
//! knowledge base of each reading; [`compare`] runs methods side by side.

pub mod compare;
pub mod f5_11;
pub mod f5_2;
pub mod f5_4;
pub mod f5_5;
pub mod f5_6;
pub mod f5_7;
pub mod f5_7_ablation;
pub mod f5_8;
pub mod f5_9;
pub mod setup;
