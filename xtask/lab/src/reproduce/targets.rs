//! The reproduce targets: the paper tables `reproduce` rebuilds, their variants and notes.

use super::*;

/// One table of the paper that `reproduce` can rebuild.
pub struct Target {
    /// `reproduce <name>`.
    pub name: &'static str,
    /// Folder of its tables under `results/` (targets of one benchmark share one).
    pub results: &'static str,
    /// Dataset name (as in `paper::omega_lambda`).
    pub dataset: &'static str,
    /// Splits, in table order.
    pub splits: &'static [&'static str],
    /// The table's own models: the default of `--models` (any registered model may be given).
    pub models: &'static [&'static str],
    /// The data section for one split.
    pub data: fn(split: &str) -> DataSpec,
    /// The paper's B and B+SSWNP for (model, split).
    pub paper: fn(model: &str, split: &str) -> Option<PaperRow>,
    /// `Some(name)` when the table's models are not the paper's and `paper` gives another
    /// model's numbers as a labelled reference: the paper model they belong to.
    pub paper_reference: Option<&'static str>,
    /// Window cap of the quick profile.
    pub quick_windows: WindowCap,
    /// Per-model notes for the table header (what was found about a model's training).
    pub notes: &'static [(&'static str, &'static str)],
    /// Variants trained beside B and B+SSWNP (the paper's ablations), same seeds and schedule.
    pub extra_variants: &'static [Variant],
    /// The paper's further tables of this target, written below the main one from the runs.
    pub extra_tables: Option<ExtraTables>,
}

/// Writes a target's further tables (markdown) for one model.
pub enum ExtraTables {
    /// The NBA ablation and choice of ω (`nba`).
    Nba,
    /// TrajNet++'s collision rates (`trajnet`).
    Trajnet,
    /// The SSWNP study's variants against B (`eth-study`).
    Study,
}

/// One way of training a model in a table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Variant {
    /// Name in tables and run directories.
    pub name: &'static str,
    /// `None`: the plain baseline.
    pub sswnp: Option<VariantSswnp>,
    /// Factor on the schedule's learning rate (1: the schedule's own; the step-size control).
    pub lr_scale: f64,
}

/// The SSWNP settings of a variant; what is not here is the paper's (λ) or on (consistency).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VariantSswnp {
    /// ω (`None`: the paper's for the split).
    pub omega: Option<f64>,
    /// The noise-prediction head and `L_ss` (off: spatial consistency alone, "B+SC").
    pub noise_prediction: bool,
    /// How the views' `L_tp` are combined (the paper: summed).
    pub views: ViewWeighting,
    /// Where the noisy view is anchored (the paper: every observed point noised).
    pub anchor: NoisyAnchor,
}

impl VariantSswnp {
    /// The paper's recipe at the paper's ω/λ.
    pub const PAPER: Self = Self {
        omega: None,
        noise_prediction: true,
        views: ViewWeighting::Sum,
        anchor: NoisyAnchor::Noisy,
    };
}

/// The plain baseline.
pub const B: Variant = Variant {
    name: "B",
    sswnp: None,
    lr_scale: 1.0,
};

/// SSWNP as the paper trains it (consistency and noise prediction at the paper's ω/λ).
pub const SSWNP: Variant = Variant {
    name: "B+SSWNP",
    sswnp: Some(VariantSswnp::PAPER),
    lr_scale: 1.0,
};

/// The controlled study of why SSWNP costs clean accuracy (`results/eth/sswnp-study.md`),
/// trained beside [`B`] and [`SSWNP`] (the paper's "S Sum"): B at twice the learning rate
/// (what the summed views do to plain SGD's step when the views agree), the views averaged
/// (B's step), averaged with the last observed point left clean, and consistency alone with
/// averaged views (no noise head).
pub(super) const STUDY: &[Variant] = &[
    Variant {
        name: "B-lr2x",
        sswnp: None,
        lr_scale: 2.0,
    },
    Variant {
        name: "S-Mean",
        sswnp: Some(VariantSswnp {
            views: ViewWeighting::Mean,
            ..VariantSswnp::PAPER
        }),
        lr_scale: 1.0,
    },
    Variant {
        name: "S-Mean-CleanLast",
        sswnp: Some(VariantSswnp {
            views: ViewWeighting::Mean,
            anchor: NoisyAnchor::CleanLast,
            ..VariantSswnp::PAPER
        }),
        lr_scale: 1.0,
    },
    Variant {
        name: "B+SC-Mean",
        sswnp: Some(VariantSswnp {
            views: ViewWeighting::Mean,
            noise_prediction: false,
            ..VariantSswnp::PAPER
        }),
        lr_scale: 1.0,
    },
];

/// The NBA ablation and choice-of-ω variants (the paper's B+SC+NP at ω = 0.05 is [`SSWNP`],
/// its ω = 0 is the plain baseline [`B`]).
pub(super) const NBA_EXTRA: &[Variant] = &[
    Variant {
        name: "B+SC",
        sswnp: Some(VariantSswnp {
            noise_prediction: false,
            ..VariantSswnp::PAPER
        }),
        lr_scale: 1.0,
    },
    Variant {
        name: "omega1",
        sswnp: Some(VariantSswnp {
            omega: Some(1.0),
            ..VariantSswnp::PAPER
        }),
        lr_scale: 1.0,
    },
    Variant {
        name: "omega0.1",
        sswnp: Some(VariantSswnp {
            omega: Some(0.1),
            ..VariantSswnp::PAPER
        }),
        lr_scale: 1.0,
    },
];

