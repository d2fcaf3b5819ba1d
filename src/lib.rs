//! Root package of the stopgo workspace: owns the cross-crate tests and benchmarks.
