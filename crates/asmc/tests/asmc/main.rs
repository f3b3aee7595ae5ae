//! The integration tests of `kestrel-asmc`, one test binary: each module is one subject.
#![allow(clippy::unwrap_used, clippy::panic)]

mod boundaries;
mod closed_loop;
mod messages;
