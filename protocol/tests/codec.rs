//! Round trips and every drop reason of `decode`.

mod common;

use common::*;
use garla_protocol::{
    DropReason, EncodeError, Header, Hello, MAGIC, MAX_MESSAGE_BYTES, Message, MessageKind,
    PREFIX_LEN, PolicyWeights, Role, RunFingerprint, SCHEMA_VERSION, SMALL_MESSAGE_BYTES, decode,
    decode_kind, encode,
};

fn reason(bytes: &[u8]) -> DropReason {
    decode(bytes, &expectation())
        .expect_err("message must be dropped")
        .reason
}

#[test]
fn every_message_kind_round_trips() {
    for (i, message) in every_message().into_iter().enumerate() {
        let header = header(i as u64);
        let bytes = encode(&header, &message).unwrap();
        assert_eq!(&bytes[..4], &MAGIC);
        assert_eq!(bytes[6], message.kind().tag());
        let decoded = decode(&bytes, &expectation()).unwrap();
        assert_eq!(decoded.header, header);
        assert_eq!(decoded.kind(), message.kind());
        assert_eq!(decoded.message, message);
    }
}

#[test]
fn door_episode_of_200_steps_encodes_to_about_66_kb() {
    // Measured: 66,792 bytes for 200 steps (observation 34, goal 2, action 6), i.e. 333
    // bytes per transition (each f32 is 4 raw bytes and each vector has a 1-byte length:
    // 2×137 + 3×9 + 25 for the vectors, 4 for the reward, 2 for the flags, 1 for the
    // varint policy version) plus 145 for the grasp's 36-value s_g and 37 for the envelope
    // (7-byte prefix, 21-byte header here) and the report's scalars, 9 for the run digest
    // (a varint of a full 64-bit value) and 1 for the absent schedule slot. A 1 Gbit/s
    // link carries ~1,900 such episodes per second.
    let bytes = encode_report(report(200));
    println!("200-step door episode report: {} bytes", bytes.len());
    assert_eq!(bytes.len(), 66_792);
    assert!(decode(&bytes, &expectation()).is_ok());
}

