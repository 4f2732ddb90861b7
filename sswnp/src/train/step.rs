//! burn-train's `TrainStep` / `InferenceStep` for any `Sswnp<P>`.

use burn::optim::GradientsParams;
use burn::prelude::*;
use burn::train::{InferenceStep, TrainOutput, TrainStep};

use super::guard::{NonFiniteEvent, NonFiniteTerm, first_non_finite_loss};
use super::output::SswnpOutput;
use crate::metrics::{MinReduction, min_displacement};
use crate::predictor::Predictor;
use crate::scene::SceneBatch;
use crate::wrapper::Sswnp;

impl<P: Predictor> TrainStep for Sswnp<P> {
    type Input = SceneBatch;
    type Output = SswnpOutput;

    fn step(&self, batch: SceneBatch) -> TrainOutput<SswnpOutput> {
        if let Some(seed) = batch.step_seed {
            // Everything random in this step (noise, dropout, sampling) follows from the seed,
            // so a resumed run repeats an uninterrupted one exactly.
            batch.observed.past.device().seed(seed);
        }
        let scenes = batch.scenes();
        let (epoch, step) = batch.step_index.unwrap_or((0, 0));
        let losses = self.forward_train(batch);
        let bad_loss = self.guard.as_ref().and_then(|_| {
            first_non_finite_loss(&losses.clean, &losses.sup, &losses.ss, &losses.total)
        });
        let grads = match bad_loss {
            // No backward pass through a NaN: the step's update is empty.
            Some(_) => GradientsParams::new(),
            None => GradientsParams::from_grads(losses.total.backward(), self),
        };
        let bad = bad_loss.or_else(|| {
            self.guard
                .as_ref()
                .filter(|_| !grads_finite(self, &grads))
                .map(|_| NonFiniteTerm::Gradient)
        });
        let mut grads = match (bad, &self.guard) {
            (Some(term), Some(guard)) => {
                guard.report(NonFiniteEvent {
                    epoch: epoch + 1,
                    step: step + 1,
                    term,
                });
                GradientsParams::new()
            }
            _ => grads,
        };
        if let Some(max_norm) = self.settings().clip_global_norm {
            super::clip::clip_grad_global_norm(self, &mut grads, max_norm);
        }
        let item = SswnpOutput {
            loss: losses.total,
            sup: losses.sup,
            clean: losses.clean,
            ss: losses.ss,
            displacement: None,
            scenes,
        };
        TrainOutput { grads, item }
    }
}

/// Whether every gradient of `module` in `grads` is finite (one read for all of them).
fn grads_finite<M: Module>(module: &M, grads: &GradientsParams) -> bool {
    struct Sums<'a> {
        grads: &'a GradientsParams,
        sums: Vec<Tensor<1>>,
    }
    impl burn::module::ModuleVisitor for Sums<'_> {
        fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
            if let Some(g) = self.grads.get::<D>(param.id) {
                // abs().sum() is NaN or inf exactly when some entry is.
                self.sums.push(g.abs().sum());
            }
        }
    }
    let mut v = Sums {
        grads,
        sums: Vec::new(),
    };
    module.visit(&mut v);
    if v.sums.is_empty() {
        return true;
    }
    Tensor::cat(v.sums, 0)
        .sum()
        .into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .map(|x| x.iter().all(|x| x.is_finite()))
        .unwrap_or(false)
}

impl<P: Predictor> InferenceStep for Sswnp<P> {
    type Input = SceneBatch;
    type Output = SswnpOutput;

    fn step(&self, batch: SceneBatch) -> SswnpOutput {
        if let Some(seed) = batch.step_seed {
            batch.observed.past.device().seed(seed);
        }
        let scenes = batch.scenes();
        let loss = self.forward_valid(&batch);
        let k = self.valid_k();
        let displacement = (k > 0).then(|| {
            let [_, _, t_pred, _] = batch.target.future.dims();
            let samples = self.predict(&batch.observed, k);
            min_displacement(
                samples,
                batch.target.future.clone(),
                batch.target.future_mask.clone(),
                batch.observed.agent_mask.clone(),
                t_pred,
                MinReduction::PerAgent,
            )
        });
        SswnpOutput {
            loss: loss.clone(),
            sup: loss.clone(),
            clean: loss.clone(),
            ss: loss.zeros_like(),
            displacement,
            scenes,
        }
    }
}
