//! The zenoh transport of garla: one session per process with explicit endpoints and no
//! multicast scouting, used the same way inside one process and across machines. Every
//! payload is a `garla-protocol` envelope; what fails to decode or validate is dropped,
//! counted by reason (and in the Prometheus metrics) and never handed on. Its security (TLS
//! with mutual authentication, logins, access control) is [`security`].

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use garla_protocol::{
    Decoded, DropCounter, Expectation, Header, Keys, Message, MessageKind, decode_kind, encode,
};
use serde::{Deserialize, Serialize};
use zenoh::Wait;
use zenoh::pubsub::Subscriber;
use zenoh::query::Queryable;

use crate::Metrics;

pub mod bench;
pub mod certs;
pub mod queue;
pub mod security;

/// Errors of the transport. Messages say what to check.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// The zenoh configuration was refused (a malformed endpoint, for example).
    #[error(
        "invalid zenoh setting `{key}` = {value}: {message}; endpoints look like tcp/HOST:PORT"
    )]
    Config {
        /// The zenoh config key.
        key: &'static str,
        /// The value given.
        value: String,
        /// zenoh's message.
        message: String,
    },
    /// The session could not be opened (the listen port is taken, or nothing answers at a
    /// connect endpoint).
    #[error(
        "cannot open the zenoh session ({mode:?}, listen {listen:?}, connect {connect:?}): {message}"
    )]
    Open {
        /// Session mode.
        mode: SessionMode,
        /// Listen endpoints.
        listen: Vec<String>,
        /// Connect endpoints.
        connect: Vec<String>,
        /// zenoh's message.
        message: String,
    },
    /// The run id cannot be used in key expressions.
    #[error(transparent)]
    RunId(#[from] garla_protocol::RunIdError),
    /// The sender id would be refused by every receiver.
    #[error(
        "sender id {0:?} cannot be used: an id is 1 to 64 of {chars} (pass another --name)",
        chars = garla_protocol::SENDER_ID_CHARS
    )]
    SenderId(String),
    /// The message could not be encoded.
    #[error(transparent)]
    Encode(#[from] garla_protocol::EncodeError),
    /// A zenoh operation failed.
    #[error("zenoh {operation} on `{key}` failed: {message}")]
    Zenoh {
        /// What was attempted.
        operation: &'static str,
        /// The key expression.
        key: String,
        /// zenoh's message.
        message: String,
    },
    /// The `[transport]` table or a file it names was refused.
    #[error(transparent)]
    Security(#[from] crate::SecurityError),
    /// A plain-text endpoint that other machines can reach, without `--insecure`.
    #[error(
        "refusing to {verb} {endpoint} in plain text: other machines can reach it, and anyone \
         who does can stop, pause or feed this run. Secure the run: `garla certs --out DIR \
         --learner HOST` writes the certificates and DIR/transport.toml, to pass with \
         --transport DIR/transport.toml or to add to the config (cluster/README.md, \"On a \
         shared network\"); or pass --insecure on a network you trust"
    )]
    Exposed {
        /// `listen on` or `connect to`.
        verb: &'static str,
        /// The endpoint as given.
        endpoint: String,
    },
    /// The session closed while waiting for a message.
    #[error("the zenoh session closed while waiting on `{key}`")]
    Closed {
        /// The key expression.
        key: String,
    },
}

/// The error of zenoh `operation` on `key`, keeping zenoh's message.
fn zenoh_error<E: std::fmt::Display>(
    operation: &'static str,
    key: &str,
) -> impl FnOnce(E) -> TransportError {
    let key = key.to_string();
    move |e| TransportError::Zenoh {
        operation,
        key,
        message: e.to_string(),
    }
}

/// The zenoh role of a process.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum SessionMode {
    /// Talks to other peers directly (the embedded single-process default).
    #[default]
    Peer,
    /// Routes for clients (the learner process of a cluster; no `zenohd` needed).
    Router,
    /// Connects to a router (actor processes of a cluster).
    Client,
}

