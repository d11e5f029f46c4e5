//! The bounded queue between zenoh and a subscription's reader. zenoh's default handler is a
//! FIFO of 256 samples of any size: 256 weights messages of up to 64 MiB each could sit in
//! memory. Here a subscription holds at most [`Bound::of`] its kind (a number of samples and
//! a number of payload bytes), and what happens when it is full depends on the kind:
//!
//! - **episodes wait** ([`WhenFull::Wait`]): zenoh's receive task waits for the reader, the
//!   link fills, and the actor processes' puts (congestion control `Block`) wait in turn, so
//!   a replay that falls behind slows its actors down instead of losing what they played;
//! - **the other kinds drop their oldest** ([`WhenFull::DropOldest`], counted as the drop
//!   reason `queue_full`): for weights, control, hellos and receipts the newest is what
//!   counts, and a reader that falls behind on them must not stall the episodes.

use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};

use garla_protocol::MessageKind;
use tokio::sync::Notify;
use zenoh::sample::Sample;

/// Payload bytes that may wait in one subscription's queue: two of the largest messages
/// the protocol allows (weights), or about 1,600 of the door's 82 KB episodes.
pub const QUEUE_BYTES: usize = 2 * garla_protocol::MAX_MESSAGE_BYTES;

/// What a push into a full queue does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WhenFull {
    /// The pusher (zenoh's receive task) waits until the reader makes room: nothing is lost,
    /// and the senders are slowed down.
    Wait,
    /// The oldest samples are dropped to make room.
    DropOldest,
}

/// How much of one kind may wait for its reader, and what a push into a full queue does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bound {
    /// Samples at most.
    pub samples: usize,
    /// Payload bytes at most (a larger single sample still fits alone).
    pub bytes: usize,
    /// Wait, or drop the oldest.
    pub when_full: WhenFull,
}

impl Bound {
    /// The bound of `kind`'s subscriptions: 256 samples (zenoh's own default) and
    /// [`QUEUE_BYTES`] each; episodes wait, the other kinds drop their oldest.
    pub fn of(kind: MessageKind) -> Bound {
        let when_full = match kind {
            MessageKind::EpisodeReport => WhenFull::Wait,
            MessageKind::PolicyWeights
            | MessageKind::ClassifierWeights
            | MessageKind::Control
            | MessageKind::Hello
            | MessageKind::EpisodeAcks
            | MessageKind::ScheduleTicket => WhenFull::DropOldest,
        };
        Bound {
            samples: 256,
            bytes: QUEUE_BYTES,
            when_full,
        }
    }
}

/// A bounded FIFO of samples; one reader, pushed to by zenoh's callback.
#[derive(Debug)]
pub struct SampleQueue {
    state: Mutex<State>,
    /// Woken when a sample arrives (the async reader).
    ready: Notify,
    /// Woken when room is made or the queue closes (a waiting pusher, [`WhenFull::Wait`]).
    room: Condvar,
    bound: Bound,
}

#[derive(Debug, Default)]
struct State {
    samples: VecDeque<Sample>,
    bytes: usize,
    closed: bool,
}

impl State {
    fn full_for(&self, size: usize, bound: &Bound) -> bool {
        !self.samples.is_empty()
            && (self.samples.len() >= bound.samples || self.bytes + size > bound.bytes)
    }
}

/// What became of a pushed sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pushed {
    /// Queued, after dropping this many of the oldest samples (0 when there was room).
    Queued {
        /// Oldest samples dropped to make room ([`WhenFull::DropOldest`]).
        dropped: usize,
    },
    /// Not queued: the reader is gone (the inbox dropped while the pusher waited).
    Closed,
}

