//! The evaluation result `eval` prints and `train`/`reproduce` store (`summary.json`).

use serde::{Deserialize, Serialize};
use sswnp::eval::{EvalOptions, EvalReport};

/// The JSON object `eval --format json` prints (scripts depend on these keys).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalJson {
    pub model: String,
    pub dataset: String,
    pub split: String,
    pub protocol: String,
    pub k: usize,
    pub min_reduction: String,
    pub min_ade: f64,
    pub min_fde: f64,
    pub windows: usize,
    pub agents: usize,
    pub seed: u64,
    /// Standard deviation of the Gaussian noise added to the observed past at test time
    /// (0: the clean environment).
    #[serde(default)]
    pub test_noise: f64,
    pub horizons: Vec<HorizonJson>,
    /// TrajNet++ collision rates of the predicted primary agent (%, Col-I against the
    /// ground-truth neighbours, Col-II against the predicted ones), where scenes have a
    /// primary and neighbours (generic protocol).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collisions: Option<CollisionJson>,
}

/// Collision rates of an evaluation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CollisionJson {
    pub col_i_percent: f64,
    pub col_ii_percent: f64,
    /// Primary agents with at least one neighbour (the denominator).
    pub primaries: usize,
}

/// One extra horizon of an evaluation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HorizonJson {
    /// Steps, or the label of a horizon that is not a step count (e.g. `"1.0 s"`).
    pub steps: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    pub min_ade: f64,
    pub min_fde: f64,
}

impl EvalJson {
    /// From the core's report; `model`, `dataset` and `split` are filled in by the caller.
    pub fn from_report(r: &EvalReport, protocol: &str, o: &EvalOptions) -> Self {
        Self {
            model: String::new(),
            dataset: String::new(),
            split: String::new(),
            protocol: protocol.into(),
            k: o.k,
            min_reduction: o.reduction.to_string(),
            min_ade: r.overall.min_ade(),
            min_fde: r.overall.min_fde(),
            windows: r.windows,
            agents: r.overall.agents,
            seed: o.seed,
            test_noise: o.test_noise,
            collisions: (r.collisions.with_neighbours > 0).then(|| CollisionJson {
                col_i_percent: r.collisions.col1_percent(),
                col_ii_percent: r.collisions.col2_percent(),
                primaries: r.collisions.with_neighbours,
            }),
            horizons: r
                .horizons
                .iter()
                .map(|(h, s)| HorizonJson {
                    steps: *h,
                    label: None,
                    min_ade: s.min_ade(),
                    min_fde: s.min_fde(),
                })
                .collect(),
        }
    }

    /// Sets where the numbers come from.
    pub fn named(mut self, model: &str, dataset: &str, split: &str) -> Self {
        self.model = model.into();
        self.dataset = dataset.into();
        self.split = split.into();
        self
    }

    /// A readable table.
    pub fn table(&self) -> String {
        let mut s = format!(
            "model {}  dataset {}  split {}  protocol {}  K {}  min {}  seed {}  test noise {}\n",
            self.model,
            self.dataset,
            self.split,
            self.protocol,
            self.k,
            self.min_reduction,
            self.seed,
            self.test_noise
        );
        s += &format!(
            "{:<10} {:>10} {:>10} {:>8} {:>8}\n",
            "horizon", "minADE", "minFDE", "windows", "agents"
        );
        for h in &self.horizons {
            let name = h
                .label
                .clone()
                .unwrap_or_else(|| format!("{} steps", h.steps));
            s += &format!("{name:<10} {:>10.4} {:>10.4}\n", h.min_ade, h.min_fde);
        }
        s += &format!(
            "{:<10} {:>10.4} {:>10.4} {:>8} {:>8}",
            "full", self.min_ade, self.min_fde, self.windows, self.agents
        );
        if let Some(c) = &self.collisions {
            s += &format!(
                "\ncollisions of the primary agent ({} with neighbours): Col-I {:.2}%  Col-II {:.2}%",
                c.primaries, c.col_i_percent, c.col_ii_percent
            );
        }
        s
    }
}
