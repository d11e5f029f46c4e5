//! The bounded queue between zenoh and a subscription's reader. zenoh's default handler is a
//! FIFO of 256 samples that, when full, blocks the session's receive task: 256 weights
//! messages of up to 64 MiB each could sit in memory, and a reader that falls behind stalls
//! every other key of the session. Here each kind holds at most [`capacity`] samples and
//! the oldest makes room for a new one (counted as the drop reason `queue_full`): for
//! weights and control the newest is what counts, and an episode pushed out is resent by
//! its sender until the replay acknowledges it.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, MutexGuard};

use garla_protocol::MessageKind;
use tokio::sync::Notify;
use zenoh::sample::Sample;

/// Samples of `kind` that may wait for their reader: weights 2 (only the latest is used;
/// 2 × 64 MiB at most), episodes 1024 (more than the outbox of a few actor processes holds
/// at once: 82 KB each for the door's 200 steps), the small kinds 256.
pub fn capacity(kind: MessageKind) -> usize {
    match kind {
        MessageKind::PolicyWeights | MessageKind::ClassifierWeights => 2,
        MessageKind::EpisodeReport => 1024,
        MessageKind::Control | MessageKind::Hello | MessageKind::EpisodeAcks => 256,
    }
}

/// A bounded FIFO of samples that drops its oldest when full; one reader.
#[derive(Debug)]
pub struct SampleQueue {
    state: Mutex<State>,
    ready: Notify,
    capacity: usize,
}

#[derive(Debug, Default)]
struct State {
    samples: VecDeque<Sample>,
    closed: bool,
}

impl SampleQueue {
    /// An empty queue of at most `capacity` (≥ 1) samples.
    pub fn new(capacity: usize) -> Arc<Self> {
        Arc::new(SampleQueue {
            state: Mutex::new(State::default()),
            ready: Notify::new(),
            capacity: capacity.max(1),
        })
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        // A push or a pop cannot leave the deque inconsistent.
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Adds `sample`; returns whether the oldest sample was dropped to make room.
    pub fn push(&self, sample: Sample) -> bool {
        let mut state = self.lock();
        let full = state.samples.len() >= self.capacity;
        if full {
            state.samples.pop_front();
        }
        state.samples.push_back(sample);
        drop(state);
        self.ready.notify_one();
        full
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

    /// Samples with payloads 0, 1, …, n-1 (put by a local session and caught by its own
    /// subscriber, the only way to make a zenoh `Sample`).
    async fn samples(n: u8) -> Vec<Sample> {
        let mut config = zenoh::Config::default();
        config
            .insert_json5("scouting/multicast/enabled", "false")
            .unwrap();
        config.insert_json5("listen/endpoints", "[]").unwrap();
        let session = zenoh::open(config).await.unwrap();
        let subscriber = session.declare_subscriber("queue/test").await.unwrap();
        for i in 0..n {
            session.put("queue/test", vec![i]).await.unwrap();
        }
        let mut got = Vec::new();
        for _ in 0..n {
            got.push(subscriber.recv_async().await.unwrap());
        }
        got
    }

    fn byte(sample: &Sample) -> u8 {
        sample.payload().to_bytes()[0]
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 1)]
    async fn a_full_queue_drops_its_oldest_and_says_so_and_a_close_ends_the_reader() {
        let queue = SampleQueue::new(3);
        let mut overflowed = 0;
        for sample in samples(5).await {
            overflowed += usize::from(queue.push(sample));
        }
        assert_eq!((overflowed, queue.len()), (2, 3));
        let guard = CloseOnDrop(Arc::clone(&queue));
        let mut read = Vec::new();
        for _ in 0..3 {
            read.push(byte(&queue.pop().await.unwrap()));
        }
        assert_eq!(read, [2, 3, 4], "the newest are kept, in order");
        // A reader waiting on an empty queue wakes with a new sample, and ends at the close.
        let reader = {
            let queue = Arc::clone(&queue);
            tokio::spawn(async move {
                let mut seen = Vec::new();
                while let Some(sample) = queue.pop().await {
                    seen.push(byte(&sample));
                }
                seen
            })
        };
        tokio::task::yield_now().await;
        queue.push(samples(1).await.remove(0));
        drop(guard);
        let seen = tokio::time::timeout(std::time::Duration::from_secs(5), reader)
            .await
            .expect("the close ends the reader")
            .unwrap();
        assert_eq!(seen, [0]);
        assert!(queue.is_empty());
    }

    #[test]
    fn weights_queues_are_short_and_episode_queues_long() {
        assert_eq!(capacity(MessageKind::PolicyWeights), 2);
        assert_eq!(capacity(MessageKind::ClassifierWeights), 2);
        assert!(capacity(MessageKind::EpisodeReport) >= 1024);
        assert!(capacity(MessageKind::Control) >= 16);
    }
}
