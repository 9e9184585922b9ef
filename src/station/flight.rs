//! Flight phases: the swarm's phase, each drone's phase, and the request/answer procedures
//! that move a drone through setup, landing and disarming.
//!
//! Phases, in order (a drone can drop out to `Lost`, `Failed` or `EmergencyStopped`):
//!
//! ```text
//! swarm: connect → configure → arm → ready → take_off → flock → land → disarm → done
//!        (any phase → emergency_stop)
//! drone: connecting → configuring → arming → armed → taking_off → flocking ⇄ holding
//!        → landing → landed → disarmed
//!                    landing → stopping → stopped   (no pose on the ground, see below)
//! ```
//!
//! Every output (summaries, `flockd ctl status`, reports, recordings) writes a phase by its
//! serialized snake_case name: [`SwarmPhase::name`], [`DronePhase::name`].
//!
//! Landed needs evidence (`station::evidence`): a fresh pose on the ground. A landing drone
//! without one goes to `Stopping` (motors stopped, confirmed by the drone) and ends
//! `Stopped`, or `Lost` when it no longer answers. A drone that did not reach the takeoff
//! height is excluded: landed (or disarmed where it stands) and never flocks.
//!
//! `Lost` is not the end while the drone may still hear the station: every 0.5 s it is sent
//! a land, and once one is acked the link counts as regained. Without a fresh pose the drone
//! then goes to `Stopping` (the land it acked would fly on an uncorrected onboard estimate);
//! with one it lands again under watch (or is landed at once when the pose is on the ground).
//!
//! Setup (per drone, unicast, each step waits for the drone's answer, retried with a poll
//! in between because the answer rides on the ack of a later packet): protocol version query
//! (≥ 12 needed for the supervisor port), `stabilizer.estimator = 2` (Kalman),
//! `stabilizer.controller` (5 Lee / 2 Mellinger: PID ignores full-state feed-forward), in
//! polynomial trajectory mode the trajectory memory's discovery (memory count on port 4
//! channel 0, then the details of memories 0, 1, … in turn until one has the trajectory
//! memory's type 0x12: its id addresses every piece upload; a list without one, one too
//! small for two pieces, or no answer fails the drone with the `no_trajectory_memory`
//! failsafe naming it), wait for the drone's first fresh mocap pose,
//! `kalman.resetEstimation = 1` then `0`, supervisor arm.
//!
//! Landing (per drone; the firmware's hand-off from streamed setpoints to the high-level commander): streaming stops first (its slot is
//! emptied), then unicast HL land, notify-setpoints-stop, HL land again — each step advances
//! on the link ack and is resent on no-ack. Sending the HL command before the notify avoids
//! the HL commander's motors-off setpoints; the second land covers a firmware that dropped
//! the first one while streaming still had priority. Disarming: HL stop, then supervisor
//! disarm.

use firmware_protocol::wire::UplinkKind;
use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::station::intent::{Answer, Intent};

/// The swarm's phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SwarmPhase {
    Connect,
    Configure,
    Arm,
    Ready,
    TakeOff,
    Flock,
    Land,
    Disarm,
    Done,
    EmergencyStop,
}

impl SwarmPhase {
    /// Every swarm phase, in flight order.
    pub const ALL: [SwarmPhase; 10] = [
        SwarmPhase::Connect,
        SwarmPhase::Configure,
        SwarmPhase::Arm,
        SwarmPhase::Ready,
        SwarmPhase::TakeOff,
        SwarmPhase::Flock,
        SwarmPhase::Land,
        SwarmPhase::Disarm,
        SwarmPhase::Done,
        SwarmPhase::EmergencyStop,
    ];

    /// The phase's name as every output writes it (the same as its serialized form).
    pub fn name(self) -> &'static str {
        match self {
            SwarmPhase::Connect => "connect",
            SwarmPhase::Configure => "configure",
            SwarmPhase::Arm => "arm",
            SwarmPhase::Ready => "ready",
            SwarmPhase::TakeOff => "take_off",
            SwarmPhase::Flock => "flock",
            SwarmPhase::Land => "land",
            SwarmPhase::Disarm => "disarm",
            SwarmPhase::Done => "done",
            SwarmPhase::EmergencyStop => "emergency_stop",
        }
    }
}

