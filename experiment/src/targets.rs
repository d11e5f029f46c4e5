//! `DIR/prometheus-targets.json`: the `/metrics` endpoints of an experiment's live runs, in
//! the format of Prometheus's file-based service discovery (`file_sd_configs`), so that one
//! Prometheus job follows every run of an experiment as runs start, end and move between
//! hosts. `cluster/prometheus.yml` reads it.
//!
//! One target group per live run, labelled with the experiment's name; the run's own `run`,
//! `agent` and `seed` labels come from its metrics' constant labels. The file is rewritten
//! whole (written beside, then renamed) at each change, so Prometheus never reads half of it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::error::{Context, Result};
use serde::{Deserialize, Serialize};

/// The targets file's name in the experiment folder.
pub const TARGETS_FILE: &str = "prometheus-targets.json";

/// One target group of a file-SD file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetGroup {
    /// `host:port` of the endpoints (one: the run's learner).
    pub targets: Vec<String>,
    /// Labels Prometheus adds to every series scraped from these targets.
    pub labels: BTreeMap<String, String>,
}

/// The live runs' endpoints, kept in step with the targets file.
#[derive(Debug)]
pub struct PrometheusTargets {
    path: PathBuf,
    experiment: String,
    live: BTreeMap<String, String>,
}

impl PrometheusTargets {
    /// Starts the targets file of the experiment folder `dir` with no live run (a file left by
    /// an earlier invocation is emptied: none of its runs is live any more).
    pub fn create(dir: &Path) -> Result<Self> {
        let experiment = dir
            .canonicalize()
            .ok()
            .and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()))
            .unwrap_or_else(|| "experiment".into());
        let targets = Self {
            path: dir.join(TARGETS_FILE),
            experiment,
            live: BTreeMap::new(),
        };
        targets.write()?;
        Ok(targets)
    }

    /// Records that `run` serves its metrics at `endpoint` (rewrites the file if that changed).
    pub fn set(&mut self, run: &str, endpoint: &str) -> Result<()> {
        if self.live.get(run).map(String::as_str) == Some(endpoint) {
            return Ok(());
        }
        self.live.insert(run.to_string(), endpoint.to_string());
        self.write()
    }

    /// Records that `run` ended (rewrites the file if it was listed).
    pub fn remove(&mut self, run: &str) -> Result<()> {
        if self.live.remove(run).is_some() {
            self.write()?;
        }
        Ok(())
    }

    /// Whether `run` is listed.
    pub fn contains(&self, run: &str) -> bool {
        self.live.contains_key(run)
    }

    /// Writes the target groups, one per live run, in run-name order.
    fn write(&self) -> Result<()> {
        let groups: Vec<TargetGroup> = self
            .live
            .values()
            .map(|endpoint| TargetGroup {
                targets: vec![endpoint.clone()],
                labels: BTreeMap::from([("experiment".to_string(), self.experiment.clone())]),
            })
            .collect();
        let text = serde_json::to_string_pretty(&groups)?;
        garla_support::fs::write_atomic(&self.path, text.as_bytes())
            .with_context(|| format!("cannot write {}", self.path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read_targets(path: &Path) -> Result<Vec<TargetGroup>> {
        Ok(serde_json::from_str(&std::fs::read_to_string(path)?)?)
    }

    #[test]
    fn the_file_lists_one_group_per_live_run_and_drops_a_run_when_it_ends() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(TARGETS_FILE);
        std::fs::write(&path, "[{\"targets\":[\"stale:1\"],\"labels\":{}}]").unwrap();
        let mut targets = PrometheusTargets::create(dir.path()).unwrap();
        assert!(
            read_targets(&path).unwrap().is_empty(),
            "a stale file is emptied"
        );

        targets.set("garla-seed0", "127.0.0.1:40001").unwrap();
        targets.set("random-seed0", "127.0.0.1:40002").unwrap();
        let groups = read_targets(&path).unwrap();
        assert_eq!(groups.len(), 2);
        assert_eq!(groups[0].targets, vec!["127.0.0.1:40001".to_string()]);
        assert_eq!(groups[1].targets, vec!["127.0.0.1:40002".to_string()]);
        let name = dir.path().canonicalize().unwrap();
        let name = name.file_name().unwrap().to_string_lossy();
        assert_eq!(groups[0].labels["experiment"], name);

        targets.remove("garla-seed0").unwrap();
        let groups = read_targets(&path).unwrap();
        assert_eq!(groups.len(), 1);
        assert_eq!(groups[0].targets, vec!["127.0.0.1:40002".to_string()]);
        assert!(!targets.contains("garla-seed0"));

        // A retried run that comes back on another port replaces its old endpoint.
        targets.set("random-seed0", "127.0.0.1:40003").unwrap();
        assert_eq!(
            read_targets(&path).unwrap()[0].targets,
            vec!["127.0.0.1:40003".to_string()]
        );
        targets.remove("random-seed0").unwrap();
        assert!(read_targets(&path).unwrap().is_empty());
        let leftovers = std::fs::read_dir(dir.path()).unwrap().count();
        assert_eq!(
            leftovers, 1,
            "no temporary file is left beside the targets file"
        );
    }
}
