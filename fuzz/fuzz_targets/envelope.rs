//! Envelopes (`garla_protocol::decode` / `decode_kind`), what every role receives from the
//! network. Anything decoded must also re-encode to a message that decodes to the same.
#![no_main]

use garla_fuzz::envelope::{expectation, seeds};
use garla_protocol::{MessageKind, decode, decode_kind, encode};
use libfuzzer_sys::fuzz_target;

fuzz_target!(init: garla_fuzz::write_seeds(seeds), |data: &[u8]| {
    let expect = expectation();
    let Ok(decoded) = decode(data, &expect) else {
        return;
    };
    for kind in MessageKind::ALL {
        let again = decode_kind(data, &expect, kind);
        assert_eq!(again.is_ok(), kind == decoded.kind(), "decode_kind({kind}) disagrees");
    }
    let bytes = encode(&decoded.header, &decoded.message).expect("a decoded message encodes");
    let round = decode(&bytes, &expect).expect("a re-encoded message decodes");
    assert_eq!(round, decoded, "a message changed through encode and decode");
});
