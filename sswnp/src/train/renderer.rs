//! A plain-text renderer for pipes and CI logs: one line per epoch with every metric.

use std::collections::BTreeMap;
use std::io::Write;

use burn::train::LearnerSummary;
use burn::train::logger::{EvaluationProgressLogger, TrainingProgressLogger};
use burn::train::metric::{MetricDefinition, NumericEntry};
use burn::train::renderer::{
    EvaluationName, MetricState, MetricsRenderer, MetricsRendererEvaluation,
    MetricsRendererTraining,
};

/// Running weighted mean of one metric in the current split.
#[derive(Default, Clone, Copy)]
struct Acc {
    sum: f64,
    count: f64,
}

/// Writes `epoch 3/20  train Loss 0.412 L_sup … | valid Loss 0.398 minADE@20 0.512 m …`
/// after each epoch to the writer it was given (stdout in the CLI).
pub struct EpochLogRenderer {
    out: Box<dyn Write + Send + Sync>,
    names: BTreeMap<String, String>,
    split: String,
    train: BTreeMap<String, Acc>,
    valid: BTreeMap<String, Acc>,
    epoch: usize,
    epochs: usize,
    label: String,
    on_epoch: Option<Box<dyn FnMut(usize) + Send + Sync>>,
}

impl EpochLogRenderer {
    /// A renderer writing to `out`, lines prefixed by `label`.
    pub fn new(out: Box<dyn Write + Send + Sync>, label: impl Into<String>) -> Self {
        Self {
            out,
            names: BTreeMap::new(),
            split: String::new(),
            train: BTreeMap::new(),
            valid: BTreeMap::new(),
            epoch: 0,
            epochs: 0,
            label: label.into(),
            on_epoch: None,
        }
    }

    /// Calls `hook` with the 1-based epoch after each epoch's line is written (e.g. to stop a
    /// demo run at a known point).
    pub fn with_epoch_hook(mut self, hook: Box<dyn FnMut(usize) + Send + Sync>) -> Self {
        self.on_epoch = Some(hook);
        self
    }

    fn record(&mut self, valid: bool, state: MetricState) {
        let MetricState::Numeric(entry, Some(value)) = state else {
            return;
        };
        let id = format!("{:?}", entry.metric_id);
        let name = self.names.get(&id).cloned().unwrap_or(id);
        let (v, c) = match value {
            NumericEntry::Value(v) => (v, 1.0),
            NumericEntry::Aggregated {
                aggregated_value,
                count,
            } => (aggregated_value, count as f64),
            NumericEntry::Final(v) => (v, 1.0),
        };
        let acc = if valid {
            &mut self.valid
        } else {
            &mut self.train
        }
        .entry(name)
        .or_default();
        if c == 0.0 {
            return;
        }
        // A non-finite batch makes the epoch's value NaN: shown, never silently dropped.
        acc.sum += if v.is_finite() { v * c } else { f64::NAN };
        acc.count += c;
    }

    fn line(map: &BTreeMap<String, Acc>) -> String {
        map.iter()
            .map(|(k, a)| format!("{k} {:.4}", a.sum / a.count))
            .collect::<Vec<_>>()
            .join("  ")
    }
}

impl MetricsRendererTraining for EpochLogRenderer {
    fn update_train(&mut self, state: MetricState) {
        self.record(false, state);
    }
    fn update_valid(&mut self, state: MetricState) {
        self.record(true, state);
    }
    fn on_train_end(
        &mut self,
        summary: Option<LearnerSummary>,
    ) -> Result<(), Box<dyn core::error::Error>> {
        if let Some(s) = summary {
            writeln!(self.out, "{s}")?;
        }
        Ok(())
    }
}

impl TrainingProgressLogger for EpochLogRenderer {
    fn start(
        &mut self,
        total_epochs: usize,
        starting_epoch: usize,
        _items: Option<usize>,
        _label: Option<&str>,
    ) {
        self.epochs = total_epochs;
        self.epoch = starting_epoch;
        // burn-train counts epochs from 1: a fresh run starts at 1.
        if starting_epoch > 1 {
            let _ = writeln!(
                self.out,
                "[{}] resuming after epoch {}/{total_epochs}",
                self.label,
                starting_epoch - 1
            );
        }
    }
    // burn-train reports the finished epoch after its validation split; the count kept in
    // `end_split` is already right.
    fn update_epoch(&mut self, _epoch: usize) {}
    fn start_split(&mut self, split: &str, _total_items: usize) {
        self.split = split.to_string();
        if split.contains("rain") {
            self.train.clear();
        } else {
            self.valid.clear();
        }
    }
    fn update_split(&mut self, _items_processed: usize) {}
    fn end_split(&mut self) {
        if !self.split.contains("rain") {
            let _ = writeln!(
                self.out,
                "[{}] epoch {}/{}  train {}  | valid {}",
                self.label,
                self.epoch,
                self.epochs,
                Self::line(&self.train),
                Self::line(&self.valid)
            );
            let _ = self.out.flush();
            if let Some(hook) = self.on_epoch.as_mut() {
                hook(self.epoch);
            }
            self.epoch += 1;
        }
    }
    fn end(&mut self) {}
    fn log_event_training(&mut self, _event: String) {}
}

impl EvaluationProgressLogger for EpochLogRenderer {
    fn start_global_progress(&mut self, _total_tests: usize) {}
    fn start_test(&mut self, _name: &str, _total_items: usize) {}
    fn update_test_progress(&mut self, _items_processed: usize) {}
    fn end_test(&mut self) {}
    fn end_global_progress(&mut self) {}
    fn log_event_evaluation(&mut self, _event: String) {}
}

impl MetricsRendererEvaluation for EpochLogRenderer {
    fn update_test(&mut self, _name: EvaluationName, _state: MetricState) {}
}

impl MetricsRenderer for EpochLogRenderer {
    fn manual_close(&mut self) {}
    fn register_metric(&mut self, definition: MetricDefinition) {
        self.names.insert(
            format!("{:?}", definition.metric_id),
            definition.name.to_string(),
        );
    }
}
