//! Securing the `/metrics` endpoint on a shared network, from the config's `[scrape]` table,
//! the way Prometheus's exporters do it (their `web.config.file`): HTTPS with the process's
//! certificate, optionally requiring the scraper's own certificate (mutual TLS), and basic
//! authentication against bcrypt hashes of the users' passwords.
//!
//! A bcrypt check costs tens of milliseconds of CPU on purpose, so a stranger guessing
//! passwords could take a core from the run: checks run one at a time on a blocking thread,
//! and a credential that passed once is remembered (at most [`REMEMBERED_CREDENTIALS`]), so a
//! Prometheus server scraping every 15 s pays for one check in all.

use std::collections::{BTreeMap, HashSet};
use std::path::Path;
use std::sync::{Arc, Mutex};

use base64::Engine;
use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{CertificateDer, PrivateKeyDer};
use serde::{Deserialize, Serialize};
use tokio::sync::Semaphore;

use crate::{Role, TransportSecurity};

/// Credentials remembered after one successful check.
pub const REMEMBERED_CREDENTIALS: usize = 64;

/// The `[scrape]` table: who may read a process's `/metrics`. Everything is off by default
/// (plain HTTP, no login), as on a trusted network.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ScrapeSecurity {
    /// Serve HTTPS. The certificate is `certificate` if given, else the process's own
    /// `[transport]` identity (the learner's on the learner, the actors' on actor processes).
    pub tls: bool,
    /// PEM certificate to present instead of the transport identity's.
    pub certificate: Option<String>,
    /// PEM private key of `certificate`.
    pub key: Option<String>,
    /// PEM CA: when set, a scraper must present a certificate this CA signed (mutual TLS,
    /// the exporters' `RequireAndVerifyClientCert`). Needs `tls`.
    pub client_ca: Option<String>,
    /// Users who may scrape: name → bcrypt hash of the password (the exporters'
    /// `basic_auth_users`; `garla certs` writes one, `htpasswd -nBC 10 USER` makes more).
    /// Empty: no login is asked.
    pub basic_auth_users: BTreeMap<String, String>,
}

/// Errors of the `[scrape]` table and of the files it names.
#[derive(Debug, thiserror::Error)]
pub enum ScrapeSecurityError {
    /// A key is missing, malformed or contradicts another.
    #[error("scrape.{key}: {message}")]
    Invalid {
        /// The key, under `[scrape]`.
        key: String,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// A certificate or key file cannot be read or parsed.
    #[error(
        "{key} = {path:?}: {message}; paths are taken from the working directory, and \
         `garla certs --out DIR` makes the files"
    )]
    File {
        /// The config key that names the file.
        key: String,
        /// The path given.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// `/metrics` on an address other machines reach, without HTTPS and a login, and
    /// without `--insecure-metrics`.
    #[error(
        "refusing to serve /metrics on {addr} {missing}: other machines can reach it, and \
         anyone who does can read the run and hold the endpoint's connections. Bind it to \
         127.0.0.1, or secure it with the [scrape] table `garla certs` writes (tls = true and \
         basic_auth_users), or pass --insecure-metrics on a network you trust"
    )]
    Exposed {
        /// The address asked for.
        addr: String,
        /// What is missing: `over plain HTTP` or `without a login`.
        missing: &'static str,
    },
    /// rustls refused the certificate, key or CA.
    #[error("the metrics endpoint's TLS settings were refused: {0}")]
    Tls(String),
}

impl ScrapeSecurity {
    /// Checks the table on its own (the files are read when the endpoint starts).
    pub fn validate(&self) -> Result<(), ScrapeSecurityError> {
        let invalid = |key: &str, message: String| {
            Err(ScrapeSecurityError::Invalid {
                key: key.to_string(),
                message,
            })
        };
        if self.certificate.is_some() != self.key.is_some() {
            return invalid(
                if self.key.is_none() {
                    "key"
                } else {
                    "certificate"
                },
                "give both the certificate and its key, or neither (then the transport \
                 identity's are used)"
                    .into(),
            );
        }
        if !self.tls && (self.certificate.is_some() || self.client_ca.is_some()) {
            return invalid(
                "tls",
                "a certificate or client CA is given but scrape.tls is false: set it to true"
                    .into(),
            );
        }
        for (user, hash) in &self.basic_auth_users {
            if user.is_empty() || user.contains(':') || user.chars().any(char::is_control) {
                return invalid(
                    "basic_auth_users",
                    format!("user {user:?}: a user name is not empty and has no ':'"),
                );
            }
            if hash.parse::<bcrypt::HashParts>().is_err() {
                return invalid(
                    &format!("basic_auth_users.{user}"),
                    "not a bcrypt hash (it starts $2b$ or $2y$ and is 60 characters): make \
                     one with `htpasswd -nBC 10 USER`"
                        .into(),
                );
            }
        }
        Ok(())
    }

