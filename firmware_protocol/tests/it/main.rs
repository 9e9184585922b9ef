//! firmware_protocol's integration tests, one crate (one binary to link instead of one per
//! file): `wire_*` for the packet codecs, `link_*` for the link layer; `common` is the
//! fuzz-corpus harness.

mod common;

mod examples_run;
mod link_fuzz_bodies;
mod link_health;
mod link_inline;
mod link_syslink;
mod link_uri;
mod link_vectors;
mod wire_fuzz_bodies;
mod wire_json;
mod wire_kinds;
mod wire_roundtrip;
mod wire_vectors;
