//! The envelope and its codec: the only place that turns messages into bytes and back.
//!
//! Wire layout, stable across schema versions so that any receiver can tell a message of
//! another version from garbage:
//!
//! | offset | bytes | content |
//! | --- | --- | --- |
//! | 0 | 4 | [`MAGIC`] |
//! | 4 | 2 | [`SCHEMA_VERSION`], little endian |
//! | 6 | 1 | [`MessageKind`] tag |
//! | 7 | … | bincode-2 (serde, `config::standard()`) [`Header`], then the [`Message`] body |

use crate::drop::{DropReason, clip};
use crate::keys::{SENDER_ID_CHARS, is_valid_sender_id};
use crate::message::{Message, MessageKind};
use crate::validate::{Expectation, validate};
use serde::{Deserialize, Serialize};

/// First bytes of every garla message.
pub const MAGIC: [u8; 4] = *b"GRLA";

/// Version of the message layout; bump it on any change to [`Header`] or [`Message`].
pub const SCHEMA_VERSION: u16 = 6;

/// Length of the fixed prefix: magic, schema version, kind tag.
pub const PREFIX_LEN: usize = MAGIC.len() + 2 + 1;

/// Largest message accepted or produced (64 MiB); also bounds what a forged length prefix
/// can make the decoder allocate.
pub const MAX_MESSAGE_BYTES: usize = 64 << 20;

fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<MAX_MESSAGE_BYTES>()
}

/// Who sent a message, for which run, and its place in the sender's stream.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Header {
    /// The run the message belongs to; receivers of other runs drop it.
    pub run_id: String,
    /// The sending process or actor, for example `actor-host3-2`.
    pub sender: String,
    /// Per-sender counter, starting anywhere and increasing by one per message, so that
    /// receivers can count gaps.
    pub sequence: u64,
}

impl Header {
    /// A header for message `sequence` of `sender` in run `run_id`.
    pub fn new(run_id: impl Into<String>, sender: impl Into<String>, sequence: u64) -> Self {
        Self {
            run_id: run_id.into(),
            sender: sender.into(),
            sequence,
        }
    }
}

/// A message that passed every check of [`decode`].
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded {
    /// Its header.
    pub header: Header,
    /// Its body.
    pub message: Message,
}

impl Decoded {
    /// The message's kind.
    pub fn kind(&self) -> MessageKind {
        self.message.kind()
    }
}

/// A message [`decode`] refused, with the sender when its header could be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("message from {} dropped: {reason}", sender.as_deref().unwrap_or("an unknown sender"))]
pub struct Dropped {
    /// The header's sender id (cut to 64 characters), if the header was readable.
    pub sender: Option<String>,
    /// Why it was dropped.
    pub reason: DropReason,
}

/// Why [`encode`] could not produce a message.
#[derive(Debug, thiserror::Error)]
pub enum EncodeError {
    /// The encoded message would exceed [`MAX_MESSAGE_BYTES`]; receivers would drop it.
    #[error(
        "{kind} message of {bytes} bytes exceeds the limit of {limit} bytes (send smaller weights or raise MAX_MESSAGE_BYTES on every role)"
    )]
    TooLarge {
        /// Kind of the message.
        kind: MessageKind,
        /// Its encoded size.
        bytes: usize,
        /// [`MAX_MESSAGE_BYTES`].
        limit: usize,
    },
    /// bincode refused the value.
    #[error("cannot encode {kind} message: {source} (a bug in garla-protocol's types: report it)")]
    Bincode {
        /// Kind of the message.
        kind: MessageKind,
        /// bincode's error.
        source: bincode::error::EncodeError,
    },
}

/// Encodes `message` in an envelope with `header`.
pub fn encode(header: &Header, message: &Message) -> Result<Vec<u8>, EncodeError> {
    let kind = message.kind();
    let mut out = Vec::with_capacity(256);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&SCHEMA_VERSION.to_le_bytes());
    out.push(kind.tag());
    append(&mut out, header, kind)?;
    append(&mut out, message, kind)?;
    if out.len() > MAX_MESSAGE_BYTES {
        return Err(EncodeError::TooLarge {
            kind,
            bytes: out.len(),
            limit: MAX_MESSAGE_BYTES,
        });
    }
    Ok(out)
}

