//! Episodes delivered at least once and stored exactly once, across links that drop.
//!
//! The sending end is the [`Outbox`] of an actor process: every episode is kept, under the
//! sequence number of its envelope, until the replay's receipt ([`EpisodeAck`]) for it
//! arrives, and sent again with the same envelope every [`RESEND_AFTER`] until then. The
//! receiving end is the replay's [`StoredEpisodes`]: the (sender, sequence) pairs it stored,
//! so that a resent copy of a stored episode is acknowledged again but not stored twice.
//! The replay batches its receipts ([`RECEIPTS_EVERY`]).

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use garla_protocol::{
    AckOutcome, DropCounter, EpisodeAck, EpisodeReport, Expectation, Message, MessageKind,
};
use tokio::task::JoinHandle;

use crate::{Metrics, RuntimeError, Transport};

/// An episode without a receipt after this long is sent again.
pub const RESEND_AFTER: Duration = Duration::from_secs(3);

/// Most episodes an actor process holds without a receipt: past it, its rollout actors wait
/// (as under a Pause) instead of playing episodes the run may never see.
pub const OUTBOX_CAPACITY: usize = 256;

/// How often the replay publishes the receipts gathered since the last batch.
pub const RECEIPTS_EVERY: Duration = Duration::from_millis(200);

/// Stored sequence numbers the replay remembers per sender: far more than an outbox holds,
/// so that every copy still being resent is recognised.
pub const REMEMBERED_PER_SENDER: usize = 4 * OUTBOX_CAPACITY;

/// Senders the replay remembers; past it the one heard from least recently is forgotten.
pub const REMEMBERED_SENDERS: usize = 1024;

/// What became of the episodes an actor process sent.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DeliveryTally {
    /// Episodes handed to the outbox.
    pub sent: u64,
    /// Copies sent again for want of a receipt.
    pub resent: u64,
    /// Receipts saying stored.
    pub stored: u64,
    /// Receipts saying an earlier copy was stored.
    pub duplicate: u64,
    /// Receipts saying refused.
    pub refused: u64,
    /// Receipts saying the run had closed.
    pub closed: u64,
    /// Episodes still without a receipt.
    pub unacknowledged: u64,
}

impl std::fmt::Display for DeliveryTally {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "sent {}, in the replay {} (stored {}, duplicate {}), refused {}, after the close {}, \
             unacknowledged {}, resent copies {}",
            self.sent,
            self.stored + self.duplicate,
            self.stored,
            self.duplicate,
            self.refused,
            self.closed,
            self.unacknowledged,
            self.resent
        )
    }
}

struct Pending {
    bytes: Vec<u8>,
    last_sent: Instant,
}

#[derive(Default)]
struct OutboxState {
    pending: BTreeMap<u64, Pending>,
    tally: DeliveryTally,
    warned_full: bool,
}

/// An actor process's episodes until the replay acknowledges them (see the module docs).
pub struct Outbox {
    transport: Arc<Transport>,
    metrics: Metrics,
    state: Mutex<OutboxState>,
}

impl std::fmt::Debug for Outbox {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Outbox")
            .field("tally", &self.tally())
            .finish_non_exhaustive()
    }
}

impl Outbox {
    /// An outbox sending on `transport`, and its task: it takes the receipts addressed to this
    /// process and resends what waited [`RESEND_AFTER`] without one.
    pub async fn start(
        transport: Arc<Transport>,
        metrics: Metrics,
        expect: Expectation,
        drops: Arc<DropCounter>,
    ) -> Result<(Arc<Outbox>, JoinHandle<()>), RuntimeError> {
        let receipts = transport
            .subscribe(
                MessageKind::EpisodeAcks,
                expect,
                drops,
                Some(metrics.clone()),
            )
            .await?;
        let outbox = Arc::new(Outbox {
            transport,
            metrics,
            state: Mutex::default(),
        });
        let me = Arc::clone(&outbox);
        let task = tokio::spawn(async move {
            let mut resend = tokio::time::interval(RESEND_AFTER / 3);
            loop {
                tokio::select! {
                    received = receipts.recv() => match received {
                        Ok(decoded) => {
                            if let Message::EpisodeAcks(batch) = decoded.message {
                                for ack in &batch.acks {
                                    me.acknowledge(ack);
                                }
                            }
                        }
                        Err(_) => break,
                    },
                    _ = resend.tick() => me.resend_due().await,
                }
            }
        });
        Ok((outbox, task))
    }

