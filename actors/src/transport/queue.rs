//! The bounded queue between zenoh and a subscription's reader. zenoh's default handler is a
//! FIFO of 256 samples that, when full, blocks the session's receive task: 256 weights
//! messages of up to 64 MiB each could sit in memory, and a reader that falls behind stalls
//! every other key of the session. Here a subscription holds at most [`Bound::of`] its kind
//! (a number of samples and a number of payload bytes), and the oldest samples make room for
//! a new one (counted as the drop reason `queue_full`): for weights and control the newest
//! is what counts, and an episode pushed out is resent by its sender until the replay
//! acknowledges it.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, MutexGuard};

use garla_protocol::MessageKind;
use tokio::sync::Notify;
use zenoh::sample::Sample;

/// Payload bytes that may wait in one subscription's queue: two of the largest messages
/// the protocol allows (weights), or about 1,600 of the door's 82 KB episodes.
pub const QUEUE_BYTES: usize = 2 * garla_protocol::MAX_MESSAGE_BYTES;

/// How much of one kind may wait for its reader.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bound {
    /// Samples at most.
    pub samples: usize,
    /// Payload bytes at most (a larger single sample still fits alone).
    pub bytes: usize,
}

impl Bound {
    /// The bound of `kind`'s subscriptions: episodes 1,024 samples (more than the outboxes of
    /// a few actor processes hold at once), the other kinds 256; each at most
    /// [`QUEUE_BYTES`].
    pub fn of(kind: MessageKind) -> Bound {
        let samples = match kind {
            MessageKind::EpisodeReport => 1024,
            MessageKind::PolicyWeights
            | MessageKind::ClassifierWeights
            | MessageKind::Control
            | MessageKind::Hello
            | MessageKind::EpisodeAcks => 256,
        };
        Bound {
            samples,
            bytes: QUEUE_BYTES,
        }
    }
}

/// A bounded FIFO of samples that drops its oldest when full; one reader.
#[derive(Debug)]
pub struct SampleQueue {
    state: Mutex<State>,
    ready: Notify,
    bound: Bound,
}

#[derive(Debug, Default)]
struct State {
    samples: VecDeque<Sample>,
    bytes: usize,
    closed: bool,
}

