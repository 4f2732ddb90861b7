//! The bivariate Gaussian output: parameters, NLL (Social-STGCNN `bivariate_loss`) and sampling
//! (`torch.distributions.MultivariateNormal(μ, Σ).sample()`, independent per frame and agent).

use burn::prelude::*;
use burn::tensor::Distribution;

/// Lower bound of the density before the log, as `torch.clamp(result, min=1e-20)`.
const PDF_FLOOR: f64 = 1e-20;

/// `|ρ| ≤ 1 − RHO_MARGIN` in the log-space NLL: `tanh` saturates to exactly ±1 in f32 for
/// `|o₄| > 9`, where the density form divides by `1 − ρ² = 0`.
const RHO_MARGIN: f64 = 1e-6;

/// Bound on the standardised residuals `(x − μ)/σ` of the log-space NLL.
const U_BOUND: f64 = 1e4;
/// `exp(−log σ)` is taken at `log σ ≥ −80` (σ ≥ 1.8e−35), below f32's overflow at −88.7.
const LOG_SIGMA_FLOOR: f64 = 80.0;

/// How the bivariate Gaussian NLL is computed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum NllForm {
    /// As the original: the density, floored at 1e-20, then `−log` ([`bivariate_nll`]).
    /// Non-finite when ρ saturates or σ under/overflows.
    Density,
    /// The same objective in log space with `|ρ| ≤ 1 − 1e-6` ([`bivariate_nll_log`]): equal to
    /// the density form wherever that is finite, finite wherever the inputs are.
    #[default]
    LogSpace,
}

/// One bivariate Gaussian per (scene, agent, frame) over the frame's displacement.
#[derive(Clone, Debug)]
pub struct BivariateGaussian {
    /// Means `μx, μy`, `[S, A, T, 2]`.
    pub mean: Tensor<4>,
    /// `σx = exp(o₂)`, `[S, A, T]`.
    pub sigma_x: Tensor<3>,
    /// `σy = exp(o₃)`, `[S, A, T]`.
    pub sigma_y: Tensor<3>,
    /// `ρ = tanh(o₄)`, `[S, A, T]`.
    pub rho: Tensor<3>,
    /// `log σx = o₂`, `log σy = o₃`, `[S, A, T]` each (for the log-space NLL).
    pub log_sigma: (Tensor<3>, Tensor<3>),
}

impl BivariateGaussian {
    /// From the TXP-CNN output.
    ///
    /// # Shapes
    /// - `raw`: `[S, 5, T, A]`.
    pub fn from_raw(raw: Tensor<4>) -> Self {
        let [s, _, t, a] = raw.dims();
        let x = raw.permute([0, 3, 2, 1]); // [S,A,T,5]
        let ch = |c: usize| x.clone().narrow(3, c, 1).reshape([s, a, t]);
        Self {
            mean: x.clone().narrow(3, 0, 2),
            sigma_x: ch(2).exp(),
            sigma_y: ch(3).exp(),
            rho: ch(4).tanh(),
            log_sigma: (ch(2), ch(3)),
        }
    }

    /// `k` independent draws per (scene, agent, frame).
    ///
    /// Uses the closed-form Cholesky factor of `Σ = [[σx², ρσxσy], [ρσxσy, σy²]]`:
    /// `x = μx + σx ε₁`, `y = μy + σy (ρ ε₁ + √(1−ρ²) ε₂)`.
    ///
    /// # Shapes
    /// - returns `[S, A, k, T, 2]` displacements.
    pub fn sample(&self, k: usize) -> Tensor<5> {
        let [s, a, t, _] = self.mean.dims();
        let device = self.mean.device();
        let eps = Tensor::<5>::random([s, a, k, t, 2], Distribution::Normal(0.0, 1.0), &device);
        let e1 = eps.clone().narrow(4, 0, 1);
        let e2 = eps.narrow(4, 1, 1);
        let per = |x: &Tensor<3>| x.clone().reshape([s, a, 1, t, 1]);
        let (sx, sy, rho) = (per(&self.sigma_x), per(&self.sigma_y), per(&self.rho));
        let mean = self.mean.clone().reshape([s, a, 1, t, 2]);
        let root = rho
            .clone()
            .square()
            .neg()
            .add_scalar(1.0)
            .clamp_min(0.0)
            .sqrt();
        let dx = sx * e1.clone();
        let dy = sy * (rho * e1 + root * e2);
        mean + Tensor::cat(vec![dx, dy], 4)
    }
}

