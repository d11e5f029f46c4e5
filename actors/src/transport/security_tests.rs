use super::*;

fn secured() -> TransportSecurity {
    let mut s = TransportSecurity {
        root_ca: Some("ca.pem".into()),
        ..TransportSecurity::default()
    };
    for (id, role) in [(&mut s.learner, "learner"), (&mut s.actor, "actor")] {
        id.certificate = Some(format!("{role}.pem"));
        id.key = Some(format!("{role}-key.pem"));
    }
    s
}

#[test]
fn tls_needs_every_identity_s_certificate_and_names_the_missing_key() {
    assert!(secured().validate().is_ok());
    let mut s = secured();
    s.actor.key = None;
    let err = s.validate().unwrap_err().to_string();
    assert!(err.contains("transport.actor.key"), "{err}");
    let mut s = secured();
    s.password_dictionary = Some("users".into());
    let err = s.validate().unwrap_err().to_string();
    assert!(err.contains("learner.password_file"), "{err}");
}

#[test]
fn identities_must_differ_and_be_usable_names() {
    let mut s = secured();
    s.actor.name = Some("garla-learner".into());
    assert!(s.validate().unwrap_err().to_string().contains("apart"));
    let mut s = secured();
    s.learner.name = Some("a:b".into());
    let err = s.validate().unwrap_err().to_string();
    assert!(err.contains("learner.name"), "{err}");
    // Without access control nothing tells them apart, and nothing needs to.
    let mut s = TransportSecurity::default();
    s.actor.name = Some("garla-learner".into());
    assert!(s.validate().is_ok());
    s.access_control = Some(true);
    let err = s.validate().unwrap_err().to_string();
    assert!(err.contains("access_control"), "{err}");
}

#[test]
fn endpoints_follow_the_link_asked_for() {
    let given = vec![
        "tcp/0.0.0.0:7447".to_string(),
        "tls/learner:7447".to_string(),
    ];
    assert_eq!(
        secured().endpoints(&given).unwrap(),
        ["quic/0.0.0.0:7447", "tls/learner:7447"]
    );
    let err = secured()
        .endpoints(&["udp/0.0.0.0:7447".to_string()])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("udp/0.0.0.0:7447") && err.contains("tls/"),
        "{err}"
    );
    let tls = TransportSecurity {
        link: SecureLink::Tls,
        ..secured()
    };
    assert_eq!(
        tls.endpoints(&given).unwrap(),
        ["tls/0.0.0.0:7447", "tls/learner:7447"]
    );
    let off = TransportSecurity::default();
    assert_eq!(off.endpoints(&given[..1]).unwrap(), ["tcp/0.0.0.0:7447"]);
    assert!(off.endpoints(&["quic/learner:7447".to_string()]).is_err());
    let err = off.endpoints(&given).unwrap_err().to_string();
    assert!(
        err.contains("tls/learner:7447") && err.contains("root_ca"),
        "{err}"
    );
}

#[test]
fn a_plain_session_other_machines_reach_is_refused_unless_insecure_or_tls() {
    let plain = |listen: &str, connect: &str| crate::TransportConfig {
        listen: vec![listen.to_string()]
            .into_iter()
            .filter(|e| !e.is_empty())
            .collect(),
        connect: vec![connect.to_string()]
            .into_iter()
            .filter(|e| !e.is_empty())
            .collect(),
        ..Default::default()
    };
    assert!(plain("tcp/127.0.0.1:7447", "").check_exposure().is_ok());
    assert!(plain("", "tcp/localhost:7447").check_exposure().is_ok());
    // The embedded run opens no endpoint at all.
    assert!(plain("", "").check_exposure().is_ok());
    let err = plain("tcp/0.0.0.0:7447", "").check_exposure().unwrap_err();
    let message = err.to_string();
    for needle in ["listen on tcp/0.0.0.0:7447", "garla certs", "--insecure"] {
        assert!(message.contains(needle), "{needle}: {message}");
    }
    let err = plain("", "tcp/10.1.2.3:7447").check_exposure().unwrap_err();
    assert!(
        err.to_string().contains("connect to tcp/10.1.2.3:7447"),
        "{err}"
    );
    let insecure = crate::TransportConfig {
        insecure: true,
        ..plain("tcp/0.0.0.0:7447", "tcp/10.1.2.3:7447")
    };
    assert!(insecure.check_exposure().is_ok());
    let tls = crate::TransportConfig {
        security: secured(),
        ..plain("tcp/0.0.0.0:7447", "tcp/10.1.2.3:7447")
    };
    assert!(tls.check_exposure().is_ok());
}

