//! Integration tests of datcos-core, one binary: synthetic traces of every
//! event kind through the whole per-wheel pipeline, and the proof that the
//! pipeline allocates nothing per sample.

mod allocations;
mod event_traces;
mod hostile_input;
mod traces;
