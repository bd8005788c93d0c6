//! The SOM growth bound of thesis section 5.3.1 (eqs. 5.4-5.5): the
//! formulas live in `som_transfer::growth_bound`; this module re-exports
//! them under the path F5.2 has always used.

pub use som_transfer::growth_bound::*;
