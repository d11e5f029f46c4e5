//! Securing a run's zenoh sessions on a shared network, from the config's `[transport]` table:
//! TLS with mutual authentication (every process presents a certificate signed by the run's
//! CA), user/password logins, and an access-control policy at the learner that lets each
//! identity put, subscribe and query only what its role needs. `garla certs` makes the files.
//!
//! Two roles per run: the learner (also `garla stop`) and the actors. The learner has one
//! identity; the actors share one (`garla-actor`) or each machine has its own (`garla certs
//! --actor NAME`), and the learner admits the names of `transport.actors` but not those of
//! `transport.revoked`. An identity's `name` is both its certificate's common name and its
//! login user, which is how the learner's access control tells them apart.

use std::path::Path;

use garla_protocol::Keys;
use serde::{Deserialize, Serialize};

/// The role a process plays on the network: it picks the identity the process presents and
/// the files it reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Role {
    /// The learner (and `garla train`, and `garla stop`): may put weights and control.
    #[default]
    Learner,
    /// An actor process: may put episodes and hello, and read weights and control.
    Actor,
}

impl Role {
    fn key(self) -> &'static str {
        match self {
            Role::Learner => "learner",
            Role::Actor => "actor",
        }
    }

    /// The identity name of the role when the config gives none.
    pub fn default_name(self) -> &'static str {
        match self {
            Role::Learner => "garla-learner",
            Role::Actor => "garla-actor",
        }
    }
}

/// Errors of the `[transport]` table and of the files it names.
#[derive(Debug, thiserror::Error)]
pub enum SecurityError {
    /// A key is missing or contradicts another.
    #[error("transport.{key}: {message}")]
    Invalid {
        /// The key, under `[transport]`.
        key: String,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// A file the process needs cannot be read.
    #[error(
        "transport.{key} = {path:?}: cannot read it ({source}); paths are taken from the working \
         directory, and `garla certs --out DIR` makes the files"
    )]
    File {
        /// The key, under `[transport]`.
        key: String,
        /// The path given.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// zenoh refused a setting (or the user's own zenoh file).
    #[error("zenoh refused {what}: {message}")]
    Zenoh {
        /// The setting or file.
        what: String,
        /// zenoh's message.
        message: String,
    },
}

/// One identity of a run: its name and the files that prove it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Identity {
    /// The certificate's common name and the login user (default: `garla-learner` for the
    /// learner, `garla-actor` for the actors, the names `garla certs` gives).
    pub name: Option<String>,
    /// PEM certificate, signed by `root_ca` (needed when TLS is on).
    pub certificate: Option<String>,
    /// PEM private key of the certificate (needed when TLS is on; keep it private).
    pub key: Option<String>,
    /// File holding the identity's password (needed when `password_dictionary` is set).
    pub password_file: Option<String>,
}

/// The secure link a `tcp/HOST:PORT` endpoint becomes when TLS is on: both use the same
/// certificates (zenoh's `transport/link/tls` keys) and the same access control.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum SecureLink {
    /// TLS over TCP (`tls/HOST:PORT`). zenoh 1.10's TLS link drops and reopens every few
    /// minutes under load (docs/benchmarks.md, "Link reopenings"), so it is not the default.
    Tls,
    /// QUIC over UDP (`quic/HOST:PORT`; quinn), TLS 1.3 inside: the default, the secure link
    /// that held for 10 minutes with 2 actor processes. Open the UDP port in a firewall.
    #[default]
    Quic,
}

impl SecureLink {
    /// The endpoint prefix of the link.
    pub fn name(self) -> &'static str {
        match self {
            SecureLink::Tls => "tls",
            SecureLink::Quic => "quic",
        }
    }
}