#[test]
fn the_access_policy_is_a_config_zenoh_accepts_and_scopes_the_actor() {
    let keys = Keys::new("run-1").unwrap();
    let s = secured();
    let policy = s.access_policy(&keys);
    let parsed: serde_json::Value = serde_json::from_str(&policy).unwrap();
    assert_eq!(parsed["default_permission"], "deny");
    assert_eq!(
        parsed["subjects"][1]["cert_common_names"][0], "garla-actor",
        "{policy}"
    );
    // The actor may put on the episodes and hello keys only.
    let sends = &parsed["rules"][1];
    assert_eq!(sends["messages"], serde_json::json!(["put"]));
    assert_eq!(
        sends["key_exprs"],
        serde_json::json!(["garla/run-1/episodes", "garla/run-1/hello"])
    );
    let mut config = zenoh::Config::default();
    config
        .insert_json5("access_control", &policy)
        .expect("zenoh parses the policy");
}

#[test]
fn a_revoked_actor_loses_its_login_and_its_place_in_the_access_control() {
    let tmp = tempfile::tempdir().unwrap();
    let dict = tmp.path().join("passwords.txt");
    std::fs::write(&dict, "garla-learner:l\ngarla-actor:a\nlab-a:x\nlab-b:y\n").unwrap();
    let mut s = secured();
    s.password_dictionary = Some(dict.display().to_string());
    s.actors = vec!["garla-actor".into(), "lab-a".into(), "lab-b".into()];
    s.revoked = vec!["lab-b".into()];
    let password = tmp.path().join("learner.password");
    std::fs::write(&password, "l\n").unwrap();
    s.learner.password_file = Some(password.display().to_string());
    s.actor.password_file = Some("actor.password".into());
    s.validate().unwrap();
    assert_eq!(s.admitted_actors(), ["garla-actor", "lab-a"]);

    // Each admitted actor is a subject of its own; the revoked one is in none.
    let keys = Keys::new("run-1").unwrap();
    let policy: serde_json::Value = serde_json::from_str(&s.access_policy(&keys)).unwrap();
    let subjects = policy["subjects"].as_array().unwrap();
    let names: Vec<&str> = subjects[1..]
        .iter()
        .map(|x| x["cert_common_names"][0].as_str().unwrap())
        .collect();
    assert_eq!(names, ["garla-actor", "lab-a"]);
    assert!(
        subjects
            .iter()
            .all(|x| x["usernames"] == x["cert_common_names"])
    );
    assert_eq!(
        policy["policies"][1]["subjects"],
        serde_json::json!(["actor-garla-actor", "actor-lab-a"])
    );

    // The learner's zenoh reads a copy of the dictionary without lab-b's login.
    let learner = |s: &TransportSecurity| {
        let mut config = zenoh::Config::default();
        let admitted = s.apply(Role::Learner, true, &keys, &mut config);
        (config, admitted)
    };
    for path in ["ca.pem", "learner.pem", "learner-key.pem"] {
        std::fs::write(tmp.path().join(path), "").unwrap();
    }
    s.root_ca = Some(tmp.path().join("ca.pem").display().to_string());
    s.learner.certificate = Some(tmp.path().join("learner.pem").display().to_string());
    s.learner.key = Some(tmp.path().join("learner-key.pem").display().to_string());
    let (config, admitted) = learner(&s);
    let admitted = admitted.unwrap();
    let read: String = serde_json::from_str(
        &config
            .get_json("transport/auth/usrpwd/dictionary_file")
            .unwrap(),
    )
    .unwrap();
    assert_ne!(read, dict.display().to_string());
    let copy = std::fs::read_to_string(&read).unwrap();
    assert_eq!(copy, "garla-learner:l\ngarla-actor:a\nlab-a:x\n");
    drop(admitted);
    assert!(!Path::new(&read).exists(), "the copy is deleted");

    // Nothing revoked: zenoh reads the dictionary itself.
    s.revoked.clear();
    let (config, _) = learner(&s);
    let read = config
        .get_json("transport/auth/usrpwd/dictionary_file")
        .unwrap();
    assert_eq!(
        read,
        serde_json::to_string(&dict.display().to_string()).unwrap()
    );

    // Every actor revoked: no actor policy at all (zenoh refuses one without subjects).
    s.revoked = s.actors.clone();
    let policy: serde_json::Value = serde_json::from_str(&s.access_policy(&keys)).unwrap();
    assert_eq!(policy["policies"].as_array().unwrap().len(), 1, "{policy}");
    let mut config = zenoh::Config::default();
    config
        .insert_json5("access_control", &policy.to_string())
        .unwrap();
}

