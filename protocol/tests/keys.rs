//! Key expressions and run-id validation.

use garla_protocol::{Keys, MAX_RUN_ID_LEN, MessageKind, RunIdError, validate_run_id};

#[test]
fn keys_live_under_the_run() {
    let keys = Keys::new("door_01-a").unwrap();
    assert_eq!(keys.run_id(), "door_01-a");
    assert_eq!(keys.episodes(), "garla/door_01-a/episodes");
    assert_eq!(keys.policy_weights(), "garla/door_01-a/weights/policy");
    assert_eq!(
        keys.classifier_weights(),
        "garla/door_01-a/weights/classifier"
    );
    assert_eq!(keys.control(), "garla/door_01-a/control");
    assert_eq!(keys.hello(), "garla/door_01-a/hello");
    assert_eq!(keys.all(), "garla/door_01-a/**");
}

#[test]
fn every_kind_has_its_own_key_and_back() {
    let keys = Keys::new("r").unwrap();
    for kind in MessageKind::ALL {
        assert_eq!(keys.kind_of(keys.for_kind(kind)), Some(kind));
    }
    assert_eq!(keys.kind_of("garla/r/other"), None);
    assert_eq!(keys.kind_of("garla/s/episodes"), None);
}

#[test]
fn run_ids_with_key_expression_specials_are_refused() {
    assert_eq!(validate_run_id(""), Err(RunIdError::Empty));
    for (bad, ch, position) in [
        ("a/b", '/', 1),
        ("*", '*', 0),
        ("run$1", '$', 3),
        ("a b", ' ', 1),
        ("é", 'é', 0),
    ] {
        let err = Keys::new(bad).unwrap_err();
        assert_eq!(
            err,
            RunIdError::BadChar {
                run_id: bad.into(),
                ch,
                position
            }
        );
        assert!(
            err.to_string()
                .contains("only letters, digits, `_` and `-`"),
            "{err}"
        );
    }
    let long = "a".repeat(MAX_RUN_ID_LEN + 1);
    assert!(matches!(
        validate_run_id(&long),
        Err(RunIdError::TooLong { .. })
    ));
    assert!(validate_run_id(&"a".repeat(MAX_RUN_ID_LEN)).is_ok());
}