/// The `[transport]` table: how a run's sessions authenticate and what each identity may do.
/// Everything is off by default (the embedded run and a trusted network need none of it).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct TransportSecurity {
    /// PEM certificate of the run's CA. When set, every session is TLS (`tls/HOST:PORT`
    /// endpoints) and every process must present a certificate this CA signed.
    pub root_ca: Option<String>,
    /// What a `tcp/HOST:PORT` endpoint becomes when TLS is on: `quic` (default) or `tls`.
    pub link: SecureLink,
    /// File of `user:password` lines the learner accepts. When set, every process that
    /// connects to the learner must log in as its identity's name.
    pub password_dictionary: Option<String>,
    /// The learner's access control: on by default whenever TLS or passwords are (it tells
    /// identities apart by them). `false` turns it off; `true` without either is refused.
    pub access_control: Option<bool>,
    /// A zenoh json5 config of your own (for example with other link or queue settings);
    /// garla's keys are set over it.
    pub zenoh_config: Option<String>,
    /// The learner's identity (`garla learner`, `garla train`, `garla stop`).
    pub learner: Identity,
    /// This actor process's identity (`garla actor`): the actors' shared one, or this
    /// machine's own (`garla certs --actor NAME` writes its table).
    pub actor: Identity,
    /// The actor identities the learner admits (each machine's `[transport.actor] name`).
    /// Empty (the default): `actor.name` alone, the identity all actors share.
    pub actors: Vec<String>,
    /// Identities the learner refuses although their certificates are valid: a stolen or
    /// retired machine's. Their logins are taken out of the dictionary the learner accepts
    /// (so their sessions do not open) and out of the access control. Restart (resume) the
    /// learner for a change to take effect; nothing needs re-keying.
    pub revoked: Vec<String>,
}

/// Every message kind zenoh's access control knows (the learner identity may do all of them).
const ALL_MESSAGES: [&str; 9] = [
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "declare_queryable",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
];

impl TransportSecurity {
    /// Whether sessions use TLS.
    pub fn tls(&self) -> bool {
        self.root_ca.is_some()
    }

    /// Whether the learner enforces the access-control policy.
    pub fn access_control_on(&self) -> bool {
        self.access_control
            .unwrap_or(self.tls() || self.password_dictionary.is_some())
    }

    /// The identity of `role`.
    pub fn identity(&self, role: Role) -> &Identity {
        match role {
            Role::Learner => &self.learner,
            Role::Actor => &self.actor,
        }
    }

    /// The identity name of `role`.
    pub fn name(&self, role: Role) -> &str {
        self.identity(role)
            .name
            .as_deref()
            .unwrap_or(role.default_name())
    }

    /// Checks the table as a whole (each process checks its own files when it opens).
    pub fn validate(&self) -> Result<(), SecurityError> {
        let invalid = |key: String, message: String| Err(SecurityError::Invalid { key, message });
        for role in [Role::Learner, Role::Actor] {
            let id = self.identity(role);
            let key = role.key();
            check_name(&format!("{key}.name"), self.name(role))?;
            if self.tls() {
                for (field, value) in [("certificate", &id.certificate), ("key", &id.key)] {
                    if value.is_none() {
                        return invalid(
                            format!("{key}.{field}"),
                            "TLS is on (transport.root_ca is set), so every identity needs a \
                             certificate and its key: `garla certs --out DIR` makes them"
                                .into(),
                        );
                    }
                }
            }
            if self.password_dictionary.is_some() && id.password_file.is_none() {
                return invalid(
                    format!("{key}.password_file"),
                    "passwords are on (transport.password_dictionary is set), so every \
                     identity needs one: `garla certs --out DIR` makes them"
                        .into(),
                );
            }
        }
        if self.access_control == Some(true) && !self.tls() && self.password_dictionary.is_none() {
            return invalid(
                "access_control".into(),
                "access control tells identities apart by their certificates or logins: set \
                 transport.root_ca or transport.password_dictionary too"
                    .into(),
            );
        }
        let learner = self.name(Role::Learner);
        for (key, names) in [("actors", &self.actors), ("revoked", &self.revoked)] {
            for name in names {
                check_name(key, name)?;
                if name == learner {
                    return invalid(
                        key.into(),
                        format!(
                            "{name:?} is the learner's identity, not an actor's; a leaked \
                             learner key needs a new set (`garla certs --force`)"
                        ),
                    );
                }
            }
        }
        if self.name(Role::Learner) == self.name(Role::Actor) && self.access_control_on() {
            return invalid(
                "actor.name".into(),
                format!(
                    "the learner and the actors are both {:?}: access control cannot tell them \
                     apart; give them different names",
                    self.name(Role::Actor)
                ),
            );
        }
        Ok(())
    }