/// What an operator's takeoff request does in swarm phase `phase`: `Ok` with what will
/// happen, or `Err` with why it is refused (a swarm that is taking off, flocking, landing,
/// done or emergency-stopped never takes off again in this run).
pub fn takeoff_answer(phase: SwarmPhase) -> Result<&'static str, &'static str> {
    match phase {
        SwarmPhase::Connect | SwarmPhase::Configure | SwarmPhase::Arm => {
            Ok("takeoff requested: the swarm takes off once every drone is armed")
        }
        SwarmPhase::Ready => Ok("takeoff requested"),
        SwarmPhase::TakeOff => Err("refused: the swarm is already taking off"),
        SwarmPhase::Flock => Err("refused: the swarm is already flying"),
        SwarmPhase::Land | SwarmPhase::Disarm => {
            Err("refused: the swarm is landing; a flight that landed does not take off again")
        }
        SwarmPhase::Done => Err("refused: the flight is over; start a new `flockd fly`"),
        SwarmPhase::EmergencyStop => {
            Err("refused: the swarm is emergency-stopped (motors locked until reboot)")
        }
    }
}

/// One drone's phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DronePhase {
    Connecting,
    Configuring,
    Arming,
    Armed,
    TakingOff,
    Flocking,
    /// Failsafe hold (tracking stale, `hold_then_land`): streams a hold setpoint.
    Holding,
    Landing,
    /// Landed: a fresh pose showed it on the ground.
    Landed,
    Disarmed,
    /// Motors being stopped (stop setpoint, its own e-stop, supervisor state query) because
    /// no pose showed it on the ground after its landing.
    Stopping,
    /// Motors stopped, confirmed by the drone's supervisor state, without a pose on the
    /// ground.
    Stopped,
    /// Link lost: marked and avoided; landing is retried whenever the link answers.
    Lost,
    /// Did not complete setup: stays on the ground, is an obstacle to the others.
    Failed,
    EmergencyStopped,
}

impl DronePhase {
    /// The phase's name as every output writes it (the same as its serialized form).
    pub fn name(self) -> &'static str {
        match self {
            DronePhase::Connecting => "connecting",
            DronePhase::Configuring => "configuring",
            DronePhase::Arming => "arming",
            DronePhase::Armed => "armed",
            DronePhase::TakingOff => "taking_off",
            DronePhase::Flocking => "flocking",
            DronePhase::Holding => "holding",
            DronePhase::Landing => "landing",
            DronePhase::Landed => "landed",
            DronePhase::Disarmed => "disarmed",
            DronePhase::Stopping => "stopping",
            DronePhase::Stopped => "stopped",
            DronePhase::Lost => "lost",
            DronePhase::Failed => "failed",
            DronePhase::EmergencyStopped => "emergency_stopped",
        }
    }
}

impl DronePhase {
    /// In the air (or possibly so) and under the station's control.
    pub fn is_airborne(self) -> bool {
        matches!(
            self,
            DronePhase::TakingOff
                | DronePhase::Flocking
                | DronePhase::Holding
                | DronePhase::Landing
                | DronePhase::Stopping
        )
    }

    /// Needs nothing more from the swarm during this run (a `Lost` drone may still be
    /// brought back when it answers again, see the module docs).
    pub fn is_terminal(self) -> bool {
        matches!(
            self,
            DronePhase::Disarmed
                | DronePhase::Stopped
                | DronePhase::Lost
                | DronePhase::Failed
                | DronePhase::EmergencyStopped
        )
    }
}

/// What ends a request.
#[derive(Debug, Clone, PartialEq)]
pub enum Expect {
    /// The link ack of the packet itself.
    LinkAck,
    ProtocolVersion,
    ParamSet {
        group: &'static str,
        name: &'static str,
    },
    ArmAnswer,
    /// The supervisor state bitfield.
    SupervisorState,
    /// The number of memories.
    MemoryCount,
    /// The details of memory `id`.
    MemoryInfo {
        id: u8,
    },
}

impl Expect {
    /// Does `answer` complete a request expecting this?
    pub fn matches(&self, answer: &Answer) -> bool {
        match (self, answer) {
            (Expect::ProtocolVersion, Answer::ProtocolVersion { .. }) => true,
            (
                Expect::ParamSet { group, name },
                Answer::ParamSet {
                    group: g, name: n, ..
                },
            ) => g == group && n == name,
            (Expect::ArmAnswer, Answer::Arm { .. }) => true,
            (Expect::SupervisorState, Answer::Supervisor { .. }) => true,
            (Expect::MemoryCount, Answer::MemoryCount { .. }) => true,
            (Expect::MemoryInfo { id }, Answer::MemoryInfo { id: got, .. }) => id == got,
            _ => false,
        }
    }
}

