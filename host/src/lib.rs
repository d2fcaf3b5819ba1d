//! # stopgo-host
//!
//! The `stopgo` command line as a library: scenario files and presets,
//! validation into a plan, Monte Carlo batches in parallel with checkpoints,
//! result tables, plots and the paper's experiments. The binary
//! (`src/main.rs`) only parses arguments and maps errors to exit codes; the
//! root package's benchmarks drive [`batch`] directly.
//!
//! Data flows one way: [`scenario`] (TOML, presets, `--set`) ->
//! [`plan`] (validated, before any work) -> [`simulate`] (the kernel's
//! `Sim`, stepped) -> [`batch`] (runs in parallel, collected by run index,
//! checkpointed) -> [`stats`] (reduced in index order) -> [`output`] (CSV
//! bytes, atomic files, metadata) and [`figures`] (through [`plot`]).
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod batch;
pub mod checkpoint;
pub mod cli;
pub mod error;
pub mod figures;
pub mod merge;
pub mod outdir;
pub mod output;
pub mod paper;
pub mod plan;
pub mod plot;
pub mod presets;
pub mod scenario;
pub mod simulate;
pub mod slurm;
pub mod stats;
