//! Shared by the integration tests: the data directory and the reference counts.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

pub mod mutate;

/// The data directory from `SSWNP_DATA_DIR` (relative values are relative to the repository
/// root, as CI sets it), or `None` after saying that the test skips.
pub fn data_dir(test: &str) -> Option<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    match sswnp_datasets::data_dir::data_dir_from_env(&root) {
        Some(d) => Some(d),
        None => {
            eprintln!(
                "{test}: SSWNP_DATA_DIR is not set; skipping (CI sets it to ../shared/datasets)"
            );
            None
        }
    }
}

/// One row of the ETH-UCY table in shared/datasets/README.md ("Sequence counts").
pub struct EthRef {
    pub split: &'static str,
    pub part: &'static str,
    pub files: usize,
    pub sequences: usize,
    pub agents: usize,
    /// Rounded to one decimal in the README.
    pub mean_agents: f64,
    pub max_agents: usize,
}

const fn r(
    split: &'static str,
    part: &'static str,
    files: usize,
    sequences: usize,
    agents: usize,
    mean_agents: f64,
    max_agents: usize,
) -> EthRef {
    EthRef {
        split,
        part,
        files,
        sequences,
        agents,
        mean_agents,
        max_agents,
    }
}

/// shared/datasets/README.md, section 1, "Sequence counts" (Social-GAN loop, min_ped = 1).
pub const ETH_UCY_README: [EthRef; 15] = [
    r("eth", "train", 7, 2785, 29809, 10.7, 57),
    r("eth", "val", 7, 660, 5349, 8.1, 42),
    r("eth", "test", 1, 70, 181, 2.6, 5),
    r("hotel", "train", 7, 2594, 29152, 11.2, 57),
    r("hotel", "val", 7, 621, 5136, 8.3, 42),
    r("hotel", "test", 1, 301, 1053, 3.5, 8),
    r("univ", "train", 6, 2076, 9231, 4.4, 14),
    r("univ", "val", 6, 530, 2708, 5.1, 13),
    r("univ", "test", 2, 947, 24334, 25.7, 57),
    r("zara1", "train", 7, 2322, 28010, 12.1, 57),
    r("zara1", "val", 7, 605, 5118, 8.5, 42),
    r("zara1", "test", 1, 602, 2253, 3.7, 14),
    r("zara2", "train", 7, 2112, 25507, 12.1, 57),
    r("zara2", "val", 7, 501, 4173, 8.3, 42),
    r("zara2", "test", 1, 921, 5833, 6.3, 14),
];

/// README: test counts when single-pedestrian windows are kept (`>= 1`): (split, sequences, agents).
pub const ETH_UCY_TEST_MIN_PED_0: [(&str, usize, usize); 5] = [
    ("eth", 253, 364),
    ("hotel", 445, 1197),
    ("univ", 947, 24334),
    ("zara1", 705, 2356),
    ("zara2", 998, 5910),
];

/// README section 2c: 20-frame windows at stride 1 of the SocialVAE rebound scenes.
pub const SOCIALVAE_WINDOWS: [(&str, usize, usize); 2] =
    [("train", 3754, 20597), ("test", 938, 5126)];

/// README section 3: (file stem, scenes, mean agents per scene, max agents per scene), counting
/// every pedestrian the Reader puts in a scene (future-only neighbours included).
pub const TRAJNET_README: [(&str, usize, f64, usize); 7] = [
    ("biwi_hotel", 229, 13.8, 27),
    ("crowds_students001", 5265, 67.4, 93),
    ("crowds_students003", 4262, 51.0, 68),
    ("crowds_zara01", 1017, 11.0, 22),
    ("crowds_zara03", 955, 11.9, 23),
    ("lcas", 889, 19.0, 31),
    ("wildtrack", 1101, 38.3, 60),
];
