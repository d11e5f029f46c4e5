//! Helpers shared by the cross-process tests: run the real `garla` binary and read its output.

use std::process::{Command, Output};

/// Runs `garla` with `args`, backtraces off so errors read as a user sees them.
pub fn garla(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_garla"))
        .args(args)
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("the garla binary runs")
}

/// The one JSON object a successful `--json` run printed.
pub fn json_report(output: &Output) -> serde_json::Value {
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let stdout = String::from_utf8_lossy(&output.stdout);
    serde_json::from_str(stdout.trim())
        .unwrap_or_else(|e| panic!("not one JSON object ({e}): {stdout}"))
}

/// Path of a shipped config file.
pub fn shipped_config(name: &str) -> String {
    format!("{}/configs/{name}.toml", env!("CARGO_MANIFEST_DIR"))
}
