//! burn-train's `TrainStep` / `InferenceStep` for any `Sswnp<P>`.

use burn::optim::{GradientsAccumulator, GradientsParams};
use burn::prelude::*;
use burn::train::{InferenceStep, TrainOutput, TrainStep};

use super::output::SswnpOutput;
use crate::metrics::{MinReduction, min_displacement};
use crate::predictor::Predictor;
use crate::scene::SceneBatch;
use crate::step_state::{MAX_NAMED_PARAMETERS, NonFiniteEvent, NonFiniteTerm};
use crate::wrapper::{LossPart, Sswnp};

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
        let lambda = self.settings().lambda;
        let per_view = self.settings().per_view();
        let mut acc = GradientsAccumulator::<Self>::new();
        let mut bad: Option<NonFiniteTerm> = None;
        // Detached values of the parts' terms, for the logged losses.
        let (mut clean, mut noisy, mut ss) = (None, None, Vec::new());
        self.train_by_view(batch, |part| {
            let total = part.total(lambda, per_view);
            if self.step_state().guard.is_some() {
                bad = first_non_finite_part(&part, &total);
                if bad.is_some() {
                    // No backward pass through a NaN: the step's update is empty.
                    return false;
                }
            }
            let detached = |t: &Option<Tensor<1>>| t.as_ref().map(|t| t.clone().detach());
            clean = clean.take().or_else(|| detached(&part.clean));
            noisy = noisy.take().or_else(|| detached(&part.noisy));
            ss.extend(detached(&part.ss));
            acc.accumulate(self, GradientsParams::from_grads(total.backward(), self));
            true
        });
        let grads = acc.grads();
        let grad_norm = (!grads.is_empty()).then(|| max_parameter_norm(self, &grads));
        let bad = bad.map(|term| (term, Vec::new())).or_else(|| {
            self.step_state()
                .guard
                .as_ref()
                .filter(|_| !grads_finite(self, &grads))
                .map(|_| (NonFiniteTerm::Gradient, non_finite_parameters(self, &grads)))
        });
        let skipped = bad.is_some();
        let mut grads = match (bad, &self.step_state().guard) {
            (Some((term, parameters)), Some(guard)) => {
                guard.report(NonFiniteEvent {
                    epoch: epoch + 1,
                    step: step + 1,
                    term,
                    parameters,
                });
                GradientsParams::new()
            }
            _ => grads,
        };
        if let Some(max_norm) = self.step_state().clip_global_norm {
            super::clip::clip_grad_global_norm(self, &mut grads, max_norm);
        }
        // A part that was never built (after a non-finite one) logs as NaN, like its step.
        let device = self.devices().into_iter().next().unwrap_or_default();
        let nan = || Tensor::<1>::from_floats([f32::NAN], &device);
        let clean = clean.unwrap_or_else(nan);
        let noisy = match noisy {
            Some(n) => Some(n),
            None if skipped && self.settings().consistency => Some(nan()),
            None => None,
        };
        let sup = match &noisy {
            Some(n) => (clean.clone() + n.clone()).mul_scalar(per_view),
            None => clean.clone(),
        };
        // `L_sup − L_tp(clean)` is the noisy view's `L_tp` only for summed views.
        let noisy = noisy.unwrap_or_else(|| clean.zeros_like());
        let ss = ss
            .into_iter()
            .reduce(|a, b| a + b)
            .unwrap_or_else(|| clean.zeros_like());
        let item = SswnpOutput {
            loss: sup.clone() + ss.clone().mul_scalar(lambda),
            sup,
            clean,
            noisy,
            ss,
            displacement: None,
            grad_norm,
            scenes,
        };
        TrainOutput { grads, item }
    }
}

/// The first non-finite term of a loss part, in the order clean `L_tp`, noisy `L_tp`, `L_ss`,
/// their sum; one read for all four.
fn first_non_finite_part(part: &LossPart, total: &Tensor<1>) -> Option<NonFiniteTerm> {
    let zero = || total.zeros_like();
    let v = Tensor::cat(
        vec![
            part.clean.clone().unwrap_or_else(zero),
            part.noisy.clone().unwrap_or_else(zero),
            part.ss.clone().unwrap_or_else(zero),
            total.clone(),
        ],
        0,
    )
    .detach()
    .into_data();
    let v: Vec<f32> = v.convert::<f32>().try_to_vec().ok()?;
    [
        NonFiniteTerm::CleanLoss,
        NonFiniteTerm::NoisyLoss,
        NonFiniteTerm::NoiseLoss,
        NonFiniteTerm::Total,
    ]
    .into_iter()
    .zip(v)
    .find_map(|(term, x)| (!x.is_finite()).then_some(term))
}

