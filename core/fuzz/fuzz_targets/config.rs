//! Fuzzes the TOML configs the `ramm` program reads: the training config (`ramm train
//! --config`, and the `config.toml` a run saves and `--resume` reads back), the navigation and
//! the pick task configs (`ramm run`/`eval --config`). The input is each of them in turn; each
//! accepted config (parsed and validated) must serialise and load back to itself — what a run
//! saves, its resume reads.
#![no_main]

use libfuzzer_sys::fuzz_target;
use ramm_sim::env::config::NavConfig;
use ramm_sim::env::pick::config::PickConfig;
use ramm_train::config::TrainConfig;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(c) = TrainConfig::from_toml(text) {
        let saved = c.to_toml().expect("a valid training config serialises");
        let back = TrainConfig::from_toml(&saved).expect("a saved training config loads");
        assert_eq!(back, c, "training config round trip:\n{saved}");
    }
    if let Ok(c) = NavConfig::from_toml(text) {
        let saved = toml::to_string(&c).expect("a valid navigation config serialises");
        let back = NavConfig::from_toml(&saved).expect("a saved navigation config loads");
        assert_eq!(back, c, "navigation config round trip:\n{saved}");
    }
    if let Ok(c) = PickConfig::from_toml(text) {
        let saved = toml::to_string(&c).expect("a valid pick config serialises");
        let back = PickConfig::from_toml(&saved).expect("a saved pick config loads");
        assert_eq!(back, c, "pick config round trip:\n{saved}");
    }
});
