//! `garla certs`: everything a run needs to be secured on a shared network, in one folder: a
//! fresh CA, the learner's and the actors' certificates (signed by it, named by the
//! identities' common names), their passwords and the learner's password dictionary, and
//! the `[transport]` table that names them. `--actor NAME` gives an actor machine an
//! identity of its own, so that one stolen machine can be shut out (`transport.revoked`)
//! without re-keying the others: it signs with the CA key the set keeps (`ca-key.pem`, to be
//! kept on the operator's machine only).

use std::io::Write;
use std::path::{Path, PathBuf};

use rand::Rng;
use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair,
    KeyUsagePurpose,
};

/// What `garla certs` makes (its command-line options).
#[derive(Debug, clap::Args)]
pub struct CertsOptions {
    /// The folder of the set (created; files already there are refused unless --force).
    #[arg(long)]
    pub out: PathBuf,
    /// The learner's host name or IP address as the actors reach it (repeat for more): the
    /// learner certificate's subject alternative names. Makes a new set; without it,
    /// `--actor` adds to the set already in --out.
    #[arg(long = "learner")]
    pub learner_hosts: Vec<String>,
    /// An identity of its own for the actor machine NAME (repeat for more): its certificate,
    /// key and password in OUT/actors/, its login in passwords.txt, its name in
    /// transport.toml's `actors`, and OUT/actors/NAME.toml, the table that machine's
    /// `garla actor --transport` takes.
    #[arg(long = "actor", value_name = "NAME")]
    pub actors: Vec<String>,
    /// Days the certificates are valid.
    #[arg(long, default_value_t = 365)]
    pub days: u32,
    /// Replace the files of an earlier set (or of an actor identity) in the folder.
    #[arg(long)]
    pub force: bool,
}

