//! A parallel map over worker threads (rayon), for the offline jobs that run one simulation
//! per item: the ground truth of a policy, the weighting study, chapter 4's datasets and
//! comparisons. Each worker builds its own state once (a MuJoCo instance, a copy of a
//! policy) and keeps it for the items it takes; items are handed out one at a time, so a
//! long item never holds others back behind it; results come back in item order, and the
//! first error ends the map as a `Result`.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Worker threads: `threads`, or one per core of the machine.
pub fn threads_or_cores(threads: Option<usize>) -> usize {
    threads.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    })
}

/// `f(state, item)` for every item, on `threads` worker threads (at least 1, at most one per
/// item), in item order. `init` builds a worker's state the first time it takes an item;
/// an error from either ends the map (items not yet started are skipped), and the error of
/// the first item that failed is returned.
///
/// ```
/// let squares = garla_support::parallel::try_map(
///     &[1, 2, 3],
///     2,
///     || Ok::<_, String>(10),
///     |offset, &x| Ok(x * x + *offset),
/// );
/// assert_eq!(squares, Ok(vec![11, 14, 19]));
/// ```
pub fn try_map<I, S, T, E>(
    items: &[I],
    threads: usize,
    init: impl Fn() -> Result<S, E> + Sync,
    f: impl Fn(&mut S, &I) -> Result<T, E> + Sync,
) -> Result<Vec<T>, E>
where
    I: Sync,
    T: Send,
    E: Send,
{
    let threads = threads.clamp(1, items.len().max(1));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("garla-worker-{i}"))
        .build()
        .expect("a thread pool of at least one thread starts");
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    // Every worker takes the next item until none is left or one has failed, with the state
    // it built for its first item (rayon's `map_init` would build one per job: per item here).
    let done: Vec<Vec<(usize, Result<T, E>)>> = pool.broadcast(|_| {
        let mut state = None;
        let mut done = Vec::new();
        while !failed.load(Ordering::SeqCst) {
            let i = next.fetch_add(1, Ordering::SeqCst);
            let Some(item) = items.get(i) else { break };
            let result = match &mut state {
                Some(state) => f(state, item),
                None => init().and_then(|built| f(state.insert(built), item)),
            };
            if result.is_err() {
                failed.store(true, Ordering::SeqCst);
            }
            done.push((i, result));
        }
        done
    });
    let mut slots: Vec<Option<Result<T, E>>> = (0..items.len()).map(|_| None).collect();
    for (i, result) in done.into_iter().flatten() {
        slots[i] = Some(result);
    }
    // Items are taken in order, and a taken item is finished: every item before the first
    // failed one has its result, and the items missing come after it.
    slots.into_iter().flatten().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_item_order_from_several_workers() {
        let items: Vec<u64> = (0..200).collect();
        let workers = std::sync::Mutex::new(std::collections::BTreeSet::new());
        let out = try_map(
            &items,
            4,
            || Ok::<_, ()>(()),
            |_, &x| {
                workers
                    .lock()
                    .unwrap()
                    .insert(std::thread::current().name().map(str::to_string));
                std::thread::sleep(std::time::Duration::from_micros(200));
                Ok(x * 2)
            },
        )
        .unwrap();
        assert_eq!(out, items.iter().map(|x| x * 2).collect::<Vec<_>>());
        let workers = workers.into_inner().unwrap();
        assert!(
            workers.len() > 1,
            "more than one worker took items: {workers:?}"
        );
        assert!(
            workers
                .iter()
                .all(|w| w.as_deref().unwrap_or("").starts_with("garla-worker-"))
        );
    }

    #[test]
    fn each_worker_builds_its_state_at_most_once() {
        let built = AtomicUsize::new(0);
        let items = vec![(); 64];
        try_map(
            &items,
            3,
            || {
                built.fetch_add(1, Ordering::SeqCst);
                Ok::<_, ()>(0u32)
            },
            |uses, _| {
                *uses += 1;
                Ok(())
            },
        )
        .unwrap();
        let built = built.load(Ordering::SeqCst);
        assert!((1..=3).contains(&built), "{built} states for 3 workers");
    }

    #[test]
    fn the_first_error_is_returned_and_an_init_error_too() {
        let items: Vec<u32> = (0..50).collect();
        let err = try_map(
            &items,
            2,
            || Ok::<_, String>(()),
            |_, &x| {
                if x == 7 {
                    Err(format!("item {x}"))
                } else {
                    Ok(x)
                }
            },
        );
        assert_eq!(err, Err("item 7".to_string()));
        let err = try_map(
            &items,
            2,
            || Err::<(), _>("no env".to_string()),
            |_, &x| Ok(x),
        );
        assert_eq!(err, Err("no env".to_string()));
        let none: Result<Vec<u32>, ()> = try_map(&[] as &[u32], 0, || Ok(()), |_, &x| Ok(x));
        assert_eq!(none, Ok(vec![]));
    }
}
