use garla_mmgpd::train::{Confusion, Scores};
use serde_json::{Value, json};

use super::*;

/// Scores whose five types each have `correct` of 10 predictions right (all predicted
/// positive), so the accuracy is `correct / 10`.
fn scores(correct: usize) -> Value {
    let c = Confusion {
        true_positive: correct,
        false_positive: 10 - correct,
        false_negative: 0,
        true_negative: 0,
    };
    serde_json::to_value(Scores::from_confusions([c; 5])).unwrap()
}

fn report(architecture: &str, epochs: usize, best: usize, chosen: usize, per_type: Value) -> Value {
    json!({
        "architecture": architecture,
        "split": "random",
        "parameters": 1234,
        "epochs": vec![json!({}); epochs],
        "best_test_epoch": 3,
        "best_validation_epoch": 1,
        "at_best_test_epoch": scores(best),
        "at_best_validation_epoch": scores(chosen),
        "per_type_epochs": per_type,
    })
}

fn write(dir: &Path, name: &str, v: &Value) {
    std::fs::write(dir.join(name), serde_json::to_string(v).unwrap()).unwrap();
}

#[test]
fn two_seeds_average_with_their_t_interval_and_the_gap_to_the_validations_epoch() {
    let dir = tempfile::tempdir().unwrap();
    write(
        dir.path(),
        "a.json",
        &report("combined", 3, 8, 7, Value::Null),
    );
    write(
        dir.path(),
        "b.json",
        &report("combined", 3, 9, 9, Value::Null),
    );
    // A run still going: fewer epochs than asked, listed and left out.
    write(
        dir.path(),
        "c.json",
        &report("combined", 2, 1, 1, Value::Null),
    );
    let t = tables(dir.path(), 3).unwrap();
    assert_eq!(t.rows.len(), 1);
    assert_eq!(t.unfinished, vec![dir.path().join("c.json")]);
    let r = &t.rows[0];
    assert_eq!(r.runs.len(), 2);
    // 0.8 and 0.9: mean 0.85, standard error 0.05, t(1) = 12.706.
    let acc = r.at_best_test_epoch.accuracy;
    assert!((acc.mean - 0.85).abs() < 1e-12, "{acc:?}");
    assert!((acc.half_width - 12.7062 * 0.05).abs() < 1e-3, "{acc:?}");
    assert!((r.at_validation_epoch.accuracy.mean - 0.8).abs() < 1e-12);
    // Gaps 0.1 and 0.0.
    assert!((r.accuracy_gap.mean - 0.05).abs() < 1e-12);
    assert_eq!(r.epoch_gap, 2.0);
    assert_eq!(r.seed.unwrap().scores, [0.867, 0.879, 0.897]);
    let text = tables_text(&t);
    assert!(
        text.contains("| random | combined | 2 | 1234 | best test | 0.850 ± 0.635"),
        "{text}"
    );
    assert!(text.contains("still running (left out)"), "{text}");
}

#[test]
fn separate_is_read_at_each_types_own_epochs() {
    let dir = tempfile::tempdir().unwrap();
    let per_type = json!({
        "best_test_epochs": [1, 2, 3, 1, 2],
        "best_validation_epochs": [1, 1, 1, 1, 1],
        "at_best_test_epochs": scores(10),
        "at_best_validation_epochs": scores(6),
    });
    write(dir.path(), "s.json", &report("separate", 3, 8, 7, per_type));
    let t = tables(dir.path(), 3).unwrap();
    let r = &t.rows[0];
    assert_eq!(r.at_best_test_epoch.accuracy.mean, 1.0);
    assert_eq!(r.at_best_test_epoch.accuracy.half_width, 0.0);
    assert_eq!(r.at_validation_epoch.accuracy.mean, 0.6);
}

#[test]
fn a_file_that_is_not_a_train_report_is_named_and_an_empty_folder_too() {
    let dir = tempfile::tempdir().unwrap();
    let err = tables(dir.path(), 3).unwrap_err().to_string();
    assert!(err.contains("holds no train reports"), "{err}");
    std::fs::write(dir.path().join("held-out.json"), "{\"objects\": 12}").unwrap();
    let err = chain(tables(dir.path(), 3).unwrap_err());
    assert!(
        err.contains("held-out.json") && err.contains("not a `garla mmgpd train` report"),
        "{err}"
    );
}

/// The error and its sources, as `garla` prints them.
fn chain(e: crate::error::StudyError) -> String {
    let mut out = e.to_string();
    let mut source = std::error::Error::source(&e);
    while let Some(s) = source {
        out.push_str(": ");
        out.push_str(&s.to_string());
        source = s.source();
    }
    out
}
