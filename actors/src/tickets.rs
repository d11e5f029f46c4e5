//! Where a rollout actor of the deterministic schedule takes its episode tickets and their
//! weights: the run's [`DeterministicSchedule`] in its own process (`garla train`), or the
//! learner's over zenoh (`garla actor`), which [`serve_tickets`] answers on
//! `garla/<run>/schedule`. Either way an episode's content is a function of the run seed and
//! its ticket, so a run played by actor processes writes the same files as an embedded one.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use garla_protocol::{
    DropCounter, Expectation, Message, MessageKind, ScheduleTicket, ScheduledWeights,
};

use crate::schedule::{DeterministicSchedule, TicketWeights};
use crate::{RuntimeError, Transport, TransportError};

/// A ticket handed to an actor process goes to another asker once its holder has not asked
/// for this long (it died, or lost its link): long enough for an episode and a slow link.
pub const REISSUE_AFTER: Duration = Duration::from_secs(60);

/// How long an actor process waits for the learner's answer before asking again.
const ASK_TIMEOUT: Duration = Duration::from_secs(5);

/// What a rollout actor does next under the deterministic schedule.
#[derive(Debug)]
pub enum NextTicket {
    /// Play `ticket`, with `weights` (`None`: the ones it holds, of the ticket's count).
    Play {
        /// The episode.
        ticket: u64,
        /// Its weights, unless held already.
        weights: Option<TicketWeights>,
    },
    /// Wait and ask again, holding `ticket` if one was handed out (its weights are not
    /// published yet, or the learner did not answer).
    Wait {
        /// The ticket held meanwhile.
        ticket: Option<u64>,
    },
    /// Every episode of the run's target is handed out.
    Done,
}

/// The schedule a rollout actor takes its tickets from.
#[derive(Debug, Clone)]
pub enum TicketSource {
    /// The run's schedule, in this process.
    Local(Arc<DeterministicSchedule>),
    /// The learner's, over zenoh.
    Remote(Arc<RemoteTickets>),
}

impl TicketSource {
    /// The seed of episode `ticket` (see [`DeterministicSchedule::episode_seed`]).
    pub fn episode_seed(&self, ticket: u64) -> u64 {
        match self {
            TicketSource::Local(schedule) => schedule.episode_seed(ticket),
            TicketSource::Remote(remote) => remote.plan.episode_seed(ticket),
        }
    }

    /// What to do next, holding `ticket` (if any) and the weights of `held_count`.
    pub async fn next(
        &self,
        ticket: Option<u64>,
        held_count: Option<u64>,
    ) -> Result<NextTicket, RuntimeError> {
        match self {
            TicketSource::Local(schedule) => {
                let Some(ticket) = ticket.or_else(|| schedule.take_ticket()) else {
                    return Ok(NextTicket::Done);
                };
                Ok(match schedule.weights_for(ticket) {
                    Some(weights) => NextTicket::Play {
                        ticket,
                        weights: Some(weights),
                    },
                    None => NextTicket::Wait {
                        ticket: Some(ticket),
                    },
                })
            }
            TicketSource::Remote(remote) => remote.next(ticket, held_count).await,
        }
    }

    /// Gives back a ticket whose episode was not sent. A remote one is handed out again by
    /// the learner once this process stops asking for it ([`REISSUE_AFTER`]).
    pub fn return_ticket(&self, ticket: u64) {
        if let TicketSource::Local(schedule) = self {
            schedule.return_ticket(ticket);
        }
    }
}

/// An actor process's end of the learner's schedule.
#[derive(Debug)]
pub struct RemoteTickets {
    transport: Arc<Transport>,
    /// The run's seeds and lag (its own copy of the schedule's plan; no tickets are taken
    /// from it).
    plan: Arc<DeterministicSchedule>,
    expect: Expectation,
    drops: Arc<DropCounter>,
    /// Queries in a row that no learner answered.
    unanswered: AtomicU64,
}

/// After this many unanswered queries in a row an actor process says why it may be waiting.
const UNANSWERED_WARNING: u64 = 6;

impl RemoteTickets {
    /// Asks the learner of `transport`'s run; `plan` is a schedule of the run's seed and lag.
    pub fn new(
        transport: Arc<Transport>,
        plan: Arc<DeterministicSchedule>,
        expect: Expectation,
        drops: Arc<DropCounter>,
    ) -> Self {
        Self {
            transport,
            plan,
            expect,
            drops,
            unanswered: AtomicU64::new(0),
        }
    }

    async fn next(
        &self,
        ticket: Option<u64>,
        held_count: Option<u64>,
    ) -> Result<NextTicket, RuntimeError> {
        let mut parameters = format!("sender={}", self.transport.sender());
        if let Some(t) = ticket {
            parameters += &format!(";ticket={t}");
        }
        if let Some(c) = held_count {
            parameters += &format!(";held={c}");
        }
        let answer = self
            .transport
            .ask(
                MessageKind::ScheduleTicket,
                &parameters,
                &self.expect,
                ASK_TIMEOUT,
                &self.drops,
            )
            .await?;
        let Some(Message::ScheduleTicket(answer)) = answer.map(|d| d.message) else {
            // No learner answered (not up yet, or a lost link): ask again later.
            if self.unanswered.fetch_add(1, Ordering::Relaxed) + 1 == UNANSWERED_WARNING {
                tracing::warn!(
                    "no learner has answered this actor's ticket queries for {} s: is the \
                     learner's run.schedule \"deterministic\" too? Every process of a run \
                     must use the same run.schedule",
                    UNANSWERED_WARNING * ASK_TIMEOUT.as_secs()
                );
            }
            return Ok(NextTicket::Wait { ticket });
        };
        self.unanswered.store(0, Ordering::Relaxed);
        let Some(ticket) = answer.ticket else {
            return Ok(NextTicket::Done);
        };
        Ok(match answer.weights {
            Some(w) => NextTicket::Play {
                ticket,
                weights: Some(TicketWeights {
                    count: answer.count,
                    policy: Arc::new(w.policy.into()),
                    classifier: w.classifier.map(|c| Arc::new(c.into())),
                }),
            },
            None if held_count == Some(answer.count) => NextTicket::Play {
                ticket,
                weights: None,
            },
            None => NextTicket::Wait {
                ticket: Some(ticket),
            },
        })
    }
}

/// Answers the actor processes' ticket queries from `schedule` while the returned queryable
/// lives (the learner side of a deterministic run).
pub async fn serve_tickets(
    transport: &Transport,
    schedule: Arc<DeterministicSchedule>,
) -> Result<zenoh::query::Queryable<()>, TransportError> {
    transport
        .serve_queries(MessageKind::ScheduleTicket, move |parameters| {
            let sender = parameters.get("sender")?;
            let number = |key: &str| parameters.get(key).and_then(|v| v.parse::<u64>().ok());
            let held_count = number("held");
            let ticket = schedule.grant(sender, number("ticket"), Instant::now(), REISSUE_AFTER);
            let Some(ticket) = ticket else {
                return Some(Message::ScheduleTicket(ScheduleTicket {
                    ticket: None,
                    count: 0,
                    weights: None,
                }));
            };
            let count = schedule.count_for(ticket);
            let weights = (held_count != Some(count))
                .then(|| schedule.weights_for(ticket))
                .flatten()
                .map(|w| ScheduledWeights {
                    policy: w.policy.policy_weights(),
                    classifier: w.classifier.map(|c| c.classifier_weights()),
                });
            Some(Message::ScheduleTicket(ScheduleTicket {
                ticket: Some(ticket),
                count,
                weights,
            }))
        })
        .await
}