/// One step of a per-drone procedure.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub intent: Intent,
    pub expect: Expect,
}

impl Step {
    pub fn new(intent: Intent, expect: Expect) -> Self {
        Self { intent, expect }
    }
}

/// Resend a request that got no answer after this long.
pub const REQUEST_RETRY: Duration = Duration::from_millis(200);
/// Poll for the answer this long after a send.
pub const REQUEST_POLL: Duration = Duration::from_millis(20);
/// Give up after this many sends of one step.
pub const REQUEST_MAX_ATTEMPTS: u32 = 15;

/// Where a procedure stands.
#[derive(Debug, Clone, PartialEq)]
pub enum ProcedureStatus {
    /// Send this now (a request or a poll).
    Send(Intent),
    /// Waiting.
    Wait,
    /// A step was answered (its answer, if any, for the caller to check).
    Answered(Option<Answer>),
    /// Every step is done.
    Done,
    /// A step got no answer after [`REQUEST_MAX_ATTEMPTS`] sends.
    GaveUp(UplinkKind),
}

/// A sequence of request steps to one drone, each retried until answered.
#[derive(Debug, Clone, PartialEq)]
pub struct Procedure {
    steps: Vec<Step>,
    index: usize,
    last_send: Option<Duration>,
    last_poll: Option<Duration>,
    attempts: u32,
    answered: Option<Option<Answer>>,
}

impl Procedure {
    pub fn new(steps: Vec<Step>) -> Self {
        Self {
            steps,
            index: 0,
            last_send: None,
            last_poll: None,
            attempts: 0,
            answered: None,
        }
    }

    pub fn is_done(&self) -> bool {
        self.index >= self.steps.len()
    }

    /// Index of the current step.
    pub fn step_index(&self) -> usize {
        self.index
    }

    pub fn current(&self) -> Option<&Step> {
        self.steps.get(self.index)
    }

    /// What to do at `now`.
    pub fn poll(&mut self, now: Duration) -> ProcedureStatus {
        if let Some(answer) = self.answered.take() {
            self.advance();
            return ProcedureStatus::Answered(answer);
        }
        let Some(step) = self.steps.get(self.index) else {
            return ProcedureStatus::Done;
        };
        match self.last_send {
            Some(t) if now < t + REQUEST_RETRY => {
                let needs_answer = step.expect != Expect::LinkAck;
                let last = self.last_poll.unwrap_or(t);
                if needs_answer && now >= last + REQUEST_POLL {
                    self.last_poll = Some(now);
                    ProcedureStatus::Send(Intent::Poll)
                } else {
                    ProcedureStatus::Wait
                }
            }
            _ => {
                if self.attempts >= REQUEST_MAX_ATTEMPTS {
                    return ProcedureStatus::GaveUp(step.intent.kind());
                }
                self.attempts += 1;
                self.last_send = Some(now);
                self.last_poll = None;
                ProcedureStatus::Send(step.intent.clone())
            }
        }
    }

    /// Insert `step` as the next one to run: how a step whose answer decides what to ask
    /// next (the memory list) extends its procedure. Called once [`Procedure::poll`]
    /// returned that answer ([`ProcedureStatus::Answered`]), so the procedure has moved past
    /// the answered step and `step` runs before the rest.
    pub fn insert_next(&mut self, step: Step) {
        let at = if self.answered.is_some() {
            self.index + 1
        } else {
            self.index
        };
        self.steps.insert(at.min(self.steps.len()), step);
    }

    fn advance(&mut self) {
        self.index += 1;
        self.last_send = None;
        self.last_poll = None;
        self.attempts = 0;
    }

    /// The link acked a packet of kind `kind` to this drone.
    pub fn on_link_ack(&mut self, kind: UplinkKind) {
        if let Some(step) = self.steps.get(self.index) {
            if step.expect == Expect::LinkAck
                && step.intent.kind() == kind
                && self.answered.is_none()
            {
                self.answered = Some(None);
            }
        }
    }

