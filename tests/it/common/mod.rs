//! Fixtures shared by several test modules: one module per kind of fixture.

pub mod bin;
pub mod configs;
pub mod fly;
pub mod foxglove_tools;
pub mod hex;
pub mod lockstep;
pub mod mocap;
pub mod proto_json;
pub mod python;
pub mod qualisys;
pub mod toml_paths;
pub mod zenoh;
