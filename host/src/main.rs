//! The `stopgo` command line (filled by the CLI issue).
fn main() {}