/// Where a process's zenoh session listens and connects, as whom, and how it is secured.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct TransportConfig {
    /// The session's zenoh mode.
    pub mode: SessionMode,
    /// Endpoints to listen on, e.g. `tcp/0.0.0.0:7447` (which is `tls/0.0.0.0:7447` when
    /// `security` turns TLS on).
    pub listen: Vec<String>,
    /// Endpoints to connect to, e.g. `tcp/learner-host:7447`.
    pub connect: Vec<String>,
    /// The process's role: which identity of `security` it presents.
    pub role: crate::Role,
    /// The run config's `[transport]` table: TLS, logins, access control.
    pub security: crate::TransportSecurity,
    /// Allow plain-text endpoints that other machines can reach (the `--insecure` flag).
    /// Without it, a session with such an endpoint and no TLS is refused
    /// ([`TransportError::Exposed`]).
    pub insecure: bool,
}

/// zenoh's receive limit: the protocol's largest message plus room for zenoh's own framing
/// (key expression, encoding, attachments), so that a bigger one is dropped by zenoh before
/// it is reassembled, not after.
pub const ZENOH_MAX_MESSAGE_BYTES: usize = garla_protocol::MAX_MESSAGE_BYTES + (64 << 10);

impl TransportConfig {
    /// The zenoh config for run `keys`: the user's zenoh file if `[transport]` names one (or
    /// zenoh's defaults), then the endpoints given, multicast scouting off (it waits about
    /// 0.5 s per session and finds peers anywhere on the LAN), the receive size limit, and the
    /// TLS, login and access-control keys of `[transport]`.
    pub fn zenoh_config(&self, keys: &Keys) -> Result<ZenohSetup, TransportError> {
        self.check_exposure()?;
        let listen = self.security.endpoints(&self.listen)?;
        let connect = self.security.endpoints(&self.connect)?;
        let mut config = self.security.base_config()?;
        let quote = |v: &[String]| serde_json::to_string(v).expect("strings serialise");
        let mode = serde_json::to_string(&self.mode).expect("a mode serialises");
        let settings: [(&'static str, String); 6] = [
            ("mode", mode),
            ("scouting/multicast/enabled", "false".to_string()),
            ("scouting/gossip/enabled", "false".to_string()),
            ("listen/endpoints", quote(&listen)),
            ("connect/endpoints", quote(&connect)),
            (
                "transport/link/rx/max_message_size",
                ZENOH_MAX_MESSAGE_BYTES.to_string(),
            ),
        ];
        for (key, value) in settings {
            config
                .insert_json5(key, &value)
                .map_err(|e| TransportError::Config {
                    key,
                    value: value.clone(),
                    message: e.to_string(),
                })?;
        }
        let logins = self
            .security
            .apply(self.role, !self.listen.is_empty(), keys, &mut config)?;
        Ok(ZenohSetup { config, logins })
    }

    /// Refuses a plain-text endpoint other machines can reach unless [`Self::insecure`]:
    /// protected mode. With TLS on every endpoint is secured (and authenticated), so any is
    /// allowed.
    pub fn check_exposure(&self) -> Result<(), TransportError> {
        if self.security.tls() || self.insecure {
            return Ok(());
        }
        let given = self.listen.iter().map(|e| ("listen on", e));
        let given = given.chain(self.connect.iter().map(|e| ("connect to", e)));
        for (verb, endpoint) in given {
            if crate::exposure::is_network_endpoint(endpoint) {
                return Err(TransportError::Exposed {
                    verb,
                    endpoint: endpoint.clone(),
                });
            }
        }
        Ok(())
    }
}

/// A session's zenoh config, and what it reads when it opens (keep both until then).
#[derive(Debug)]
pub struct ZenohSetup {
    /// The config to open the session with.
    pub config: zenoh::Config,
    /// The learner's dictionary of admitted logins, if it made a copy without revoked ones.
    pub logins: security::AdmittedLogins,
}

/// One process's zenoh session for one run, stamping every message it sends with its sender
/// id and a sequence number.
#[derive(Debug)]
pub struct Transport {
    session: zenoh::Session,
    keys: Keys,
    sender: String,
    sequence: Arc<AtomicU64>,
    config: TransportConfig,
}

impl Transport {
    /// Opens the session of `config` for run `run_id`, as `sender`.
    pub async fn open(
        config: &TransportConfig,
        run_id: &str,
        sender: &str,
    ) -> Result<Self, TransportError> {
        let keys = Keys::new(run_id)?;
        if !garla_protocol::is_valid_sender_id(sender) {
            return Err(TransportError::SenderId(sender.to_string()));
        }
        let setup = config.zenoh_config(&keys)?;
        let session = zenoh::open(setup.config)
            .await
            .map_err(|e| TransportError::Open {
                mode: config.mode,
                listen: config.listen.clone(),
                connect: config.connect.clone(),
                message: e.to_string(),
            })?;
        let security = &config.security;
        if security.tls() || security.password_dictionary.is_some() {
            tracing::info!(
                identity = security.name(config.role),
                tls = security.tls(),
                logins = security.password_dictionary.is_some(),
                access_control = !config.listen.is_empty() && security.access_control_on(),
                admitted_actors = ?(!config.listen.is_empty()).then(|| security.admitted_actors()),
                revoked = ?security.revoked,
                "zenoh session secured"
            );
        }
        Ok(Transport {
            session,
            keys,
            sender: sender.to_string(),
            sequence: Arc::new(AtomicU64::new(first_sequence())),
            config: config.clone(),
        })
    }