/// Every variant a target trains, B and B+SSWNP first.
pub fn variants(t: &Target) -> Vec<Variant> {
    let mut v = vec![B, SSWNP];
    v.extend_from_slice(t.extra_variants);
    v
}

pub(super) const GRU_NOTE: &str = "The reference GRU is not a model of the SSWNP paper: the paper columns hold the paper's Graph-TERN (B1) numbers per split, as a reference for the scale of the errors, not a figure the GRU should match (the CSV's paper_model column names the model; our Graph-TERN and SSAGCN against their own paper rows: results/eth/graph-tern*.md and ssagcn*.md). ω/λ are the paper's per split.";

pub(super) const SSAGCN_NOTE: &str = "SSAGCN's NLL is computed in log space (|ρ| ≤ 1−1e-6, bounded residuals; equal to the original's density form wherever that is finite). With the original's density form, B+SSWNP (eth, seed 0, SGD 0.01) went NaN in the clean L_tp at epoch 5, and so did B at lr 0.02; in log space neither goes NaN, but both collapse to the NLL cap (B at lr 0.02 from epoch 3, B+SSWNP at lr 0.01 from epoch 18) while B at lr 0.01 keeps improving: at ω = 0.01 the noisy view's L_tp equals the clean one, so the summed L_sup doubles SGD's step. See results/eth/ssagcn-divergence.md";

/// Every reproduce target.
pub const TARGETS: &[Target] = &[
    Target {
        name: "eth",
        results: "eth",
        dataset: "eth-ucy",
        splits: &["eth", "hotel", "univ", "zara1", "zara2"],
        models: &["graph-tern", "ssagcn"],
        data: |split| {
            DataSpec::EthUcy(EthUcySpec {
                split: split.into(),
                max_windows: None,
            })
        },
        paper: paper::eth_ucy,
        paper_reference: None,
        quick_windows: WindowCap {
            train: 128,
            valid: 32,
            test: 32,
        },
        notes: &[("ssagcn", SSAGCN_NOTE)],
        extra_variants: &[],
        extra_tables: None,
    },
    Target {
        name: "eth-gru",
        results: "eth",
        dataset: "eth-ucy",
        splits: &["eth", "hotel", "univ", "zara1", "zara2"],
        models: &["gru"],
        data: |split| {
            DataSpec::EthUcy(EthUcySpec {
                split: split.into(),
                max_windows: None,
            })
        },
        // The GRU is no model of the paper: the paper's Graph-TERN (B1) numbers per split stand
        // beside it as a reference, labelled as Graph-TERN's in the table and the CSV.
        paper: |_, split| paper::eth_ucy("graph-tern", split),
        paper_reference: Some("Graph-TERN"),
        quick_windows: WindowCap {
            train: 256,
            valid: 64,
            test: 64,
        },
        notes: &[("gru", GRU_NOTE)],
        extra_variants: &[],
        extra_tables: None,
    },
    Target {
        name: "eth-study",
        results: "eth/study",
        dataset: "eth-ucy",
        splits: &["eth", "hotel", "univ", "zara1", "zara2"],
        models: &["ssagcn", "gru", "graph-tern"],
        data: |split| {
            DataSpec::EthUcy(EthUcySpec {
                split: split.into(),
                max_windows: None,
            })
        },
        // The GRU is no model of the paper: no paper column beside it here (eth-gru has the
        // labelled Graph-TERN reference).
        paper: |model, split| paper::eth_ucy(model, split),
        paper_reference: None,
        quick_windows: WindowCap {
            train: 128,
            valid: 32,
            test: 32,
        },
        notes: &[("ssagcn", SSAGCN_NOTE), ("gru", GRU_NOTE)],
        extra_variants: STUDY,
        extra_tables: Some(ExtraTables::Study),
    },
    Target {
        name: "nba",
        results: "nba",
        dataset: "nba",
        splits: &["nba"],
        models: &["groupnet"],
        data: |_| DataSpec::Nba(NbaSpec::default()),
        paper: |_, _| {
            let (_, row) = paper::nba_main()[3];
            Some(row)
        },
        paper_reference: None,
        quick_windows: WindowCap {
            train: 256,
            valid: 64,
            test: 64,
        },
        notes: &[],
        extra_variants: NBA_EXTRA,
        extra_tables: Some(ExtraTables::Nba),
    },
    Target {
        name: "trajnet",
        results: "trajnet",
        dataset: "trajnet",
        splits: &["real"],
        models: &["autobot"],
        data: |group| {
            DataSpec::Trajnet(TrajnetSpec {
                group: group.into(),
                ..Default::default()
            })
        },
        paper: |_, _| Some(paper::trajnet()),
        paper_reference: None,
        quick_windows: WindowCap {
            train: 256,
            valid: 64,
            test: 64,
        },
        notes: &[],
        extra_variants: &[],
        extra_tables: Some(ExtraTables::Trajnet),
    },
];

/// The target called `name`.
pub fn target(name: &str) -> Result<&'static Target> {
    TARGETS.iter().find(|t| t.name == name).with_context(|| {
        format!(
            "unknown reproduce target `{name}`; expected one of {}",
            TARGETS
                .iter()
                .map(|t| t.name)
                .collect::<Vec<_>>()
                .join(", ")
        )
    })
}