/// Appends the bincode encoding of `value` to `out`.
fn append<T: Serialize>(
    out: &mut Vec<u8>,
    value: &T,
    kind: MessageKind,
) -> Result<(), EncodeError> {
    bincode::serde::encode_into_std_write(value, out, config())
        .map(|_| ())
        .map_err(|source| EncodeError::Bincode { kind, source })
}

/// Decodes and checks a message: envelope, run id, kind tag, dimensions and finiteness.
/// Whatever fails comes back as [`Dropped`]; nothing here panics on any input.
pub fn decode(bytes: &[u8], expect: &Expectation) -> Result<Decoded, Dropped> {
    let anonymous = |reason| Dropped {
        sender: None,
        reason,
    };
    let kind = read_prefix(bytes).map_err(anonymous)?;
    // Each kind its own limit: a hello or a Control of megabytes is not decoded.
    let limit = expect.max_bytes(kind);
    if bytes.len() > limit {
        return Err(anonymous(DropReason::TooLarge {
            bytes: bytes.len(),
            limit,
        }));
    }
    let (header, used) =
        bincode::serde::decode_from_slice::<Header, _>(&bytes[PREFIX_LEN..], config())
            .map_err(|e| anonymous(undecodable(format!("header: {e}"))))?;
    let sender = Some(clip(&header.sender));
    let dropped = |reason| Dropped {
        sender: sender.clone(),
        reason,
    };
    if !is_valid_sender_id(&header.sender) {
        return Err(anonymous(DropReason::Sender {
            found: clip(&header.sender),
            allowed: SENDER_ID_CHARS,
        }));
    }
    if header.run_id != expect.run_id {
        return Err(dropped(DropReason::RunId {
            found: clip(&header.run_id),
            expected: expect.run_id.clone(),
        }));
    }
    let body = &bytes[PREFIX_LEN + used..];
    let (message, used) = bincode::serde::decode_from_slice::<Message, _>(body, config())
        .map_err(|e| dropped(undecodable(format!("{kind} body: {e}"))))?;
    if used != body.len() {
        let trailing = body.len() - used;
        return Err(dropped(undecodable(format!(
            "{trailing} trailing bytes after the {kind} body"
        ))));
    }
    if message.kind() != kind {
        return Err(dropped(DropReason::Kind {
            expected: kind,
            found: message.kind(),
        }));
    }
    validate(&message, expect).map_err(dropped)?;
    Ok(Decoded { header, message })
}

/// [`decode`], also requiring the message to be of `kind` (the one its key carries).
pub fn decode_kind(
    bytes: &[u8],
    expect: &Expectation,
    kind: MessageKind,
) -> Result<Decoded, Dropped> {
    let decoded = decode(bytes, expect)?;
    if decoded.kind() != kind {
        return Err(Dropped {
            sender: Some(clip(&decoded.header.sender)),
            reason: DropReason::Kind {
                expected: kind,
                found: decoded.kind(),
            },
        });
    }
    Ok(decoded)
}

/// Checks size, magic, schema version and kind tag; returns the kind.
fn read_prefix(bytes: &[u8]) -> Result<MessageKind, DropReason> {
    if bytes.len() > MAX_MESSAGE_BYTES {
        return Err(DropReason::TooLarge {
            bytes: bytes.len(),
            limit: MAX_MESSAGE_BYTES,
        });
    }
    let magic = &bytes[..bytes.len().min(MAGIC.len())];
    if magic != &MAGIC[..magic.len()] {
        return Err(DropReason::Magic {
            found: magic.to_vec(),
            expected: MAGIC.to_vec(),
        });
    }
    if bytes.len() < PREFIX_LEN {
        return Err(undecodable(format!(
            "truncated: {} bytes, the envelope prefix alone is {PREFIX_LEN}",
            bytes.len()
        )));
    }
    let schema = u16::from_le_bytes([bytes[4], bytes[5]]);
    if schema != SCHEMA_VERSION {
        return Err(DropReason::Schema {
            found: schema,
            expected: SCHEMA_VERSION,
        });
    }
    MessageKind::from_tag(bytes[6])
        .ok_or_else(|| undecodable(format!("unknown message kind tag {}", bytes[6])))
}

/// [`DropReason::Decode`] with `detail`.
fn undecodable(detail: String) -> DropReason {
    DropReason::Decode { detail }
}