    /// Counts, in `metrics`, every zenoh transport of this session that opens or closes
    /// (`garla_transports_{opened,closed}_total{peer}`), and logs each with the peer's id: how
    /// often a link drops and comes back, for as long as the session lives.
    pub async fn count_transports(&self, metrics: Metrics) -> Result<(), TransportError> {
        self.session
            .info()
            .transport_events_listener()
            .history(true)
            .callback(move |event| {
                let transport = event.transport();
                let peer = transport.zid().to_string();
                let opened = event.kind() == zenoh::sample::SampleKind::Put;
                if opened {
                    tracing::info!(%peer, whatami = %transport.whatami(), "zenoh transport opened");
                } else {
                    tracing::warn!(%peer, whatami = %transport.whatami(), "zenoh transport closed");
                }
                metrics.record_transport(&peer, opened);
            })
            .background()
            .await
            .map_err(zenoh_error("transport_events_listener", "(session)"))
    }

    /// The run's key expressions.
    pub fn keys(&self) -> &Keys {
        &self.keys
    }

    /// The config the session was opened with.
    pub fn config(&self) -> &TransportConfig {
        &self.config
    }

    /// The envelope bytes of `message`, with the next sequence number.
    pub fn envelope(&self, message: &Message) -> Result<Vec<u8>, TransportError> {
        Ok(self.numbered_envelope(message)?.bytes)
    }

    /// The envelope of `message` with the next sequence number, and that number (what the
    /// replay's receipt for an episode names).
    pub fn numbered_envelope(&self, message: &Message) -> Result<Numbered, TransportError> {
        let sequence = self.sequence.fetch_add(1, Ordering::Relaxed);
        let header = Header::new(self.keys.run_id(), self.sender.clone(), sequence);
        Ok(Numbered {
            sequence,
            bytes: encode(&header, message)?,
        })
    }

    /// What [`Transport::envelope`] does, as a value a zenoh callback can own.
    fn envelope_maker(
        &self,
    ) -> impl Fn(&Message) -> Result<Vec<u8>, TransportError> + Send + Sync + 'static {
        let sequence = Arc::clone(&self.sequence);
        let run_id = self.keys.run_id().to_string();
        let sender = self.sender.clone();
        move |message| {
            let header = Header::new(
                &run_id,
                sender.clone(),
                sequence.fetch_add(1, Ordering::Relaxed),
            );
            Ok(encode(&header, message)?)
        }
    }

    /// This process's sender id.
    pub fn sender(&self) -> &str {
        &self.sender
    }

    /// Publishes `message` on its kind's key.
    pub async fn publish(&self, message: &Message) -> Result<(), TransportError> {
        let bytes = self.envelope(message)?;
        self.put_bytes(message.kind(), bytes).await
    }

    /// Publishes raw bytes on a kind's key (used to send already-encoded envelopes, and by
    /// tests that send garbage).
    ///
    /// Episodes and control messages block under congestion rather than being dropped (zenoh
    /// drops puts by default): an episode must not vanish silently. Weights may be dropped: a
    /// newer version follows, and a slow receiver must not stall the learner.
    pub async fn put_bytes(&self, kind: MessageKind, bytes: Vec<u8>) -> Result<(), TransportError> {
        use zenoh::qos::CongestionControl;
        let key = self.keys.for_kind(kind);
        let congestion = match kind {
            // Receipts too: a lost one only costs a resend.
            MessageKind::PolicyWeights
            | MessageKind::ClassifierWeights
            | MessageKind::EpisodeAcks => CongestionControl::Drop,
            _ => CongestionControl::Block,
        };
        self.session
            .put(key, bytes)
            .congestion_control(congestion)
            .await
            .map_err(zenoh_error("put", key))
    }