impl SampleQueue {
    /// An empty queue holding at most `bound` (at least one sample).
    pub fn new(bound: Bound) -> Arc<Self> {
        Arc::new(SampleQueue {
            state: Mutex::new(State::default()),
            ready: Notify::new(),
            room: Condvar::new(),
            bound: Bound {
                samples: bound.samples.max(1),
                ..bound
            },
        })
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        // A push or a pop cannot leave the deque inconsistent.
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Adds `sample`. A full queue makes room as its [`WhenFull`] says: by dropping its
    /// oldest samples, or by blocking this thread until the reader takes some (or goes).
    pub fn push(&self, sample: Sample) -> Pushed {
        let size = sample.payload().len();
        let mut state = self.lock();
        let mut dropped = 0;
        while !state.closed && state.full_for(size, &self.bound) {
            match self.bound.when_full {
                WhenFull::Wait => match waiting_here() {
                    Waiting::Blocking => {
                        state = self.room.wait(state).unwrap_or_else(|p| p.into_inner());
                    }
                    Waiting::InPlace => {
                        let room = &self.room;
                        state = tokio::task::block_in_place(|| {
                            room.wait(state).unwrap_or_else(|p| p.into_inner())
                        });
                    }
                    // The reader may be a task of this very thread: waiting would never end.
                    Waiting::Impossible => break,
                },
                WhenFull::DropOldest => {
                    if let Some(old) = state.samples.pop_front() {
                        state.bytes -= old.payload().len();
                        dropped += 1;
                    }
                }
            }
        }
        if state.closed {
            return Pushed::Closed;
        }
        state.bytes += size;
        state.samples.push_back(sample);
        drop(state);
        self.ready.notify_one();
        Pushed::Queued { dropped }
    }

    /// No more samples will come, or none will be read: zenoh dropped the subscription's
    /// callback, or the reader dropped its inbox. A waiting pusher returns at once.
    pub fn close(&self) {
        self.lock().closed = true;
        self.ready.notify_one();
        self.room.notify_all();
    }

    /// The oldest sample, waiting for one; `None` once the queue is closed and empty.
    pub async fn pop(&self) -> Option<Sample> {
        loop {
            {
                let mut state = self.lock();
                if let Some(sample) = state.samples.pop_front() {
                    state.bytes -= sample.payload().len();
                    drop(state);
                    self.room.notify_one();
                    return Some(sample);
                }
                if state.closed {
                    return None;
                }
            }
            // notify_one keeps a permit when no one waits, so a push between the check above
            // and this wait is not missed.
            self.ready.notified().await;
        }
    }

    /// Samples waiting.
    pub fn len(&self) -> usize {
        self.lock().samples.len()
    }

    /// Whether no sample waits.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// How the current thread can wait for room.
enum Waiting {
    /// A thread outside any tokio runtime: block.
    Blocking,
    /// A thread of a multi-thread tokio runtime (zenoh's receive tasks run on zenoh's own;
    /// a local put runs on the rollout actor's): block, handing this worker's other tasks
    /// (the reader may be among them) to another thread first.
    InPlace,
    /// A current-thread runtime, which also runs the reader: the sample is queued past the
    /// bound instead (tests only; garla's processes run multi-thread runtimes).
    Impossible,
}

fn waiting_here() -> Waiting {
    use tokio::runtime::{Handle, RuntimeFlavor};
    match Handle::try_current().map(|h| h.runtime_flavor()) {
        Err(_) => Waiting::Blocking,
        Ok(RuntimeFlavor::CurrentThread) => Waiting::Impossible,
        Ok(_) => Waiting::InPlace,
    }
}

/// Closes its queue when dropped: the subscription's callback holds one, so the reader
/// learns when zenoh lets go of it (the subscriber undeclared, the session closed), and the
/// inbox holds one, so a pusher waiting for room stops waiting once nobody reads.
#[derive(Debug)]
pub struct CloseOnDrop(pub Arc<SampleQueue>);

impl Drop for CloseOnDrop {
    fn drop(&mut self) {
        self.0.close();
    }
}

#[cfg(test)]
#[path = "queue_tests.rs"]
mod tests;
