//! The envelope target's receiver: a small run, so that the fuzzer can reach valid episodes.

use garla_protocol::{
    AckOutcome, ClassifierWeights, Control, ControlCommand, Episode, EpisodeAck, EpisodeAcks,
    EpisodeReport, Expectation, GraspOutcome, Header, Hello, Message, PolicyWeights, Role,
    RunFingerprint, ScheduleTicket, ScheduledWeights, Transition, encode,
};

/// The run every envelope is decoded for.
pub const RUN: &str = "fuzz-run";
/// Observation length of the run.
pub const OBS: usize = 3;
/// Goal length of the run.
pub const GOAL: usize = 2;
/// Action length of the run.
pub const ACTION: usize = 2;
/// The run's step limit.
pub const STEPS: usize = 4;

/// The run's task and candidate set.
pub fn fingerprint() -> RunFingerprint {
    RunFingerprint {
        task: "door".into(),
        candidates: 3,
        candidates_digest: 0xfeed,
    }
}

/// What the receiver accepts.
pub fn expectation() -> Expectation {
    Expectation::new(RUN, OBS, GOAL, ACTION, STEPS).with_fingerprint(fingerprint())
}

fn ramp(n: usize, offset: f32) -> Vec<f32> {
    (0..n).map(|i| offset + i as f32 * 0.25).collect()
}

/// A valid episode of `steps` transitions, successful at its last.
fn episode(steps: usize) -> Episode {
    let transitions = (0..steps)
        .map(|t| Transition {
            observation: ramp(OBS, t as f32),
            achieved_goal: ramp(GOAL, 0.5),
            desired_goal: ramp(GOAL, 1.0),
            action: ramp(ACTION, -0.5),
            reward: if t + 1 == steps { 1.0 } else { 0.0 },
            next_observation: ramp(OBS, t as f32 + 1.0),
            next_achieved_goal: ramp(GOAL, 0.75),
            terminated: t + 1 == steps,
            truncated: false,
            policy_version: 7,
        })
        .collect();
    Episode { transitions }
}

/// One valid message of every kind.
pub fn messages() -> Vec<Message> {
    vec![
        Message::EpisodeReport(EpisodeReport {
            episode: episode(2),
            grasp: GraspOutcome {
                grasp_id: 1,
                s_g: ramp(OBS + GOAL, 0.25),
                label: true,
            },
            policy_version: 7,
            classifier_version: 3,
            env_steps: 40,
            run_digest: fingerprint().digest(),
            schedule_slot: None,
        }),
        Message::PolicyWeights(PolicyWeights {
            incarnation: 0,
            version: 9,
            bytes: (0..=15).collect(),
        }),
        Message::ClassifierWeights(ClassifierWeights {
            incarnation: 1,
            version: 2,
            bytes: vec![7; 9],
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
                    sequence: 1 << 40,
                    outcome: AckOutcome::Stored,
                },
                EpisodeAck {
                    sender: "actor@lab-4".into(),
                    sequence: 7,
                    outcome: AckOutcome::Closed,
                },
            ],
        }),
        Message::ScheduleTicket(ScheduleTicket {
            ticket: Some(12),
            count: 10,
            weights: Some(ScheduledWeights {
                policy: PolicyWeights {
                    incarnation: 0,
                    version: 4,
                    bytes: vec![3; 12],
                },
                classifier: None,
            }),
        }),
    ]
}

/// Every message of [`messages`] encoded, as a sender of the run would.
pub fn seeds() -> Vec<Vec<u8>> {
    messages()
        .iter()
        .enumerate()
        .map(|(i, m)| encode(&Header::new(RUN, "actor-0", i as u64), m).expect("encodes"))
        .collect()
}