    /// Refuses to serve `/metrics` on `addr` (`HOST:PORT`) where other machines reach it
    /// unless the table asks for HTTPS and a login (a password or a client certificate), or
    /// `insecure` (the `--insecure-metrics` flag) says the network is trusted.
    pub fn check_exposure(&self, addr: &str, insecure: bool) -> Result<(), ScrapeSecurityError> {
        if insecure || crate::exposure::is_loopback_address(addr) {
            return Ok(());
        }
        let missing = if !self.tls {
            "over plain HTTP"
        } else if self.basic_auth_users.is_empty() && self.client_ca.is_none() {
            "without a login"
        } else {
            return Ok(());
        };
        Err(ScrapeSecurityError::Exposed {
            addr: addr.to_string(),
            missing,
        })
    }

    /// Reads the files and builds what the endpoint checks with, for a process of `role`
    /// secured by `transport`.
    pub fn load(
        &self,
        role: Role,
        transport: &TransportSecurity,
    ) -> Result<ScrapeGuard, ScrapeSecurityError> {
        self.validate()?;
        let tls = self
            .tls
            .then(|| self.acceptor(role, transport))
            .transpose()?;
        let auth = (!self.basic_auth_users.is_empty()).then(|| {
            Arc::new(BasicAuth {
                users: self.basic_auth_users.clone(),
                remembered: Mutex::new(HashSet::new()),
                checks: Semaphore::new(1),
            })
        });
        Ok(ScrapeGuard { tls, auth })
    }

    fn acceptor(
        &self,
        role: Role,
        transport: &TransportSecurity,
    ) -> Result<tokio_rustls::TlsAcceptor, ScrapeSecurityError> {
        let identity = transport.identity(role);
        let role_key = match role {
            Role::Learner => "transport.learner",
            Role::Actor => "transport.actor",
        };
        // Which table the certificate and key come from (named in errors).
        let (table, cert, key) = match (&self.certificate, &self.key) {
            (Some(c), Some(k)) => ("scrape", c, k),
            _ => match (&identity.certificate, &identity.key) {
                (Some(c), Some(k)) => (role_key, c, k),
                _ => {
                    return Err(ScrapeSecurityError::Invalid {
                        key: "tls".into(),
                        message: format!(
                            "HTTPS needs a certificate: set scrape.certificate and scrape.key, \
                             or {role_key}.certificate and .key (`garla certs` makes them)"
                        ),
                    });
                }
            },
        };
        let cert_key = format!("{table}.certificate");
        let chain = read_certificates(&cert_key, cert)?;
        let private = PrivateKeyDer::from_pem_file(key).map_err(|e| ScrapeSecurityError::File {
            key: format!("{table}.key"),
            path: key.clone(),
            message: format!("no PEM private key could be read ({e})"),
        })?;
        // ring, the provider zenoh's TLS links already (aws-lc-rs, rustls's default, would
        // add a C build); rustls deprecates it only for its lack of post-quantum key exchange.
        #[allow(deprecated)]
        let provider = Arc::new(rustls::crypto::ring::default_provider());
        let builder = rustls::ServerConfig::builder_with_provider(provider.clone())
            .with_safe_default_protocol_versions()
            .map_err(|e| ScrapeSecurityError::Tls(e.to_string()))?;
        let builder = match &self.client_ca {
            None => builder.with_no_client_auth(),
            Some(ca) => {
                let mut roots = rustls::RootCertStore::empty();
                for c in read_certificates("scrape.client_ca", ca)? {
                    roots
                        .add(c)
                        .map_err(|e| ScrapeSecurityError::Tls(format!("scrape.client_ca: {e}")))?;
                }
                let verifier = rustls::server::WebPkiClientVerifier::builder_with_provider(
                    roots.into(),
                    provider,
                )
                .build()
                .map_err(|e| ScrapeSecurityError::Tls(format!("scrape.client_ca: {e}")))?;
                builder.with_client_cert_verifier(verifier)
            }
        };
        let mut config = builder
            .with_single_cert(chain, private)
            .map_err(|e| ScrapeSecurityError::Tls(format!("{cert_key} and its key: {e}")))?;
        config.alpn_protocols = vec![b"http/1.1".to_vec()];
        Ok(tokio_rustls::TlsAcceptor::from(Arc::new(config)))
    }
}

