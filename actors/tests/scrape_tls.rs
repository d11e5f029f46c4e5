//! `/metrics` over HTTPS with basic auth (`[scrape]`), read by a real HTTPS client (ureq with
//! rustls) that trusts only the test's own CA: the right login gets the metrics, a wrong or
//! missing one a 401 (counted), a client that does not trust the CA fails its handshake
//! (counted), and with `client_ca` set a scraper without a certificate of that CA is refused.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use garla_actors::{Metrics, Role, ScrapeLimits, ScrapeSecurity, TransportSecurity};
use rcgen::{BasicConstraints, CertificateParams, DnType, IsCa, Issuer, KeyPair};
use ureq::tls::{Certificate, ClientCert, PrivateKey, RootCerts, TlsConfig};

/// A CA and two certificates it signed: a server's for 127.0.0.1 and a scraper's.
struct Pki {
    ca: PathBuf,
    server: (PathBuf, PathBuf),
    client: (String, String),
}

fn make_pki(dir: &Path) -> Pki {
    let ca_key = KeyPair::generate().unwrap();
    let mut ca = CertificateParams::new(Vec::<String>::new()).unwrap();
    ca.distinguished_name.push(DnType::CommonName, "test CA");
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    let ca_cert = ca.self_signed(&ca_key).unwrap();
    let issuer = Issuer::new(ca, ca_key);
    let signed = |names: Vec<String>, common: &str| {
        let key = KeyPair::generate().unwrap();
        let mut params = CertificateParams::new(names).unwrap();
        params.distinguished_name.push(DnType::CommonName, common);
        let cert = params.signed_by(&key, &issuer).unwrap();
        (cert.pem(), key.serialize_pem())
    };
    let write = |name: &str, text: &str| {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    };
    let (server_cert, server_key) = signed(vec!["127.0.0.1".into()], "metrics");
    Pki {
        ca: write("ca.pem", &ca_cert.pem()),
        server: (
            write("server.pem", &server_cert),
            write("server-key.pem", &server_key),
        ),
        client: signed(Vec::new(), "prometheus"),
    }
}

/// HTTPS with the server certificate of `pki`, nothing else asked.
fn https(pki: &Pki) -> ScrapeSecurity {
    ScrapeSecurity {
        tls: true,
        certificate: Some(pki.server.0.display().to_string()),
        key: Some(pki.server.1.display().to_string()),
        ..Default::default()
    }
}

/// An HTTPS agent trusting `ca_pem` (and presenting `client` if given).
fn agent(ca_pem: &[u8], client: Option<&(String, String)>) -> ureq::Agent {
    #[allow(deprecated)]
    let _ = rustls::crypto::ring::default_provider().install_default();
    let roots = RootCerts::Specific(Arc::new(vec![Certificate::from_pem(ca_pem).unwrap()]));
    let client = client.map(|(cert, key)| {
        ClientCert::new_with_certs(
            &[Certificate::from_pem(cert.as_bytes()).unwrap()],
            PrivateKey::from_pem(key.as_bytes()).unwrap(),
        )
    });
    ureq::Agent::config_builder()
        .tls_config(
            TlsConfig::builder()
                .root_certs(roots)
                .client_cert(client)
                .build(),
        )
        .http_status_as_error(false)
        .build()
        .new_agent()
}

fn basic(user: &str, password: &str) -> String {
    use base64::Engine;
    format!(
        "Basic {}",
        base64::engine::general_purpose::STANDARD.encode(format!("{user}:{password}"))
    )
}

fn serve(
    security: &ScrapeSecurity,
    metrics: &Metrics,
) -> (tokio::runtime::Runtime, garla_actors::MetricsServer) {
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let guard = security
        .load(Role::Learner, &TransportSecurity::default())
        .unwrap();
    let server = runtime
        .block_on(garla_actors::serve_metrics_with(
            "127.0.0.1:0",
            metrics.clone(),
            ScrapeLimits::default(),
            guard,
        ))
        .unwrap();
    (runtime, server)
}

#[test]
fn https_with_a_login_serves_only_the_right_user_and_counts_the_rest() {
    let tmp = tempfile::tempdir().unwrap();
    let pki = make_pki(tmp.path());
    let security = ScrapeSecurity {
        basic_auth_users: [(
            "prometheus".to_string(),
            bcrypt::hash("correct horse", 4).unwrap(),
        )]
        .into(),
        ..https(&pki)
    };
    let metrics = Metrics::new();
    metrics.policy_version.set(11);
    let (_runtime, server) = serve(&security, &metrics);
    let url = format!("https://{}/metrics", server.local_addr());
    let trusting = agent(&std::fs::read(&pki.ca).unwrap(), None);

    let mut ok = trusting
        .get(&url)
        .header("Authorization", &basic("prometheus", "correct horse"))
        .call()
        .unwrap();
    assert_eq!(ok.status(), 200);
    let body = ok.body_mut().read_to_string().unwrap();
    assert!(body.contains("garla_policy_version 11"), "{body}");

    for header in [
        None,
        Some(basic("prometheus", "wrong")),
        Some(basic("root", "correct horse")),
    ] {
        let mut request = trusting.get(&url);
        if let Some(h) = &header {
            request = request.header("Authorization", h);
        }
        let response = request.call().unwrap();
        assert_eq!(response.status(), 401, "{header:?}");
        assert!(
            response.headers().get("www-authenticate").is_some(),
            "a 401 names the scheme to use"
        );
    }
    assert_eq!(metrics.scrape_unauthorized.get(), 3);

    // Plain HTTP to the HTTPS port, and a client that does not trust the CA, both fail the
    // handshake; the endpoint goes on serving.
    let plain = ureq::get(&format!("http://{}/metrics", server.local_addr())).call();
    assert!(plain.is_err(), "plain HTTP got an answer: {plain:?}");
    let other = make_pki(&subdir(tmp.path(), "other"));
    let stranger = agent(&std::fs::read(&other.ca).unwrap(), None);
    assert!(
        stranger.get(&url).call().is_err(),
        "a client of another CA got through"
    );
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(5);
    while metrics.scrape_tls_failures.get() < 2 && std::time::Instant::now() < deadline {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert_eq!(metrics.scrape_tls_failures.get(), 2);
    let again = trusting
        .get(&url)
        .header("Authorization", &basic("prometheus", "correct horse"))
        .call()
        .unwrap();
    assert_eq!(again.status(), 200);
}

#[test]
fn with_a_client_ca_only_a_scraper_with_its_certificate_gets_in() {
    let tmp = tempfile::tempdir().unwrap();
    let pki = make_pki(tmp.path());
    let security = ScrapeSecurity {
        client_ca: Some(pki.ca.display().to_string()),
        ..https(&pki)
    };
    let metrics = Metrics::new();
    let (_runtime, server) = serve(&security, &metrics);
    let url = format!("https://{}/metrics", server.local_addr());
    let ca = std::fs::read(&pki.ca).unwrap();
    let with_certificate = agent(&ca, Some(&pki.client));
    assert_eq!(with_certificate.get(&url).call().unwrap().status(), 200);
    let without = agent(&ca, None);
    assert!(
        without.get(&url).call().is_err(),
        "no client certificate got in"
    );
    let other = make_pki(&subdir(tmp.path(), "other"));
    let foreign = agent(&ca, Some(&other.client));
    assert!(
        foreign.get(&url).call().is_err(),
        "a certificate of another CA got in"
    );
}

/// A new folder `name` under `dir`.
fn subdir(dir: &Path, name: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::create_dir_all(&path).unwrap();
    path
}