    /// The actor identities the learner admits: `actors` (or `actor.name` when it is empty)
    /// without the revoked ones.
    pub fn admitted_actors(&self) -> Vec<&str> {
        let listed: Vec<&str> = if self.actors.is_empty() {
            vec![self.name(Role::Actor)]
        } else {
            self.actors.iter().map(String::as_str).collect()
        };
        listed
            .into_iter()
            .filter(|name| !self.revoked.iter().any(|r| r == name))
            .collect()
    }

    /// The endpoints a session uses for `given`: with TLS on, `tcp/HOST:PORT` becomes
    /// `quic/HOST:PORT` (or `tls/HOST:PORT` with `link = "tls"`; so launchers and job
    /// scripts need not know), `tls/` and `quic/` are kept, and any other link is refused (a
    /// plain listener would let anyone in); with TLS off, a `tls/` or `quic/` endpoint is
    /// refused, since there is no certificate to present.
    pub fn endpoints(&self, given: &[String]) -> Result<Vec<String>, SecurityError> {
        given
            .iter()
            .map(|endpoint| {
                let refuse = |fix: &str| SecurityError::Invalid {
                    key: "root_ca".into(),
                    message: format!("endpoint {endpoint:?} refused: {fix}"),
                };
                match (self.tls(), endpoint.split_once('/')) {
                    (true, Some(("tls" | "quic", _))) => Ok(endpoint.clone()),
                    (true, Some(("tcp", address))) => Ok(format!("{}/{address}", self.link.name())),
                    (true, _) => Err(refuse("TLS is on: write tls/HOST:PORT or quic/HOST:PORT")),
                    (false, Some(("tls" | "quic", _))) => Err(refuse(
                        "TLS is off: write tcp/HOST:PORT, or set transport.root_ca and the \
                         certificates (`garla certs`)",
                    )),
                    (false, _) => Ok(endpoint.clone()),
                }
            })
            .collect()
    }

    /// The zenoh config to start from: the user's own file, or zenoh's defaults.
    pub fn base_config(&self) -> Result<zenoh::Config, SecurityError> {
        match &self.zenoh_config {
            None => Ok(zenoh::Config::default()),
            Some(path) => {
                std::fs::metadata(path).map_err(file_error("zenoh_config", path))?;
                zenoh::Config::from_file(path).map_err(|e| SecurityError::Zenoh {
                    what: format!("transport.zenoh_config = {path:?}"),
                    message: e.to_string(),
                })
            }
        }
    }

