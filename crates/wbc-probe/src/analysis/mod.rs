//! Offline analysis of a recording: figures computed from its CSV after the run.
//!
//! New analysis goes here, one job per file; `summarize` and `contacts` (still at the
//! crate's root) are the same job and belong here too.

pub mod envelope;
pub mod walk;
pub mod walk_envelope;
