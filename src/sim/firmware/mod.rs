//! A simulated Crazyflie: the firmware subsystems a ground station talks to, on top of the
//! quadrotor plant, fed with the same CRTP radio bytes a real Crazyflie receives.
//!
//! Time: the firmware has its own 1 kHz tick counter (`now_ms` = ticks since boot); the
//! owner advances it with [`SimCrazyflie::step_tick`] (the world does this in lock-step
//! with physics). Packets are handled at the firmware's current time.
//!
//! One tick, in firmware order:
//! 1. the estimator predicts with the plant's truth (see [`estimator`]);
//! 2. every 10 ms the high-level commander offers its setpoint at priority high-level
//!    ([`high_level`]); every 40 ms the supervisor evaluates ([`supervisor`]);
//! 3. the supervisor filters the commander's setpoint (level-out, null when it cannot fly);
//! 4. the stabilizer runs Lee on even ticks and the mixer ([`crate::sim::stabilizer`]);
//!    a locked drone gets zero motors;
//! 5. the plant integrates 1 ms (optionally in substeps), the battery drains, due log
//!    blocks are queued for downlink.
//!
//! Radio: [`radio`] models the nRF side (ack payloads, safelink); [`crtp`] decodes the
//! CRTP ports with `firmware_protocol::wire` and applies them.
//!
//! Controllers: only Lee is modelled. `stabilizer.controller` accepts every firmware value
//! (as the firmware does) but any value other than 5 is flown with Lee too and recorded in
//! [`SimCrazyflie::unmodelled_controller`] so tests and the station can see it.
//!
//! Estimator: the mode ("true state" or "external pose plus noise") is a simulation
//! setting, [`SimFirmwareParams::estimator`]; the `stabilizer.estimator` param is stored
//! and answered like any param but does not switch it. `kalman.resetEstimation` does reset
//! the observer.

pub mod battery;
pub mod commander;
pub mod crtp;
pub mod estimator;
pub mod high_level;
pub mod log;
pub mod params;
pub mod piecewise;
pub mod radio;
pub mod supervisor;

use firmware_protocol::wire::{Downlink, LogData};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::model::RadioAddress;
use crate::model::Vec3;
use crate::sim::lee::LeeParams;
use crate::sim::mixer::MixerParams;
use crate::sim::quadrotor::{Quadrotor, QuadrotorParams, QuadrotorState};
use crate::sim::setpoint::{EstimatedState, Setpoint};
use crate::sim::stabilizer::Stabilizer;

use self::battery::Battery;
use self::commander::{Commander, CommanderPriority};
use self::estimator::{Estimator, EstimatorParams, TruthSample};
use self::high_level::{HighLevelCommander, HIGH_LEVEL_PERIOD_MS};
use self::log::LogBlocks;
use self::params::{ParamTable, ParamValue};
use self::radio::{Exchange, RadioLink};
use self::supervisor::{Supervisor, SupervisorState, SUPERVISOR_PERIOD_MS};

/// CRTP protocol version the simulated firmware reports.
pub const PROTOCOL_VERSION: i32 = 12;

/// Everything configurable about one simulated Crazyflie.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimFirmwareParams {
    pub quadrotor: QuadrotorParams,
    pub lee: LeeParams,
    pub mixer: MixerParams,
    pub estimator: EstimatorParams,
    /// RK4 steps per 1 ms firmware tick (1 → physics at 1 kHz).
    pub physics_substeps: u32,
    /// The id the trajectory memory has in the drone's memory list (default
    /// [`crtp::TRAJECTORY_MEMORY_ID`], a Crazyflie 2.1's), `None` for a drone without one
    /// (see [`crtp::memory_list`]).
    pub trajectory_memory: Option<u8>,
}

impl Default for SimFirmwareParams {
    fn default() -> Self {
        Self {
            quadrotor: QuadrotorParams::default(),
            lee: LeeParams::default(),
            mixer: MixerParams::default(),
            estimator: EstimatorParams::default(),
            physics_substeps: 1,
            trajectory_memory: Some(crtp::TRAJECTORY_MEMORY_ID),
        }
    }
}