    /// Sets the TLS, login and access-control keys of `role` in `config`. `listens` says
    /// whether the process accepts sessions (only then does it read the password dictionary
    /// and enforce access control). Keep what it returns until the session has opened.
    pub fn apply(
        &self,
        role: Role,
        listens: bool,
        keys: &Keys,
        config: &mut zenoh::Config,
    ) -> Result<AdmittedLogins, SecurityError> {
        let id = self.identity(role);
        if role == Role::Actor && self.revoked.iter().any(|r| r == self.name(role)) {
            return Err(SecurityError::Invalid {
                key: "actor.name".into(),
                message: format!(
                    "{:?} is in transport.revoked: the learner refuses this identity; ask \
                     the operator for a new one (`garla certs --out DIR --actor NAME`)",
                    self.name(role)
                ),
            });
        }
        let mut admitted = AdmittedLogins { _filtered: None };
        let mut settings: Vec<(String, String)> = Vec::new();
        if let Some(ca) = &self.root_ca {
            let cert: &String = id.certificate.as_ref().unwrap_or(ca);
            let key: &String = id.key.as_ref().unwrap_or(ca);
            check_readable("root_ca", ca)?;
            check_readable(&format!("{}.certificate", role.key()), cert)?;
            check_readable(&format!("{}.key", role.key()), key)?;
            let tls = "transport/link/tls";
            for (k, v) in [
                ("root_ca_certificate", ca),
                ("listen_certificate", cert),
                ("listen_private_key", key),
                ("connect_certificate", cert),
                ("connect_private_key", key),
            ] {
                settings.push((format!("{tls}/{k}"), json_string(v)));
            }
            settings.push((format!("{tls}/enable_mtls"), "true".into()));
            settings.push((format!("{tls}/verify_name_on_connect"), "true".into()));
            // No plain link can be opened or accepted beside the secure ones.
            let protocols = "[\"tls\", \"quic\"]";
            settings.push(("transport/link/protocols".into(), protocols.into()));
        }
        if self.password_dictionary.is_some() {
            let file = id.password_file.as_deref().unwrap_or_default();
            let key = format!("{}.password_file", role.key());
            let password = std::fs::read_to_string(file).map_err(file_error(&key, file))?;
            let password = password.trim_end_matches(['\n', '\r']);
            if password.is_empty() {
                return Err(SecurityError::Invalid {
                    key,
                    message: format!("{file:?} is empty: the password is its first line"),
                });
            }
            let usrpwd = "transport/auth/usrpwd";
            settings.push((format!("{usrpwd}/user"), json_string(self.name(role))));
            settings.push((format!("{usrpwd}/password"), json_string(password)));
            if listens {
                let dict = self.password_dictionary.as_deref().unwrap_or_default();
                let dict = match self.without_revoked(dict)? {
                    None => dict.to_string(),
                    Some(filtered) => {
                        let path = filtered.to_string_lossy().into_owned();
                        admitted._filtered = Some(filtered);
                        path
                    }
                };
                settings.push((format!("{usrpwd}/dictionary_file"), json_string(&dict)));
            }
        }
        if listens && self.access_control_on() {
            settings.push(("access_control".into(), self.access_policy(keys)));
        }
        for (key, value) in settings {
            config
                .insert_json5(&key, &value)
                .map_err(|e| SecurityError::Zenoh {
                    what: format!("`{key}`"),
                    message: e.to_string(),
                })?;
        }
        Ok(admitted)
    }

    /// A private copy of the password dictionary `path` without the revoked logins, or `None`
    /// when nothing is revoked (zenoh then reads `path` itself).
    fn without_revoked(&self, path: &str) -> Result<Option<tempfile::TempPath>, SecurityError> {
        let text =
            std::fs::read_to_string(path).map_err(file_error("password_dictionary", path))?;
        if self.revoked.is_empty() {
            return Ok(None);
        }
        let kept: String = text
            .lines()
            .filter(|line| {
                let user = line.split_once(':').map_or(*line, |(user, _)| user);
                !self.revoked.iter().any(|r| r == user)
            })
            .map(|line| format!("{line}\n"))
            .collect();
        let write_error = |source| SecurityError::File {
            key: "password_dictionary".into(),
            path: format!("{path} (its copy without the revoked logins)"),
            source,
        };
        // tempfile creates it readable by its owner only.
        let mut file = tempfile::NamedTempFile::new().map_err(write_error)?;
        std::io::Write::write_all(&mut file, kept.as_bytes()).map_err(write_error)?;
        Ok(Some(file.into_temp_path()))
    }

