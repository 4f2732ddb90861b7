//! Global gradient-norm clipping (PyTorch's `torch.nn.utils.clip_grad_norm_`).
//!
//! Burn's optimiser clipping (`GradientClippingConfig::Norm`) clips each parameter tensor on
//! its own; originals that call `clip_grad_norm_(model.parameters(), c)` scale *all*
//! gradients by one factor `min(1, c / (‖g‖₂ + 1e-6))`, `‖g‖₂` over every parameter.

use burn::module::{Module, ModuleVisitor, Param, ParamId};
use burn::optim::GradientsParams;
use burn::prelude::*;

struct SquaredNorm<'a> {
    grads: &'a GradientsParams,
    sum: Option<Tensor<1>>,
}

impl ModuleVisitor for SquaredNorm<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.get::<D>(param.id) {
            let s = g.square().sum();
            self.sum = Some(match self.sum.take() {
                Some(acc) => acc + s,
                None => s,
            });
        }
    }
}

struct Scale<'a> {
    grads: &'a mut GradientsParams,
    factor: Tensor<1>,
    ids: Vec<ParamId>,
}

impl ModuleVisitor for Scale<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if self.ids.contains(&param.id) {
            return;
        }
        if let Some(g) = self.grads.remove::<D>(param.id) {
            let f = self.factor.clone().to_device(&g.device());
            let scaled = g * f.unsqueeze::<D>();
            self.grads.register::<D>(param.id, scaled);
            self.ids.push(param.id);
        }
    }
}

/// Scales every gradient of `module` in `grads` so that their global L2 norm is at most
/// `max_norm` (unchanged when it already is), as `clip_grad_norm_`. No host sync: the factor
/// stays a tensor. Returns nothing; does nothing when `grads` holds no gradient of `module`.
pub fn clip_grad_global_norm<M: Module>(module: &M, grads: &mut GradientsParams, max_norm: f32) {
    let mut norm = SquaredNorm { grads, sum: None };
    module.visit(&mut norm);
    let Some(sum) = norm.sum else { return };
    let factor = sum
        .sqrt()
        .add_scalar(1e-6)
        .recip()
        .mul_scalar(max_norm as f64)
        .clamp_max(1.0);
    let mut scale = Scale {
        grads,
        factor,
        ids: Vec::new(),
    };
    module.visit(&mut scale);
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::{Linear, LinearConfig};

    fn grads_of(model: &Linear, scale: f32) -> GradientsParams {
        let x = Tensor::<2>::ones([1, 2], &model.weight.device()).mul_scalar(scale);
        GradientsParams::from_grads(model.forward(x).sum().backward(), model)
    }

    #[test]
    fn scales_all_tensors_by_one_factor() {
        let device = Device::flex().autodiff();
        let model = LinearConfig::new(2, 1).init(&device);
        // d(sum(xW + b))/dW = x = [3, 3], /db = 1: global norm √19.
        let mut g = grads_of(&model, 3.0);
        clip_grad_global_norm(&model, &mut g, 1.0);
        let w: Vec<f32> = g
            .get::<2>(model.weight.id)
            .unwrap()
            .into_data()
            .try_to_vec()
            .unwrap();
        let b: Vec<f32> = g
            .get::<1>(model.bias.as_ref().unwrap().id)
            .unwrap()
            .into_data()
            .try_to_vec()
            .unwrap();
        let n = 19f32.sqrt();
        assert!(
            (w[0] - 3.0 / n).abs() < 1e-5 && (w[1] - 3.0 / n).abs() < 1e-5,
            "{w:?}"
        );
        assert!((b[0] - 1.0 / n).abs() < 1e-5, "{b:?}");
        // Below the threshold nothing changes.
        let mut g = grads_of(&model, 3.0);
        clip_grad_global_norm(&model, &mut g, 100.0);
        let w: Vec<f32> = g
            .get::<2>(model.weight.id)
            .unwrap()
            .into_data()
            .try_to_vec()
            .unwrap();
        assert!((w[0] - 3.0).abs() < 1e-5, "{w:?}");
    }
}
