//! Fixtures shared by the integration tests: door-task sized messages.
#![allow(dead_code)]

use garla_protocol::{
    AckOutcome, ClassifierWeights, Control, ControlCommand, Episode, EpisodeAck, EpisodeAcks,
    EpisodeReport, Expectation, GraspOutcome, Header, Hello, Message, PolicyWeights, Role,
    Transition, encode,
};

/// The door task's dimensions.
pub const OBS: usize = 34;
/// Goal length of the door task.
pub const GOAL: usize = 2;
/// Action length of the door task.
pub const ACTION: usize = 6;
/// The door task's step limit.
pub const STEP_LIMIT: usize = 200;
/// The run of the fixtures.
pub const RUN: &str = "door-test_1";

/// What a receiver of the door run accepts.
pub fn expectation() -> Expectation {
    Expectation::new(RUN, OBS, GOAL, ACTION, STEP_LIMIT)
}

/// Header of message `sequence` from `actor-0`.
pub fn header(sequence: u64) -> Header {
    Header::new(RUN, "actor-0", sequence)
}

fn ramp(n: usize, offset: f32) -> Vec<f32> {
    (0..n).map(|i| offset + i as f32 * 0.01).collect()
}

/// A door episode of `steps` transitions that succeeds at its last (as a rollout actor's
/// episode ends before the step limit).
pub fn episode(steps: usize) -> Episode {
    let transitions = (0..steps)
        .map(|t| Transition {
            observation: ramp(OBS, t as f32),
            achieved_goal: ramp(GOAL, 0.5),
            desired_goal: ramp(GOAL, 1.0),
            action: ramp(ACTION, -0.5),
            reward: if t + 1 == steps { 1.0 } else { 0.0 },
            next_observation: ramp(OBS, t as f32 + 1.0),
            next_achieved_goal: ramp(GOAL, 0.6),
            terminated: t + 1 == steps,
            truncated: false,
            policy_version: 7,
        })
        .collect();
    Episode { transitions }
}

/// An episode report of a `steps`-step door episode.
pub fn report(steps: usize) -> EpisodeReport {
    EpisodeReport {
        episode: episode(steps),
        grasp: GraspOutcome {
            grasp_id: 12,
            s_g: ramp(OBS + GOAL, 0.25),
            label: true,
        },
        policy_version: 7,
        classifier_version: 3,
        env_steps: 4200,
        run_digest: fingerprint().digest(),
        schedule_slot: None,
    }
}

/// The fingerprint of the tests' run: a door with 3 candidates.
pub fn fingerprint() -> garla_protocol::RunFingerprint {
    garla_protocol::RunFingerprint {
        task: "door".into(),
        candidates: 3,
        candidates_digest: 0xfeed,
    }
}

/// One message of every kind.
pub fn every_message() -> Vec<Message> {
    vec![
        Message::EpisodeReport(report(5)),
        Message::PolicyWeights(PolicyWeights {
            incarnation: 0,
            version: 9,
            bytes: (0..=255).collect(),
        }),
        Message::ClassifierWeights(ClassifierWeights {
            incarnation: 0,
            version: 2,
            bytes: vec![0; 17],
        }),
        Message::Control(Control {
            command: ControlCommand::Stop,
        }),
        Message::Control(Control {
            command: ControlCommand::Checkpoint,
        }),
        Message::Hello(Hello {
            role: Role::Rollout,
            actors: 4,
            fingerprint: fingerprint(),
            incarnation: 2,
        }),
        Message::EpisodeAcks(EpisodeAcks {
            acks: vec![
                EpisodeAck {
                    sender: "actor@lab-3".into(),
                    sequence: 1_766_000_000_000_000,
                    outcome: AckOutcome::Stored,
                },
                EpisodeAck {
                    sender: "actor@lab-4".into(),
                    sequence: 7,
                    outcome: AckOutcome::Closed,
                },
            ],
        }),
    ]
}

/// Encodes a report, panicking (test-only) if it cannot.
pub fn encode_report(report: EpisodeReport) -> Vec<u8> {
    encode(&header(1), &Message::EpisodeReport(report)).expect("fixture encodes")
}