/// A simulated Crazyflie 2.1.
#[derive(Debug, Clone)]
pub struct SimCrazyflie {
    address: RadioAddress,
    params: SimFirmwareParams,
    quad: Quadrotor,
    stabilizer: Stabilizer,
    commander: Commander,
    supervisor: Supervisor,
    high_level: HighLevelCommander,
    estimator: Estimator,
    param_table: ParamTable,
    log_blocks: LogBlocks,
    battery: Battery,
    radio: RadioLink,
    tick: u64,
    boot_rng: ChaCha8Rng,
    unmodelled_controller: Option<u8>,
    setpoints_accepted: u64,
    downlink_encode_errors: u64,
    malformed_packets: u64,
    legacy_thrust_unlocked: bool,
}

impl SimCrazyflie {
    /// A drone at rest at `position` that has just booted.
    pub fn new(
        address: RadioAddress,
        position: Vec3,
        params: SimFirmwareParams,
        rng: ChaCha8Rng,
    ) -> Self {
        let quad = Quadrotor::new(params.quadrotor, QuadrotorState::at_rest(position, 0.0));
        let mut drone = Self {
            address,
            params,
            quad,
            stabilizer: Stabilizer::new(params.lee, params.mixer),
            commander: Commander::new(),
            supervisor: Supervisor::new(),
            high_level: HighLevelCommander::new(),
            estimator: Estimator::new(params.estimator, rng.clone()),
            param_table: ParamTable::new(),
            log_blocks: LogBlocks::default(),
            battery: Battery::default(),
            radio: RadioLink::new(),
            tick: 0,
            boot_rng: rng,
            unmodelled_controller: None,
            setpoints_accepted: 0,
            downlink_encode_errors: 0,
            malformed_packets: 0,
            legacy_thrust_unlocked: false,
        };
        drone.feed_estimator();
        drone
    }

    /// Reboot the firmware (power cycle): every subsystem restarts, the airframe stays where
    /// it is (with motors off). The only way out of Locked.
    pub fn reboot(&mut self) {
        let mut state = *self.quad.state();
        state.motor_forces = [0.0; 4];
        self.quad.set_state(state);
        self.quad.set_motor_commands([0.0; 4]);
        self.stabilizer = Stabilizer::new(self.params.lee, self.params.mixer);
        self.commander = Commander::new();
        self.supervisor = Supervisor::new();
        self.high_level = HighLevelCommander::new();
        self.estimator = Estimator::new(self.params.estimator, self.boot_rng.clone());
        self.param_table = ParamTable::new();
        self.log_blocks = LogBlocks::default();
        self.radio.reset();
        self.unmodelled_controller = None;
        self.legacy_thrust_unlocked = false;
        self.feed_estimator();
    }

    pub fn address(&self) -> RadioAddress {
        self.address
    }

    /// Firmware "my id" for packed localization: the lowest address byte.
    pub fn id(&self) -> u8 {
        self.address.drone_id()
    }

    /// Firmware time since boot, ms.
    pub fn now_ms(&self) -> u64 {
        self.tick
    }

    pub fn true_state(&self) -> &QuadrotorState {
        self.quad.state()
    }

    /// Place the airframe (tests, scenario set-up).
    pub fn set_true_state(&mut self, state: QuadrotorState) {
        self.quad.set_state(state);
        self.quad.set_motor_commands(state.motor_forces);
        self.feed_estimator();
    }

    pub fn estimate(&self) -> EstimatedState {
        self.estimator.estimate()
    }

    pub fn supervisor_state(&self) -> SupervisorState {
        self.supervisor.state()
    }

    pub fn supervisor(&self) -> &Supervisor {
        &self.supervisor
    }

    pub fn high_level(&self) -> &HighLevelCommander {
        &self.high_level
    }

    pub fn commander(&self) -> &Commander {
        &self.commander
    }

    pub fn stabilizer(&self) -> &Stabilizer {
        &self.stabilizer
    }

    /// Motor PWM values after the cap (M1..M4).
    pub fn motor_pwm(&self) -> [u16; 4] {
        self.stabilizer.mixer_output().capped
    }

