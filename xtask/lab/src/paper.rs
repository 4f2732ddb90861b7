//! The SSWNP paper's numbers, transcribed once from `shared/design/paper-tables.md`: ω/λ per
//! experiment and the B / B+SSWNP results every `results/` table puts beside ours.
//!
//! Nothing else in the workspace holds a paper figure: tables and reproduce targets read them
//! from here.

/// ω (noise scale, m) and λ (weight of `L_ss`) of one paper experiment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OmegaLambda {
    /// Standard deviation of the waypoint noise, in the data's unit.
    pub omega: f64,
    /// Weight of the noise-prediction loss.
    pub lambda: f64,
}

/// Paper table "Noise factor and λ values used in our experiments".
pub fn omega_lambda(dataset: &str, split: &str) -> Option<OmegaLambda> {
    let (omega, lambda) = match (dataset, split) {
        ("nba", _) => (0.05, 0.01),
        ("trajnet", _) => (0.1, 0.1),
        ("eth-ucy", "eth" | "univ") => (0.01, 0.1),
        ("eth-ucy", "zara1" | "zara2") => (0.1, 0.1),
        ("eth-ucy", "hotel") => (0.001, 0.1),
        _ => return None,
    };
    Some(OmegaLambda { omega, lambda })
}

/// minADE / minFDE of one paper cell.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdeFde {
    /// minADE.
    pub ade: f64,
    /// minFDE.
    pub fde: f64,
}

const fn c(ade: f64, fde: f64) -> AdeFde {
    AdeFde { ade, fde }
}

/// The paper's B and B+SSWNP for one (model, split) of a results table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaperRow {
    /// The baseline as the SSWNP paper reports it.
    pub baseline: AdeFde,
    /// The baseline trained with SSWNP.
    pub sswnp: AdeFde,
}

/// ETH-UCY table: Graph-TERN (B1) and SSAGCN (B2), best-of-20 minADE/minFDE (m).
pub fn eth_ucy(model: &str, split: &str) -> Option<PaperRow> {
    let (baseline, sswnp) = match (model, split) {
        ("graph-tern", "eth") => (c(0.42, 0.58), c(0.38, 0.48)),
        ("graph-tern", "hotel") => (c(0.14, 0.23), c(0.14, 0.23)),
        ("graph-tern", "univ") => (c(0.26, 0.45), c(0.24, 0.40)),
        ("graph-tern", "zara1") => (c(0.21, 0.37), c(0.19, 0.32)),
        ("graph-tern", "zara2") => (c(0.17, 0.29), c(0.15, 0.25)),
        ("ssagcn", "eth") => (c(0.21, 0.38), c(0.21, 0.38)),
        ("ssagcn", "hotel") => (c(0.11, 0.19), c(0.078, 0.104)),
        ("ssagcn", "univ") => (c(0.14, 0.25), c(0.10, 0.17)),
        ("ssagcn", "zara1") => (c(0.12, 0.22), c(0.11, 0.19)),
        ("ssagcn", "zara2") => (c(0.09, 0.15), c(0.079, 0.118)),
        _ => return None,
    };
    Some(PaperRow { baseline, sswnp })
}

/// NBA horizons of the paper's tables, in seconds.
pub const NBA_HORIZONS_S: [f64; 4] = [1.0, 2.0, 3.0, 4.0];

/// NBA main table (GroupNet): B and B+SSWNP at 1, 2, 3 and 4 s.
pub fn nba_main() -> [(f64, PaperRow); 4] {
    [
        (
            1.0,
            PaperRow {
                baseline: c(0.34, 0.48),
                sswnp: c(0.23, 0.31),
            },
        ),
        (
            2.0,
            PaperRow {
                baseline: c(0.62, 0.95),
                sswnp: c(0.45, 0.63),
            },
        ),
        (
            3.0,
            PaperRow {
                baseline: c(0.87, 1.31),
                sswnp: c(0.67, 0.92),
            },
        ),
        (
            4.0,
            PaperRow {
                baseline: c(1.13, 1.69),
                sswnp: c(0.90, 1.14),
            },
        ),
    ]
}

