//! Which actor processes count in `garla_connected_actors`: a process that says hello and has
//! delivered an episode the replay stored, for as long as its hellos keep coming. A hello
//! alone proves nothing (anyone who reaches the learner can send one claiming any number of
//! actors), so a flood of hellos from made-up senders moves neither the gauge nor the
//! learner's memory: the book holds at most [`MAX_SENDERS`] senders.

use std::collections::HashMap;
use std::time::{Duration, Instant};

/// A process counts as connected this long after its last hello.
pub const CONNECTED_FOR: Duration = Duration::from_secs(5);

/// Senders the book remembers at once; a new one beyond it is not recorded until silent
/// ones expire (a real cluster has far fewer actor processes).
pub const MAX_SENDERS: usize = 1024;

/// What a hello did to the book.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HelloOutcome {
    /// A sender heard within [`CONNECTED_FOR`]: its time and actor count are renewed.
    Known,
    /// A sender not in the book, now recorded.
    New,
    /// A new sender while the book is full of live ones: not recorded.
    Refused,
}

#[derive(Debug, Clone, Copy)]
struct Entry {
    seen: Instant,
    actors: u32,
    delivered: bool,
}

/// The hellos of the actor processes, and which of them have delivered an episode.
#[derive(Debug, Default)]
pub struct ConnectedActors {
    entries: HashMap<String, Entry>,
}

impl ConnectedActors {
    /// Records `sender`'s hello at `now`, announcing `actors` rollout actors.
    pub fn hello(&mut self, sender: String, actors: u32, now: Instant) -> HelloOutcome {
        if let Some(entry) = self.entries.get_mut(&sender) {
            entry.seen = now;
            entry.actors = actors;
            return HelloOutcome::Known;
        }
        if self.entries.len() >= MAX_SENDERS {
            self.forget_silent(now);
            if self.entries.len() >= MAX_SENDERS {
                return HelloOutcome::Refused;
            }
        }
        let entry = Entry {
            seen: now,
            actors,
            delivered: false,
        };
        self.entries.insert(sender, entry);
        HelloOutcome::New
    }

    /// `sender` delivered an episode the replay stored at `now`: its actors count from now
    /// on (an episode that comes before the sender's first hello is remembered too, counting
    /// no actors until a hello says how many). Whether the count may have changed.
    pub fn delivered(&mut self, sender: &str, now: Instant) -> bool {
        if let Some(entry) = self.entries.get_mut(sender) {
            return !std::mem::replace(&mut entry.delivered, true);
        }
        if self.entries.len() >= MAX_SENDERS {
            self.forget_silent(now);
            if self.entries.len() >= MAX_SENDERS {
                return false;
            }
        }
        let entry = Entry {
            seen: now,
            actors: 0,
            delivered: true,
        };
        self.entries.insert(sender.to_string(), entry);
        false
    }

    /// Forgets the senders silent for [`CONNECTED_FOR`] at `now`; the rollout actors of the
    /// others that have delivered an episode.
    pub fn count(&mut self, now: Instant) -> i64 {
        self.forget_silent(now);
        self.entries
            .values()
            .filter(|e| e.delivered)
            .map(|e| i64::from(e.actors))
            .sum()
    }

    /// Senders in the book.
    pub fn senders(&self) -> usize {
        self.entries.len()
    }

    fn forget_silent(&mut self, now: Instant) {
        self.entries
            .retain(|_, e| now.duration_since(e.seen) < CONNECTED_FOR);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_processes_that_delivered_count_and_only_while_they_say_hello() {
        let mut book = ConnectedActors::default();
        let t0 = Instant::now();
        assert_eq!(book.hello("a".into(), 4, t0), HelloOutcome::New);
        assert_eq!(book.hello("boaster".into(), 1000, t0), HelloOutcome::New);
        assert_eq!(book.count(t0), 0, "a hello alone counts nothing");
        assert!(
            book.delivered("a", t0),
            "a's first delivery changes the count"
        );
        assert!(!book.delivered("a", t0));
        assert_eq!(book.count(t0), 4);
        // An episode before the sender's first hello counts once the hello says how many.
        assert!(!book.delivered("early", t0));
        assert_eq!(book.count(t0), 4);
        assert_eq!(book.hello("early".into(), 2, t0), HelloOutcome::Known);
        assert_eq!(book.count(t0), 6);
        assert_eq!(book.hello("early".into(), 0, t0), HelloOutcome::Known);
        let t1 = t0 + Duration::from_secs(3);
        assert_eq!(book.hello("a".into(), 6, t1), HelloOutcome::Known);
        assert_eq!(
            book.count(t1),
            6,
            "the newest claim of a delivering process"
        );
        // `boaster` fell silent, `a` too a little later.
        assert_eq!(book.count(t0 + CONNECTED_FOR), 6);
        assert_eq!(book.senders(), 1);
        assert_eq!(book.count(t1 + CONNECTED_FOR), 0);
        assert_eq!(book.senders(), 0);
    }

    #[test]
    fn a_flood_of_new_senders_is_bounded_and_silent_ones_make_room() {
        let mut book = ConnectedActors::default();
        let t0 = Instant::now();
        book.hello("real".into(), 2, t0);
        book.delivered("real", t0);
        for i in 1..MAX_SENDERS {
            assert_eq!(book.hello(format!("f{i}"), 1000, t0), HelloOutcome::New);
        }
        assert_eq!(
            book.hello("one-more".into(), 1000, t0),
            HelloOutcome::Refused
        );
        assert_eq!(book.senders(), MAX_SENDERS);
        assert_eq!(book.count(t0), 2, "the flood moved the gauge");
        // The real process keeps saying hello; the flood's senders expire.
        let later = t0 + CONNECTED_FOR;
        assert_eq!(book.hello("real".into(), 2, later), HelloOutcome::Known);
        assert_eq!(book.hello("joiner".into(), 3, later), HelloOutcome::New);
        assert_eq!(book.senders(), 2);
    }
}
