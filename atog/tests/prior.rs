//! The runtime's stability prior (the TOGC's optional input, seed §6.2) on real MuJoCo: each
//! feasible switch candidate's prior is the branch's probability for the very crop the labelled
//! domain stores for it, so a run and `garla atog compare` see one value per grasp; a file that
//! is not a branch is an error naming it.

use burn::tensor::Device;
use garla_atog::pointconv::GroupingPlan;
use garla_atog::{BranchConfig, CropConfig, DomainSpec, StabilityNet, build_domain};
use garla_atog::{save_branch, stability_priors};
use garla_envs::{CacheUse, EnvConfig, GraspsConfig, ManipulationEnv, TaskKind, task_candidates};

#[test]
fn each_candidate_s_prior_is_the_branch_on_its_domain_crop() {
    let dir = std::env::temp_dir().join(format!("garla-prior-{}", std::process::id()));
    let env_config = EnvConfig::for_task(TaskKind::Switch);
    let mut grasps = GraspsConfig::default();
    grasps.generator.num_centroids = 40;
    grasps.cache_dir = dir.join("candidates").display().to_string();
    let branch = BranchConfig::default();
    let crop = CropConfig {
        points: 256,
        ..CropConfig::default()
    };
    let spec = DomainSpec {
        env: &env_config,
        grasps: &grasps,
        crop: &crop,
        slip_limit: None,
    };
    let (domain, _) = build_domain(spec, 2, &dir.join("domain"), &|_, _| {}).unwrap();
    assert_eq!(
        domain.too_few_points, 0,
        "every switch candidate has a crop"
    );
    let device = Device::flex();
    let net = StabilityNet::new(&branch, &device).unwrap();
    let file = dir.join("branch.bin");
    save_branch(&file, &net, &branch, &crop).unwrap();

    let mut env = ManipulationEnv::new(env_config.clone()).unwrap();
    let candidates =
        task_candidates(&mut env, &env_config, &grasps, None, CacheUse::MustExist).unwrap();
    let priors = stability_priors(&candidates, &file).unwrap();
    assert_eq!(priors.len(), candidates.feasible.candidates.len());
    assert_eq!(priors.len(), domain.examples.len());
    let plans: Vec<GroupingPlan> = domain
        .examples
        .iter()
        .map(|e| GroupingPlan::new(&e.crop, &branch.layers).unwrap())
        .collect();
    let expected = net.success_probability(&plans.iter().collect::<Vec<_>>(), &device);
    for ((p, q), e) in priors.iter().zip(&expected).zip(&domain.examples) {
        assert!(
            (p - q).abs() < 1e-5,
            "candidate {}: {p} vs {q}",
            e.candidate
        );
        assert!((0.0..=1.0).contains(p));
    }
    // An untrained branch still tells the candidates apart (not one constant).
    let spread = priors.iter().copied().fold(f32::MIN, f32::max)
        - priors.iter().copied().fold(f32::MAX, f32::min);
    assert!(spread > 1e-4, "priors spread {spread}");

    let not_a_branch = dir.join("not-a-branch.bin");
    std::fs::write(&not_a_branch, b"weights?").unwrap();
    let err = stability_priors(&candidates, &not_a_branch)
        .unwrap_err()
        .to_string();
    assert!(err.contains("not-a-branch.bin"), "{err}");
    std::fs::remove_dir_all(dir).ok();
}