    /// Forces the motors are commanded to, N.
    pub fn motor_commands(&self) -> [f64; 4] {
        self.quad.motor_commands()
    }

    pub fn params(&self) -> &ParamTable {
        &self.param_table
    }

    pub fn battery(&self) -> &Battery {
        &self.battery
    }

    /// Swap the battery for a pack resting at `volts` (scenario set-up: a low battery).
    pub fn set_battery_rest_voltage(&mut self, volts: f64) {
        self.battery = Battery::with_rest_voltage(volts);
    }

    pub fn radio(&self) -> &RadioLink {
        &self.radio
    }

    /// Set when `stabilizer.controller` was set to a controller the sim does not model.
    pub fn unmodelled_controller(&self) -> Option<u8> {
        self.unmodelled_controller
    }

    /// CRTP packets the firmware could not decode (ignored, as the firmware does).
    pub fn malformed_packets(&self) -> u64 {
        self.malformed_packets
    }

    /// CRTP setpoints accepted by the commander since boot.
    pub fn setpoints_accepted(&self) -> u64 {
        self.setpoints_accepted
    }

    fn truth(&self) -> TruthSample {
        let s = self.quad.state();
        TruthSample {
            position: s.position,
            velocity: s.velocity,
            acceleration: self.quad.world_acceleration(),
            orientation: s.orientation,
            angular_velocity: s.angular_velocity,
        }
    }

    fn feed_estimator(&mut self) {
        let truth = self.truth();
        self.estimator.predict(0.0, truth);
    }

    /// One 1 ms firmware tick (see the module docs for the order).
    pub fn step_tick(&mut self) {
        let now = self.tick;
        let dt = 0.001;
        let truth = self.truth();
        self.estimator.predict(dt, truth);
        let estimate = self.estimator.estimate();

        if now.is_multiple_of(HIGH_LEVEL_PERIOD_MS) {
            if let Some(sp) = self.high_level.update(now as f64 / 1000.0, &estimate) {
                self.commander
                    .set_setpoint(now, sp, CommanderPriority::HighLevel);
            }
        }
        if now.is_multiple_of(SUPERVISOR_PERIOD_MS) {
            self.supervisor.update(now, self.commander.age_ms(now));
        }

        let forces = if self.supervisor.is_locked() {
            self.stabilizer.stop_motors();
            [0.0; 4]
        } else {
            let setpoint = self.supervisor.filter_setpoint(self.commander.setpoint());
            self.stabilizer.tick(now, &setpoint, &estimate)
        };
        self.supervisor
            .note_motors(now, forces.iter().any(|&f| f > 0.0));
        self.quad.set_motor_commands(forces);
        let substeps = self.params.physics_substeps.max(1);
        let h = dt / f64::from(substeps);
        for _ in 0..substeps {
            self.quad.step(h);
        }
        let prm = &self.params.quadrotor;
        let thrust: f64 = self.quad.state().motor_forces.iter().sum();
        self.battery
            .drain(dt, thrust, prm.mass * prm.gravity, 4.0 * prm.thrust_max);

        self.tick += 1;
        let values = self.log_values();
        for (block_id, timestamp_ms, data) in self.log_blocks.due(self.tick, &values) {
            self.send(Downlink::LogData(LogData {
                block_id,
                timestamp_ms,
                data,
            }));
        }
    }

    /// Advance the firmware by `ticks` ms.
    pub fn run_ms(&mut self, ticks: u64) {
        for _ in 0..ticks {
            self.step_tick();
        }
    }

    /// Current values of `log::LOG_VARIABLES`, in TOC order.
    pub fn log_values(&self) -> Vec<f64> {
        let est = self.estimator.estimate();
        let (roll, pitch, yaw) = est.orientation.euler_angles();
        let q = est.orientation.quaternion();
        let now = self.tick;
        vec![
            est.position.x,
            est.position.y,
            est.position.z,
            est.velocity.x,
            est.velocity.y,
            est.velocity.z,
            roll.to_degrees(),
            // The firmware's legacy convention: stateEstimate.pitch is negated.
            -pitch.to_degrees(),
            yaw.to_degrees(),
            q.i,
            q.j,
            q.k,
            q.w,
            self.battery.voltage(),
            f64::from(self.battery.level_percent()),
            f64::from(self.battery.pm_state()),
            f64::from(self.supervisor.info_bits(
                now,
                self.high_level.is_active(),
                self.high_level.is_finished(),
            )),
            40.0,
        ]
    }