    /// Subscribes to a kind's key; the inbox hands out only messages that decode and
    /// validate against `expect`. At most [`queue::Bound::of`] the kind waits for the reader:
    /// episodes then hold zenoh's receive task (and so their senders) until there is room,
    /// the other kinds drop their oldest (`garla_messages_dropped_total{reason="queue_full"}`).
    /// `garla_messages_received_total` counts every arrival, before the queue.
    pub async fn subscribe(
        &self,
        kind: MessageKind,
        expect: Expectation,
        drops: Arc<DropCounter>,
        metrics: Option<Metrics>,
    ) -> Result<Inbox, TransportError> {
        let key = self.keys.for_kind(kind).to_string();
        let queue = queue::SampleQueue::new(queue::Bound::of(kind));
        let guard = queue::CloseOnDrop(Arc::clone(&queue));
        let (queue_key, queue_metrics) = (key.clone(), metrics.clone());
        let subscriber = self
            .session
            .declare_subscriber(&key)
            .callback(move |sample| {
                if let Some(metrics) = &queue_metrics {
                    metrics.record_received(kind);
                }
                match guard.0.push(sample) {
                    queue::Pushed::Queued { dropped: 0 } => {}
                    queue::Pushed::Queued { dropped } => {
                        if let Some(metrics) = &queue_metrics {
                            for _ in 0..dropped {
                                metrics.record_drop("queue_full");
                            }
                        }
                        tracing::debug!(key = %queue_key, dropped, "subscription queue full: its oldest messages dropped");
                    }
                    queue::Pushed::Closed => {
                        tracing::debug!(key = %queue_key, "a message came after its inbox was dropped");
                    }
                }
            })
            .await
            .map_err(zenoh_error("declare_subscriber", &key))?;
        Ok(Inbox {
            _reader_gone: queue::CloseOnDrop(Arc::clone(&queue)),
            _subscriber: subscriber,
            queue,
            key,
            kind,
            expect,
            drops,
            metrics,
        })
    }

    /// Publishes `message` and keeps it as the latest of its kind, answered to every query
    /// on the kind's key (so a process joining later gets the current weights at once).
    pub async fn serve_latest(&self, kind: MessageKind) -> Result<LatestValue, TransportError> {
        let key = self.keys.for_kind(kind).to_string();
        let latest: Arc<Mutex<Option<Vec<u8>>>> = Arc::new(Mutex::new(None));
        let held = Arc::clone(&latest);
        let reply_key = key.clone();
        let queryable = self
            .session
            .declare_queryable(&key)
            .callback(move |query| {
                let bytes = held.lock().unwrap_or_else(|p| p.into_inner()).clone();
                if let Some(bytes) = bytes
                    && let Err(e) = query.reply(&reply_key, bytes).wait()
                {
                    tracing::warn!(key = %reply_key, error = %e, "could not answer a query for the latest value");
                }
            })
            .await
            .map_err(zenoh_error("declare_queryable", &key))?;
        Ok(LatestValue {
            kind,
            latest,
            _queryable: queryable,
        })
    }

