//! The PyTorch reference of `garla bench learner`: CleanRL's TD3 update at the same sizes,
//! timed by `learner/bench/td3_torch.py` (embedded in the binary) on the same number of
//! threads, run when the machine's Python can import torch, so that garla's figure is always
//! printed beside the tool a user would pick instead, or beside the command to get it.

use std::io::Write;
use std::process::{Command, Stdio};

use serde::Serialize;

/// The script, as committed next to the learner.
const SCRIPT: &str = include_str!("../../learner/bench/td3_torch.py");

/// The Python interpreter to use: `GARLA_PYTHON`, else `python3`.
fn python() -> String {
    std::env::var("GARLA_PYTHON").unwrap_or_else(|_| "python3".into())
}

/// What became of the reference.
#[derive(Debug, Clone, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ReferenceStatus {
    /// Timed.
    Measured,
    /// Not run: `--no-reference`.
    Skipped,
    /// The interpreter is missing or cannot import torch.
    Unavailable,
    /// torch imported but the timing failed.
    Failed,
}

/// The reference's figure, or why there is none and how to get it.
#[derive(Debug, Clone, Serialize)]
pub struct Reference {
    /// What became of it.
    pub status: ReferenceStatus,
    /// PyTorch's updates/s (when measured).
    pub updates_per_s: Option<f64>,
    /// garla's updates/s ÷ PyTorch's (when measured).
    pub ratio: Option<f64>,
    /// The torch version (when measured).
    pub torch: Option<String>,
    /// The threads PyTorch was given.
    pub threads: usize,
    /// What was run, or what went wrong and what to do.
    pub note: String,
}

impl Reference {
    /// A reference with no figure: skipped, unavailable or failed, and why.
    pub fn without_figure(
        status: ReferenceStatus,
        torch: Option<String>,
        threads: usize,
        note: String,
    ) -> Self {
        Self {
            status,
            updates_per_s: None,
            ratio: None,
            torch,
            threads,
            note,
        }
    }
}

/// Times the reference for `seconds` at `batch` and a policy input of `obs_dim`, on `threads`
/// threads, and sets its figure beside garla's `garla_updates_per_s`.
pub fn measure(
    batch: usize,
    seconds: f64,
    obs_dim: usize,
    action_dim: usize,
    threads: usize,
    garla_updates_per_s: f64,
) -> Reference {
    let python = python();
    let unavailable = |why: String| {
        Reference::without_figure(
            ReferenceStatus::Unavailable,
            None,
            threads,
            format!(
                "{why}; to get PyTorch's figure beside garla's: `{python} -m pip install torch` \
                 (or set GARLA_PYTHON to an interpreter that has it), then rerun"
            ),
        )
    };
    let version = match Command::new(&python)
        .args(["-c", "import torch; print(torch.__version__)"])
        .output()
    {
        Err(e) => return unavailable(format!("cannot run `{python}`: {e}")),
        Ok(out) if !out.status.success() => {
            return unavailable(format!("`{python}` cannot import torch"));
        }
        Ok(out) => String::from_utf8_lossy(&out.stdout).trim().to_string(),
    };
    let args = [
        "-".to_string(),
        format!("--batch={batch}"),
        format!("--seconds={seconds}"),
        format!("--threads={threads}"),
        format!("--obs-dim={obs_dim}"),
        format!("--action-dim={action_dim}"),
    ];
    let failed = |note: String| {
        Reference::without_figure(
            ReferenceStatus::Failed,
            Some(version.clone()),
            threads,
            note,
        )
    };
    let output = Command::new(&python)
        .args(&args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .and_then(|mut child| {
            child
                .stdin
                .take()
                .expect("stdin is piped")
                .write_all(SCRIPT.as_bytes())?;
            child.wait_with_output()
        });
    let output = match output {
        Ok(output) => output,
        Err(e) => return failed(format!("cannot run the reference with `{python}`: {e}")),
    };
    let stdout = String::from_utf8_lossy(&output.stdout);
    let figure = stdout
        .lines()
        .rev()
        .find_map(|line| serde_json::from_str::<serde_json::Value>(line).ok())
        .and_then(|v| v["updates_per_s"].as_f64());
    match (output.status.success(), figure) {
        (true, Some(updates_per_s)) if updates_per_s > 0.0 => Reference {
            status: ReferenceStatus::Measured,
            updates_per_s: Some(updates_per_s),
            ratio: Some(garla_updates_per_s / updates_per_s),
            torch: Some(version),
            threads,
            note: format!("learner/bench/td3_torch.py {}", args[1..].join(" ")),
        },
        _ => {
            let stderr = String::from_utf8_lossy(&output.stderr);
            let tail: Vec<&str> = stderr.lines().rev().take(3).collect();
            failed(format!(
                "the reference (torch {version}) did not print a figure ({}): {}",
                output.status,
                tail.into_iter().rev().collect::<Vec<_>>().join(" | ")
            ))
        }
    }
}

/// The line printed under garla's figure.
pub fn describe(reference: &Reference) -> String {
    match (reference.updates_per_s, reference.ratio) {
        (Some(ups), Some(ratio)) => format!(
            "PyTorch reference: {ups:.1} TD3 updates/s (torch {}, {} threads); garla ÷ PyTorch = {ratio:.2}",
            reference.torch.as_deref().unwrap_or("?"),
            reference.threads
        ),
        _ => format!("PyTorch reference: not measured: {}", reference.note),
    }
}