    /// A unicast radio packet arrives: returns the ack payload (prepared before the packet is
    /// handled) and handles the packet at once. For delayed handling use
    /// [`Self::radio_unicast`] + [`Self::handle_crtp`].
    pub fn handle_uplink(&mut self, bytes: &[u8]) -> Vec<u8> {
        let exchange = self.radio_unicast(bytes);
        if let Some(crtp) = exchange.deliver {
            self.handle_crtp(&crtp);
        }
        exchange.ack_payload
    }

    /// Take every queued downlink packet, oldest first: what a datagram link (one CRTP
    /// packet per datagram, no nRF acks) sends down as soon as the firmware queues it.
    pub fn take_downlink(&mut self) -> Vec<Vec<u8>> {
        self.radio.take_queued()
    }

    /// A broadcast radio packet arrives and is handled at once.
    pub fn handle_broadcast(&mut self, bytes: &[u8]) {
        if let Some(crtp) = self.radio.broadcast(bytes) {
            self.handle_crtp(&crtp);
        }
    }

    /// The nRF side of a unicast exchange (no CRTP handling).
    pub fn radio_unicast(&mut self, bytes: &[u8]) -> Exchange {
        self.radio.unicast(bytes)
    }

    /// The nRF side of a broadcast: the CRTP bytes to handle, if any.
    pub fn radio_broadcast(&mut self, bytes: &[u8]) -> Option<Vec<u8>> {
        self.radio.broadcast(bytes)
    }

    /// Handle one CRTP packet (header + payload) now. Malformed packets are ignored, as
    /// the firmware does; they never panic.
    pub fn handle_crtp(&mut self, bytes: &[u8]) {
        crtp::dispatch(self, bytes);
    }

    /// Queue a downlink packet. A packet the codec refuses (never expected for the values
    /// the model produces) is counted and dropped, never panics.
    fn send(&mut self, packet: Downlink) {
        match packet.to_bytes() {
            Ok(bytes) => self.radio.queue(bytes),
            Err(_) => self.downlink_encode_errors += 1,
        }
    }

    /// Offer a streamed (CRTP-priority) setpoint, as the port 7 decoders do.
    fn accept_crtp_setpoint(&mut self, setpoint: Setpoint) {
        let now = self.tick;
        if self
            .commander
            .set_setpoint(now, setpoint, CommanderPriority::Crtp)
        {
            self.setpoints_accepted += 1;
            self.high_level.stop();
        }
    }

    fn notify_setpoints_stop(&mut self) {
        self.commander.relax_priority();
    }

    fn external_position(&mut self, position: Vec3) {
        let now = self.tick;
        self.estimator.on_external_position(now, position);
    }

    fn emergency_stop(&mut self) {
        self.supervisor.emergency_stop();
        self.stabilizer.stop_motors();
        self.quad.set_motor_commands([0.0; 4]);
    }

    fn keep_alive(&mut self) {
        let now = self.tick;
        self.supervisor.keep_alive(now);
    }

    /// Apply the side effects of a param that was just written.
    fn on_param_written(&mut self, group: &str, name: &str, value: ParamValue) {
        match (group, name) {
            ("stabilizer", "controller") => {
                let v = value.as_i64();
                self.unmodelled_controller = if v == 5 { None } else { u8::try_from(v).ok() };
            }
            ("stabilizer", "stop") if value.as_i64() != 0 => self.emergency_stop(),
            ("kalman", "resetEstimation") if value.as_i64() != 0 => {
                self.estimator.reset();
                self.param_table
                    .set_internal("kalman", "resetEstimation", ParamValue::U8(0));
            }
            ("hlCommander", "groupmask") => {
                self.high_level
                    .set_group_mask(u8::try_from(value.as_i64()).unwrap_or(0));
            }
            _ => {}
        }
    }
}
