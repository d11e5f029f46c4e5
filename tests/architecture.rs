//! ARCHITECTURE.md cannot go stale: every path it names exists, and every crate of the
//! workspace is in its table of layers.

use std::path::Path;

/// The backticked words of `text` that name files or folders of the checkout.
fn paths(text: &str) -> Vec<String> {
    text.split('`')
        .skip(1)
        .step_by(2)
        .filter(|w| !w.contains(' ') && !w.contains('<') && !w.starts_with('['))
        .filter(|w| {
            w.contains('/')
                || [".rs", ".toml", ".md", ".xml", ".sh"]
                    .iter()
                    .any(|e| w.ends_with(e))
        })
        .map(str::to_string)
        .collect()
}

#[test]
fn every_path_in_the_architecture_exists_and_every_crate_is_in_its_layers() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("ARCHITECTURE.md")).expect("ARCHITECTURE.md");
    let named = paths(&text);
    assert!(named.len() > 40, "the paths were found: {named:?}");
    let missing: Vec<&String> = named.iter().filter(|p| !root.join(p).exists()).collect();
    assert!(
        missing.is_empty(),
        "ARCHITECTURE.md names paths that do not exist: {missing:?}"
    );
    // Every workspace member has a row `| layer | `crate` | `folder/` |`.
    let manifest: toml::Table =
        toml::from_str(&std::fs::read_to_string(root.join("Cargo.toml")).expect("Cargo.toml"))
            .expect("the manifest parses");
    let members = manifest["workspace"]["members"]
        .as_array()
        .expect("members");
    for member in members {
        let folder = member.as_str().expect("a path");
        let name = format!("garla-{folder}");
        let row = format!("| `{name}` | `{folder}/` |");
        assert!(
            text.contains(&row),
            "ARCHITECTURE.md has no row for {name}: {row}"
        );
        assert!(
            root.join(folder).join("README.md").is_file(),
            "{folder}/README.md says why {name} is a crate"
        );
    }
}

#[test]
fn the_path_finder_takes_paths_and_leaves_code() {
    let found = paths("see `src/main.rs` and `run.publish_every_updates`, `a b/c`, `configs/`");
    assert_eq!(found, ["src/main.rs", "configs/"]);
}
