//! The garla config file: one TOML file per experiment, one table per role (`[env]`,
//! `[grasps]`, `[learner.*]`, `[run]`). Each role's crate owns its table's schema, defaults
//! and validation; this type only assembles them and refuses unknown tables. The shipped
//! configs of the tasks (`configs/<task>.toml`) are embedded.

use std::path::Path;

use garla_actors::{RunConfig, ScrapeSecurity, TransportSecurity};
use garla_envs::{EnvConfig, GraspsConfig, TaskKind};
use garla_learner::LearnerConfig;
use serde::{Deserialize, Serialize};

use crate::error::{Context, Result, RunError};

/// A whole garla config file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct GarlaConfig {
    /// The `[env]` table: task, physics and control.
    pub env: EnvConfig,
    /// The `[grasps]` table: depth views, GEN, the grasp controller.
    pub grasps: GraspsConfig,
    /// The `[learner.*]` tables: TD3, replay and HER, rate limiter, TOGC, WeightGrasp,
    /// grasp selector.
    pub learner: LearnerConfig,
    /// The `[run]` table: rollout actors, episodes, seeds, broadcast and checkpoint periods.
    pub run: RunConfig,
    /// The `[transport]` table: TLS, logins and access control for runs on shared networks.
    pub transport: TransportSecurity,
    /// The `[scrape]` table: HTTPS and logins for the `/metrics` endpoint.
    pub scrape: ScrapeSecurity,
}

impl GarlaConfig {
    /// Reads and validates a config file; errors name the file and the bad key.
    ///
    /// A file may start with `base = "OTHER.toml"` (a path from the file's folder): it is then
    /// that config with this file's keys merged over it, key by key.
    ///
    /// (A file without `base` is parsed straight into the config, so that seeds above
    /// `i64::MAX`, which a TOML table cannot hold, still load.)
    pub fn load(path: &Path) -> Result<Self> {
        let text = read_config(path)?;
        let has_base = toml::from_str::<toml::Table>(&text).is_ok_and(|t| t.contains_key("base"));
        if has_base {
            Self::load_with_overrides(path, &toml::Table::new(), "no overrides")
        } else {
            Self::parse(&text, &path.display().to_string())
        }
    }

    /// Reads a config file with `overrides` merged over it key by key (a table of the same
    /// shape as the file, e.g. an experiment's `[overrides.learner.td3]`), then validates the
    /// result; errors name both origins.
    pub fn load_with_overrides(
        path: &Path,
        overrides: &toml::Table,
        overrides_origin: &str,
    ) -> Result<Self> {
        let mut table = read_table(path, 0)?;
        merge_tables(&mut table, overrides);
        let origin = if overrides.is_empty() {
            path.display().to_string()
        } else {
            format!("{} with {overrides_origin}", path.display())
        };
        Self::parse(&toml::to_string(&table)?, &origin)
    }

    /// Parses and validates config text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self> {
        let config: GarlaConfig = parse_toml(text, origin)?;
        config.validate()?;
        Ok(config)
    }

    /// The config with the `[transport]` and `[scrape]` tables of `file` (a `--transport`
    /// file: what `garla certs` writes to DIR/transport.toml) in place of its own, so the
    /// files that secure a cluster stay apart from the run's settings. The file may hold
    /// nothing else.
    pub fn secured_by(mut self, file: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(file)
            .with_context(|| format!("--transport {}: cannot read it", file.display()))?;
        let origin = format!(
            "--transport {} (only [transport] and [scrape])",
            file.display()
        );
        let tables: SecurityTables = parse_toml(&text, &origin)?;
        if tables.transport.is_none() && tables.scrape.is_none() {
            return Err(RunError::Invalid(format!(
                "{origin}: it has neither table; `garla certs --out DIR` writes one as \
                 DIR/transport.toml"
            )));
        }
        if let Some(transport) = tables.transport {
            self.transport = transport;
        }
        if let Some(scrape) = tables.scrape {
            self.scrape = scrape;
        }
        self.validate().with_context(|| origin.clone())?;
        Ok(self)
    }

    /// Checks every table; the error names the first bad key.
    pub fn validate(&self) -> Result<()> {
        self.env.validate()?;
        self.grasps.validate()?;
        self.learner.validate()?;
        self.run.validate()?;
        self.transport.validate()?;
        self.scrape.validate()?;
        Ok(())
    }

    /// The config as TOML with every default spelled out (what a run folder records).
    pub fn to_toml(&self) -> Result<String> {
        Ok(toml::to_string(self)?)
    }

    /// The shipped config of a task (`configs/<task>.toml`, embedded in the binary): the
    /// seed's settings for it.
    pub fn shipped(task: TaskKind) -> Result<Self> {
        // The file's text and its name in errors, from one spelling of the name.
        macro_rules! shipped {
            ($file:literal) => {
                (
                    include_str!(concat!("../../configs/", $file)),
                    concat!("configs/", $file),
                )
            };
        }
        let (text, origin) = match task {
            TaskKind::Door => shipped!("door.toml"),
            TaskKind::Switch => shipped!("switch.toml"),
            TaskKind::Mug => shipped!("mug.toml"),
            TaskKind::Pitcher => shipped!("pitcher.toml"),
            TaskKind::Cylinder => shipped!("cylinder.toml"),
        };
        Self::parse(text, origin)
    }

    /// The config of a task: the file if given, else the task's shipped config (see
    /// [`GarlaConfig::shipped`]; the door's when no task is named). A task named on the
    /// command line must agree with the file's.
    pub fn for_task(path: Option<&Path>, task: Option<TaskKind>) -> Result<Self> {
        let mut config = match (path, task) {
            (Some(p), _) => Self::load(p)?,
            (None, Some(task)) => Self::shipped(task)?,
            // No task named: the door's shipped config, so that every command without a
            // config sees the same defaults as one given `configs/door.toml`.
            (None, None) => Self::shipped(TaskKind::Door)?,
        };
        if let Some(task) = task {
            if path.is_some() && config.env.task != task {
                return Err(RunError::Invalid(format!(
                    "--env {} contradicts env.task = \"{}\" in the config file; drop one of them",
                    task.name(),
                    config.env.task.name()
                )));
            }
            config.env.task = task;
        }
        Ok(config)
    }
}

