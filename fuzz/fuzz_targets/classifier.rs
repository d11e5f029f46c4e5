//! Classifier records (`Togc::load_weights`), what rollout actors load the classifier's
//! broadcast weights with, here without the length check in front of it
//! (`garla_actors::system::classifier_check`): the loader must refuse bad bytes alone.
#![no_main]

use garla_fuzz::learner::{classifier_seeds, togc_config};
use garla_learner::{Device, Togc};
use libfuzzer_sys::fuzz_target;

fuzz_target!(init: garla_fuzz::write_seeds(classifier_seeds), |data: &[u8]| {
    let mut togc = Togc::new(togc_config(), &Device::flex()).expect("a valid config");
    if togc.load_weights(data).is_ok() {
        let bytes = togc.weights_bytes().expect("loaded weights encode");
        let mut again = Togc::new(togc_config(), &Device::flex()).expect("a valid config");
        again.load_weights(&bytes).expect("re-encoded weights load");
    }
});