    fn lock(&self) -> MutexGuard<'_, OutboxState> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Whether another episode may be played: fewer than [`OUTBOX_CAPACITY`] wait for a
    /// receipt. Warns once each time the outbox fills.
    pub fn has_room(&self) -> bool {
        let mut state = self.lock();
        let room = state.pending.len() < OUTBOX_CAPACITY;
        if !room && !state.warned_full {
            state.warned_full = true;
            tracing::warn!(
                waiting = state.pending.len(),
                "{OUTBOX_CAPACITY} episodes wait for the replay's receipt: rollout actors \
                 wait too (is the learner process up, and does this process reach it?)"
            );
        }
        state.warned_full &= !room;
        room
    }

    /// Sends `report` and keeps it until its receipt. Returns its sequence number.
    pub async fn send(&self, report: EpisodeReport) -> Result<u64, RuntimeError> {
        let numbered = self
            .transport
            .numbered_envelope(&Message::EpisodeReport(report))?;
        {
            let mut state = self.lock();
            state.pending.insert(
                numbered.sequence,
                Pending {
                    bytes: numbered.bytes.clone(),
                    last_sent: Instant::now(),
                },
            );
            state.tally.sent += 1;
            self.set_gauge(&state);
        }
        if let Err(e) = self
            .transport
            .put_bytes(MessageKind::EpisodeReport, numbered.bytes)
            .await
        {
            tracing::warn!(error = %e, "an episode was not sent; it is resent until acknowledged");
        }
        Ok(numbered.sequence)
    }

    /// Takes a receipt: one addressed to this process ends the resending of its episode.
    pub fn acknowledge(&self, ack: &EpisodeAck) {
        if ack.sender != self.transport.sender() {
            return;
        }
        let mut state = self.lock();
        if state.pending.remove(&ack.sequence).is_none() {
            // A receipt for a second copy, or for no episode of ours.
            return;
        }
        let tally = &mut state.tally;
        match ack.outcome {
            AckOutcome::Stored => tally.stored += 1,
            AckOutcome::Duplicate => tally.duplicate += 1,
            AckOutcome::Refused => tally.refused += 1,
            AckOutcome::Closed => tally.closed += 1,
        }
        self.metrics
            .episode_acks
            .with_label_values(&[ack.outcome.as_str()])
            .inc();
        self.set_gauge(&state);
    }

    /// Sends again every episode whose last copy went out [`RESEND_AFTER`] ago or more.
    pub async fn resend_due(&self) {
        let now = Instant::now();
        let due: Vec<Vec<u8>> = {
            let mut state = self.lock();
            let due: Vec<Vec<u8>> = state
                .pending
                .values_mut()
                .filter(|p| now.duration_since(p.last_sent) >= RESEND_AFTER)
                .map(|p| {
                    p.last_sent = now;
                    p.bytes.clone()
                })
                .collect();
            state.tally.resent += due.len() as u64;
            due
        };
        if !due.is_empty() {
            tracing::debug!(copies = due.len(), "resending unacknowledged episodes");
        }
        for bytes in due {
            self.metrics.episodes_resent.inc();
            if let Err(e) = self
                .transport
                .put_bytes(MessageKind::EpisodeReport, bytes)
                .await
            {
                tracing::debug!(error = %e, "a resend failed; tried again later");
            }
        }
    }

    /// What became of the episodes so far.
    pub fn tally(&self) -> DeliveryTally {
        let state = self.lock();
        DeliveryTally {
            unacknowledged: state.pending.len() as u64,
            ..state.tally
        }
    }

    /// Waits, at most `timeout`, until every episode has its receipt (resending meanwhile);
    /// then what became of them.
    pub async fn drain(&self, timeout: Duration) -> DeliveryTally {
        let deadline = tokio::time::Instant::now() + timeout;
        while self.tally().unacknowledged > 0 && tokio::time::Instant::now() < deadline {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        self.tally()
    }

    fn set_gauge(&self, state: &OutboxState) {
        self.metrics
            .episodes_unacknowledged
            .set(state.pending.len() as i64);
    }
}

/// What the replay has stored, by sender and sequence number (see the module docs).
#[derive(Debug, Default)]
pub struct StoredEpisodes {
    senders: HashMap<String, SenderRecord>,
    clock: u64,
}

#[derive(Debug, Default)]
struct SenderRecord {
    sequences: BTreeSet<u64>,
    heard: u64,
}

/// One sender's remembered sequence numbers, as a checkpoint keeps them
/// ([`StoredEpisodes::remembered`]).
#[derive(Debug, Clone, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct SenderSequences {
    /// The sender id of the envelopes.
    pub sender: String,
    /// The sequence numbers of its episodes the replay handled, ascending.
    pub sequences: Vec<u64>,
}

impl StoredEpisodes {
    /// What the replay remembers, for a checkpoint: each sender's sequence numbers, the
    /// sender heard from least recently first (the order [`StoredEpisodes::restore`] keeps).
    pub fn remembered(&self) -> Vec<SenderSequences> {
        let mut senders: Vec<(&String, &SenderRecord)> = self.senders.iter().collect();
        senders.sort_by_key(|(_, r)| r.heard);
        senders
            .into_iter()
            .map(|(sender, r)| SenderSequences {
                sender: sender.clone(),
                sequences: r.sequences.iter().copied().collect(),
            })
            .collect()
    }

