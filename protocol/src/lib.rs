//! The wire protocol of garla's distributed runtime.
//!
//! Every role — rollout actors, replay, learner, classifier — sends and receives the same
//! messages, so their layout, their checks and their drop accounting live here once:
//!
//! - [`Message`]: what crosses the wire (episode reports with their grasp outcome, versioned
//!   weights, control commands, a late joiner's hello), each a named struct;
//! - [`encode`] / [`decode`]: a versioned envelope ([`MAGIC`], [`SCHEMA_VERSION`], kind tag,
//!   [`Header`] with run id, sender id and sequence number) around a bincode-2 (serde) body;
//! - [`Expectation`]: what a receiver accepts; anything else becomes a [`Dropped`] with a
//!   [`DropReason`] — never a panic, never stored;
//! - [`DropCounter`]: per-reason counts for `garla_messages_dropped_total{reason}` and one
//!   warning per sender and reason;
//! - [`Keys`]: the key expressions under `garla/<run>/…`, with run-id validation.
//!
//! The crate does no networking: the transport hands it bytes and gets bytes back.
//!
//! ```
//! use garla_protocol::{
//!     Control, ControlCommand, DropCounter, Expectation, Header, Keys, Message, decode_kind,
//!     encode,
//! };
//!
//! let keys = Keys::new("door-01")?;
//! let stop = Message::Control(Control { command: ControlCommand::Stop });
//! let bytes = encode(&Header::new("door-01", "learner", 0), &stop)?;
//!
//! // Receiving side: the run's expectation, the key's kind, and a shared drop counter.
//! let expect = Expectation::new("door-01", 34, 2, 6, 200);
//! let drops = DropCounter::new();
//! let kind = keys.kind_of(keys.control()).expect("a key of this run");
//! match decode_kind(&bytes, &expect, kind) {
//!     Ok(decoded) => assert_eq!(decoded.message, stop),
//!     Err(dropped) => {
//!         drops.record_dropped(&dropped);
//!     }
//! }
//! assert_eq!(drops.total(), 0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod bytes;
mod codec;
mod drop;
#[cfg(feature = "fuzz")]
pub mod fuzz;
mod keys;
mod message;
mod validate;

pub use codec::{
    Decoded, Dropped, EncodeError, Header, MAGIC, MAX_MESSAGE_BYTES, PREFIX_LEN, SCHEMA_VERSION,
    decode, decode_kind, encode,
};
pub use drop::{DEFAULT_MAX_SENDERS, DropCounter, DropReason};
pub use keys::{
    Keys, MAX_RUN_ID_LEN, MAX_SENDER_ID_LEN, RunIdError, SENDER_ID_CHARS, is_valid_sender_id,
    validate_run_id,
};
pub use message::{
    AckOutcome, ClassifierWeights, Control, ControlCommand, EpisodeAck, EpisodeAcks, EpisodeReport,
    GraspOutcome, Hello, MAX_ACKS_PER_MESSAGE, Message, MessageKind, PolicyWeights, Role,
    RunFingerprint, ScheduleTicket, ScheduledWeights,
};
pub use validate::{Expectation, MAX_ABS_VALUE, SMALL_MESSAGE_BYTES, validate};

/// Re-exported so that users of the protocol name the same episode types.
pub use garla_types::{Episode, Transition};
