use std::time::Duration;

use super::*;

/// Samples whose payloads are `sizes` bytes long, the first byte of each its index (put by
/// a local session and caught by its own subscriber, the only way to make a zenoh `Sample`).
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

fn dropping(samples: usize, bytes: usize) -> Arc<SampleQueue> {
    SampleQueue::new(Bound {
        samples,
        bytes,
        when_full: WhenFull::DropOldest,
    })
}

fn dropped(pushed: Pushed) -> usize {
    match pushed {
        Pushed::Queued { dropped } => dropped,
        Pushed::Closed => panic!("the queue is open"),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 1)]
async fn a_full_dropping_queue_drops_its_oldest_and_says_so_and_a_close_ends_the_reader() {
    let queue = dropping(3, 1 << 20);
    let count: usize = samples(&[1; 5])
        .await
        .into_iter()
        .map(|s| dropped(queue.push(s)))
        .sum();
    assert_eq!((count, queue.len()), (2, 3));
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
    let seen = tokio::time::timeout(Duration::from_secs(5), reader)
        .await
        .expect("the close ends the reader")
        .unwrap();
    assert_eq!(seen, [0]);
    assert!(queue.is_empty());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 1)]
async fn payload_bytes_are_bounded_too_but_many_small_messages_fit() {
    let queue = dropping(256, 1000);
    // Small ones (garbage, control) are all kept; a large one pushes out what it must.
    let mut sizes = vec![10; 20];
    sizes.extend([600, 600, 2000]);
    let got = samples(&sizes).await;
    let counts: Vec<usize> = got.into_iter().map(|s| dropped(queue.push(s))).collect();
    assert!(counts[..20].iter().all(|d| *d == 0), "{counts:?}");
    // The first 600: 200 + 600 fit. The second: 20 small ones and the first 600 go.
    assert_eq!(counts[20], 0);
    assert_eq!(counts[21], 20 + 1, "{counts:?}");
    // Larger than the whole bound: it still gets through, alone.
    assert_eq!(counts[22], 1);
    assert_eq!(queue.len(), 1);
    assert_eq!(first_byte(&queue.pop().await.unwrap()), 22);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_waiting_queue_holds_its_pusher_until_the_reader_makes_room_and_loses_nothing() {
    let queue = SampleQueue::new(Bound {
        samples: 2,
        bytes: 1 << 20,
        when_full: WhenFull::Wait,
    });
    let all = samples(&[1; 6]).await;
    // The pusher is a plain thread, as zenoh's receive task is to the queue.
    let pusher = {
        let queue = Arc::clone(&queue);
        std::thread::spawn(move || {
            all.into_iter()
                .map(|s| queue.push(s))
                .collect::<Vec<Pushed>>()
        })
    };
    // It fills the queue and then waits: 2 queued, the third held.
    let deadline = std::time::Instant::now() + Duration::from_secs(5);
    while queue.len() < 2 && std::time::Instant::now() < deadline {
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    tokio::time::sleep(Duration::from_millis(100)).await;
    assert_eq!(queue.len(), 2, "a waiting queue never grows past its bound");
    assert!(!pusher.is_finished(), "the pusher waits for room");
    let mut read = Vec::new();
    for _ in 0..6 {
        read.push(first_byte(&queue.pop().await.unwrap()));
    }
    assert_eq!(read, [0, 1, 2, 3, 4, 5], "every sample, in order");
    let pushed = pusher.join().unwrap();
    assert!(pushed.iter().all(|p| *p == Pushed::Queued { dropped: 0 }));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_pusher_waiting_on_a_queue_nobody_reads_any_more_returns_at_the_close() {
    let queue = SampleQueue::new(Bound {
        samples: 1,
        bytes: 1 << 20,
        when_full: WhenFull::Wait,
    });
    let mut two = samples(&[1, 1]).await;
    let second = two.pop().unwrap();
    assert_eq!(
        queue.push(two.pop().unwrap()),
        Pushed::Queued { dropped: 0 }
    );
    let pusher = {
        let queue = Arc::clone(&queue);
        std::thread::spawn(move || queue.push(second))
    };
    tokio::time::sleep(Duration::from_millis(100)).await;
    assert!(!pusher.is_finished(), "the pusher waits for room");
    drop(CloseOnDrop(Arc::clone(&queue)));
    assert_eq!(pusher.join().unwrap(), Pushed::Closed);
}

#[test]
fn episodes_wait_the_other_kinds_drop_and_none_holds_more_than_two_weights_messages() {
    for kind in MessageKind::ALL {
        let bound = Bound::of(kind);
        assert_eq!(bound.bytes, 2 * garla_protocol::MAX_MESSAGE_BYTES);
        assert_eq!(bound.samples, 256);
        let waits = bound.when_full == WhenFull::Wait;
        assert_eq!(waits, kind == MessageKind::EpisodeReport, "{kind:?}");
    }
}
