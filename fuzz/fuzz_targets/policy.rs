//! Policy records (`Policy::from_bytes_expecting`), what rollout actors and the classifier
//! check policy weights from the network with. A record that loads must also round-trip.
#![no_main]

use garla_fuzz::learner::{policy_seeds, policy_shape};
use garla_learner::{Device, Policy};
use libfuzzer_sys::fuzz_target;

fuzz_target!(init: garla_fuzz::write_seeds(policy_seeds), |data: &[u8]| {
    let device = Device::flex();
    let Ok(policy) = Policy::from_bytes_expecting(data, &device, &policy_shape()) else {
        return;
    };
    assert!(policy.parameters_finite(), "a policy with non-finite parameters loaded");
    let bytes = policy.to_bytes().expect("a loaded policy encodes");
    let again = Policy::from_bytes_expecting(&bytes, &device, &policy_shape())
        .expect("a re-encoded policy loads");
    assert_eq!(again.version(), policy.version());
});
