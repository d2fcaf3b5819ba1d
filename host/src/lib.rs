//! The `stopgo` command line as a library: scenarios, Monte Carlo batches, outputs and plots.

pub mod plot;
