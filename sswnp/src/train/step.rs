//! burn-train's `TrainStep` / `InferenceStep` for any `Sswnp<P>`.

use burn::optim::{GradientsAccumulator, GradientsParams};
use burn::prelude::*;
use burn::train::{InferenceStep, TrainOutput, TrainStep};

use super::output::SswnpOutput;
use crate::metrics::{MinReduction, min_displacement};
use crate::predictor::{LossReduction, LossSums, Predictor};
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
        let halves = self.step_state().concurrent_halves && scenes >= 2;
        let Backward {
            grads,
            bad,
            clean,
            noisy,
            ss,
        } = if halves && self.predictor.splits_loss() {
            self.backward_joined_halves(batch)
        } else if halves && self.predictor.loss_reduction() == LossReduction::SumOverScenes {
            self.backward_in_halves(batch)
        } else {
            self.backward_parts(batch)
        };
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

/// What the backward passes of one batch (or of each half of it) leave: the summed gradients
/// and the detached terms for the logged losses.
struct Backward {
    grads: GradientsParams,
    /// The first non-finite term met; no backward pass ran through it.
    bad: Option<NonFiniteTerm>,
    clean: Option<Tensor<1>>,
    noisy: Option<Tensor<1>>,
    ss: Vec<Tensor<1>>,
}

impl Backward {
    /// No update, and nothing logged but NaN, after the non-finite term `bad`.
    fn empty(bad: NonFiniteTerm) -> Self {
        Self {
            grads: GradientsParams::new(),
            bad: Some(bad),
            clean: None,
            noisy: None,
            ss: Vec::new(),
        }
    }
}

impl<P: Predictor> Sswnp<P> {
    /// Back-propagates `L_total` of `batch` part by part ([`Sswnp::train_by_view`]).
    fn backward_parts(&self, batch: SceneBatch) -> Backward {
        let (lambda, per_view) = (self.settings().lambda, self.settings().per_view());
        let mut acc = GradientsAccumulator::<Self>::new();
        let mut bad: Option<NonFiniteTerm> = None;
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
        Backward {
            grads: acc.grads(),
            bad,
            clean,
            noisy,
            ss,
        }
    }

    /// `each` on the batch's two halves at the same time, on Rayon's pool, each half on its
    /// own fork of the module (its own autodiff graph) and drawing from its own stream
    /// ([`crate::draw::with_stream`], keyed by two seeds taken in order from the device's
    /// stream), so the numbers do not depend on how the threads interleave; each result comes
    /// back with the module it ran on.
    ///
    /// Why: a step of a model with many small operations (Graph-TERN's) keeps one core busy
    /// and the other waiting much of the time; two independent halves fill both.
    fn on_halves<T: Send>(
        &self,
        batch: SceneBatch,
        each: impl Fn(&Self, SceneBatch) -> T + Sync,
    ) -> [(T, Self); 2] {
        let device = batch.observed.past.device();
        let (first, second) = batch.split_at(batch.scenes().div_ceil(2));
        let seeds = [
            crate::draw::device_seed(&device),
            crate::draw::device_seed(&device),
        ];
        // Moved into the closures (a predictor need not be `Sync`); the fork keeps the
        // parameter ids, so both halves' gradients land on this module's parameters.
        let (this, other) = (self.clone(), self.clone().fork(&device));
        let each = &each;
        let (a, b) = rayon::join(
            move || {
                (
                    crate::draw::with_stream(seeds[0], || each(&this, first)),
                    this,
                )
            },
            move || {
                (
                    crate::draw::with_stream(seeds[1], || each(&other, second)),
                    other,
                )
            },
        );
        [a, b]
    }

    /// [`Self::backward_parts`] of the batch's two halves at the same time
    /// ([`Self::on_halves`]). Exact for a loss that sums over scenes (the gradients and logged
    /// losses of the halves add up to the batch's), which is the only case the step uses it
    /// for.
    fn backward_in_halves(&self, batch: SceneBatch) -> Backward {
        let [(a, _), (b, _)] = self.on_halves(batch, |m, half| m.backward_parts(half));
        let mut acc = GradientsAccumulator::<Self>::new();
        acc.accumulate(self, a.grads);
        acc.accumulate(self, b.grads);
        let add = |x: Option<Tensor<1>>, y: Option<Tensor<1>>| match (x, y) {
            (Some(x), Some(y)) => Some(x + y),
            (x, y) => x.or(y),
        };
        if let Some(bad) = a.bad.or(b.bad) {
            // A non-finite half empties the step's update and logs as NaN, as a non-finite
            // part does.
            return Backward::empty(bad);
        }
        Backward {
            grads: acc.grads(),
            bad: None,
            clean: add(a.clean, b.clean),
            noisy: add(a.noisy, b.noisy),
            // The step sums the terms it is given.
            ss: a.ss.into_iter().chain(b.ss).collect(),
        }
    }

