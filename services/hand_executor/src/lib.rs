//! The hand executor's logic: the trial loop run over the pipeline's messages
//! (`executor`). The simulated hand it drives is `sim_hand`'s.

pub mod executor;

pub use executor::{Executor, Outgoing};