/// How many `base` files a config may chain through (a loop is refused at this depth).
const MAX_BASE_DEPTH: usize = 8;

/// A config file as a table, with its `base` chain (if any) resolved.
fn read_table(path: &Path, depth: usize) -> Result<toml::Table> {
    let text = read_config(path)?;
    let mut table: toml::Table = parse_toml(&text, &path.display().to_string())?;
    let Some(base) = table.remove("base") else {
        return Ok(table);
    };
    let Some(base) = base.as_str() else {
        return Err(RunError::Invalid(format!(
            "{}: base must be the path of another config file, as a string",
            path.display()
        )));
    };
    if depth >= MAX_BASE_DEPTH {
        return Err(RunError::Invalid(format!(
            "{}: more than {MAX_BASE_DEPTH} configs chained through `base`; do they name \
             each other in a loop?",
            path.display()
        )));
    }
    let base_path = path.parent().unwrap_or(Path::new(".")).join(base);
    let mut merged = read_table(&base_path, depth + 1)
        .with_context(|| format!("in the base of {}", path.display()))?;
    merge_tables(&mut merged, &table);
    Ok(merged)
}

/// `text` as TOML of type `T`; a syntax or schema error names `origin`.
fn parse_toml<T: serde::de::DeserializeOwned>(text: &str, origin: &str) -> Result<T> {
    toml::from_str(text).map_err(|e| {
        RunError::Env(garla_envs::EnvError::ConfigParse {
            origin: origin.to_string(),
            message: e.to_string(),
        })
    })
}

/// What a `--transport` file holds.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SecurityTables {
    transport: Option<TransportSecurity>,
    scrape: Option<ScrapeSecurity>,
}

/// The text of a config file.
fn read_config(path: &Path) -> Result<String> {
    std::fs::read_to_string(path)
        .with_context(|| format!("cannot read config file {}", path.display()))
}

