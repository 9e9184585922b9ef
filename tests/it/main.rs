//! flockd's integration tests, one crate (one binary to link instead of one per file): each
//! module is one area, named `<area>_<what>`; shared fixtures live in `common`.

mod common;

mod cli_crtp;
mod cli_help;
mod config_check_cli;
mod config_extremes;
mod config_load;
mod config_ranges;
mod config_ranges_cli;
mod ctl_socket;
mod ctl_socket_place;
mod flocking_cli;
mod flocking_cohesion;
mod flocking_config;
mod flocking_oracles;
mod flocking_solver;
mod fly_signals;
mod fly_sigstop;
mod fly_sim;
mod lab_cflib;
mod lab_udp_fly;
mod mocap_fuzz_bodies;
mod mocap_natnet;
mod mocap_qualisys;
mod mocap_vrpn;
mod readme_commands;
mod record_capture;
mod record_foxglove;
mod record_integrity;
mod record_roundtrip;
mod replay_sim;
mod sim_check;
mod sim_controller;
mod sim_firmware;
mod sim_firmware_go_to;
mod sim_firmware_golden;
mod sim_flight_cli;
mod sim_flight_crash;
mod sim_flight_drills;
mod sim_flight_evidence;
mod sim_flight_failsafes;
mod sim_flight_fifty;
mod sim_flight_limits;
mod sim_flight_noisy;
mod sim_flight_ten;
mod sim_flight_trajectory;
mod sim_transport;
mod source_durations;
mod station_replay_inputs;
mod transport_crazyradio;
mod transport_scan;
#[cfg(feature = "serial")]
mod transport_serial;
mod transport_stagger;
mod transport_udp;
