//! The text formats: config files and a checkpoint's `state.json`.

use garla_actors::run_folder::RunCounters;
use garla_replay::RateLimiterCounters;

/// The shipped configs (the task configs and their extensions).
pub fn config_seeds() -> Vec<Vec<u8>> {
    [
        include_str!("../../configs/door.toml"),
        include_str!("../../configs/switch.toml"),
        include_str!("../../configs/switch-eased.toml"),
        include_str!("../../configs/cylinder.toml"),
        include_str!("../../configs/mug.toml"),
        include_str!("../../configs/pitcher.toml"),
        include_str!("../../configs/atog.toml"),
    ]
    .into_iter()
    .map(|text| text.as_bytes().to_vec())
    .collect()
}

/// `state.json` of a fresh run and of one well into training.
pub fn state_seeds() -> Vec<Vec<u8>> {
    let trained = RunCounters {
        episodes: 120,
        successes: 40,
        env_steps: 24_000,
        updates: 5_000,
        policy_version: 2_500,
        classifier_version: 12,
        replay_transitions: 24_000,
        grasp_dataset: 120,
        limiter: RateLimiterCounters {
            inserts: 24_000,
            samples: 1_280_000,
        },
        recent_successes: vec![true, false, true],
        resumes: 1,
        wall_seconds: 1234.5,
        ..RunCounters::default()
    };
    [RunCounters::default(), trained]
        .iter()
        .map(|c| serde_json::to_vec_pretty(c).expect("serializes"))
        .collect()
}
