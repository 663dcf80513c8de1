//! Integration tests of datcos-core, one binary: synthetic traces of every
//! event kind through the whole per-wheel pipeline, and the proof that the
//! pipeline allocates nothing per sample, and no stray sample makes an
//! output non-finite.

mod allocations;
mod event_traces;
mod hostile_input;
mod stray_samples;
mod traces;