impl SampleQueue {
    /// An empty queue holding at most `bound` (at least one sample).
    pub fn new(bound: Bound) -> Arc<Self> {
        Arc::new(SampleQueue {
            state: Mutex::new(State::default()),
            ready: Notify::new(),
            bound: Bound {
                samples: bound.samples.max(1),
                bytes: bound.bytes,
            },
        })
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        // A push or a pop cannot leave the deque inconsistent.
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Adds `sample`; returns how many of the oldest samples were dropped to make room.
    pub fn push(&self, sample: Sample) -> usize {
        let size = sample.payload().len();
        let mut state = self.lock();
        let mut dropped = 0;
        while !state.samples.is_empty()
            && (state.samples.len() >= self.bound.samples || state.bytes + size > self.bound.bytes)
        {
            if let Some(old) = state.samples.pop_front() {
                state.bytes -= old.payload().len();
                dropped += 1;
            }
        }
        state.bytes += size;
        state.samples.push_back(sample);
        drop(state);
        self.ready.notify_one();
        dropped
    }

    /// No more samples will come (zenoh dropped the subscription's callback).
    pub fn close(&self) {
        self.lock().closed = true;
        self.ready.notify_one();
    }

    /// The oldest sample, waiting for one; `None` once the queue is closed and empty.
    pub async fn pop(&self) -> Option<Sample> {
        loop {
            {
                let mut state = self.lock();
                if let Some(sample) = state.samples.pop_front() {
                    state.bytes -= sample.payload().len();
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

/// Closes its queue when dropped: the subscription's callback holds one, so the reader
/// learns when zenoh lets go of it (the subscriber undeclared, the session closed).
#[derive(Debug)]
pub struct CloseOnDrop(pub Arc<SampleQueue>);

impl Drop for CloseOnDrop {
    fn drop(&mut self) {
        self.0.close();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Samples whose payloads are `sizes` bytes long, the first byte of each its index
    /// (put by a local session and caught by its own subscriber, the only way to make a
    /// zenoh `Sample`).
    async fn samples(sizes: &[usize]) -> Vec<Sample> {
        let mut config = zenoh::Config::default();
        config
            .insert_json5("scouting/multicast/enabled", "false")
            .unwrap();
        config.insert_json5("listen/endpoints", "[]").unwrap();
        let session = zenoh::open(config).await.unwrap();
        let subscriber = session.declare_subscriber("queue/test").await.unwrap();
        for (i, size) in sizes.iter().enumerate() {
            let mut payload = vec![0_u8; (*size).max(1)];
            payload[0] = i as u8;
            session.put("queue/test", payload).await.unwrap();
        }
        let mut got = Vec::new();
        for _ in sizes {
            got.push(subscriber.recv_async().await.unwrap());
        }
        got
    }

    fn first_byte(sample: &Sample) -> u8 {
        sample.payload().to_bytes()[0]
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 1)]
    async fn a_full_queue_drops_its_oldest_and_says_so_and_a_close_ends_the_reader() {
        let queue = SampleQueue::new(Bound {
            samples: 3,
            bytes: 1 << 20,
        });
        let dropped: usize = samples(&[1; 5])
            .await
            .into_iter()
            .map(|s| queue.push(s))
            .sum();
        assert_eq!((dropped, queue.len()), (2, 3));
        let guard = CloseOnDrop(Arc::clone(&queue));
        let mut read = Vec::new();
        for _ in 0..3 {
            read.push(first_byte(&queue.pop().await.unwrap()));
        }
        assert_eq!(read, [2, 3, 4], "the newest are kept, in order");
        // A reader waiting on an empty queue wakes with a new sample, and ends at the close.
        let reader = {
            let queue = Arc::clone(&queue);
            tokio::spawn(async move {
                let mut seen = Vec::new();
                while let Some(sample) = queue.pop().await {
                    seen.push(first_byte(&sample));
                }
                seen
            })
        };
        tokio::task::yield_now().await;
        queue.push(samples(&[1]).await.remove(0));
        drop(guard);
        let seen = tokio::time::timeout(std::time::Duration::from_secs(5), reader)
            .await
            .expect("the close ends the reader")
            .unwrap();
        assert_eq!(seen, [0]);
        assert!(queue.is_empty());
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 1)]
    async fn payload_bytes_are_bounded_too_but_many_small_messages_fit() {
        let queue = SampleQueue::new(Bound {
            samples: 256,
            bytes: 1000,
        });
        // Small ones (garbage, control) are all kept; a large one pushes out what it must.
        let mut sizes = vec![10; 20];
        sizes.extend([600, 600, 2000]);
        let got = samples(&sizes).await;
        let dropped: Vec<usize> = got.into_iter().map(|s| queue.push(s)).collect();
        assert!(dropped[..20].iter().all(|d| *d == 0), "{dropped:?}");
        // The first 600: 200 + 600 fit. The second: 20 small ones and the first 600 go.
        assert_eq!(dropped[20], 0);
        assert_eq!(dropped[21], 20 + 1, "{dropped:?}");
        // Larger than the whole bound: it still gets through, alone.
        assert_eq!(dropped[22], 1);
        assert_eq!(queue.len(), 1);
        assert_eq!(first_byte(&queue.pop().await.unwrap()), 22);
    }

    #[test]
    fn episodes_may_queue_longest_and_no_kind_holds_more_than_two_weights_messages() {
        assert_eq!(Bound::of(MessageKind::EpisodeReport).samples, 1024);
        for kind in MessageKind::ALL {
            assert_eq!(Bound::of(kind).bytes, 2 * garla_protocol::MAX_MESSAGE_BYTES);
        }
    }
}
