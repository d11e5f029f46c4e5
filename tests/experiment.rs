//! `garla experiment`: a tiny experiment end to end (2 agents × 2 seeds × 6 episodes), its
//! CSV columns, its seeding (same root seed → same grasp sequence for the random agent),
//! resumption, the oracle restricted to its file's grasps, and `garla plot`.

mod common;

use std::path::Path;

use common::{garla, small_switch_config, write_experiment};

/// Runs `garla experiment --config file --out out`.
fn experiment(file: &Path, out: &Path) -> std::process::Output {
    garla(&[
        "experiment",
        "--config",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
}

fn rows(out: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(out.join("episodes.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

fn grasps_of(rows: &[Vec<String>], agent: &str, seed: &str) -> Vec<String> {
    rows.iter()
        .filter(|r| r[0] == agent && r[1] == seed)
        .map(|r| r[3].clone())
        .collect()
}

#[test]
fn a_tiny_experiment_runs_end_to_end_and_reproduces_its_seeds() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    small_switch_config(dir, "experiment-test");
    let body = "agents = [\"random\", \"garla\"]\nseeds = 2\nepisodes = 6\nroot_seed = 3\nactors = 1\n\
         [overrides.learner.togc]\nmin_per_class = 3\n";
    let file = write_experiment(dir, "tiny.toml", body);
    let out = dir.join("out");
    let run = experiment(&file, &out);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let header = std::fs::read_to_string(out.join("episodes.csv")).unwrap();
    assert_eq!(
        header.lines().next(),
        Some("agent,seed,episode,grasp_id,success,steps,policy_version")
    );
    let first = rows(&out);
    assert_eq!(first.len(), 2 * 2 * 6);
    let curves = std::fs::read_to_string(out.join("curves.csv")).unwrap();
    assert_eq!(
        curves.lines().next(),
        Some("agent,episode,mean,stderr,seeds")
    );
    assert_eq!(curves.lines().count(), 1 + 2 * 6);
    let png = std::fs::read(out.join("curves.png")).expect("curves.png");
    assert_eq!(&png[1..4], b"PNG");
    let summary = String::from_utf8_lossy(&run.stdout);
    assert!(
        summary.contains("| random |") && summary.contains("| garla |"),
        "{summary}"
    );
    assert!(summary.contains("garla experiment --config"), "{summary}");
    // The overrides reach every run and are stated in the summary; one row per run.
    assert!(summary.contains("min_per_class = 3"), "{summary}");
    assert!(
        summary.contains("| random-seed1 |") && summary.contains("| garla-seed0 |"),
        "{summary}"
    );
    let resolved = std::fs::read_to_string(out.join("runs/garla-seed1/config.toml")).unwrap();
    assert!(resolved.contains("min_per_class = 3"), "{resolved}");
    let (r0, r1) = (
        grasps_of(&first, "random", "0"),
        grasps_of(&first, "random", "1"),
    );
    assert_ne!(r0, r1, "two seeds, two grasp sequences");

    // Run again (into a fresh folder): the same root seed gives the same random sequences.
    let again = dir.join("again");
    let run = experiment(&file, &again);
    assert!(run.status.success());
    let second = rows(&again);
    assert_eq!(grasps_of(&second, "random", "0"), r0);
    assert_eq!(grasps_of(&second, "random", "1"), r1);

    // Into the same folder: finished runs are kept, not rerun.
    let rerun = experiment(&file, &out);
    assert!(rerun.status.success());
    assert!(String::from_utf8_lossy(&rerun.stderr).contains("done before, kept"));
    assert_eq!(rows(&out), first);

    // The oracle chooses only among its file's grasps.
    let ids: Vec<u64> = r0.iter().take(2).map(|g| g.parse().unwrap()).collect();
    std::fs::write(
        dir.join("oracle.json"),
        serde_json::to_string(&ids).unwrap(),
    )
    .unwrap();
    // (With `videos`: its run ends with a video, which summary.md links.)
    let body = "agents = [\"oracle\"]\nseeds = 1\nepisodes = 5\nactors = 1\noracle_file = \"oracle.json\"\nvideos = true\n";
    let file = write_experiment(dir, "oracle.toml", body);
    let out = dir.join("oracle-out");
    let run = experiment(&file, &out);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    for g in grasps_of(&rows(&out), "oracle", "0") {
        assert!(ids.contains(&g.parse().unwrap()), "{g} not in {ids:?}");
    }
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    let link = "(runs/oracle-seed0/episode-failure.gif)";
    assert!(summary.contains(link), "{summary}");
    assert!(out.join("runs/oracle-seed0/episode-failure.gif").is_file());

    // An oracle without a file first runs its own source, garla with a seed that is none of
    // the evaluated ones; here (3 rad in 2 episodes) it never succeeds, and the error says
    // so, naming the source run and the key that gives a file instead.
    let file = write_experiment(
        dir,
        "source.toml",
        "agents = [\"oracle\"]\nseeds = 1\nepisodes = 2\nactors = 1\n",
    );
    let source = experiment(&file, &dir.join("x"));
    assert!(!source.status.success());
    let stderr = String::from_utf8_lossy(&source.stderr);
    assert!(
        stderr.contains("oracle-source") && stderr.contains("oracle_file"),
        "{stderr}"
    );
    // `run.seed` as written (seeds use all 64 bits, more than a TOML integer holds).
    let run_seed = |run: &Path| {
        let text = std::fs::read_to_string(run.join("config.toml")).unwrap();
        let run_table = text.split("\n[run]\n").nth(1).expect("a [run] table");
        run_table
            .lines()
            .find_map(|l| l.strip_prefix("seed = "))
            .expect("run.seed")
            .to_string()
    };
    assert_ne!(
        run_seed(&dir.join("x/runs/oracle-source")),
        run_seed(&out.join("runs/oracle-seed0")),
        "the source's seed is not the evaluated seed 0"
    );
    assert!(
        !dir.join("x/runs/oracle-seed0").exists(),
        "no evaluated run before the source"
    );
}

#[test]
fn plot_redraws_a_valid_png_of_the_expected_size_and_names_a_bad_csv() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let mut csv = String::from("agent,episode,mean,stderr,seeds\n");
    for e in 1..=300 {
        let x = e as f64 / 300.0;
        csv += &format!(
            "garla,{e},{:.4},0.05,5\nrandom,{e},{:.4},0.03,5\n",
            0.8 * x,
            0.5 * x
        );
    }
    std::fs::write(dir.join("curves.csv"), csv).unwrap();
    let out = garla(&["plot", dir.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let file = std::fs::File::open(dir.join("curves.png")).unwrap();
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (960, 600));
    // Both agents' colours are drawn (garla blue, random green).
    let has = |c: [u8; 3]| buf.chunks(3).any(|p| p == c);
    assert!(has([31, 119, 180]) && has([44, 160, 44]));
    std::fs::write(
        dir.join("curves.csv"),
        "agent,episode,mean,stderr,seeds\ngarla,1,nan,0,1\n",
    )
    .unwrap();
    let bad = garla(&["plot", dir.to_str().unwrap()]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("curves.csv line 2"));
}
