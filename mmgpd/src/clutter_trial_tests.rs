use super::*;

/// A world whose answers are scripted: `proposals` grasps of `grasp_type` per generation, the
/// candidates at or past `reachable_from` reachable once `samples` reaches `reachable_samples`,
/// and execution results taken from `results` in turn (a success removes one object).
struct Scripted {
    objects: usize,
    removed: usize,
    grasp_type: GraspType,
    proposals: usize,
    reachable_from: usize,
    reachable_samples: usize,
    results: Vec<GraspResult>,
    samples_asked: Vec<usize>,
    reachability_asked: usize,
    last_samples: usize,
}

impl Scripted {
    fn new(objects: usize, results: Vec<GraspResult>) -> Self {
        Scripted {
            objects,
            removed: 0,
            grasp_type: GraspType::Pincher,
            proposals: 30,
            reachable_from: 0,
            reachable_samples: 0,
            results,
            samples_asked: Vec::new(),
            reachability_asked: 0,
            last_samples: 0,
        }
    }
}

impl ClutterWorld for Scripted {
    fn objects_left(&self) -> usize {
        self.objects
    }

    fn objects_removed(&self) -> usize {
        self.removed
    }

    fn propose(&mut self, samples: usize) -> Result<Vec<Proposal>, MmgpdError> {
        self.samples_asked.push(samples);
        self.last_samples = samples;
        Ok((0..self.proposals)
            .map(|candidate| Proposal {
                candidate,
                grasp_type: self.grasp_type,
                probability: 1.0 - candidate as f32 / 100.0,
            })
            .collect())
    }

    fn reachable(&mut self, proposal: &Proposal) -> Result<bool, MmgpdError> {
        self.reachability_asked += 1;
        Ok(
            proposal.candidate >= self.reachable_from
                && self.last_samples >= self.reachable_samples,
        )
    }

    fn execute(&mut self, _: &Proposal) -> Result<GraspResult, MmgpdError> {
        let result = if self.results.is_empty() {
            GraspResult::Success { objects: vec![0] }
        } else {
            self.results.remove(0)
        };
        if let GraspResult::Success { objects } = &result {
            self.objects -= objects.len();
            self.removed += objects.len();
        }
        Ok(result)
    }
}

fn rules() -> TrialRules {
    TrialRules {
        samples: 10,
        max_attempts: 100,
    }
}

fn failure(object: usize, cause: FailureCause) -> GraspResult {
    GraspResult::Failure {
        object: Some(object),
        cause,
    }
}

#[test]
fn three_identical_failures_end_the_trial() {
    let mut world = Scripted::new(5, vec![failure(2, FailureCause::Slip); 10]);
    let trial = run_trial(&mut world, &rules()).unwrap();
    assert_eq!(trial.stop, StopReason::RepeatedFailure);
    assert_eq!(trial.attempts.len(), 3);
    assert_eq!(trial.success_rate(), 0.0);
    assert_eq!(trial.removal_rate(), 0.0);
    assert_eq!(trial.type_usage(), [0, 0, 0, 0, 3]);
}

#[test]
fn a_different_cause_or_object_in_between_restarts_the_count() {
    let script = vec![
        failure(2, FailureCause::Slip),
        failure(2, FailureCause::Slip),
        failure(2, FailureCause::Missed),
        failure(2, FailureCause::Slip),
        failure(3, FailureCause::Slip),
        GraspResult::Success { objects: vec![1] },
        failure(3, FailureCause::Slip),
        failure(3, FailureCause::Slip),
        failure(3, FailureCause::Slip),
    ];
    let mut world = Scripted::new(5, script);
    let trial = run_trial(&mut world, &rules()).unwrap();
    assert_eq!(trial.stop, StopReason::RepeatedFailure);
    assert_eq!(trial.attempts.len(), 9);
    assert!((trial.success_rate() - 1.0 / 9.0).abs() < 1e-12);
    assert!((trial.removal_rate() - 0.2).abs() < 1e-12);
}

#[test]
fn regeneration_doubles_the_samples_and_only_the_top_25_are_planned() {
    // Reachable only from the fourth-fold samples: the first two generations find nothing.
    let mut world = Scripted::new(1, vec![]);
    world.reachable_samples = 40;
    let trial = run_trial(&mut world, &rules()).unwrap();
    assert_eq!(world.samples_asked, [10, 20, 40]);
    assert_eq!(trial.attempts[0].generations, 3);
    assert_eq!(world.reachability_asked, TOP_K + TOP_K + 1);
    assert_eq!(trial.stop, StopReason::TableClear);
    assert_eq!(trial.removal_rate(), 1.0);
}

#[test]
fn three_decisions_without_a_reachable_grasp_end_the_trial() {
    // Only the 27th proposal is reachable: past the top 25, so never planned.
    let mut world = Scripted::new(4, vec![]);
    world.reachable_from = 26;
    let trial = run_trial(&mut world, &rules()).unwrap();
    assert_eq!(trial.stop, StopReason::NoReachableGrasp);
    assert!(trial.attempts.is_empty());
    assert_eq!(trial.unreachable_decisions, 3);
    assert_eq!(world.samples_asked, [10, 20, 40, 10, 20, 40, 10, 20, 40]);
    assert_eq!(world.reachability_asked, 9 * TOP_K);
}

#[test]
fn a_cleared_table_ends_the_trial_and_the_cap_ends_a_trial_that_never_does() {
    let mut world = Scripted::new(3, vec![]);
    let trial = run_trial(&mut world, &rules()).unwrap();
    assert_eq!(
        (trial.stop, trial.attempts.len()),
        (StopReason::TableClear, 3)
    );
    assert_eq!(trial.success_rate(), 1.0);
    let alternating: Vec<GraspResult> = (0..50)
        .map(|i| failure(i % 2, FailureCause::Missed))
        .collect();
    let mut world = Scripted::new(3, alternating);
    let capped = run_trial(
        &mut world,
        &TrialRules {
            samples: 10,
            max_attempts: 7,
        },
    )
    .unwrap();
    assert_eq!(
        (capped.stop, capped.attempts.len()),
        (StopReason::AttemptLimit, 7)
    );
}

#[test]
fn a_target_pushed_out_by_the_close_is_told_from_one_never_touched() {
    let grasp = |lifted, touched_in_close, held_at_close, heavy| {
        FailureCause::of(&FailedGrasp {
            lifted,
            touched_in_close,
            held_at_close,
            heavy,
        })
    };
    assert_eq!(grasp(0, false, false, false), FailureCause::Missed);
    assert_eq!(grasp(0, true, false, false), FailureCause::PushedAway);
    assert_eq!(grasp(0, true, false, true), FailureCause::PushedAway);
    assert_eq!(grasp(0, true, true, true), FailureCause::HeavyObject);
    assert_eq!(grasp(0, true, true, false), FailureCause::Slip);
    assert_eq!(grasp(1, true, false, false), FailureCause::Slip);
    assert_eq!(grasp(2, false, false, false), FailureCause::SeveralObjects);
}