/// Negative log-likelihood of `target` per (scene, agent, frame), literally as the original:
/// `−log(max(pdf, 1e−20))` (so the loss saturates at 46.05 and has no gradient beyond it).
///
/// # Shapes
/// - `target`: `[S, A, T, 2]` displacements.
/// - returns `[S, A, T]`.
pub fn bivariate_nll(g: &BivariateGaussian, target: Tensor<4>) -> Tensor<3> {
    let [s, a, t, _] = target.dims();
    let d = target - g.mean.clone();
    let nx = d.clone().narrow(3, 0, 1).reshape([s, a, t]);
    let ny = d.narrow(3, 1, 1).reshape([s, a, t]);
    let (sx, sy, rho) = (g.sigma_x.clone(), g.sigma_y.clone(), g.rho.clone());
    let sxsy = sx.clone() * sy.clone();
    let z = (nx.clone() / sx).square() + (ny.clone() / sy).square()
        - (rho.clone() * nx * ny / sxsy.clone()).mul_scalar(2.0);
    let neg_rho = rho.square().neg().add_scalar(1.0);
    let numerator = (z.neg() / neg_rho.clone().mul_scalar(2.0)).exp();
    let denom = (sxsy * neg_rho.sqrt()).mul_scalar(2.0 * std::f64::consts::PI);
    (numerator / denom).clamp_min(PDF_FLOOR).log().neg()
}