    /// The record a checkpoint kept ([`StoredEpisodes::remembered`]): a resumed replay then
    /// knows what its predecessor stored up to the checkpoint, so a copy resent because its
    /// receipt was lost in the crash is acknowledged as a duplicate, not stored twice. The
    /// bounds hold as if the episodes had been recorded one by one.
    pub fn restore(records: &[SenderSequences]) -> StoredEpisodes {
        let mut stored = StoredEpisodes::default();
        for record in records {
            for &sequence in &record.sequences {
                stored.record(&record.sender, sequence);
            }
        }
        stored
    }

    /// Whether `sender`'s episode `sequence` was stored (or refused) before. A sequence older
    /// than all [`REMEMBERED_PER_SENDER`] remembered ones counts as seen: no outbox holds an
    /// episode that long, so such a copy can only be a stale resend.
    pub fn seen(&self, sender: &str, sequence: u64) -> bool {
        self.senders.get(sender).is_some_and(|r| {
            r.sequences.contains(&sequence)
                || (r.sequences.len() >= REMEMBERED_PER_SENDER
                    && r.sequences.first().is_some_and(|&oldest| sequence < oldest))
        })
    }

    /// Remembers that `sender`'s episode `sequence` was handled.
    pub fn record(&mut self, sender: &str, sequence: u64) {
        self.clock += 1;
        if !self.senders.contains_key(sender) && self.senders.len() >= REMEMBERED_SENDERS {
            let quietest = self
                .senders
                .iter()
                .min_by_key(|(_, r)| r.heard)
                .map(|(s, _)| s.clone());
            if let Some(quietest) = quietest {
                self.senders.remove(&quietest);
            }
        }
        let record = self.senders.entry(sender.to_string()).or_default();
        record.heard = self.clock;
        record.sequences.insert(sequence);
        if record.sequences.len() > REMEMBERED_PER_SENDER {
            record.sequences.pop_first();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stored_episode_is_recognised_and_old_copies_count_as_seen() {
        let mut stored = StoredEpisodes::default();
        assert!(!stored.seen("a", 10));
        stored.record("a", 10);
        assert!(stored.seen("a", 10));
        assert!(!stored.seen("a", 11), "another episode of the sender");
        assert!(!stored.seen("b", 10), "the same number of another sender");
        for s in 0..REMEMBERED_PER_SENDER as u64 {
            stored.record("a", 100 + s);
        }
        assert!(stored.seen("a", 50), "older than anything remembered");
        assert!(stored.seen("a", 100 + REMEMBERED_PER_SENDER as u64 - 1));
        assert!(!stored.seen("a", 99 + 2 * REMEMBERED_PER_SENDER as u64));
    }

    #[test]
    fn a_restored_record_recognises_what_its_predecessor_stored_and_keeps_its_bounds() {
        let mut stored = StoredEpisodes::default();
        for s in 0..10 {
            stored.record("quiet", s);
        }
        for s in 0..(REMEMBERED_PER_SENDER as u64 + 5) {
            stored.record("busy", 1_000 + s);
        }
        let kept = stored.remembered();
        assert_eq!(kept[0].sender, "quiet", "least recently heard first");
        assert_eq!(kept[1].sequences.len(), REMEMBERED_PER_SENDER);
        let json = serde_json::to_string(&kept).unwrap();
        let back: Vec<SenderSequences> = serde_json::from_str(&json).unwrap();
        let restored = StoredEpisodes::restore(&back);
        for s in 0..10 {
            assert!(restored.seen("quiet", s));
        }
        assert!(!restored.seen("quiet", 10), "an episode it never stored");
        assert!(restored.seen("busy", 1_000 + REMEMBERED_PER_SENDER as u64 + 4));
        assert!(
            restored.seen("busy", 1_000),
            "older than anything remembered"
        );
        assert!(!restored.seen("busy", 5_000));
        assert_eq!(restored.remembered(), kept);
    }

    #[test]
    fn the_sender_book_is_bounded_and_forgets_the_quietest() {
        let mut stored = StoredEpisodes::default();
        stored.record("first", 1);
        for i in 0..REMEMBERED_SENDERS {
            stored.record(&format!("s{i}"), 1);
            stored.record("first", 2 + i as u64);
        }
        assert_eq!(stored.senders.len(), REMEMBERED_SENDERS);
        assert!(stored.seen("first", 1), "the busy sender is kept");
        assert!(!stored.seen("s0", 1), "the quietest was forgotten");
    }
}
