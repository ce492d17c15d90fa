//! Terrain (issue 17): digital elevation models ([`dem`]) and what they hide from a
//! standpoint ([`horizon`]): occluded landmarks and the skyline.

pub mod dem;
pub mod horizon;

pub use dem::{Dem, DemError, Grid};
pub use horizon::{Horizon, HorizonParams, HorizonWorker, Ridge, Sight};