    /// The drone sent `answer`; true when it completed the current step.
    pub fn on_answer(&mut self, answer: &Answer) -> bool {
        if let Some(step) = self.steps.get(self.index) {
            if self.answered.is_none() && step.expect.matches(answer) {
                self.answered = Some(Some(answer.clone()));
                return true;
            }
        }
        false
    }
}

/// Setup steps before the pose wait (version, estimator, controller, and with
/// `find_trajectory_memory` the memory count that starts the trajectory memory's
/// discovery: see [`memory_info_step`]).
pub fn setup_before_pose(controller: u8, find_trajectory_memory: bool) -> Vec<Step> {
    let mut steps = vec![
        Step::new(Intent::VersionQuery, Expect::ProtocolVersion),
        param_step("stabilizer", "estimator", 2),
        param_step("stabilizer", "controller", controller),
    ];
    if find_trajectory_memory {
        steps.push(Step::new(Intent::MemoryCount, Expect::MemoryCount));
    }
    steps
}

/// Asking for the details of memory `id`: after the count, the station asks ids 0, 1, …
/// in turn (as cflib does), each step inserted once the previous answer was not the
/// trajectory memory, until it is found or the count is exhausted.
pub fn memory_info_step(id: u8) -> Step {
    Step::new(Intent::MemoryInfo { id }, Expect::MemoryInfo { id })
}

/// Setup steps once the drone is tracked (estimator reset, arm).
pub fn setup_after_pose() -> Vec<Step> {
    vec![
        param_step("kalman", "resetEstimation", 1),
        param_step("kalman", "resetEstimation", 0),
        Step::new(Intent::Arm(true), Expect::ArmAnswer),
    ]
}

fn param_step(group: &'static str, name: &'static str, value: u8) -> Step {
    Step::new(
        Intent::ParamSetU8 { group, name, value },
        Expect::ParamSet { group, name },
    )
}

/// Landing hand-off: land, notify-stop, land again (see the module docs).
pub fn landing(height: f32, yaw: f32, duration_s: f32) -> Vec<Step> {
    let land = Intent::Land {
        height,
        yaw,
        duration_s,
    };
    vec![
        Step::new(land.clone(), Expect::LinkAck),
        Step::new(Intent::NotifySetpointStop, Expect::LinkAck),
        Step::new(land, Expect::LinkAck),
    ]
}

/// Stopping the motors of a drone that may still be in the air (see the module docs): the
/// stop setpoint (motors off at streaming priority, so HL commands that reach it later
/// cannot spin it up), its own emergency stop (latching until reboot), then the
/// supervisor state as confirmation.
pub fn stopping() -> Vec<Step> {
    vec![
        Step::new(Intent::StopSetpoint, Expect::LinkAck),
        Step::new(Intent::EmergencyStop, Expect::LinkAck),
        Step::new(Intent::SupervisorQuery, Expect::SupervisorState),
    ]
}