/// Every certificate of a PEM file, refused if it holds none.
fn read_certificates(
    key: &str,
    path: &str,
) -> Result<Vec<CertificateDer<'static>>, ScrapeSecurityError> {
    let file_error = |message: String| ScrapeSecurityError::File {
        key: key.to_string(),
        path: path.to_string(),
        message,
    };
    if !Path::new(path).is_file() {
        return Err(file_error("no such file".into()));
    }
    let certificates = CertificateDer::pem_file_iter(path)
        .and_then(|all| all.collect::<Result<Vec<_>, _>>())
        .map_err(|e| file_error(format!("not a PEM certificate file ({e})")))?;
    if certificates.is_empty() {
        return Err(file_error("holds no PEM certificate".into()));
    }
    Ok(certificates)
}

/// What the endpoint checks a connection and a request with, built once from a
/// [`ScrapeSecurity`].
#[derive(Clone, Default)]
pub struct ScrapeGuard {
    /// Present when the endpoint serves HTTPS.
    pub(crate) tls: Option<tokio_rustls::TlsAcceptor>,
    /// Present when requests must log in.
    pub(crate) auth: Option<Arc<BasicAuth>>,
}

impl std::fmt::Debug for ScrapeGuard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ScrapeGuard")
            .field("tls", &self.tls.is_some())
            .field("basic_auth", &self.auth.is_some())
            .finish()
    }
}

impl ScrapeGuard {
    /// Plain HTTP, no login.
    pub fn open() -> Self {
        ScrapeGuard::default()
    }
}

/// Basic-auth users and the credentials that passed a check.
pub(crate) struct BasicAuth {
    users: BTreeMap<String, String>,
    /// `Authorization` header values that passed (bounded by [`REMEMBERED_CREDENTIALS`]).
    remembered: Mutex<HashSet<String>>,
    /// One bcrypt check at a time.
    checks: Semaphore,
}

impl BasicAuth {
    /// Whether an `Authorization` header value names a user and that user's password.
    pub(crate) async fn allows(self: &Arc<Self>, header: Option<&str>) -> bool {
        let Some(header) = header else {
            return false;
        };
        if self
            .remembered
            .lock()
            .expect("not poisoned")
            .contains(header)
        {
            return true;
        }
        let Some((user, password)) = decode_basic(header) else {
            return false;
        };
        let Ok(_turn) = self.checks.acquire().await else {
            return false;
        };
        let this = self.clone();
        let checked = tokio::task::spawn_blocking(move || {
            match this.users.get(&user) {
                Some(hash) => bcrypt::verify(&password, hash).unwrap_or(false),
                None => {
                    // The same work for an unknown user, so the time taken does not tell
                    // which users exist.
                    if let Some(hash) = this.users.values().next() {
                        let _ = bcrypt::verify(&password, hash);
                    }
                    false
                }
            }
        })
        .await
        .unwrap_or(false);
        if checked {
            let mut remembered = self.remembered.lock().expect("not poisoned");
            if remembered.len() < REMEMBERED_CREDENTIALS {
                remembered.insert(header.to_string());
            }
        }
        checked
    }
}