/// The NLL of [`bivariate_nll`] in log space:
/// `log 2π + log σx + log σy + ½ log(1−ρ²) + z / (2(1−ρ²))`, capped at `−log 1e−20` as the
/// original's density floor (no gradient beyond it), with `|ρ| ≤ 1 − 1e−6`.
///
/// # Shapes
/// - `target`: `[S, A, T, 2]` displacements.
/// - returns `[S, A, T]`.
pub fn bivariate_nll_log(g: &BivariateGaussian, target: Tensor<4>) -> Tensor<3> {
    let [s, a, t, _] = target.dims();
    let d = target - g.mean.clone();
    let (lsx, lsy) = g.log_sigma.clone();
    // (x − μ)/σ as (x − μ)·exp(−log σ), both kept finite. Beyond either bound the NLL is far
    // above the cap (z/(2(1−ρ²)) ≥ 2.5e7 there), so the capped value and its zero gradient are
    // unchanged; without the bounds an overflowing u² makes a finite capped loss whose
    // gradient is 0·∞ = NaN.
    let inv = |l: Tensor<3>| l.clamp_min(-LOG_SIGMA_FLOOR).neg().exp();
    let ux =
        (d.clone().narrow(3, 0, 1).reshape([s, a, t]) * inv(lsx.clone())).clamp(-U_BOUND, U_BOUND);
    let uy = (d.narrow(3, 1, 1).reshape([s, a, t]) * inv(lsy.clone())).clamp(-U_BOUND, U_BOUND);
    let rho = g.rho.clone().clamp(RHO_MARGIN - 1.0, 1.0 - RHO_MARGIN);
    let one_m = rho.clone().square().neg().add_scalar(1.0);
    let z = ux.clone().square() + uy.clone().square() - (rho * ux * uy).mul_scalar(2.0);
    let nll = z / one_m.clone().mul_scalar(2.0)
        + lsx
        + lsy
        + one_m.log().mul_scalar(0.5)
        + (2.0 * std::f64::consts::PI).ln();
    nll.clamp_max(-PDF_FLOOR.ln())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raw(mx: f32, my: f32, lsx: f32, lsy: f32, r: f32, d: &Device) -> Tensor<4> {
        Tensor::from_data(TensorData::new(vec![mx, my, lsx, lsy, r], [1, 5, 1, 1]), d)
    }

    /// Against the closed-form density: with ρ = 0, σ = 1 and d = (1, 0),
    /// −log pdf = log(2π) + ½ = 2.337877.
    /// With ρ = tanh(0.5) = 0.462117, σx = e^0.1, σy = e^−0.2, d = (0.3, −0.4):
    /// z = (0.3/1.105171)² + (−0.4/0.818731)² − 2·0.462117·0.3·(−0.4)/(1.105171·0.818731)
    ///   = 0.073686 + 0.238696 + 0.122569 = 0.434950; 1 − ρ² = 0.786448;
    /// −log pdf = z/(2·0.786448) + log(2π·0.904837·√0.786448) = 0.276528 + 1.617763 = 1.894291.
    #[test]
    fn nll_hand_values() {
        let d = Device::flex();
        let g = BivariateGaussian::from_raw(raw(0.0, 0.0, 0.0, 0.0, 0.0, &d));
        let t = Tensor::from_data(TensorData::new(vec![1.0f32, 0.0], [1, 1, 1, 2]), &d);
        let v = bivariate_nll(&g, t).into_scalar::<f32>() as f64;
        assert!((v - 2.337877).abs() < 1e-5, "{v}");

        let g = BivariateGaussian::from_raw(raw(0.0, 0.0, 0.1, -0.2, 0.5, &d));
        let t = Tensor::from_data(TensorData::new(vec![0.3f32, -0.4], [1, 1, 1, 2]), &d);
        let v = bivariate_nll(&g, t).into_scalar::<f32>() as f64;
        assert!((v - 1.894291).abs() < 1e-5, "{v}");
    }

    /// The log-space form equals the density form on the hand values and at the floor, and
    /// stays finite where the density form is not (ρ saturated to 1).
    #[test]
    fn log_space_nll_matches_and_stays_finite() {
        let d = Device::flex();
        for (r, t) in [
            (raw(0.0, 0.0, 0.0, 0.0, 0.0, &d), [1.0f32, 0.0]),
            (raw(0.0, 0.0, 0.1, -0.2, 0.5, &d), [0.3, -0.4]),
            (raw(0.0, 0.0, 0.0, 0.0, 0.0, &d), [100.0, 0.0]),
            (raw(0.2, 0.1, -1.5, 0.7, -2.0, &d), [0.25, -0.3]),
        ] {
            let g = BivariateGaussian::from_raw(r);
            let t = Tensor::from_data(TensorData::new(t.to_vec(), [1, 1, 1, 2]), &d);
            let a = bivariate_nll(&g, t.clone()).into_scalar::<f32>();
            let b = bivariate_nll_log(&g, t).into_scalar::<f32>();
            assert!((a - b).abs() < 1e-4 * a.abs().max(1.0), "{a} vs {b}");
        }
        // o₄ = 20: tanh is exactly 1 in f32, the density form divides by zero.
        let g = BivariateGaussian::from_raw(raw(0.0, 0.0, 0.0, 0.0, 20.0, &d));
        let t = Tensor::from_data(TensorData::new(vec![0.5f32, -0.5], [1, 1, 1, 2]), &d);
        let dens = bivariate_nll(&g, t.clone()).into_scalar::<f32>();
        let log = bivariate_nll_log(&g, t).into_scalar::<f32>();
        assert!(!dens.is_finite() || dens == 46.0517, "density form: {dens}");
        assert!(log.is_finite() && log <= 46.06, "log form: {log}");
    }

    /// A residual of 1e30 σ: the loss is capped and, unlike an unbounded u², its gradient is
    /// finite (zero).
    #[test]
    fn log_space_nll_gradient_is_finite_far_beyond_the_cap() {
        let d = Device::flex().autodiff();
        let r = raw(0.0, 0.0, -30.0, 0.0, 0.3, &d).require_grad();
        let g = BivariateGaussian::from_raw(r.clone());
        let t = Tensor::from_data(TensorData::new(vec![1e17f32, 0.0], [1, 1, 1, 2]), &d);
        let nll = bivariate_nll_log(&g, t).sum();
        let v = nll.clone().into_scalar::<f32>();
        assert!((v - 46.0517).abs() < 1e-3, "{v}");
        let grads = nll.backward();
        let gr = r
            .grad(&grads)
            .unwrap()
            .into_data()
            .try_into_vec::<f32>()
            .unwrap();
        assert!(gr.iter().all(|x| x.is_finite()), "{gr:?}");
    }

    /// The floor: a target 100 σ away gives exactly −log(1e−20).
    #[test]
    fn nll_floor() {
        let d = Device::flex();
        let g = BivariateGaussian::from_raw(raw(0.0, 0.0, 0.0, 0.0, 0.0, &d));
        let t = Tensor::from_data(TensorData::new(vec![100.0f32, 0.0], [1, 1, 1, 2]), &d);
        let v = bivariate_nll(&g, t).into_scalar::<f32>() as f64;
        assert!((v - 46.0517).abs() < 1e-3, "{v}");
    }

    /// Sample moments match μ, σ and ρ.
    #[test]
    fn sample_moments() {
        let d = Device::flex();
        d.seed(3);
        let g = BivariateGaussian::from_raw(raw(0.5, -1.0, 0.2, -0.3, 0.8, &d));
        let n = 40_000;
        let x = g.sample(n).into_data().try_into_vec::<f32>().unwrap();
        let (mut mx, mut my) = (0f64, 0f64);
        for p in x.chunks(2) {
            mx += p[0] as f64;
            my += p[1] as f64;
        }
        mx /= n as f64;
        my /= n as f64;
        let (mut vx, mut vy, mut cxy) = (0f64, 0f64, 0f64);
        for p in x.chunks(2) {
            let (a, b) = (p[0] as f64 - mx, p[1] as f64 - my);
            vx += a * a;
            vy += b * b;
            cxy += a * b;
        }
        let (sx, sy) = ((vx / n as f64).sqrt(), (vy / n as f64).sqrt());
        let r = cxy / n as f64 / sx / sy;
        assert!(
            (mx - 0.5).abs() < 0.02 && (my + 1.0).abs() < 0.02,
            "{mx} {my}"
        );
        assert!((sx - 0.2f64.exp()).abs() < 0.02, "{sx}");
        assert!((sy - (-0.3f64).exp()).abs() < 0.02, "{sy}");
        assert!((r - 0.8f64.tanh()).abs() < 0.02, "{r}");
    }
}