/// NBA ablation: (variant, ADE at 1/2/3/4 s, FDE at 1/2/3/4 s).
pub fn nba_ablation() -> [(&'static str, [f64; 4], [f64; 4]); 3] {
    [
        ("B", [0.34, 0.62, 0.87, 1.13], [0.48, 0.95, 1.31, 1.69]),
        (
            "B+SC",
            [0.283, 0.521, 0.771, 1.018],
            [0.370, 0.754, 1.101, 1.362],
        ),
        (
            "B+SC+NP",
            [0.239, 0.452, 0.678, 0.903],
            [0.311, 0.637, 0.920, 1.147],
        ),
    ]
}

/// NBA choice of ω: validation ADE/FDE at 4.0 s (ω = 0 is the plain baseline).
pub fn nba_omega() -> [(f64, AdeFde); 4] {
    [
        (1.0, c(0.908, 1.154)),
        (0.1, c(0.905, 1.131)),
        (0.05, c(0.896, 1.130)),
        (0.0, c(1.13, 1.69)),
    ]
}

/// TrajNet++ (AutoBot): scene-level minADE/minFDE, best-of-6.
pub fn trajnet() -> PaperRow {
    PaperRow {
        baseline: c(0.128, 0.234),
        sswnp: c(0.091, 0.162),
    }
}

/// Noisy test environment (scale not stated in the paper): (model, dataset, clean, noisy).
pub fn noisy_environment(model: &str) -> Option<(PaperRow, PaperRow)> {
    match model {
        "autobot" => Some((
            trajnet(),
            PaperRow {
                baseline: c(0.301, 0.469),
                sswnp: c(0.134, 0.195),
            },
        )),
        "groupnet" => Some((
            PaperRow {
                baseline: c(1.13, 1.69),
                sswnp: c(0.90, 1.14),
            },
            PaperRow {
                baseline: c(1.784, 1.771),
                sswnp: c(0.95, 1.23),
            },
        )),
        _ => None,
    }
}

/// Relative difference `(ours − reference) / reference` in percent.
pub fn rel_pct(ours: f64, reference: f64) -> f64 {
    100.0 * (ours - reference) / reference
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_averages_match_the_papers_avg_column() {
        // The paper's AVG column is the mean of the five splits (rounded to 2 decimals).
        let avg = |m: &str, f: fn(&PaperRow) -> AdeFde| {
            let v: Vec<AdeFde> = ["eth", "hotel", "univ", "zara1", "zara2"]
                .iter()
                .map(|s| f(&eth_ucy(m, s).unwrap()))
                .collect();
            let n = v.len() as f64;
            (
                v.iter().map(|x| x.ade).sum::<f64>() / n,
                v.iter().map(|x| x.fde).sum::<f64>() / n,
            )
        };
        // A transcription error of one cell would move the mean by more than the rounding.
        let close =
            |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() < 0.01 && (a.1 - b.1).abs() < 0.01;
        assert!(close(avg("graph-tern", |r| r.baseline), (0.24, 0.38)));
        assert!(close(avg("graph-tern", |r| r.sswnp), (0.22, 0.33)));
        assert!(close(avg("ssagcn", |r| r.baseline), (0.13, 0.24)));
        assert!(close(avg("ssagcn", |r| r.sswnp), (0.11, 0.19)));
    }

    #[test]
    fn every_split_has_omega_lambda() {
        for s in ["eth", "hotel", "univ", "zara1", "zara2"] {
            assert!(omega_lambda("eth-ucy", s).is_some(), "{s}");
        }
        assert_eq!(omega_lambda("nba", "").unwrap().lambda, 0.01);
        assert!(omega_lambda("eth-ucy", "nope").is_none());
    }
}