    /// The learner's access-control policy (zenoh's `access_control` json): everything is
    /// denied that is not allowed here. The learner identity may do anything under the run's
    /// keys; each admitted actor identity ([`Self::admitted_actors`]) may put episodes and
    /// hello, subscribe to and query the weights and subscribe to control and the episode
    /// receipts, and receive those; nothing else may declare a queryable (serve weights) or
    /// put weights or control. Each actor is a subject of its own, so that a certificate and
    /// a login count only together (zenoh matches every pairing of a subject's names).
    pub fn access_policy(&self, keys: &Keys) -> String {
        let subject = |id: &str, name: &str| {
            let mut s = serde_json::json!({ "id": id });
            if self.tls() {
                s["cert_common_names"] = serde_json::json!([name]);
            }
            if self.password_dictionary.is_some() {
                s["usernames"] = serde_json::json!([name]);
            }
            s
        };
        let rule = |id: &str, messages: &[&str], flows: &[&str], key_exprs: &[&str]| {
            serde_json::json!({
                "id": id,
                "permission": "allow",
                "messages": messages,
                "flows": flows,
                "key_exprs": key_exprs,
            })
        };
        let [policy, classifier] = [keys.policy_weights(), keys.classifier_weights()];
        let from_learner = [policy, classifier, keys.control(), keys.acks()];
        // The weights, the learner's hello (its task and candidate set), and the
        // deterministic schedule's tickets.
        let asked = [policy, classifier, keys.hello(), keys.schedule()];
        let answered = [
            policy,
            classifier,
            keys.control(),
            keys.acks(),
            keys.hello(),
            keys.schedule(),
        ];
        let rules = [
            rule(
                "learner-anything",
                &ALL_MESSAGES,
                &["ingress", "egress"],
                &[keys.all()],
            ),
            rule(
                "actor-sends",
                &["put"],
                &["ingress"],
                &[keys.episodes(), keys.hello()],
            ),
            rule(
                "actor-listens",
                &["declare_subscriber"],
                &["ingress"],
                &from_learner,
            ),
            rule("actor-asks", &["query"], &["ingress"], &asked),
            rule("actor-receives", &["put", "reply"], &["egress"], &answered),
            // What the actors' sessions learn of the learner's subscribers and queryables
            // (so that their puts and queries are routed at all).
            rule(
                "actor-sees-routes",
                &["declare_subscriber", "declare_queryable"],
                &["egress"],
                &[keys.all()],
            ),
        ];
        let actors: Vec<(String, &str)> = self
            .admitted_actors()
            .into_iter()
            .map(|name| (format!("actor-{name}"), name))
            .collect();
        let mut subjects = vec![subject("learner", self.name(Role::Learner))];
        subjects.extend(actors.iter().map(|(id, name)| subject(id, name)));
        let mut policies = vec![serde_json::json!(
            { "id": "learner", "rules": ["learner-anything"], "subjects": ["learner"] }
        )];
        // zenoh refuses a policy without subjects: with every actor revoked, none is written.
        if !actors.is_empty() {
            let ids: Vec<&str> = actors.iter().map(|(id, _)| id.as_str()).collect();
            policies.push(serde_json::json!({
                "id": "actor",
                "rules": [
                    "actor-sends",
                    "actor-listens",
                    "actor-asks",
                    "actor-receives",
                    "actor-sees-routes",
                ],
                "subjects": ids,
            }));
        }
        serde_json::json!({
            "enabled": true,
            "default_permission": "deny",
            "rules": rules,
            "subjects": subjects,
            "policies": policies,
        })
        .to_string()
    }
}

/// What [`TransportSecurity::apply`] made for the session to read when it opens: the
/// learner's copy of the password dictionary without the revoked logins (deleted when this
/// is dropped).
#[derive(Debug)]
pub struct AdmittedLogins {
    _filtered: Option<tempfile::TempPath>,
}

/// Refuses a `name` (at `transport.<key>`) that cannot be a certificate's common name and a
/// login.
pub(crate) fn check_name(key: &str, name: &str) -> Result<(), SecurityError> {
    let good = |c: char| c.is_ascii_alphanumeric() || "-_.@".contains(c);
    if name.is_empty() || name.len() > 64 || !name.chars().all(good) {
        return Err(SecurityError::Invalid {
            key: key.into(),
            message: format!(
                "{name:?} cannot be a certificate name and login: use 1 to 64 of ASCII \
                 letters, digits and - _ . @"
            ),
        });
    }
    Ok(())
}

fn check_readable(key: &str, path: &str) -> Result<(), SecurityError> {
    std::fs::File::open(Path::new(path))
        .map(drop)
        .map_err(file_error(key, path))
}

/// The [`SecurityError::File`] of `transport.<key> = path`.
fn file_error(key: &str, path: &str) -> impl FnOnce(std::io::Error) -> SecurityError {
    let (key, path) = (key.to_string(), path.to_string());
    move |source| SecurityError::File { key, path, source }
}

fn json_string(s: &str) -> String {
    serde_json::to_string(s).expect("a string")
}

#[cfg(test)]
#[path = "security_tests.rs"]
mod tests;
