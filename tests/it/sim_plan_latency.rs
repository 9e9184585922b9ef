//! Plans answered late, or never (virtual time): the core asks for each plan ahead of its
//! due time and keeps streaming meanwhile; a plan back before its due time takes effect at
//! it, a later one from its due time (counted late), and one not back by the next planning
//! tick is dropped (counted) while the drones keep their current plan. Every case flies the
//! whole mission and lands every drone.
//!
//! This file plays the driver (the same lock-step loop as `flockd sim`) so the planner's
//! answers can be held back by a chosen virtual delay.

use std::collections::VecDeque;
use std::time::Duration;

use flockd::config::FlockdConfig;
use flockd::mocap::MocapSource;
use flockd::station::core::PlanningCounters;
use flockd::station::evidence::FlightOutcome;
use flockd::station::io::StationEvent;
use flockd::station::{PlanAnswer, Station, StationInputs, StationOptions};

const STEP: Duration = Duration::from_millis(1);

struct Flight {
    planning: PlanningCounters,
    /// (step time, due time) of every applied plan.
    applied: Vec<(f64, f64)>,
    outcomes: Vec<FlightOutcome>,
    min_separation: f64,
}

/// Fly four drones through a 4 s mission, each plan answered `delay` after its request.
fn fly(delay: Duration) -> Flight {
    let mut config = FlockdConfig::default_config().unwrap();
    config.drones.truncate(4);
    config.flocking.k = 3;
    config.flight.mission_duration_s = 4.0;
    let (swarm, mut radios, mut mocap) = crate::common::lockstep::sim_edges(&config);
    let mut station = Station::new(&config.station_config().unwrap(), StationOptions::default())
        .expect("station");
    let mut planner = station.planner().expect("planner");
    let mut answers: VecDeque<(Duration, PlanAnswer)> = VecDeque::new();
    let mut outcomes = Vec::new();
    let mut applied = Vec::new();
    let mut min_separation = f64::INFINITY;
    let mut now = Duration::ZERO;
    loop {
        let mut plans = Vec::new();
        while answers.front().is_some_and(|(at, _)| *at <= now) {
            plans.extend(answers.pop_front().map(|(_, a)| a));
        }
        let inputs = StationInputs {
            mocap: mocap.poll(now).expect("mocap frames"),
            outcomes: std::mem::take(&mut outcomes),
            commands: Vec::new(),
            swarm: Vec::new(),
            plans,
        };
        let out = station.step(now, inputs);
        if let Some(request) = &out.plan_request {
            answers.push_back((now + delay, planner.answer(request)));
        }
        for e in &out.events {
            if let StationEvent::Plan { t, due, .. } = e {
                applied.push((*t, due.expect("a requested plan has a due time")));
            }
        }
        outcomes = crate::common::lockstep::send_packets(&mut radios, now, &out.packets);
        if out.finished || now >= Duration::from_secs(40) {
            break;
        }
        let mut w = swarm.world.lock().expect("world lock");
        let states = w.true_states();
        for i in 0..states.len() {
            for j in (i + 1)..states.len() {
                min_separation =
                    min_separation.min((states[i].position - states[j].position).norm());
            }
        }
        w.step(STEP.as_secs_f64());
        now += STEP;
    }
    Flight {
        planning: station.planning_counters(),
        applied,
        outcomes: (0..config.drones.len())
            .map(|i| {
                station
                    .drone_outcome(flockd::model::DroneIndex(i))
                    .expect("drone")
            })
            .collect(),
        min_separation,
    }
}

fn lands_everyone(f: &Flight) {
    assert!(
        f.outcomes.iter().all(|o| *o == FlightOutcome::Landed),
        "{:?}",
        f.outcomes
    );
    assert!(
        f.min_separation > 0.2,
        "min separation {}",
        f.min_separation
    );
}

#[test]
fn plans_back_before_their_due_time_take_effect_at_it() {
    let f = fly(Duration::from_millis(10));
    lands_everyone(&f);
    assert!(f.planning.requested >= 15, "{:?}", f.planning);
    assert_eq!(f.planning.late, 0, "{:?}", f.planning);
    assert!(f.planning.dropped <= 1, "{:?}", f.planning);
    assert!(f.applied.len() as u64 == f.planning.applied);
    // Each took effect exactly at its due time (50 ms after its tick).
    for (t, due) in &f.applied {
        assert!((t - due).abs() < 1e-9, "applied at {t}, due {due}");
    }
}

#[test]
fn late_plans_are_used_from_their_due_time_and_counted() {
    let f = fly(Duration::from_millis(120));
    lands_everyone(&f);
    assert!(f.planning.applied >= 15, "{:?}", f.planning);
    assert_eq!(f.planning.late, f.planning.applied, "{:?}", f.planning);
    for (t, due) in &f.applied {
        let late = t - due;
        assert!(
            (0.069..0.071).contains(&late),
            "applied {late} s after its due time"
        );
    }
}

#[test]
fn plans_that_never_come_back_in_time_are_dropped_and_the_flight_still_lands() {
    let f = fly(Duration::from_millis(450));
    lands_everyone(&f);
    assert_eq!(f.planning.applied, 0, "{:?}", f.planning);
    assert!(f.planning.dropped >= 15, "{:?}", f.planning);
    assert_eq!(f.planning.dropped, f.planning.requested, "{:?}", f.planning);
}