/// Why `garla certs` could not make the folder.
#[derive(Debug, thiserror::Error)]
pub enum CertsError {
    /// An option is missing or out of range.
    #[error("{0}")]
    Options(String),
    /// The folder holds a set already.
    #[error(
        "{0} exists already: give another --out folder, or --force to replace the whole set \
         (the processes using the old one must then get the new one)"
    )]
    Exists(String),
    /// `--actor` without `--learner`, and the folder holds no set to add to.
    #[error(
        "cannot add an actor identity to {dir}: {file} is missing ({source}); make the set \
         first (`garla certs --out {dir} --learner HOST`), or give --learner to make it now"
    )]
    NoSet {
        /// The folder given.
        dir: String,
        /// The file of the set that could not be read.
        file: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The set's own files do not parse.
    #[error("{file} is not what `garla certs` wrote: {message}")]
    Damaged {
        /// The file.
        file: String,
        /// What is wrong with it.
        message: String,
    },
    /// A file or the folder could not be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file or folder.
        path: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A key or certificate could not be made (a host name rcgen refuses, for example).
    #[error("cannot make the certificates (--learner {hosts:?}): {source}")]
    Certificate {
        /// The learner hosts given.
        hosts: Vec<String>,
        /// rcgen's error.
        #[source]
        source: rcgen::Error,
    },
    /// The Prometheus login's hash could not be made.
    #[error("cannot hash the scrape password: {0}")]
    Hash(#[from] bcrypt::BcryptError),
    /// The clock is before 1970.
    #[error("this machine's clock is before 1970: {0}")]
    Clock(#[from] std::time::SystemTimeError),
}

/// The learner's and the actors' names: the certificates' common names and the logins (the
/// defaults of `[transport.learner]` and `[transport.actor]`).
const NAMES: [(&str, &str); 2] = [("learner", "garla-learner"), ("actor", "garla-actor")];

/// The common name of every set's CA.
const CA_NAME: &str = "garla run CA";

/// The files of a set (`actors/` beside them holds the machines' own identities).
const SET_FILES: [&str; 12] = [
    "ca.pem",
    "ca-key.pem",
    "learner.pem",
    "learner-key.pem",
    "learner.password",
    "actor.pem",
    "actor-key.pem",
    "actor.password",
    "passwords.txt",
    "scrape.password",
    "prometheus-tls.yml",
    "transport.toml",
];

/// Makes a new set (with `--learner`) and adds the `--actor` identities to it (or to the set
/// already in the folder); returns the `[transport]` table to add to the learner's config (a
/// new set) or the tables of the machines added.
pub fn run(options: &CertsOptions) -> Result<String, CertsError> {
    if options.learner_hosts.is_empty() && options.actors.is_empty() {
        return Err(CertsError::Options(
            "give the learner's host name or address (--learner HOST, as the actors reach it) \
             to make a set, or --actor NAME to add a machine's identity to the set in --out"
                .into(),
        ));
    }
    if options.days == 0 {
        return Err(CertsError::Options("--days must be at least 1".into()));
    }
    for name in &options.actors {
        crate::transport::security::check_name("--actor", name)
            .map_err(|e| CertsError::Options(e.to_string()))?;
        if NAMES.iter().any(|(_, n)| n == name) {
            return Err(CertsError::Options(format!(
                "--actor {name}: the set has that identity already; give the machine a name \
                 of its own (its host name, say)"
            )));
        }
    }
    let out = &options.out;
    std::fs::create_dir_all(out).map_err(write_error(out))?;
    let mut made = String::new();
    if !options.learner_hosts.is_empty() {
        made = new_set(options)?;
    }
    if !options.actors.is_empty() {
        let tables = add_actors(options)?;
        if made.is_empty() {
            made = tables;
        } else {
            // The learner's table, with the new names admitted.
            made = std::fs::read_to_string(out.join("transport.toml"))
                .map_err(write_error(&out.join("transport.toml")))?;
        }
    }
    Ok(made)
}

/// Writes a new set into `options.out`; returns its `[transport]` table.
fn new_set(options: &CertsOptions) -> Result<String, CertsError> {
    let out = &options.out;
    if let Some(f) = SET_FILES.iter().find(|f| out.join(f).exists())
        && !options.force
    {
        return Err(CertsError::Exists(out.join(f).display().to_string()));
    }
    let cert_error = |source| CertsError::Certificate {
        hosts: options.learner_hosts.clone(),
        source,
    };
    let ca_key = KeyPair::generate().map_err(cert_error)?;
    let mut ca = CertificateParams::new(Vec::<String>::new()).map_err(cert_error)?;
    ca.distinguished_name.push(DnType::CommonName, CA_NAME);
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    set_validity(&mut ca, options.days)?;
    let ca_cert = ca.self_signed(&ca_key).map_err(cert_error)?;
    write(out, "ca.pem", &ca_cert.pem(), false)?;
    write(out, "ca-key.pem", &ca_key.serialize_pem(), true)?;
    let issuer = Issuer::new(ca, ca_key);

    let mut dictionary = String::new();
    for (role, name) in NAMES {
        // The learner listens (server) and may connect (client: `garla stop`, a router);
        // the actors only connect. Names are checked on the learner's certificate only
        // (zenoh), and on each process's certificate when Prometheus scrapes its HTTPS
        // /metrics (with `server_name` set to the identity's name, which every certificate
        // also carries, since actors run on hosts not known here).
        let mut hosts = vec![name.to_string()];
        if role == "learner" {
            hosts.extend(options.learner_hosts.iter().cloned());
        }
        let signed = sign(&issuer, name, hosts, options.days).map_err(|e| match e {
            Signing::Rcgen(source) => cert_error(source),
            Signing::Clock(e) => CertsError::Clock(e),
        })?;
        write(out, &format!("{role}.pem"), &signed.certificate, false)?;
        write(out, &format!("{role}-key.pem"), &signed.key, true)?;
        let password = new_password(out, &format!("{role}.password"))?;
        dictionary += &format!("{name}:{password}\n");
    }
    write(out, "passwords.txt", &dictionary, true)?;
    let scrape_password = new_password(out, "scrape.password")?;
    let scrape_hash = bcrypt::hash(&scrape_password, SCRAPE_HASH_COST)?;

    let dir = out.display().to_string();
    let table = format!(
        "# made by `garla certs` for learner {hosts}: TLS with mutual authentication, logins and\n\
         # access control. The learner's machine needs ca.pem, learner*, passwords.txt; every\n\
         # actor machine ca.pem and actor* (or its own actors/NAME*); the machine that runs\n\
         # `garla stop` the learner's. ca-key.pem stays on the operator's machine only.\n\
         [transport]\n\
         root_ca = \"{dir}/ca.pem\"\n\
         password_dictionary = \"{dir}/passwords.txt\"\n\
         # What tcp/ endpoints become: QUIC (UDP; held in a 10-minute soak) or \"tls\" (TCP).\n\
         link = \"quic\"\n\
         # The actor identities the learner admits (`garla certs --actor NAME` adds one).\n\
         actors = [\"garla-actor\"]\n\
         # Identities the learner refuses from its next start (a stolen machine's), e.g.\n\
         # revoked = [\"lab-pc-3\"]\n\
         revoked = []\n\n\
         [transport.learner]\n\
         name = \"garla-learner\"\n\
         certificate = \"{dir}/learner.pem\"\n\
         key = \"{dir}/learner-key.pem\"\n\
         password_file = \"{dir}/learner.password\"\n\n\
         [transport.actor]\n\
         name = \"garla-actor\"\n\
         certificate = \"{dir}/actor.pem\"\n\
         key = \"{dir}/actor-key.pem\"\n\
         password_file = \"{dir}/actor.password\"\n\n\
         # /metrics over HTTPS with each process's certificate, for the login of\n\
         # prometheus-tls.yml (its password is in scrape.password).\n\
         [scrape]\n\
         tls = true\n\
         basic_auth_users = {{ {SCRAPE_USER} = \"{scrape_hash}\" }}\n",
        hosts = options.learner_hosts.join(", "),
    );
    write(out, "transport.toml", &table, false)?;
    let job = format!(
        "# What a Prometheus scrape job needs to read a run secured by `garla certs` (merge into\n\
         # the job of cluster/prometheus.yml; copy ca.pem and scrape.password to the\n\
         # Prometheus machine). server_name is the identity in each certificate: garla-learner\n\
         # for the learner's endpoint, garla-actor for the actors' (every actor certificate,\n\
         # a machine's own too, carries that name).\n\
         scheme: https\n\
         tls_config:\n  ca_file: {dir}/ca.pem\n  server_name: garla-learner\n\
         basic_auth:\n  username: {SCRAPE_USER}\n  password_file: {dir}/scrape.password\n"
    );
    write(out, "prometheus-tls.yml", &job, false)?;
    Ok(table)
}

/// Adds the `--actor` identities to the set in `options.out`: signs each machine's
/// certificate with the set's CA, adds its login to passwords.txt and its name to
/// transport.toml's `actors`, and writes the machine's table; returns the tables.
fn add_actors(options: &CertsOptions) -> Result<String, CertsError> {
    let out = &options.out;
    let dir = out.display().to_string();
    let read = |name: &str| {
        std::fs::read_to_string(out.join(name)).map_err(|source| CertsError::NoSet {
            dir: dir.clone(),
            file: out.join(name).display().to_string(),
            source,
        })
    };
    let damaged = |name: &str, message: String| CertsError::Damaged {
        file: out.join(name).display().to_string(),
        message,
    };
    let ca_key = KeyPair::from_pem(&read("ca-key.pem")?)
        .map_err(|e| damaged("ca-key.pem", e.to_string()))?;
    let issuer = Issuer::from_ca_cert_pem(&read("ca.pem")?, ca_key)
        .map_err(|e| damaged("ca.pem", e.to_string()))?;
    let mut dictionary = read("passwords.txt")?;
    let learner_table = read("transport.toml")?;
    let set: toml::Table =
        toml::from_str(&learner_table).map_err(|e| damaged("transport.toml", e.to_string()))?;
    let actors_dir = out.join("actors");
    std::fs::create_dir_all(&actors_dir).map_err(write_error(&actors_dir))?;

    let mut tables = String::new();
    for name in &options.actors {
        let pem = actors_dir.join(format!("{name}.pem"));
        if pem.exists() && !options.force {
            return Err(CertsError::Exists(pem.display().to_string()));
        }
        // Its own name (the access control's) and the actors' shared one, so that the
        // Prometheus job's `server_name = garla-actor` fits every actor's /metrics.
        let hosts = vec![name.clone(), "garla-actor".to_string()];
        let signed = sign(&issuer, name, hosts, options.days).map_err(|e| match e {
            Signing::Rcgen(source) => CertsError::Certificate {
                hosts: options.learner_hosts.clone(),
                source,
            },
            Signing::Clock(e) => CertsError::Clock(e),
        })?;
        write(
            &actors_dir,
            &format!("{name}.pem"),
            &signed.certificate,
            false,
        )?;
        write(&actors_dir, &format!("{name}-key.pem"), &signed.key, true)?;
        let password = new_password(&actors_dir, &format!("{name}.password"))?;
        // A replaced identity's old login goes.
        let prefix = format!("{name}:");
        dictionary = dictionary
            .lines()
            .filter(|line| !line.starts_with(&prefix))
            .map(|line| format!("{line}\n"))
            .collect();
        dictionary += &format!("{name}:{password}\n");

        let mut machine = set.clone();
        let transport = machine
            .get_mut("transport")
            .and_then(toml::Value::as_table_mut)
            .ok_or_else(|| damaged("transport.toml", "it has no [transport] table".into()))?;
        // The learner's lists; an actor needs neither.
        transport.remove("actors");
        transport.remove("revoked");
        let path = |suffix: &str| format!("{dir}/actors/{name}{suffix}");
        let mut actor = toml::Table::new();
        actor.insert("name".into(), name.clone().into());
        actor.insert("certificate".into(), path(".pem").into());
        actor.insert("key".into(), path("-key.pem").into());
        actor.insert("password_file".into(), path(".password").into());
        transport.insert("actor".into(), actor.into());
        let table = format!(
            "# made by `garla certs --actor {name}`: the tables of the actor machine {name}\n\
             # (`garla actor --transport {dir}/actors/{name}.toml`). That machine needs\n\
             # ca.pem and actors/{name}.pem, actors/{name}-key.pem, actors/{name}.password.\n\
             {}",
            toml::to_string(&machine).map_err(|e| damaged("transport.toml", e.to_string()))?
        );
        write(&actors_dir, &format!("{name}.toml"), &table, false)?;
        tables += &table;
    }
    write(out, "passwords.txt", &dictionary, true)?;
    let admitted = admit(&learner_table, &set, &options.actors)
        .map_err(|message| damaged("transport.toml", message))?;
    write(out, "transport.toml", &admitted, false)?;
    Ok(tables)
}

/// `table` (the text of a set's transport.toml, parsed as `parsed`) with `names` added to
/// `[transport] actors`, its comments kept.
fn admit(table: &str, parsed: &toml::Table, names: &[String]) -> Result<String, String> {
    let mut actors: Vec<String> = match parsed.get("transport").and_then(|t| t.get("actors")) {
        None => vec!["garla-actor".to_string()],
        Some(list) => list
            .clone()
            .try_into()
            .map_err(|e| format!("transport.actors is not a list of names: {e}"))?,
    };
    for name in names {
        if !actors.contains(name) {
            actors.push(name.clone());
        }
    }
    let line = format!("actors = {}", toml::Value::from(actors.clone()));
    let mut lines: Vec<String> = table.lines().map(str::to_string).collect();
    match lines
        .iter()
        .position(|l| l.trim_start().starts_with("actors ="))
    {
        Some(i) => lines[i] = line,
        None => {
            let header = lines
                .iter()
                .position(|l| l.trim() == "[transport]")
                .ok_or("it has no [transport] table")?;
            lines.insert(header + 1, line);
        }
    }
    Ok(lines.join("\n") + "\n")
}

/// A certificate and its key, as PEM.
struct Signed {
    certificate: String,
    key: String,
}

/// Why an identity could not be signed.
enum Signing {
    Rcgen(rcgen::Error),
    Clock(std::time::SystemTimeError),
}

/// A new key and a certificate for it with common name `name` and subject alternative names
/// `hosts`, signed by `issuer`, valid for a day before now (for clocks a little behind) to
/// `days` after.
fn sign(
    issuer: &Issuer<'_, KeyPair>,
    name: &str,
    hosts: Vec<String>,
    days: u32,
) -> Result<Signed, Signing> {
    let key = KeyPair::generate().map_err(Signing::Rcgen)?;
    let mut params = CertificateParams::new(hosts).map_err(Signing::Rcgen)?;
    params.distinguished_name.push(DnType::CommonName, name);
    params.key_usages = vec![KeyUsagePurpose::DigitalSignature];
    params.extended_key_usages = vec![
        ExtendedKeyUsagePurpose::ClientAuth,
        ExtendedKeyUsagePurpose::ServerAuth,
    ];
    set_validity(&mut params, days).map_err(Signing::Clock)?;
    let cert = params.signed_by(&key, issuer).map_err(Signing::Rcgen)?;
    Ok(Signed {
        certificate: cert.pem(),
        key: key.serialize_pem(),
    })
}

/// Valid from a day ago to `days` from now.
fn set_validity(
    params: &mut CertificateParams,
    days: u32,
) -> Result<(), std::time::SystemTimeError> {
    let now = rcgen::date_time_ymd(1970, 1, 1) + std::time::UNIX_EPOCH.elapsed()?;
    params.not_before = now - std::time::Duration::from_secs(86_400);
    params.not_after = now + std::time::Duration::from_secs(86_400 * u64::from(days));
    Ok(())
}

/// bcrypt's cost for the Prometheus login: the exporters' documented `htpasswd -nBC 10`
/// (bcrypt's own default, 12, takes four times as long a check).
const SCRAPE_HASH_COST: u32 = 10;

/// The basic-auth user `garla certs` makes for Prometheus.
const SCRAPE_USER: &str = "prometheus";

/// A new password of 32 random letters and digits, written as the secret file `out/name`.
fn new_password(out: &Path, name: &str) -> Result<String, CertsError> {
    let password: String = rand::rng()
        .sample_iter(rand::distr::Alphanumeric)
        .take(32)
        .map(char::from)
        .collect();
    write(out, name, &format!("{password}\n"), true)?;
    Ok(password)
}

/// Writes `out/name`; `secret` files are readable by their owner only.
fn write(out: &Path, name: &str, text: &str, secret: bool) -> Result<(), CertsError> {
    let path = out.join(name);
    let mut open = std::fs::OpenOptions::new();
    open.write(true).create(true).truncate(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        open.mode(if secret { 0o600 } else { 0o644 });
    }
    open.open(&path)
        .and_then(|mut file| file.write_all(text.as_bytes()))
        .map_err(write_error(&path))
}

/// The [`CertsError::Write`] of `path`.
fn write_error(path: &Path) -> impl FnOnce(std::io::Error) -> CertsError {
    let path = path.display().to_string();
    move |source| CertsError::Write { path, source }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_folder_is_made_once_and_its_table_names_its_files() {
        let tmp = tempfile::tempdir().unwrap();
        let options = CertsOptions {
            out: tmp.path().join("certs"),
            learner_hosts: vec!["learner.lab".into(), "127.0.0.1".into()],
            actors: vec![],
            days: 30,
            force: false,
        };
        let table = run(&options).unwrap();
        let parsed: toml::Table = toml::from_str(&table).unwrap();
        let transport = parsed["transport"].as_table().unwrap();
        for key in ["root_ca", "password_dictionary"] {
            let path = transport[key].as_str().unwrap();
            assert!(Path::new(path).is_file(), "{key} = {path}");
        }
        let dictionary = std::fs::read_to_string(options.out.join("passwords.txt")).unwrap();
        let actor_password = std::fs::read_to_string(options.out.join("actor.password")).unwrap();
        assert!(
            dictionary.contains(&format!("garla-actor:{}", actor_password.trim())),
            "{dictionary}"
        );
        // The `[scrape]` table is valid and its hash is the one of scrape.password.
        let scrape: crate::ScrapeSecurity = parsed["scrape"].clone().try_into().unwrap();
        scrape.validate().unwrap();
        assert!(scrape.tls);
        let scrape_password = std::fs::read_to_string(options.out.join("scrape.password")).unwrap();
        assert!(
            bcrypt::verify(
                scrape_password.trim(),
                &scrape.basic_auth_users["prometheus"]
            )
            .unwrap()
        );
        assert!(!bcrypt::verify("guess", &scrape.basic_auth_users["prometheus"]).unwrap());
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(options.out.join("actor-key.pem"))
                .unwrap()
                .permissions()
                .mode();
            assert_eq!(mode & 0o077, 0, "a key is private: {mode:o}");
        }
        // A second run refuses to replace the set unless told to.
        let err = run(&options).unwrap_err().to_string();
        assert!(err.contains("--force"), "{err}");
        let forced = CertsOptions {
            force: true,
            ..options
        };
        assert!(run(&forced).is_ok());
    }

    #[test]
    fn an_actor_machine_gets_an_identity_of_its_own_signed_by_the_set_s_ca() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("certs");
        let options = |learner: &[&str], actors: &[&str], force| CertsOptions {
            out: out.clone(),
            learner_hosts: learner.iter().map(|s| s.to_string()).collect(),
            actors: actors.iter().map(|s| s.to_string()).collect(),
            days: 30,
            force,
        };
        // No set to add to yet: the error names the missing file and how to make the set.
        let err = run(&options(&[], &["lab-a"], false))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("ca-key.pem") && err.contains("--learner"),
            "{err}"
        );
        run(&options(&["127.0.0.1"], &["lab-a"], false)).unwrap();
        let tables = run(&options(&[], &["lab-b"], false)).unwrap();
        assert!(tables.contains("name = \"lab-b\""), "{tables}");

        // The learner's table admits both machines and the shared identity, comments kept.
        let learner = std::fs::read_to_string(out.join("transport.toml")).unwrap();
        assert!(learner.contains("# The actor identities"), "{learner}");
        let parsed: toml::Table = toml::from_str(&learner).unwrap();
        let security: crate::TransportSecurity = parsed["transport"].clone().try_into().unwrap();
        security.validate().unwrap();
        assert_eq!(security.actors, ["garla-actor", "lab-a", "lab-b"]);
        let dictionary = std::fs::read_to_string(out.join("passwords.txt")).unwrap();
        for name in ["lab-a", "lab-b"] {
            let password = std::fs::read_to_string(out.join(format!("actors/{name}.password")));
            let line = format!("{name}:{}", password.unwrap().trim());
            assert!(dictionary.lines().any(|l| l == line), "{dictionary}");
        }

        // The machine's table is one its actor can use: its own files, the learner's lists not.
        let machine = std::fs::read_to_string(out.join("actors/lab-b.toml")).unwrap();
        let parsed: toml::Table = toml::from_str(&machine).unwrap();
        let security: crate::TransportSecurity = parsed["transport"].clone().try_into().unwrap();
        security.validate().unwrap();
        assert_eq!(security.actor.name.as_deref(), Some("lab-b"));
        assert!(security.actors.is_empty() && security.revoked.is_empty());
        for file in [&security.actor.certificate, &security.actor.key] {
            assert!(Path::new(file.as_ref().unwrap()).is_file(), "{file:?}");
        }
        assert!(parsed.contains_key("scrape"), "{machine}");

        // The certificate chains to the set's CA (as a client, the way the learner checks it;
        // that its common name is the machine's, the access control of tests/secure_attacks.rs
        // shows).
        use rustls::pki_types::{CertificateDer, UnixTime, pem::PemObject};
        let ca = CertificateDer::from_pem_file(out.join("ca.pem")).unwrap();
        let mut roots = rustls::RootCertStore::empty();
        roots.add(ca).unwrap();
        #[allow(deprecated)] // ring, as on /metrics (actors/src/metrics/security.rs)
        let provider = std::sync::Arc::new(rustls::crypto::ring::default_provider());
        let verifier =
            rustls::server::WebPkiClientVerifier::builder_with_provider(roots.into(), provider)
                .build()
                .unwrap();
        let cert = CertificateDer::from_pem_file(out.join("actors/lab-b.pem")).unwrap();
        verifier
            .verify_client_cert(&cert, &[], UnixTime::now())
            .expect("signed by the set's CA, for client authentication");

        // A name taken is refused unless --force, which replaces its login.
        let err = run(&options(&[], &["lab-b"], false))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("lab-b.pem") && err.contains("--force"),
            "{err}"
        );
        run(&options(&[], &["lab-b"], true)).unwrap();
        let dictionary = std::fs::read_to_string(out.join("passwords.txt")).unwrap();
        assert_eq!(
            dictionary
                .lines()
                .filter(|l| l.starts_with("lab-b:"))
                .count(),
            1
        );
        let err = run(&options(&[], &["garla-learner"], false))
            .unwrap_err()
            .to_string();
        assert!(err.contains("name of its own"), "{err}");
    }
}
