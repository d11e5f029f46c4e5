//! `garla certs`: everything a run needs to be secured on a shared network, in one folder: a
//! fresh CA, the learner's and the actors' certificates (signed by it, named by the
//! identities' common names), their passwords and the learner's password dictionary, and
//! the `[transport]` table that names them. The CA's key is not kept: to add or replace a
//! certificate, make a new folder (and hand it out again).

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
    /// The folder to write (created; files already there are refused unless --force).
    #[arg(long)]
    pub out: PathBuf,
    /// The learner's host name or IP address as the actors reach it (repeat for more): the
    /// learner certificate's subject alternative names.
    #[arg(long = "learner", required = true)]
    pub learner_hosts: Vec<String>,
    /// Days the certificates are valid.
    #[arg(long, default_value_t = 365)]
    pub days: u32,
    /// Replace the files of an earlier set in the folder.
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

/// Writes the folder; returns the `[transport]` table to add to the run's config.
pub fn run(options: &CertsOptions) -> Result<String, CertsError> {
    if options.learner_hosts.is_empty() {
        return Err(CertsError::Options(
            "give the learner's host name or address (--learner HOST, as the actors reach it)"
                .into(),
        ));
    }
    if options.days == 0 {
        return Err(CertsError::Options("--days must be at least 1".into()));
    }
    let out = &options.out;
    std::fs::create_dir_all(out).map_err(write_error(out))?;
    let cert_error = |source| CertsError::Certificate {
        hosts: options.learner_hosts.clone(),
        source,
    };
    let files = [
        "ca.pem",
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
    if let Some(f) = files.iter().find(|f| out.join(f).exists())
        && !options.force
    {
        return Err(CertsError::Exists(out.join(f).display().to_string()));
    }

    let now = rcgen::date_time_ymd(1970, 1, 1) + std::time::UNIX_EPOCH.elapsed()?;
    let validity = |params: &mut CertificateParams| {
        // A day's slack for machines whose clocks are a little behind.
        params.not_before = now - std::time::Duration::from_secs(86_400);
        params.not_after = now + std::time::Duration::from_secs(86_400 * u64::from(options.days));
    };

    let ca_key = KeyPair::generate().map_err(cert_error)?;
    let mut ca = CertificateParams::new(Vec::<String>::new()).map_err(cert_error)?;
    ca.distinguished_name
        .push(DnType::CommonName, "garla run CA");
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    validity(&mut ca);
    let ca_cert = ca.self_signed(&ca_key).map_err(cert_error)?;
    write(out, "ca.pem", &ca_cert.pem(), false)?;
    let issuer = Issuer::new(ca, ca_key);

    let mut dictionary = String::new();
    for (role, name) in NAMES {
        let key = KeyPair::generate().map_err(cert_error)?;
        // The learner listens (server) and may connect (client: `garla stop`, a router);
        // the actors only connect. Names are checked on the learner's certificate only
        // (zenoh), and on each process's certificate when Prometheus scrapes its HTTPS
        // /metrics (with `server_name` set to the identity's name, which every certificate
        // also carries, since actors run on hosts not known here).
        let mut hosts = vec![name.to_string()];
        if role == "learner" {
            hosts.extend(options.learner_hosts.iter().cloned());
        }
        let mut params = CertificateParams::new(hosts).map_err(cert_error)?;
        params.distinguished_name.push(DnType::CommonName, name);
        params.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        params.extended_key_usages = vec![
            ExtendedKeyUsagePurpose::ClientAuth,
            ExtendedKeyUsagePurpose::ServerAuth,
        ];
        validity(&mut params);
        let cert = params.signed_by(&key, &issuer).map_err(cert_error)?;
        write(out, &format!("{role}.pem"), &cert.pem(), false)?;
        write(out, &format!("{role}-key.pem"), &key.serialize_pem(), true)?;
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
         # actor machine ca.pem and actor*; the machine that runs `garla stop` the learner's.\n\
         [transport]\n\
         root_ca = \"{dir}/ca.pem\"\n\
         password_dictionary = \"{dir}/passwords.txt\"\n\n\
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
         # for the learner's endpoint, garla-actor for the actors'.\n\
         scheme: https\n\
         tls_config:\n  ca_file: {dir}/ca.pem\n  server_name: garla-learner\n\
         basic_auth:\n  username: {SCRAPE_USER}\n  password_file: {dir}/scrape.password\n"
    );
    write(out, "prometheus-tls.yml", &job, false)?;
    Ok(table)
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
}