    /// Answers every query on `kind`'s key with `answer(parameters)` (the query's selector
    /// parameters, `a=1;b=2`) while the returned queryable lives; `None` answers nothing. The
    /// answer is built on zenoh's thread: keep it short.
    pub async fn serve_queries(
        &self,
        kind: MessageKind,
        answer: impl Fn(&zenoh::query::Parameters<'_>) -> Option<Message> + Send + Sync + 'static,
    ) -> Result<Queryable<()>, TransportError> {
        let key = self.keys.for_kind(kind).to_string();
        let envelope = self.envelope_maker();
        let reply_key = key.clone();
        self.session
            .declare_queryable(&key)
            .callback(move |query| {
                let Some(message) = answer(query.parameters()) else {
                    return;
                };
                let bytes = match envelope(&message) {
                    Ok(bytes) => bytes,
                    Err(e) => {
                        tracing::warn!(key = %reply_key, error = %e, "could not encode an answer");
                        return;
                    }
                };
                if let Err(e) = query.reply(&reply_key, bytes).wait() {
                    tracing::warn!(key = %reply_key, error = %e, "could not answer a query");
                }
            })
            .await
            .map_err(zenoh_error("declare_queryable", &key))
    }

    /// Asks `kind`'s key with selector `parameters` (see [`Transport::serve_queries`]; empty:
    /// none); the first valid answer, `None` when none comes within `timeout`.
    pub async fn ask(
        &self,
        kind: MessageKind,
        parameters: &str,
        expect: &Expectation,
        timeout: Duration,
        drops: &DropCounter,
    ) -> Result<Option<Decoded>, TransportError> {
        let key = self.keys.for_kind(kind);
        let selector = match parameters {
            "" => key.to_string(),
            _ => format!("{key}?{parameters}"),
        };
        let replies = self
            .session
            .get(&selector)
            .timeout(timeout)
            .await
            .map_err(zenoh_error("get", key))?;
        while let Ok(reply) = replies.recv_async().await {
            let Ok(sample) = reply.result() else { continue };
            match decode_kind(&sample.payload().to_bytes(), expect, kind) {
                Ok(decoded) => return Ok(Some(decoded)),
                Err(dropped) => {
                    drops.record_dropped(&dropped);
                }
            }
        }
        Ok(None)
    }

    /// Asks the run for the latest message of `kind` (see [`Transport::serve_latest`]); `None`
    /// when nobody answers with a valid one within `timeout`.
    pub async fn fetch_latest(
        &self,
        kind: MessageKind,
        expect: &Expectation,
        timeout: Duration,
        drops: &DropCounter,
    ) -> Result<Option<Decoded>, TransportError> {
        self.ask(kind, "", expect, timeout, drops).await
    }
}

/// An encoded envelope and its sequence number.
#[derive(Debug, Clone)]
pub struct Numbered {
    /// The header's sequence number.
    pub sequence: u64,
    /// The envelope.
    pub bytes: Vec<u8>,
}

/// Where a session's sequence numbers start: the microseconds since 1970. A process that
/// restarts under the same sender id then numbers past its earlier life (unless it sent more
/// than a million messages a second), so the replay's record of stored episodes, kept by
/// sender and sequence, does not take its new episodes for resent old ones.
fn first_sequence() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

/// The latest message of one kind, answered to queries while this value lives.
pub struct LatestValue {
    kind: MessageKind,
    latest: Arc<Mutex<Option<Vec<u8>>>>,
    _queryable: Queryable<()>,
}

impl std::fmt::Debug for LatestValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LatestValue")
            .field("kind", &self.kind)
            .finish_non_exhaustive()
    }
}

impl LatestValue {
    /// Encodes `message`, keeps it as the latest, and publishes it.
    pub async fn publish(
        &self,
        transport: &Transport,
        message: &Message,
    ) -> Result<(), TransportError> {
        let bytes = transport.envelope(message)?;
        *self.latest.lock().unwrap_or_else(|p| p.into_inner()) = Some(bytes.clone());
        transport.put_bytes(self.kind, bytes).await
    }
}

/// Valid messages of one kind, in arrival order.
pub struct Inbox {
    /// Dropped first: closes `queue`, so a callback waiting for room returns.
    _reader_gone: queue::CloseOnDrop,
    /// Declared while the inbox lives; its callback fills `queue`.
    _subscriber: Subscriber<()>,
    queue: Arc<queue::SampleQueue>,
    key: String,
    kind: MessageKind,
    expect: Expectation,
    drops: Arc<DropCounter>,
    metrics: Option<Metrics>,
}

impl std::fmt::Debug for Inbox {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Inbox")
            .field("key", &self.key)
            .finish_non_exhaustive()
    }
}

impl Inbox {
    /// The next message that decodes and validates; the others are dropped and counted.
    pub async fn recv(&self) -> Result<Decoded, TransportError> {
        loop {
            let Some(sample) = self.queue.pop().await else {
                return Err(TransportError::Closed {
                    key: self.key.clone(),
                });
            };
            match decode_kind(&sample.payload().to_bytes(), &self.expect, self.kind) {
                Ok(decoded) => return Ok(decoded),
                Err(dropped) => {
                    self.drops.record_dropped(&dropped);
                    if let Some(metrics) = &self.metrics {
                        metrics.record_drop(dropped.reason.as_str());
                    }
                }
            }
        }
    }
}