/// `Basic base64(user:password)` → (user, password).
fn decode_basic(header: &str) -> Option<(String, String)> {
    let (scheme, encoded) = header.trim().split_once(' ')?;
    if !scheme.eq_ignore_ascii_case("basic") {
        return None;
    }
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(encoded.trim())
        .ok()?;
    let text = String::from_utf8(bytes).ok()?;
    let (user, password) = text.split_once(':')?;
    Some((user.to_string(), password.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn basic(user: &str, password: &str) -> String {
        format!(
            "Basic {}",
            base64::engine::general_purpose::STANDARD.encode(format!("{user}:{password}"))
        )
    }

    #[test]
    fn a_header_decodes_to_its_user_and_password_and_junk_to_nothing() {
        assert_eq!(
            decode_basic(&basic("prometheus", "a:b c")),
            Some(("prometheus".into(), "a:b c".into()))
        );
        assert_eq!(decode_basic("Bearer abc"), None);
        assert_eq!(decode_basic("Basic !!!"), None);
        assert_eq!(decode_basic("Basic"), None);
    }

    #[test]
    fn metrics_other_machines_reach_need_https_and_a_login_or_the_flag() {
        let open = ScrapeSecurity::default();
        assert!(open.check_exposure("127.0.0.1:9100", false).is_ok());
        assert!(open.check_exposure("localhost:0", false).is_ok());
        let err = open.check_exposure("0.0.0.0:9100", false).unwrap_err();
        let message = err.to_string();
        for needle in [
            "0.0.0.0:9100 over plain HTTP",
            "--insecure-metrics",
            "[scrape]",
        ] {
            assert!(message.contains(needle), "{needle}: {message}");
        }
        assert!(open.check_exposure("0.0.0.0:9100", true).is_ok());
        let https_only = ScrapeSecurity {
            tls: true,
            ..Default::default()
        };
        let err = https_only.check_exposure("[::]:9100", false).unwrap_err();
        assert!(err.to_string().contains("without a login"), "{err}");
        let with_login = ScrapeSecurity {
            tls: true,
            basic_auth_users: [("prometheus".to_string(), "$2b$hash".to_string())].into(),
            ..Default::default()
        };
        assert!(with_login.check_exposure("0.0.0.0:9100", false).is_ok());
        let mutual_tls = ScrapeSecurity {
            tls: true,
            client_ca: Some("ca.pem".into()),
            ..Default::default()
        };
        assert!(mutual_tls.check_exposure("0.0.0.0:9100", false).is_ok());
    }

    #[test]
    fn the_table_refuses_what_cannot_work_naming_the_key() {
        let bad_hash = ScrapeSecurity {
            basic_auth_users: [("prometheus".to_string(), "secret".to_string())].into(),
            ..Default::default()
        };
        let err = bad_hash.validate().unwrap_err().to_string();
        assert!(err.contains("scrape.basic_auth_users.prometheus"), "{err}");
        assert!(err.contains("bcrypt"), "{err}");
        let half_pair = ScrapeSecurity {
            tls: true,
            certificate: Some("c.pem".into()),
            ..Default::default()
        };
        assert!(
            half_pair
                .validate()
                .unwrap_err()
                .to_string()
                .contains("scrape.key")
        );
        let ca_without_tls = ScrapeSecurity {
            client_ca: Some("ca.pem".into()),
            ..Default::default()
        };
        assert!(
            ca_without_tls
                .validate()
                .unwrap_err()
                .to_string()
                .contains("scrape.tls")
        );
        let no_certificate = ScrapeSecurity {
            tls: true,
            ..Default::default()
        };
        let err = no_certificate
            .load(Role::Actor, &TransportSecurity::default())
            .unwrap_err()
            .to_string();
        assert!(err.contains("transport.actor.certificate"), "{err}");
        let missing = ScrapeSecurity {
            tls: true,
            certificate: Some("/nonexistent/c.pem".into()),
            key: Some("/nonexistent/k.pem".into()),
            ..Default::default()
        };
        let err = missing
            .load(Role::Learner, &TransportSecurity::default())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("scrape.certificate") && err.contains("no such file"),
            "{err}"
        );
    }

    /// What one login check costs at the cost `garla certs` uses (10) and at bcrypt's
    /// default (12), a figure for the docs:
    /// `cargo test --workspace --lib -- --ignored bcrypt_check_time --nocapture`.
    #[test]
    #[ignore = "a benchmark: prints the time of one bcrypt check"]
    fn bcrypt_check_time() {
        for cost in [10, 12] {
            let hash = bcrypt::hash("correct horse", cost).unwrap();
            let mut times: Vec<f64> = (0..7)
                .map(|_| {
                    let t = std::time::Instant::now();
                    assert!(bcrypt::verify("correct horse", &hash).unwrap());
                    t.elapsed().as_secs_f64() * 1e3
                })
                .collect();
            times.sort_by(f64::total_cmp);
            eprintln!(
                "bcrypt verify at cost {cost}: median {:.1} ms (min {:.1}, max {:.1}) over 7",
                times[3], times[0], times[6]
            );
        }
    }

    #[tokio::test]
    async fn only_a_user_s_own_password_passes_and_a_pass_is_remembered() {
        let hash = bcrypt::hash("right horse", 4).unwrap();
        let guard = ScrapeSecurity {
            basic_auth_users: [("prometheus".to_string(), hash)].into(),
            ..Default::default()
        }
        .load(Role::Learner, &TransportSecurity::default())
        .unwrap();
        let auth = guard.auth.unwrap();
        assert!(!auth.allows(None).await);
        assert!(!auth.allows(Some(&basic("prometheus", "wrong"))).await);
        assert!(!auth.allows(Some(&basic("grafana", "right horse"))).await);
        assert!(auth.remembered.lock().unwrap().is_empty());
        assert!(auth.allows(Some(&basic("prometheus", "right horse"))).await);
        assert_eq!(auth.remembered.lock().unwrap().len(), 1);
        assert!(auth.allows(Some(&basic("prometheus", "right horse"))).await);
    }
}