#[test]
fn garbage_bytes_are_dropped_for_their_magic() {
    let garbage: Vec<u8> = (0..300u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
        .collect();
    assert!(matches!(reason(&garbage), DropReason::Magic { .. }));
    assert_eq!(reason(&garbage).as_str(), "magic");
    assert!(matches!(
        reason(b"GRLB\x01\x00\x01"),
        DropReason::Magic { .. }
    ));
}

#[test]
fn garbage_after_a_valid_prefix_is_a_decode_drop() {
    let mut bytes = encode(&header(1), &every_message()[4]).unwrap();
    bytes.truncate(PREFIX_LEN);
    bytes.extend_from_slice(&[0xff; 40]);
    let dropped = decode(&bytes, &expectation()).unwrap_err();
    assert_eq!(dropped.reason.as_str(), "decode");
    assert_eq!(dropped.sender, None);
}

#[test]
fn every_truncation_is_a_decode_drop() {
    for message in every_message() {
        let bytes = encode(&header(1), &message).unwrap();
        for len in 0..bytes.len() {
            let r = reason(&bytes[..len]);
            assert!(
                matches!(r, DropReason::Decode { .. }),
                "cut at {len} of {}: {r}",
                message.kind()
            );
        }
    }
    let bytes = encode_report(report(200));
    for len in [0, 3, PREFIX_LEN, 40, bytes.len() / 2, bytes.len() - 1] {
        assert_eq!(reason(&bytes[..len]).as_str(), "decode", "cut at {len}");
    }
}

#[test]
fn trailing_bytes_are_a_decode_drop() {
    let mut bytes = encode_report(report(2));
    bytes.push(0);
    let r = reason(&bytes);
    assert_eq!(r.as_str(), "decode");
    assert!(r.to_string().contains("1 trailing bytes"), "{r}");
}

#[test]
fn unknown_kind_tag_is_a_decode_drop() {
    let mut bytes = encode_report(report(2));
    bytes[6] = 200;
    assert!(
        reason(&bytes)
            .to_string()
            .contains("unknown message kind tag 200")
    );
}

#[test]
fn another_schema_version_is_dropped() {
    let mut bytes = encode_report(report(2));
    bytes[4..6].copy_from_slice(&(SCHEMA_VERSION + 1).to_le_bytes());
    let r = reason(&bytes);
    assert_eq!(
        r,
        DropReason::Schema {
            found: SCHEMA_VERSION + 1,
            expected: SCHEMA_VERSION
        }
    );
    assert_eq!(r.as_str(), "schema");
}

#[test]
fn another_run_id_is_dropped_and_names_the_sender() {
    let bytes = encode(&Header::new("other-run", "actor-9", 3), &every_message()[4]).unwrap();
    let dropped = decode(&bytes, &expectation()).unwrap_err();
    assert_eq!(dropped.sender.as_deref(), Some("actor-9"));
    assert_eq!(dropped.reason.as_str(), "run_id");
    assert!(dropped.to_string().contains("`other-run`"), "{dropped}");
}

#[test]
fn a_wrong_size_observation_is_a_dimension_drop_naming_the_transition() {
    let mut report = report(5);
    report.episode.transitions[3].observation.pop();
    let r = reason(&encode_report(report));
    assert_eq!(r.as_str(), "dimension");
    assert!(
        r.to_string()
            .starts_with("transition 3: observation has 33 values, expected 34"),
        "{r}"
    );
}

#[test]
fn every_transition_vector_is_dimension_checked() {
    let fields = [
        "achieved_goal",
        "desired_goal",
        "action",
        "next_observation",
        "next_achieved_goal",
    ];
    for field in fields {
        let mut report = report(3);
        let t = &mut report.episode.transitions[1];
        let v = match field {
            "achieved_goal" => &mut t.achieved_goal,
            "desired_goal" => &mut t.desired_goal,
            "action" => &mut t.action,
            "next_observation" => &mut t.next_observation,
            _ => &mut t.next_achieved_goal,
        };
        v.push(0.0);
        let r = reason(&encode_report(report));
        assert!(
            r.to_string()
                .starts_with(&format!("transition 1: {field} has")),
            "{r}"
        );
    }
}

#[test]
fn a_wrong_size_s_g_is_a_dimension_drop() {
    let mut report = report(5);
    report.grasp.s_g.truncate(OBS);
    let r = reason(&encode_report(report));
    assert_eq!(
        r,
        DropReason::Dimension {
            field: "grasp s_g".into(),
            found: OBS,
            expected: OBS + GOAL
        }
    );
}

#[test]
fn a_nan_in_an_action_is_a_non_finite_drop() {
    let mut report = report(5);
    report.episode.transitions[4].action[2] = f32::NAN;
    let r = reason(&encode_report(report));
    assert_eq!(r.as_str(), "non_finite");
    assert!(
        r.to_string().starts_with("transition 4: action[2] is NaN"),
        "{r}"
    );
}

#[test]
fn an_infinite_reward_or_s_g_is_a_non_finite_drop() {
    let mut with_reward = report(5);
    with_reward.episode.transitions[0].reward = f32::INFINITY;
    let r = reason(&encode_report(with_reward));
    assert!(
        r.to_string().starts_with("transition 0: reward is inf"),
        "{r}"
    );
    let mut with_s_g = report(5);
    with_s_g.grasp.s_g[35] = f32::NEG_INFINITY;
    assert_eq!(reason(&encode_report(with_s_g)).as_str(), "non_finite");
}

#[test]
fn empty_episodes_and_empty_weights_are_dropped() {
    let r = reason(&encode_report(report(0)));
    assert_eq!(r.as_str(), "empty");
    let weights = Message::PolicyWeights(PolicyWeights {
        incarnation: 0,
        version: 1,
        bytes: vec![],
    });
    assert_eq!(
        reason(&encode(&header(1), &weights).unwrap()).as_str(),
        "empty"
    );
}

#[test]
fn receipts_that_no_replay_sends_are_dropped() {
    use garla_protocol::{AckOutcome, EpisodeAck, EpisodeAcks, MAX_ACKS_PER_MESSAGE};
    let ack = |sender: &str| EpisodeAck {
        sender: sender.into(),
        sequence: 3,
        outcome: AckOutcome::Stored,
    };
    let batch = |acks: Vec<EpisodeAck>| {
        encode(&header(1), &Message::EpisodeAcks(EpisodeAcks { acks })).unwrap()
    };
    assert_eq!(reason(&batch(vec![])).as_str(), "empty");
    assert_eq!(
        reason(&batch(vec![ack("ok"), ack("a\nb")])).as_str(),
        "sender"
    );
    let flood = batch(vec![ack("a"); MAX_ACKS_PER_MESSAGE + 1]);
    let r = reason(&flood);
    assert_eq!(r.as_str(), "acks");
    assert!(r.to_string().contains("4097 receipts"), "{r}");
    assert!(decode(&batch(vec![ack("a"); MAX_ACKS_PER_MESSAGE]), &expectation()).is_ok());
}

#[test]
fn a_kind_tag_disagreeing_with_the_body_is_a_kind_drop() {
    let mut bytes = encode_report(report(2));
    bytes[6] = MessageKind::Hello.tag();
    let r = reason(&bytes);
    assert_eq!(
        r,
        DropReason::Kind {
            expected: MessageKind::Hello,
            found: MessageKind::EpisodeReport
        }
    );
}

#[test]
fn decode_kind_drops_a_message_on_the_wrong_key() {
    let bytes = encode(&header(1), &every_message()[4]).unwrap();
    let dropped = decode_kind(&bytes, &expectation(), MessageKind::EpisodeReport).unwrap_err();
    assert_eq!(dropped.reason.as_str(), "kind");
    assert!(decode_kind(&bytes, &expectation(), MessageKind::Control).is_ok());
}

#[test]
fn oversized_messages_are_refused_on_both_sides() {
    let huge = Message::PolicyWeights(PolicyWeights {
        incarnation: 0,
        version: 1,
        bytes: vec![7; MAX_MESSAGE_BYTES],
    });
    let err = encode(&header(1), &huge).unwrap_err();
    assert!(matches!(
        err,
        EncodeError::TooLarge {
            kind: MessageKind::PolicyWeights,
            ..
        }
    ));
    let too_long = vec![0u8; MAX_MESSAGE_BYTES + 1];
    assert_eq!(reason(&too_long).as_str(), "too_large");
}

#[test]
fn each_kind_has_its_own_size_limit() {
    let expect = expectation();
    // An episode at the step limit fits an episode's limit with room to spare (the bound
    // counts every varint at its widest); one ten times as long is dropped for its size.
    let at_limit = encode_report(report(STEP_LIMIT));
    let episode_limit = expect.max_bytes(MessageKind::EpisodeReport);
    println!(
        "door episode of {STEP_LIMIT} steps: {} bytes; an episode's limit: {episode_limit}",
        at_limit.len()
    );
    assert!(at_limit.len() < episode_limit, "{} bytes", at_limit.len());
    assert!(episode_limit < 2 * at_limit.len(), "{episode_limit} bytes");
    assert!(decode(&at_limit, &expect).is_ok());
    let r = reason(&encode_report(report(10 * STEP_LIMIT)));
    assert_eq!(r.as_str(), "too_large", "{r}");
    assert!(r.to_string().contains(&episode_limit.to_string()), "{r}");
    // A hello made 8 KiB by a task name is too large for a hello, and a Control cannot be
    // padded past a few KiB either; weights keep the one limit of every message.
    let hello = Message::Hello(Hello {
        role: Role::Rollout,
        actors: 1,
        fingerprint: RunFingerprint {
            task: "x".repeat(8 << 10),
            ..fingerprint()
        },
        incarnation: 0,
    });
    let bytes = encode(&header(1), &hello).unwrap();
    assert_eq!(reason(&bytes).as_str(), "too_large");
    assert_eq!(expect.max_bytes(MessageKind::Hello), SMALL_MESSAGE_BYTES);
    assert_eq!(expect.max_bytes(MessageKind::Control), SMALL_MESSAGE_BYTES);
    assert_eq!(
        expect.max_bytes(MessageKind::PolicyWeights),
        MAX_MESSAGE_BYTES
    );
}

#[test]
fn a_forged_length_prefix_does_not_allocate_it() {
    // A policy-weights body claiming u64::MAX bytes: bincode's limit refuses it up front.
    let mut bytes = encode(&header(1), &every_message()[1]).unwrap();
    let body_start = bytes.len() - (1 + 1 + 3 + 256); // variant, version, len 256 (varint 3 bytes), bytes
    bytes.truncate(body_start);
    bytes.extend_from_slice(&[1, 9, 0xfd]);
    bytes.extend_from_slice(&u64::MAX.to_le_bytes());
    let r = reason(&bytes);
    assert_eq!(r.as_str(), "decode");
    assert!(r.to_string().contains("LimitExceeded"), "{r}");
}

#[test]
fn mutated_messages_of_every_kind_decode_or_drop_by_a_known_reason_never_panic() {
    // 20,000 mutations of a valid message of each kind (and of pure noise), seeded: each is
    // a message or a counted drop, never a panic or an allocation of what a length claims.
    let drops = garla_protocol::DropCounter::default();
    let mut mutator = garla_protocol::fuzz::Mutator::new(13);
    let mut originals: Vec<Vec<u8>> = every_message()
        .iter()
        .map(|m| encode(&header(1), m).unwrap())
        .collect();
    originals.push(encode_report(report(20)));
    originals.push(Vec::new());
    let (mut accepted, mut dropped) = (0u64, 0u64);
    for original in &originals {
        for _ in 0..20_000 {
            let bytes = mutator.mutate(original);
            match decode(&bytes, &expectation()) {
                Ok(_) => accepted += 1,
                Err(d) => {
                    drops.record_dropped(&d);
                    dropped += 1;
                }
            }
        }
    }
    assert_eq!(drops.total(), dropped, "every drop is counted");
    assert!(
        dropped > accepted,
        "mutations mostly break a message: {accepted} accepted"
    );
    // The mutations reach past the prefix checks into the body's.
    let reasons = drops.counts();
    let hit: Vec<_> = reasons.iter().filter(|(_, n)| **n > 0).collect();
    assert!(hit.len() >= 6, "reasons reached: {reasons:?}");
}

#[test]
fn a_hello_or_an_episode_of_another_task_or_candidate_set_is_a_fingerprint_drop_naming_it() {
    let ours = common::fingerprint();
    let expect = expectation().with_fingerprint(ours.clone());
    // Ours passes.
    assert!(decode(&encode_report(report(5)), &expect).is_ok());
    // A hello with other candidates: the drop says what differs.
    let theirs = garla_protocol::RunFingerprint {
        candidates: 274,
        ..ours.clone()
    };
    let hello = Message::Hello(garla_protocol::Hello {
        role: garla_protocol::Role::Rollout,
        actors: 1,
        fingerprint: theirs.clone(),
        incarnation: 0,
    });
    let dropped = decode(&encode(&header(1), &hello).unwrap(), &expect).unwrap_err();
    assert_eq!(dropped.reason.as_str(), "fingerprint");
    let text = dropped.reason.to_string();
    assert!(
        text.contains("3 grasp candidates here, 274 there"),
        "{text}"
    );
    // The same count but other candidates, or another task, are named too.
    let other = garla_protocol::RunFingerprint {
        candidates_digest: 1,
        ..ours.clone()
    };
    assert!(ours.difference(&other).unwrap().contains("other ones"));
    let switch = garla_protocol::RunFingerprint {
        task: "switch".into(),
        ..ours.clone()
    };
    assert!(
        ours.difference(&switch)
            .unwrap()
            .contains("task door here, switch there")
    );
    // An episode played with another candidate set.
    let mut foreign = report(5);
    foreign.run_digest = theirs.digest();
    let dropped = decode(&encode_report(foreign), &expect).unwrap_err();
    assert_eq!(dropped.reason.as_str(), "fingerprint");
    // Without a fingerprint in the expectation nothing is checked (tools, benchmarks).
    assert!(decode(&encode(&header(1), &hello).unwrap(), &expectation()).is_ok());
}

#[test]
fn a_finite_value_beyond_the_range_of_any_task_is_an_out_of_range_drop() {
    // 1e30 is finite, but squared in a critic loss it is inf: the learner would stop.
    let mut r = report(5);
    r.episode.transitions[2].next_observation[4] = 1e30;
    let d = decode(&encode_report(r), &expectation()).unwrap_err();
    assert_eq!(d.reason.as_str(), "out_of_range");
    assert!(
        d.reason
            .to_string()
            .contains("transition 2: next_observation[4]"),
        "{}",
        d.reason
    );
    let mut r = report(5);
    r.grasp.s_g[0] = -2e6;
    assert_eq!(reason(&encode_report(r)).as_str(), "out_of_range");
    let mut r = report(5);
    r.episode.transitions[0].observation[0] = garla_protocol::MAX_ABS_VALUE;
    assert!(
        decode(&encode_report(r), &expectation()).is_ok(),
        "the bound itself passes"
    );
}
