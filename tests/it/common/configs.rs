//! The shipped configuration files (`configs/`).

use std::path::PathBuf;

/// The repository's `configs/` directory.
pub fn configs_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs")
}

/// The shipped configuration file `name` (e.g. `"sim_50.toml"`).
pub fn config_path(name: &str) -> PathBuf {
    configs_dir().join(name)
}

/// Two simulated drones on one simulated radio (`k = 1`), every other table at its default.
pub const TWO_DRONES: &str = r#"
[[drones]]
name = "a"
uri = "sim://0/E7E7E7E701"
initial_position = [0.0, 0.0, 0.0]

[[drones]]
name = "b"
uri = "sim://0/E7E7E7E702"
initial_position = [1.0, 0.0, 0.0]

[flocking]
k = 1
"#;

/// [`TWO_DRONES`] with every optional numeric key set: a simulated battery, tracking
/// overrides, a planner seed,
/// a simulated mocap outage, one failure drill of each kind with numbers and a `[swarm]`
/// table.
pub fn every_sim_key() -> String {
    let drones = TWO_DRONES.replace(
        "initial_position = [1.0, 0.0, 0.0]",
        "initial_position = [1.0, 0.0, 0.0]\nsim_battery_v = 4.0",
    );
    format!(
        r#"{drones}
[flight]
planner_seed = 7

[tracking]
position_noise_m = 0.001
mocap_rate_hz = 100.0
mocap_latency_ms = 10.0

[mocap]
kind = "sim"

[[mocap.outages]]
body = "a"
from_s = 1.0
until_s = 2.0

[[sim.faults]]
kind = "loss_burst"
radio = "radio0"
from_s = 1.0
until_s = 2.0
probability = 0.5

[[sim.faults]]
kind = "mocap_noise"
from_s = 1.0
until_s = 2.0
noise_m = 0.01

[[sim.faults]]
kind = "link_cut"
drone = "a"
from_s = 1.0
until_s = 2.0

[swarm]
name = "lab"
station = "east"
stations = ["east", "west"]
"#
    )
}

/// [`TWO_DRONES`] with a real mocap system of `kind` (`natnet`, `vrpn`, `qualisys`) and
/// every optional numeric key of its table set.
pub fn every_real_mocap_key(kind: &str) -> String {
    let system = match kind {
        "natnet" => "server = \"10.0.0.1\"\ndata_port = 1511",
        "vrpn" => "trackers = [\"a@localhost\", \"b@localhost\"]",
        "qualisys" => "server = \"localhost\"\nudp_port = 0",
        other => panic!("no mocap fixture for `{other}`"),
    };
    format!(
        r#"{TWO_DRONES}
[mocap]
kind = "{kind}"
{system}

[[mocap.bodies]]
name = "a"
id = 1

[mocap.frame]
offset_m = [0.0, 0.0, 0.0]
"#
    )
}

/// Every fixture above, named.
pub fn every_key_fixtures() -> Vec<(&'static str, String)> {
    vec![
        ("sim", every_sim_key()),
        ("natnet", every_real_mocap_key("natnet")),
        ("vrpn", every_real_mocap_key("vrpn")),
        ("qualisys", every_real_mocap_key("qualisys")),
    ]
}