#[test]
fn revocation_names_are_checked_and_a_revoked_actor_is_told_so() {
    let mut s = secured();
    s.revoked = vec!["garla-learner".into()];
    let err = s.validate().unwrap_err().to_string();
    assert!(
        err.contains("transport.revoked") && err.contains("--force"),
        "{err}"
    );
    let mut s = secured();
    s.actors = vec!["lab a".into()];
    let err = s.validate().unwrap_err().to_string();
    assert!(err.contains("transport.actors"), "{err}");
    let mut s = secured();
    s.revoked = vec!["garla-actor".into()];
    s.validate().unwrap();
    let keys = Keys::new("run-1").unwrap();
    let err = s
        .apply(Role::Actor, false, &keys, &mut zenoh::Config::default())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("transport.revoked") && err.contains("--actor"),
        "{err}"
    );
}

#[test]
fn the_zenohd_template_parses_and_holds_garla_s_policy_and_size_limit() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../cluster/zenoh-router-tls.json5"
    );
    let config = zenoh::Config::from_file(path).expect("zenoh parses the template");
    let json = |key: &str| -> serde_json::Value {
        serde_json::from_str(&config.get_json(key).expect(key)).expect("JSON")
    };
    // The learner's own policy, for every run id at once.
    let mut s = secured();
    s.password_dictionary = Some("passwords.txt".into());
    let keys = Keys::new("RUNID").unwrap();
    let ours = s.access_policy(&keys).replace("garla/RUNID/", "garla/*/");
    let ours: serde_json::Value = serde_json::from_str(&ours).unwrap();
    let theirs = json("access_control");
    for key in ["enabled", "default_permission"] {
        assert_eq!(theirs[key], ours[key], "{key}");
    }
    for (list, fields) in [
        (
            "rules",
            &["id", "permission", "messages", "flows", "key_exprs"][..],
        ),
        ("subjects", &["id", "cert_common_names", "usernames"][..]),
        ("policies", &["id", "rules", "subjects"][..]),
    ] {
        let (a, b) = (
            theirs[list].as_array().unwrap(),
            ours[list].as_array().unwrap(),
        );
        assert_eq!(a.len(), b.len(), "{list}");
        for (a, b) in a.iter().zip(b) {
            for field in fields {
                assert_eq!(a[field], b[field], "{list}.{field} of {}", b["id"]);
            }
        }
    }
    assert_eq!(
        json("transport/link/rx/max_message_size"),
        serde_json::json!(crate::transport::ZENOH_MAX_MESSAGE_BYTES)
    );
    assert_eq!(
        json("transport/link/protocols"),
        serde_json::json!(["quic", "tls"])
    );
    assert_eq!(
        json("listen/endpoints"),
        serde_json::json!(["quic/0.0.0.0:7447", "tls/0.0.0.0:7447"])
    );
    assert_eq!(
        json("transport/link/tls/enable_mtls"),
        serde_json::json!(true)
    );
}

#[test]
fn a_missing_file_is_named_with_its_key() {
    let keys = Keys::new("run-1").unwrap();
    let mut config = zenoh::Config::default();
    let err = secured()
        .apply(Role::Actor, false, &keys, &mut config)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("transport.root_ca") && err.contains("ca.pem"),
        "{err}"
    );
    let s = TransportSecurity {
        zenoh_config: Some("nowhere.json5".into()),
        ..TransportSecurity::default()
    };
    let err = s.base_config().unwrap_err().to_string();
    assert!(err.contains("transport.zenoh_config"), "{err}");
}
