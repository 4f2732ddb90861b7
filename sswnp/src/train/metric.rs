//! burn-train metrics: `L_sup`, `L_ss`, `minADE@K`, `minFDE@K`.

use std::sync::Arc;

use burn::tensor::TensorReadError;
use burn::train::metric::state::{FormatOptions, NumericMetricState};
use burn::train::metric::{
    Metric, MetricAttributes, MetricMetadata, MetricName, Numeric, NumericAttributes, NumericEntry,
    SerializedEntry,
};

use super::output::{DisplacementInput, ScalarInput, ScalarKind};
use crate::metrics::MinReduction;

/// Logs `L_sup` or `L_ss` of every step.
#[derive(Clone)]
pub struct ScalarMetric {
    kind: ScalarKind,
    name: MetricName,
    state: NumericMetricState,
}

impl ScalarMetric {
    /// `L_sup`.
    pub fn sup() -> Self {
        Self {
            kind: ScalarKind::Sup,
            name: Arc::new("L_sup".into()),
            state: Default::default(),
        }
    }
    /// `L_ss`.
    pub fn ss() -> Self {
        Self {
            kind: ScalarKind::Ss,
            name: Arc::new("L_ss".into()),
            state: Default::default(),
        }
    }
    /// `L_tp` of the clean view.
    pub fn clean() -> Self {
        Self {
            kind: ScalarKind::Clean,
            name: Arc::new("L_tp clean".into()),
            state: Default::default(),
        }
    }
    /// `L_tp` of the noisy view.
    pub fn noisy() -> Self {
        Self {
            kind: ScalarKind::Noisy,
            name: Arc::new("L_tp noisy".into()),
            state: Default::default(),
        }
    }
    /// The largest per-parameter gradient norm of each training step, before clipping: the
    /// number to look at when choosing `grad_clip_norm` or when a run becomes unstable.
    pub fn grad_norm() -> Self {
        Self {
            kind: ScalarKind::GradNorm,
            name: Arc::new("grad norm max".into()),
            state: Default::default(),
        }
    }
}

impl Metric for ScalarMetric {
    type Input = ScalarInput;

    fn name(&self) -> MetricName {
        self.name.clone()
    }

    fn update(
        &mut self,
        item: &ScalarInput,
        _m: &MetricMetadata,
    ) -> Result<SerializedEntry, TensorReadError> {
        let t = item
            .values
            .iter()
            .find(|(k, _)| *k == self.kind)
            .map(|(_, t)| t.clone());
        if let Some(t) = t {
            let v = t.mean().try_into_scalar::<f64>()?;
            self.state.update(v, 1);
        }
        Ok(self
            .state
            .compute_update(FormatOptions::new(self.name()).precision(4)))
    }

    fn compute(&mut self) -> Result<SerializedEntry, TensorReadError> {
        Ok(self
            .state
            .compute_final(FormatOptions::new(self.name()).precision(4)))
    }

    fn clear(&mut self) {
        self.state.reset()
    }

    fn attributes(&self) -> MetricAttributes {
        NumericAttributes {
            unit: None,
            higher_is_better: false,
        }
        .into()
    }
}

impl Numeric for ScalarMetric {
    fn value(&self) -> Option<NumericEntry> {
        Some(self.state.current_value())
    }
    fn running_value(&self) -> Option<NumericEntry> {
        Some(self.state.running_value())
    }
    fn final_value(&self) -> NumericEntry {
        self.state.final_value()
    }
}

/// `minADE@K` or `minFDE@K`, averaged over agent-windows (batch values weighted by their
/// agent counts), unit metres, lower is better.
#[derive(Clone)]
pub struct DisplacementMetric {
    final_only: bool,
    name: MetricName,
    state: NumericMetricState,
}

impl DisplacementMetric {
    /// `minADE@k` with the given reduction (the name carries a suffix unless per-agent).
    pub fn ade(k: usize, reduction: MinReduction) -> Self {
        Self::named(false, k, reduction)
    }
    /// `minFDE@k`.
    pub fn fde(k: usize, reduction: MinReduction) -> Self {
        Self::named(true, k, reduction)
    }
    fn named(final_only: bool, k: usize, reduction: MinReduction) -> Self {
        let base = if final_only { "minFDE" } else { "minADE" };
        let name = match reduction {
            MinReduction::PerAgent => format!("{base}@{k}"),
            r => format!("{base}@{k} ({r})"),
        };
        Self {
            final_only,
            name: Arc::new(name),
            state: Default::default(),
        }
    }
}

impl Metric for DisplacementMetric {
    type Input = DisplacementInput;

    fn name(&self) -> MetricName {
        self.name.clone()
    }

    fn update(
        &mut self,
        item: &DisplacementInput,
        _m: &MetricMetadata,
    ) -> Result<SerializedEntry, TensorReadError> {
        if let Some(s) = item.sums.filter(|s| s.agents > 0) {
            let v = if self.final_only {
                s.min_fde()
            } else {
                s.min_ade()
            };
            self.state.update(v, s.agents);
        }
        Ok(self
            .state
            .compute_update(FormatOptions::new(self.name()).unit("m").precision(4)))
    }

    fn compute(&mut self) -> Result<SerializedEntry, TensorReadError> {
        Ok(self
            .state
            .compute_final(FormatOptions::new(self.name()).unit("m").precision(4)))
    }

    fn clear(&mut self) {
        self.state.reset()
    }

    fn attributes(&self) -> MetricAttributes {
        NumericAttributes {
            unit: Some("m".into()),
            higher_is_better: false,
        }
        .into()
    }
}

impl Numeric for DisplacementMetric {
    fn value(&self) -> Option<NumericEntry> {
        Some(self.state.current_value())
    }
    fn running_value(&self) -> Option<NumericEntry> {
        Some(self.state.running_value())
    }
    fn final_value(&self) -> NumericEntry {
        self.state.final_value()
    }
}