/// Writes every key of `over` into `base`; tables merge recursively, anything else replaces.
fn merge_tables(base: &mut toml::Table, over: &toml::Table) {
    for (key, value) in over {
        match (base.get_mut(key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_tables(b, o),
            _ => {
                base.insert(key.clone(), value.clone());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_configs_parse_and_name_their_task() {
        let door = GarlaConfig::parse(include_str!("../../configs/door.toml"), "configs/door.toml")
            .unwrap();
        assert_eq!(door.env.task, TaskKind::Door);
        let switch = GarlaConfig::parse(
            include_str!("../../configs/switch.toml"),
            "configs/switch.toml",
        )
        .unwrap();
        assert_eq!(switch.env.task, TaskKind::Switch);
        assert_eq!(switch.env.switch_angle, 3.0);
        // The seed's learning rates (§5.4): door 3e-5, switch 3e-6.
        assert_eq!(door.learner.td3.actor_lr, 3e-5);
        assert_eq!(switch.learner.td3.critic_lr, 3e-6);
        // The resolved config reads back as the same config.
        let again = GarlaConfig::parse(&switch.to_toml().unwrap(), "resolved").unwrap();
        assert_eq!(again, switch);
    }

    #[test]
    fn an_unknown_table_or_key_is_refused_by_name() {
        let err = GarlaConfig::parse("[lerner]\nlr = 1.0\n", "x.toml").unwrap_err();
        assert!(err.to_string().contains("lerner"), "{err}");
        let err = GarlaConfig::parse("[learner.td3]\nactor_rl = 1.0\n", "x.toml").unwrap_err();
        assert!(err.to_string().contains("actor_rl"), "{err}");
        let err = GarlaConfig::parse("[run]\nactors = 0\n", "x.toml").unwrap_err();
        assert!(err.to_string().contains("run.actors"), "{err}");
        let err = GarlaConfig::parse("[env]\nframe_skp = 3\n", "x.toml").unwrap_err();
        assert!(
            err.to_string().contains("frame_skp") && err.to_string().contains("x.toml"),
            "{err}"
        );
    }

    #[test]
    fn every_shipped_config_shows_the_security_tables_and_they_parse_uncommented() {
        for (name, text) in [
            ("door", include_str!("../../configs/door.toml")),
            ("switch", include_str!("../../configs/switch.toml")),
            (
                "switch-eased",
                include_str!("../../configs/switch-eased.toml"),
            ),
            ("mug", include_str!("../../configs/mug.toml")),
            ("pitcher", include_str!("../../configs/pitcher.toml")),
            ("cylinder", include_str!("../../configs/cylinder.toml")),
        ] {
            let block: String = text
                .lines()
                .skip_while(|l| *l != "# [transport]")
                .filter_map(|l| l.strip_prefix("# ").or(l.strip_prefix('#')))
                .map(|l| format!("{l}\n"))
                .collect();
            assert!(
                block.starts_with("[transport]"),
                "{name}: no commented [transport]"
            );
            let tables: SecurityTables = toml::from_str(&block)
                .unwrap_or_else(|e| panic!("{name}: the commented tables do not parse: {e}"));
            let transport = tables.transport.expect("[transport]");
            assert!(transport.tls() && transport.access_control_on(), "{name}");
            assert!(transport.learner.key.is_some() && transport.actor.key.is_some());
            assert!(tables.scrape.is_some_and(|s| s.tls), "{name}: [scrape] tls");
        }
    }

    #[test]
    fn a_transport_file_replaces_the_security_tables_and_nothing_else() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("transport.toml");
        std::fs::write(
            &file,
            "[transport]\nroot_ca = \"ca.pem\"\n\n[transport.learner]\ncertificate = \"l.pem\"\n\
             key = \"l-key.pem\"\n\n[transport.actor]\ncertificate = \"a.pem\"\nkey = \"a-key.pem\"\n\n\
             [scrape]\ntls = true\n",
        )
        .unwrap();
        let door = GarlaConfig::shipped(TaskKind::Door).unwrap();
        let secured = door.clone().secured_by(&file).unwrap();
        assert_eq!(secured.transport.root_ca.as_deref(), Some("ca.pem"));
        assert!(secured.scrape.tls);
        assert_eq!(secured.learner, door.learner);
        assert_eq!(secured.run, door.run);
        // Anything but the two tables is refused by name, and so is a file with neither.
        std::fs::write(&file, "[run]\nepisodes = 3\n").unwrap();
        let err = door.clone().secured_by(&file).unwrap_err().to_string();
        assert!(err.contains("run") && err.contains("--transport"), "{err}");
        std::fs::write(&file, "").unwrap();
        let err = door.clone().secured_by(&file).unwrap_err().to_string();
        assert!(err.contains("neither"), "{err}");
        // A table that cannot work is refused as the config's would be.
        std::fs::write(&file, "[transport]\nroot_ca = \"ca.pem\"\n").unwrap();
        let err = door.secured_by(&file).unwrap_err();
        let chain = format!("{err} {:?}", err);
        assert!(chain.contains("learner.certificate"), "{chain}");
    }

    #[test]
    fn overrides_replace_single_keys_and_keep_the_rest() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("base.toml");
        std::fs::write(
            &path,
            "[env]\ntask = \"door\"\n[learner.td3]\nactor_lr = 3e-5\ngamma = 0.9\n",
        )
        .unwrap();
        let over: toml::Table = toml::from_str("[learner.td3]\nactor_lr = 1e-3\n").unwrap();
        let c = GarlaConfig::load_with_overrides(&path, &over, "[overrides]").unwrap();
        assert_eq!(c.learner.td3.actor_lr, 1e-3);
        assert_eq!(c.learner.td3.gamma, 0.9);
        assert_eq!(c.env.task, TaskKind::Door);
        // A misspelt override is refused by name, with where it came from.
        let bad: toml::Table = toml::from_str("[learner.td3]\nactor_rl = 1e-3\n").unwrap();
        let err = GarlaConfig::load_with_overrides(&path, &bad, "[overrides] of x.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("actor_rl") && err.contains("x.toml"), "{err}");
    }

    #[test]
    fn the_eased_switch_is_the_seeds_switch_but_for_the_keys_it_names() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/switch-eased.toml");
        let eased = GarlaConfig::load(&path).unwrap();
        let mut expected = GarlaConfig::shipped(TaskKind::Switch).unwrap();
        expected.env.switch_angle = 0.75;
        expected.learner.td3.actor_lr = 3e-4;
        expected.learner.td3.critic_lr = 3e-4;
        expected.learner.rate_limiter.samples_per_insert = 16.0;
        expected.learner.togc.min_per_class = 5;
        expected.run.id = "switch-eased".into();
        expected.run.episodes = 2000;
        // Not an easing: the main job ends with videos of its final policy.
        expected.run.final_videos = true;
        assert_eq!(eased, expected);
    }

    #[test]
    fn a_config_file_holds_any_u64_seed() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.toml");
        std::fs::write(&path, "[run]\nseed = 16610677807223098294\n").unwrap();
        assert_eq!(
            GarlaConfig::load(&path).unwrap().run.seed,
            16_610_677_807_223_098_294
        );
    }

    #[test]
    fn a_config_with_a_base_is_the_base_with_its_own_keys_over_it() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("task.toml"),
            "[env]\ntask = \"door\"\n[learner.td3]\nactor_lr = 3e-5\ngamma = 0.9\n",
        )
        .unwrap();
        let eased = dir.path().join("eased.toml");
        std::fs::write(
            &eased,
            "base = \"task.toml\"\n[learner.td3]\nactor_lr = 3e-4\n",
        )
        .unwrap();
        let c = GarlaConfig::load(&eased).unwrap();
        assert_eq!(c.learner.td3.actor_lr, 3e-4);
        assert_eq!(c.learner.td3.gamma, 0.9);
        assert_eq!(c.env.task, TaskKind::Door);
        // A missing base and a loop are refused by name.
        std::fs::write(&eased, "base = \"nowhere.toml\"\n").unwrap();
        let err = format!(
            "{:#}",
            anyhow::Error::from(GarlaConfig::load(&eased).unwrap_err())
        );
        assert!(
            err.contains("nowhere.toml") && err.contains("eased.toml"),
            "{err}"
        );
        std::fs::write(&eased, "base = \"eased.toml\"\n").unwrap();
        let err = format!(
            "{:#}",
            anyhow::Error::from(GarlaConfig::load(&eased).unwrap_err())
        );
        assert!(err.contains("loop"), "{err}");
    }

    #[test]
    fn an_out_of_range_value_is_refused_by_key() {
        let err = GarlaConfig::parse("[env]\nmax_delta_position = 5.0\n", "x.toml").unwrap_err();
        assert!(err.to_string().contains("env.max_delta_position"), "{err}");
    }

    #[test]
    fn the_command_line_task_must_agree_with_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("door.toml");
        std::fs::write(&path, "[env]\ntask = \"door\"\n").unwrap();
        assert!(GarlaConfig::for_task(Some(&path), Some(TaskKind::Switch)).is_err());
        assert_eq!(
            GarlaConfig::for_task(Some(&path), None).unwrap().env.task,
            TaskKind::Door
        );
        assert_eq!(
            GarlaConfig::for_task(None, Some(TaskKind::Switch))
                .unwrap()
                .env
                .task,
            TaskKind::Switch
        );
        // A task alone is its shipped config (the door's own learning rate, not the default).
        assert_eq!(
            GarlaConfig::for_task(None, Some(TaskKind::Door)).unwrap(),
            GarlaConfig::shipped(TaskKind::Door).unwrap()
        );
        // Neither a file nor a task: the door's shipped config too, the very file in
        // configs/ (so `garla grasps` and `garla grasps --config configs/door.toml` build one
        // candidate set, not one from the code's defaults and one from the file).
        let shipped_file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/door.toml");
        assert_eq!(
            GarlaConfig::for_task(None, None).unwrap(),
            GarlaConfig::load(&shipped_file).unwrap()
        );
        let missing = dir.path().join("nope.toml");
        let err = anyhow::Error::from(GarlaConfig::for_task(Some(&missing), None).unwrap_err());
        assert!(format!("{err:#}").contains("nope.toml"), "{err:#}");
    }
}
