//! Config files (`GarlaConfig::parse`: TOML, then every table's validation). A config that
//! parses must also survive what a run folder does with it: written out with every default
//! spelled out, read back the same.
#![no_main]

use garla_run::GarlaConfig;
use libfuzzer_sys::fuzz_target;

fuzz_target!(init: garla_fuzz::write_seeds(garla_fuzz::text::config_seeds), |data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(config) = GarlaConfig::parse(text, "fuzz input") else {
        return;
    };
    if let Ok(written) = config.to_toml() {
        let again = GarlaConfig::parse(&written, "written config").expect("a written config parses");
        assert_eq!(again, config, "a config changed through to_toml and parse");
    }
});
