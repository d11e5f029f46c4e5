//! Classifier records (`Togc::load_weights`), what rollout actors load the classifier's
//! broadcast weights with, here without the length check in front of it
//! (`garla_actors::system::classifier_check`): the loader must refuse bad bytes alone. One
//! classifier takes every input, as a rollout actor's copy takes every broadcast.
#![no_main]

use std::cell::RefCell;

use garla_fuzz::learner::{classifier_seeds, togc_config};
use garla_learner::{Device, Togc};
use libfuzzer_sys::fuzz_target;

thread_local! {
    static TOGC: RefCell<Togc> =
        RefCell::new(Togc::new(togc_config(), &Device::flex()).expect("a valid config"));
}

fuzz_target!(init: garla_fuzz::write_seeds(classifier_seeds), |data: &[u8]| {
    TOGC.with_borrow_mut(|togc| {
        if togc.load_weights(data).is_ok() {
            let bytes = togc.weights_bytes().expect("loaded weights encode");
            togc.load_weights(&bytes).expect("re-encoded weights load");
        }
    });
});