    /// The two halves of the batch at the same time ([`Self::on_halves`]), for a
    /// model whose loss is a function of sums over scenes ([`Predictor::loss_sums`]; a mean,
    /// or GroupNet's KL clamped after the batch mean), exactly: the halves' forward passes run
    /// at once and return their sums `s_h`; the sums of the batch `S = s_1 + s_2` are joined
    /// into `L_total` in a small graph of their own, whose derivatives `c = ∂L/∂S` weight
    /// each half's sums in a second pair of concurrent backward passes, `(c · s_h).sum()`:
    /// `∂L/∂θ = Σ_h c · ∂s_h/∂θ`, the whole batch's gradient. Costs three small reads between
    /// the passes (the sums, the joined terms, their derivatives), and both halves' graphs are
    /// alive at once (as one pass over the batch holds).
    fn backward_joined_halves(&self, batch: SceneBatch) -> Backward {
        let (lambda, per_view) = (self.settings().lambda, self.settings().per_view());
        let device = batch.observed.past.device();
        let [(a, this), (b, other)] = self.on_halves(batch, |m, half| m.sums_by_view(half));
        let (a, b) = (terms_of(a), terms_of(b));
        let kinds: Vec<NonFiniteTerm> = a.iter().map(|(t, _)| *t).collect();
        assert_eq!(
            a.iter().map(|(_, x)| x.sums.dims()).collect::<Vec<_>>(),
            b.iter().map(|(_, x)| x.sums.dims()).collect::<Vec<_>>(),
            "both halves build the same terms"
        );
        let totals: Vec<Tensor<1>> = a
            .iter()
            .zip(&b)
            .map(|((_, x), (_, y))| (x.sums.clone() + y.sums.clone()).detach())
            .collect();
        let leaves = as_leaves(totals, &device);
        let values: Vec<Tensor<1>> = a
            .iter()
            .zip(&leaves)
            .map(|((_, x), leaf)| (x.join)(leaf.clone()))
            .collect();
        let total = kinds
            .iter()
            .zip(&values)
            .map(|(term, v)| {
                let w = if *term == NonFiniteTerm::NoiseLoss {
                    lambda
                } else {
                    per_view
                };
                if w == 1.0 {
                    v.clone()
                } else {
                    v.clone().mul_scalar(w)
                }
            })
            .reduce(|x, y| x + y)
            .expect("the clean view's L_tp is always a term");
        let read: Vec<f32> = read_floats(Tensor::cat(
            values
                .iter()
                .chain([&total])
                .map(|v| v.clone().detach())
                .collect(),
            0,
        ));
        let bad = self.step_state().guard.as_ref().and_then(|_| {
            kinds
                .iter()
                .copied()
                .chain([NonFiniteTerm::Total])
                .zip(&read)
                .find_map(|(t, x)| (!x.is_finite()).then_some(t))
        });
        if let Some(bad) = bad {
            // No backward pass through a NaN: the step's update is empty.
            return Backward::empty(bad);
        }
        let grads = total.backward();
        let weights: Vec<Tensor<1>> = leaves
            .iter()
            .map(|leaf| {
                let g = leaf.grad(&grads).expect("every sum reaches the loss");
                Tensor::from_data(g.into_data(), &device)
            })
            .collect();
        let weighted = |terms: Vec<(NonFiniteTerm, LossSums)>| {
            terms
                .into_iter()
                .zip(&weights)
                .map(|((_, x), c)| (x.sums * c.clone()).sum())
                .reduce(|x, y| x + y)
                .expect("at least one term")
        };
        let (wa, wb) = (weighted(a), weighted(b));
        let (ga, gb) = rayon::join(
            move || GradientsParams::from_grads(wa.backward(), &this),
            move || GradientsParams::from_grads(wb.backward(), &other),
        );
        let mut acc = GradientsAccumulator::<Self>::new();
        acc.accumulate(self, ga);
        acc.accumulate(self, gb);
        // The logged terms are the batch's, from the read before the backward passes.
        let value = |term: NonFiniteTerm| {
            kinds
                .iter()
                .zip(&read)
                .filter(|(t, _)| **t == term)
                .map(|(_, v)| Tensor::<1>::from_floats([*v], &device))
                .collect::<Vec<_>>()
        };
        Backward {
            grads: acc.grads(),
            bad: None,
            clean: value(NonFiniteTerm::CleanLoss).pop(),
            noisy: value(NonFiniteTerm::NoisyLoss).pop(),
            ss: value(NonFiniteTerm::NoiseLoss),
        }
    }
}