/// The largest L2 norm of one parameter's gradient, `[1]` (lazy: nothing is read here).
fn max_parameter_norm<M: Module>(module: &M, grads: &GradientsParams) -> Tensor<1> {
    struct Norms<'a> {
        grads: &'a GradientsParams,
        norms: Vec<Tensor<1>>,
    }
    impl burn::module::ModuleVisitor for Norms<'_> {
        fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
            if let Some(g) = self.grads.get::<D>(param.id) {
                self.norms.push(g.square().sum().sqrt());
            }
        }
    }
    let mut v = Norms {
        grads,
        norms: Vec::new(),
    };
    module.visit(&mut v);
    Tensor::cat(v.norms, 0).max()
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

/// The module paths of the parameters whose gradient holds a NaN or an infinity, at most
/// [`MAX_NAMED_PARAMETERS`] (one read per parameter: only on the failure path).
fn non_finite_parameters<M: Module>(module: &M, grads: &GradientsParams) -> Vec<String> {
    struct Names<'a> {
        grads: &'a GradientsParams,
        path: Vec<String>,
        found: Vec<String>,
    }
    impl burn::module::ModuleVisitor for Names<'_> {
        fn enter_module(&mut self, name: &str, _container_type: &str) {
            self.path.push(name.to_string());
        }
        fn exit_module(&mut self, _name: &str, _container_type: &str) {
            self.path.pop();
        }
        fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
            if self.found.len() >= MAX_NAMED_PARAMETERS {
                return;
            }
            let Some(g) = self.grads.get::<D>(param.id) else {
                return;
            };
            let finite = g
                .abs()
                .sum()
                .into_data()
                .convert::<f32>()
                .try_to_vec::<f32>()
                .map(|x| x.iter().all(|x| x.is_finite()))
                .unwrap_or(false);
            if !finite {
                self.found.push(self.path.join("."));
            }
        }
    }
    let mut v = Names {
        grads,
        path: Vec::new(),
        found: Vec::new(),
    };
    module.visit(&mut v);
    v.found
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
        let k = self.step_state().valid_k;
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
            noisy: loss.zeros_like(),
            ss: loss.zeros_like(),
            displacement,
            grad_norm: None,
            scenes,
        }
    }
}

#[cfg(test)]
mod tests {
    use burn::nn::{Linear, LinearConfig};

    use super::*;

    #[derive(Module, Debug)]
    struct Two {
        a: Linear,
        b: Linear,
    }

    fn two(device: &Device) -> Two {
        Two {
            a: LinearConfig::new(2, 2).init(device),
            b: LinearConfig::new(2, 1).with_bias(false).init(device),
        }
    }

    #[test]
    fn a_non_finite_gradient_is_named_by_its_module_path() {
        let device = Device::flex().autodiff();
        let model = two(&device);
        let x = Tensor::<2>::zeros([1, 2], &device);
        // b's output is exactly 0, so √ has an infinite derivative there; a's loss is finite.
        let loss = model.a.forward(x.clone()).sum() + model.b.forward(x).sqrt().sum();
        assert!(loss.clone().into_scalar::<f32>().is_finite());
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        assert!(!grads_finite(&model, &grads));
        assert_eq!(non_finite_parameters(&model, &grads), vec!["b.weight"]);
    }

    #[test]
    fn the_logged_gradient_norm_is_the_largest_parameter_norm() {
        let device = Device::flex().autodiff();
        let model = two(&device);
        let x = Tensor::<2>::ones([1, 2], &device);
        // d/dW of sum(x W) is xᵀ·1: a.weight's gradient is all ones (norm 2), a.bias's too
        // (√2), b.weight's all threes (√18).
        let loss = model.a.forward(x.clone()).sum() + model.b.forward(x).sum().mul_scalar(3.0);
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        let got = max_parameter_norm(&model, &grads).into_scalar::<f32>();
        assert!((got - 18f32.sqrt()).abs() < 1e-5, "{got}");
    }
}
