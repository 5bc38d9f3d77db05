//! The integration tests of `playsafe-dataset`, one binary (ripgrep's `tests/integration` layout:
//! one link step per crate instead of one per file).

mod common;
mod damage;
mod format_md;
mod hostile;
mod limits;
mod reader_rejects;
mod roundtrip;
mod stream;
mod writer_rejects;