/// The terms of a batch half's parts in order (clean `L_tp`, noisy `L_tp`, `L_ss` of each
/// part), each named by the term a non-finite value of it would be reported as.
fn terms_of(parts: Vec<LossPart<LossSums>>) -> Vec<(NonFiniteTerm, LossSums)> {
    parts
        .into_iter()
        .flat_map(|p| {
            [
                (NonFiniteTerm::CleanLoss, p.clean),
                (NonFiniteTerm::NoisyLoss, p.noisy),
                (NonFiniteTerm::NoiseLoss, p.ss),
            ]
        })
        .filter_map(|(t, x)| x.map(|x| (t, x)))
        .collect()
}

/// `values` (detached) as fresh leaves of one small graph, with one read for all of them.
fn as_leaves(values: Vec<Tensor<1>>, device: &Device) -> Vec<Tensor<1>> {
    let lens: Vec<usize> = values.iter().map(|t| t.dims()[0]).collect();
    let flat = read_floats(Tensor::cat(values, 0));
    let mut at = 0;
    lens.into_iter()
        .map(|m| {
            let leaf =
                Tensor::<1>::from_data(TensorData::new(flat[at..at + m].to_vec(), [m]), device);
            at += m;
            leaf.require_grad()
        })
        .collect()
}

/// A tensor's values as `f32` (NaN where they cannot be read).
fn read_floats(t: Tensor<1>) -> Vec<f32> {
    let n = t.dims()[0];
    t.into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .unwrap_or_else(|_| vec![f32::NAN; n])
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

    /// A linear model with (optionally) a term drawn through [`crate::draw`], so that the
    /// halves' streams show in its gradients. Its loss is the squared error summed over
    /// scenes, or with a `floor` the mean over the batch's real coordinates clamped from below
    /// (the shape of GroupNet's KL term), written as [`LossSums`].
    #[derive(Module, Debug)]
    struct Summed {
        enc: Linear,
        #[module(skip)]
        draws: bool,
        #[module(skip)]
        floor: Option<f64>,
        /// A summed loss (no floor) that also says it splits: the joined halves then run.
        #[module(skip)]
        joined: bool,
    }

    #[derive(Clone)]
    struct SummedF(Tensor<3>);

    impl Summed {
        /// `[squared error, real coordinates]` and the loss of them.
        fn sums(&self, f: &SummedF, t: &crate::Target) -> LossSums {
            let [s, a, _] = f.0.dims();
            // Padding agents are masked out, so the loss does not depend on the pad width.
            let mask = t.future_mask.clone().unsqueeze_dim::<4>(3);
            let pred = f.0.clone().reshape([s, a, 3, 2]) * mask.clone();
            let mut se = (pred.clone() - t.future.clone() * mask.clone())
                .square()
                .sum();
            if self.draws {
                let eps = crate::draw::standard_normal([s, a, 3, 2], &pred.device());
                se = se + (pred * eps).sum().mul_scalar(0.1);
            }
            let count = mask.sum().mul_scalar(2.0);
            let floor = self.floor;
            LossSums::new(Tensor::cat(vec![se, count], 0), move |s| {
                let se = s.clone().narrow(0, 0, 1);
                match floor {
                    None => se,
                    Some(floor) => (se / s.narrow(0, 1, 1)).clamp_min(floor),
                }
            })
        }
    }

    impl Predictor for Summed {
        type Features = SummedF;
        fn feature_dim(&self) -> usize {
            6
        }
        fn encode(&self, o: &crate::Observed) -> SummedF {
            let [s, a, t, _] = o.dims();
            SummedF(self.enc.forward(o.past.clone().reshape([s, a, t * 2])))
        }
        fn agent_features(&self, f: &SummedF) -> Tensor<3> {
            f.0.clone()
        }
        fn decode(&self, f: &SummedF, k: usize) -> Tensor<5> {
            let [s, a, _] = f.0.dims();
            f.0.clone().reshape([s, a, 1, 3, 2]).repeat_dim(2, k)
        }
        fn loss(&self, f: &SummedF, t: &crate::Target) -> Tensor<1> {
            self.sums(f, t).loss()
        }
        fn loss_reduction(&self) -> LossReduction {
            match self.floor {
                None => LossReduction::SumOverScenes,
                Some(_) => LossReduction::Mean,
            }
        }
        fn loss_sums(&self, f: &SummedF, t: &crate::Target) -> Option<LossSums> {
            self.splits_loss().then(|| self.sums(f, t))
        }
        fn splits_loss(&self) -> bool {
            self.floor.is_some() || self.joined
        }
    }

    fn summed_scenes() -> Vec<crate::Scene> {
        (0..5)
            .map(|k| {
                let agents = 1 + k % 3;
                let past = (0..agents * 4)
                    .map(|i| [k as f32 + 0.3 * i as f32, 0.1 * i as f32])
                    .collect();
                let future = (0..agents * 3)
                    .map(|i| [k as f32 - 0.2 * i as f32, 0.4 * i as f32])
                    .collect();
                crate::Scene::complete(4, 3, 0.4, past, future, Default::default())
            })
            .collect()
    }

    fn summed(draws: bool, halves: bool, device: &Device) -> Sswnp<Summed> {
        let p = Summed {
            enc: LinearConfig::new(8, 6).init(device),
            draws,
            floor: None,
            joined: false,
        };
        crate::SswnpConfig::new(0.05, 0.1)
            .init(p, 4, device)
            .unwrap()
            .with_step_state(crate::step_state::StepState {
                concurrent_halves: halves,
                ..Default::default()
            })
    }

    fn flat(model: &Sswnp<Summed>, g: &GradientsParams) -> Vec<f32> {
        let enc = &model.predictor.enc;
        let w = g.get::<2>(enc.weight.id).unwrap().into_data();
        let b = g
            .get::<1>(enc.bias.as_ref().unwrap().id)
            .unwrap()
            .into_data();
        [w, b].iter().flat_map(|d| d.iter::<f32>()).collect()
    }

    fn close(a: &[f32], b: &[f32]) {
        assert_eq!(a.len(), b.len());
        let scale = b.iter().fold(0f32, |m, x| m.max(x.abs())).max(1e-12);
        let diff = a.iter().zip(b).fold(0f32, |m, (x, y)| m.max((x - y).abs()));
        assert!(diff <= 1e-5 * scale, "max diff {diff} of scale {scale}");
    }

    /// With nothing random in the step (the baseline of a model that draws nothing), the two
    /// halves give one pass's gradients and loss over the whole batch, to float rounding.
    #[test]
    fn the_halves_give_the_whole_batchs_gradients() {
        let device = Device::flex().autodiff();
        let whole = summed(false, false, &device);
        let baseline = |m: Sswnp<Summed>| {
            crate::SswnpConfig::baseline()
                .init(m.predictor, 4, &device)
                .unwrap()
        };
        let batch = crate::SceneBatcher::default().batch_scenes(&summed_scenes(), &device);
        halves_match_one_pass(&baseline(whole), batch);
    }

    /// Asserts that `one`'s step in two halves gives its one-pass gradients and loss, to
    /// 1e-5 relative; returns the loss.
    fn halves_match_one_pass(one: &Sswnp<Summed>, batch: SceneBatch) -> f32 {
        let two = halves_on(one.clone());
        let a = TrainStep::step(one, batch.clone());
        let b = TrainStep::step(&two, batch);
        close(&flat(&two, &b.grads), &flat(one, &a.grads));
        let (la, lb) = (
            a.item.loss.into_scalar::<f32>(),
            b.item.loss.into_scalar::<f32>(),
        );
        assert!((la - lb).abs() <= 1e-5 * la.abs(), "{la} vs {lb}");
        la
    }

    /// The step of `m` under stream 11, checked to repeat exactly: its output, its flat
    /// gradients, and the two seeds its halves draw from.
    fn step_in_stream(
        m: &Sswnp<Summed>,
        batch: &SceneBatch,
        device: &Device,
    ) -> (TrainOutput<SswnpOutput>, Vec<f32>, [u64; 2]) {
        let run = || crate::draw::with_stream(11, || TrainStep::step(m, batch.clone()));
        let (x, y) = (run(), run());
        let gx = flat(m, &x.grads);
        assert_eq!(gx, flat(m, &y.grads), "the step must repeat exactly");
        let seeds = crate::draw::with_stream(11, || {
            [
                crate::draw::device_seed(device),
                crate::draw::device_seed(device),
            ]
        });
        (x, gx, seeds)
    }

    /// With draws (SSWNP's noise and the model's own), each half draws from its own stream,
    /// keyed by the next two seeds of the stream the step runs in: the step is the sum of the
    /// two halves' own steps under those seeds, and repeats exactly.
    #[test]
    fn each_half_draws_from_its_own_stream() {
        let device = Device::flex().autodiff();
        let two = summed(true, true, &device);
        let one = two.clone().with_step_state(Default::default());
        let batch = crate::SceneBatcher::default().batch_scenes(&summed_scenes(), &device);
        let (_, gx, seeds) = step_in_stream(&two, &batch, &device);
        let (first, second) = batch.split_at(3);
        let ga = crate::draw::with_stream(seeds[0], || TrainStep::step(&one, first));
        let gb = crate::draw::with_stream(seeds[1], || TrainStep::step(&one, second));
        let want: Vec<f32> = flat(&one, &ga.grads)
            .iter()
            .zip(flat(&one, &gb.grads))
            .map(|(p, q)| p + q)
            .collect();
        close(&gx, &want);
        let other = crate::draw::with_stream(12, || TrainStep::step(&two, batch.clone()));
        assert_ne!(flat(&two, &other.grads), gx, "the stream must matter");
    }

    /// A non-finite loss in one half empties the whole step's update and logs the step as NaN,
    /// as a non-finite part of a sequential step does.
    #[test]
    fn a_non_finite_half_empties_the_steps_update() {
        use crate::step_state::{NonFiniteGuard, NonFinitePolicy};
        let device = Device::flex().autodiff();
        // Summed halves, and joined ones (the NaN is then in the second half's sums).
        for model in [
            summed(false, true, &device),
            clamped(crate::SswnpConfig::baseline(), 0.0, false, &device),
        ] {
            let guard = std::sync::Arc::new(NonFiniteGuard::new(
                NonFinitePolicy::Skip,
                burn::train::Interrupter::new(),
            ));
            let model = model.with_step_state(crate::step_state::StepState {
                concurrent_halves: true,
                guard: Some(guard),
                ..Default::default()
            });
            let mut scenes = summed_scenes();
            // The last scene falls in the second half.
            scenes[4].future[0] = [f32::NAN, 0.0];
            let batch = crate::SceneBatcher::default().batch_scenes(&scenes, &device);
            let out = TrainStep::step(&model, batch);
            assert!(out.grads.is_empty(), "a NaN half must not update the model");
            assert!(out.item.loss.into_scalar::<f32>().is_nan());
            // Without the NaN the same step does update.
            let batch = crate::SceneBatcher::default().batch_scenes(&summed_scenes(), &device);
            assert!(!TrainStep::step(&model, batch).grads.is_empty());
        }
    }

    fn clamped(cfg: crate::SswnpConfig, floor: f64, draws: bool, device: &Device) -> Sswnp<Summed> {
        device.seed(5);
        let p = Summed {
            enc: LinearConfig::new(8, 6).init(device),
            draws,
            floor: Some(floor),
            joined: false,
        };
        cfg.init(p, 4, device).unwrap()
    }

    fn halves_on<P: Predictor>(m: Sswnp<P>) -> Sswnp<P> {
        m.with_step_state(crate::step_state::StepState {
            concurrent_halves: true,
            ..Default::default()
        })
    }

    /// A mean whose clamp holds for one half and not for the other: the joined halves give the
    /// whole batch's loss and gradients, where the halves' own clamped means would not.
    #[test]
    fn joined_halves_give_the_whole_batchs_gradients() {
        let device = Device::flex().autodiff();
        let batch = crate::SceneBatcher::default().batch_scenes(&summed_scenes(), &device);
        let (first, second) = batch.clone().split_at(3);
        let own = |m: &Sswnp<Summed>, b: SceneBatch| {
            let f = m.predictor.encode(&b.observed);
            let s = m.predictor.sums(&f, &b.target).sums.into_data();
            let s: Vec<f32> = s.iter::<f32>().collect();
            s[0] / s[1]
        };
        let probe = clamped(crate::SswnpConfig::baseline(), 0.0, false, &device);
        let (ma, mb) = (own(&probe, first), own(&probe, second));
        let whole_mean = own(&probe, batch.clone());
        // A floor between the lower half's mean and the batch's (which lies between the two
        // halves'): it clamps that half's own loss, whose gradient would then vanish, and not
        // the batch's.
        assert!(ma.min(mb) < whole_mean, "{ma} {mb} {whole_mean}");
        let floor = f64::from(ma.min(mb) + whole_mean) / 2.0;
        assert!(
            f64::from(whole_mean) > floor,
            "{ma} {mb} {whole_mean} {floor}"
        );
        let one = clamped(crate::SswnpConfig::baseline(), floor, false, &device);
        let la = halves_match_one_pass(&one, batch);
        assert!(
            f64::from(la) > floor,
            "the whole batch's mean is above the floor"
        );
    }

    /// A summed loss that also splits runs the joined halves, with the same streams as the
    /// summed halves: the same step (so `L_ss` keeps its per-scene sum there).
    #[test]
    fn joined_halves_of_a_summed_loss_are_its_summed_halves() {
        let device = Device::flex().autodiff();
        let summed_halves = summed(true, true, &device);
        let mut joined = summed_halves.clone();
        joined.predictor.joined = true;
        let batch = crate::SceneBatcher::default().batch_scenes(&summed_scenes(), &device);
        let (a, ga, _) = step_in_stream(&summed_halves, &batch, &device);
        let (b, gb, _) = step_in_stream(&joined, &batch, &device);
        close(&gb, &ga);
        let (la, lb) = (
            a.item.loss.into_scalar::<f32>(),
            b.item.loss.into_scalar::<f32>(),
        );
        assert!((la - lb).abs() <= 1e-5 * la.abs(), "{la} vs {lb}");
    }

    /// With SSWNP's noise and the model's own draws, each half draws from its own stream (the
    /// next two seeds of the step's stream): the step's gradients are those of the batch's
    /// joined loss over both halves' sums drawn under those seeds, and it repeats exactly.
    #[test]
    fn joined_halves_draw_from_their_own_streams() {
        let device = Device::flex().autodiff();
        let m = halves_on(clamped(
            crate::SswnpConfig::new(0.05, 0.1),
            0.0,
            true,
            &device,
        ));
        let batch = crate::SceneBatcher::default().batch_scenes(&summed_scenes(), &device);
        let (x, gx, seeds) = step_in_stream(&m, &batch, &device);
        // The reference: both halves' sums in one graph, added per term, joined, weighted
        // (per view 1, λ on L_ss), one backward pass.
        let (first, second) = batch.clone().split_at(3);
        let pa = crate::draw::with_stream(seeds[0], || terms_of(m.sums_by_view(first)));
        let pb = crate::draw::with_stream(seeds[1], || terms_of(m.sums_by_view(second)));
        let total = pa
            .into_iter()
            .zip(pb)
            .map(|((term, x), (_, y))| {
                let v = (x.join)(x.sums + y.sums);
                if term == NonFiniteTerm::NoiseLoss {
                    v.mul_scalar(0.1)
                } else {
                    v
                }
            })
            .reduce(|p, q| p + q)
            .unwrap();
        let want_loss = total.clone().into_scalar::<f32>();
        let want = GradientsParams::from_grads(total.backward(), &m);
        close(&gx, &flat(&m, &want));
        let got = x.item.loss.into_scalar::<f32>();
        assert!(
            (got - want_loss).abs() <= 1e-5 * want_loss.abs(),
            "{got} vs {want_loss}"
        );
        let other = crate::draw::with_stream(12, || TrainStep::step(&m, batch.clone()));
        assert_ne!(flat(&m, &other.grads), gx, "the stream must matter");
    }
}
