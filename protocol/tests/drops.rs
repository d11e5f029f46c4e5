//! Drop accounting: counts per reason, one warning per sender and reason, bounded memory.

mod common;

use common::*;
use garla_protocol::{DropCounter, DropReason, SCHEMA_VERSION, decode};
use std::io::Write;
use std::sync::{Arc, Mutex};

fn schema() -> DropReason {
    DropReason::Schema {
        found: SCHEMA_VERSION + 1,
        expected: SCHEMA_VERSION,
    }
}

fn decode_error() -> DropReason {
    DropReason::Decode {
        detail: "test".into(),
    }
}

#[test]
fn labels_are_stable() {
    assert_eq!(
        DropReason::LABELS,
        [
            "decode",
            "too_large",
            "magic",
            "schema",
            "run_id",
            "kind",
            "dimension",
            "non_finite",
            "empty",
            "episode_shape",
            "sender",
            "fingerprint",
            "out_of_range",
            "acks"
        ]
    );
}

#[test]
fn counts_start_at_zero_for_every_label() {
    let counter = DropCounter::new();
    let counts = counter.counts();
    assert_eq!(counts.len(), DropReason::LABELS.len());
    assert!(counts.values().all(|&c| c == 0));
    assert_eq!(counter.total(), 0);
}

#[test]
fn each_decoded_drop_is_counted_under_its_reason() {
    let counter = DropCounter::new();
    let mut wrong_schema = encode_report(report(2));
    wrong_schema[4..6].copy_from_slice(&(SCHEMA_VERSION + 1).to_le_bytes());
    let mut nan = report(2);
    nan.episode.transitions[0].action[0] = f32::NAN;
    let mut short = report(2);
    short.episode.transitions[1].observation.pop();
    let payloads = [
        b"not garla at all".to_vec(),
        wrong_schema,
        encode_report(nan),
        encode_report(short),
    ];
    for bytes in &payloads {
        counter.record_dropped(&decode(bytes, &expectation()).unwrap_err());
    }
    let counts = counter.counts();
    assert_eq!(counts["magic"], 1);
    assert_eq!(counts["schema"], 1);
    assert_eq!(counts["non_finite"], 1);
    assert_eq!(counts["dimension"], 1);
    assert_eq!(counter.total(), 4);
}

#[test]
fn only_the_first_drop_per_sender_and_reason_is_new() {
    let counter = DropCounter::new();
    assert!(counter.record(Some("actor-1"), &schema()));
    assert!(!counter.record(Some("actor-1"), &schema()));
    assert!(
        counter.record(Some("actor-1"), &decode_error()),
        "another reason is new"
    );
    assert!(
        counter.record(Some("actor-2"), &schema()),
        "another sender is new"
    );
    assert!(
        counter.record(None, &schema()),
        "an unknown sender is its own sender"
    );
    assert!(!counter.record(None, &schema()));
    assert_eq!(counter.counts()["schema"], 5);
    assert_eq!(counter.counts()["decode"], 1);
}

#[test]
fn the_sender_map_is_bounded() {
    let counter = DropCounter::with_max_senders(3);
    for i in 0..3 {
        assert!(counter.record(Some(&format!("actor-{i}")), &schema()));
    }
    // Full: new senders share one overflow slot, warned once per reason.
    assert!(counter.record(Some("garbage-1"), &schema()));
    assert!(!counter.record(Some("garbage-2"), &schema()));
    assert!(counter.record(Some("garbage-3"), &decode_error()));
    // Known senders keep their own slots.
    assert!(!counter.record(Some("actor-0"), &schema()));
    assert!(counter.record(Some("actor-0"), &decode_error()));
    assert_eq!(counter.senders(), 3);
    assert_eq!(counter.total(), 8);
}

#[test]
fn long_sender_ids_are_clipped_before_they_are_stored() {
    let counter = DropCounter::new();
    let long = "x".repeat(10_000);
    assert!(counter.record(Some(&long), &schema()));
    // Another id with the same 64-character prefix is the same (clipped) sender.
    assert!(!counter.record(Some(&"x".repeat(5_000)), &schema()));
}

#[derive(Clone, Default)]
struct Captured(Arc<Mutex<Vec<u8>>>);

impl Write for Captured {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn a_warning_is_logged_once_per_sender_and_reason() {
    let captured = Captured::default();
    let writer = captured.clone();
    let subscriber = tracing_subscriber::fmt()
        .with_writer(move || writer.clone())
        .with_ansi(false)
        .finish();
    tracing::subscriber::with_default(subscriber, || {
        let counter = DropCounter::new();
        for _ in 0..5 {
            counter.record(Some("actor-7"), &schema());
        }
        counter.record(Some("actor-8"), &schema());
    });
    let log = String::from_utf8(captured.0.lock().unwrap().clone()).unwrap();
    let warnings: Vec<&str> = log.lines().filter(|l| l.contains("WARN")).collect();
    assert_eq!(warnings.len(), 2, "{log}");
    assert!(
        warnings[0].contains("actor-7") && warnings[0].contains("reason=\"schema\""),
        "{log}"
    );
    assert!(
        warnings[0].contains("run the same garla version on every machine"),
        "{log}"
    );
    assert!(warnings[1].contains("actor-8"), "{log}");
}