/// Disarming after landing: HL stop, then supervisor disarm.
pub fn disarming() -> Vec<Step> {
    vec![
        Step::new(Intent::HlStop, Expect::LinkAck),
        Step::new(Intent::Arm(false), Expect::ArmAnswer),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(v: u64) -> Duration {
        Duration::from_millis(v)
    }

    #[test]
    fn drone_phase_names_are_their_serialized_form() {
        use DronePhase::*;
        for phase in [
            Connecting,
            Configuring,
            Arming,
            Armed,
            TakingOff,
            Flocking,
            Holding,
            Landing,
            Landed,
            Disarmed,
            Stopping,
            Stopped,
            Lost,
            Failed,
            EmergencyStopped,
        ] {
            let json = serde_json::to_string(&phase).unwrap();
            assert_eq!(json, format!("\"{}\"", phase.name()));
        }
    }

    #[test]
    fn takeoff_is_refused_once_the_swarm_has_left_the_ground() {
        for phase in SwarmPhase::ALL {
            let before_takeoff = phase < SwarmPhase::TakeOff;
            assert_eq!(takeoff_answer(phase).is_ok(), before_takeoff, "{phase:?}");
        }
        let landing = takeoff_answer(SwarmPhase::Land).unwrap_err();
        assert!(landing.contains("refused") && landing.contains("landing"));
    }

    #[test]
    fn swarm_phase_names_are_their_serialized_form() {
        for phase in SwarmPhase::ALL {
            let json = serde_json::to_string(&phase).unwrap();
            assert_eq!(json, format!("\"{}\"", phase.name()));
        }
    }

    #[test]
    fn request_is_polled_retried_and_answered() {
        let mut p = Procedure::new(setup_before_pose(5, false));
        assert_eq!(p.poll(ms(0)), ProcedureStatus::Send(Intent::VersionQuery));
        assert_eq!(p.poll(ms(10)), ProcedureStatus::Wait);
        assert_eq!(p.poll(ms(20)), ProcedureStatus::Send(Intent::Poll));
        assert_eq!(p.poll(ms(30)), ProcedureStatus::Wait);
        assert_eq!(p.poll(ms(200)), ProcedureStatus::Send(Intent::VersionQuery));
        // An unrelated answer does not complete the step.
        assert!(!p.on_answer(&Answer::Arm {
            success: true,
            armed: true
        }));
        assert!(p.on_answer(&Answer::ProtocolVersion { version: 12 }));
        assert_eq!(
            p.poll(ms(201)),
            ProcedureStatus::Answered(Some(Answer::ProtocolVersion { version: 12 }))
        );
        assert_eq!(p.step_index(), 1);
        match p.poll(ms(202)) {
            ProcedureStatus::Send(Intent::ParamSetU8 { name, value, .. }) => {
                assert_eq!((name, value), ("estimator", 2));
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn an_answer_can_insert_the_next_request() {
        let mut p = Procedure::new(vec![
            Step::new(Intent::MemoryCount, Expect::MemoryCount),
            Step::new(Intent::Arm(true), Expect::ArmAnswer),
        ]);
        assert_eq!(p.poll(ms(0)), ProcedureStatus::Send(Intent::MemoryCount));
        assert!(p.on_answer(&Answer::MemoryCount { count: 2 }));
        assert!(matches!(p.poll(ms(1)), ProcedureStatus::Answered(Some(_))));
        p.insert_next(memory_info_step(0));
        assert_eq!(
            p.poll(ms(2)),
            ProcedureStatus::Send(Intent::MemoryInfo { id: 0 })
        );
        // Another id's details do not answer it.
        let info = |id| Answer::MemoryInfo {
            id,
            memory_type: 0x12,
            size: 4096,
        };
        assert!(!p.on_answer(&info(1)));
        assert!(p.on_answer(&info(0)));
        assert!(matches!(p.poll(ms(3)), ProcedureStatus::Answered(Some(_))));
        assert_eq!(p.poll(ms(4)), ProcedureStatus::Send(Intent::Arm(true)));
    }

    #[test]
    fn link_ack_steps_advance_on_ack_of_the_same_kind() {
        let mut p = Procedure::new(landing(0.0, 0.0, 3.0));
        assert!(matches!(
            p.poll(ms(0)),
            ProcedureStatus::Send(Intent::Land { .. })
        ));
        p.on_link_ack(UplinkKind::FullState);
        assert_eq!(p.poll(ms(1)), ProcedureStatus::Wait);
        p.on_link_ack(UplinkKind::Land);
        assert_eq!(p.poll(ms(2)), ProcedureStatus::Answered(None));
        assert_eq!(
            p.poll(ms(2)),
            ProcedureStatus::Send(Intent::NotifySetpointStop)
        );
        p.on_link_ack(UplinkKind::NotifySetpointStop);
        p.poll(ms(3));
        assert!(matches!(
            p.poll(ms(3)),
            ProcedureStatus::Send(Intent::Land { .. })
        ));
        p.on_link_ack(UplinkKind::Land);
        p.poll(ms(4));
        assert_eq!(p.poll(ms(5)), ProcedureStatus::Done);
        assert!(p.is_done());
    }

    #[test]
    fn gives_up_after_max_attempts() {
        let mut p = Procedure::new(disarming());
        let mut sends = 0;
        let mut t = 0;
        loop {
            match p.poll(ms(t)) {
                ProcedureStatus::Send(_) => sends += 1,
                ProcedureStatus::GaveUp(kind) => {
                    assert_eq!(kind, UplinkKind::HlStop);
                    break;
                }
                _ => {}
            }
            t += 10;
            assert!(t < 100_000);
        }
        assert_eq!(sends, REQUEST_MAX_ATTEMPTS);
    }
}
