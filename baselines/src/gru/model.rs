use burn::nn::{Gru, GruConfig, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::relu;

/// Configuration of [`GruPredictor`].
#[derive(Config, Debug)]
pub struct GruPredictorConfig {
    /// Observed steps.
    #[config(default = 8)]
    pub t_obs: usize,
    /// Predicted steps.
    #[config(default = 12)]
    pub t_pred: usize,
    /// GRU hidden size = feature size `D` seen by the noise head.
    #[config(default = 64)]
    pub hidden: usize,
    /// Width of the decoder's hidden layer.
    #[config(default = 128)]
    pub decoder_hidden: usize,
}

/// GRU encoder + MLP decoder with a diagonal Gaussian per future step.
#[derive(Module, Debug)]
pub struct GruPredictor {
    pub(crate) input: Linear,
    pub(crate) gru: Gru,
    pub(crate) dec1: Linear,
    pub(crate) dec2: Linear,
    #[module(skip)]
    pub(crate) t_obs: usize,
    #[module(skip)]
    pub(crate) t_pred: usize,
    #[module(skip)]
    pub(crate) hidden: usize,
}

impl GruPredictorConfig {
    /// Builds the model on `device`.
    pub fn init(&self, device: &Device) -> GruPredictor {
        GruPredictor {
            input: LinearConfig::new(4, 32).init(device),
            gru: GruConfig::new(32, self.hidden, true).init(device),
            dec1: LinearConfig::new(self.hidden, self.decoder_hidden).init(device),
            dec2: LinearConfig::new(self.decoder_hidden, self.t_pred * 4).init(device),
            t_obs: self.t_obs,
            t_pred: self.t_pred,
            hidden: self.hidden,
        }
    }
}

/// What the encoder hands to the decoder and the loss.
#[derive(Clone, Debug)]
pub struct GruFeatures {
    /// Final GRU state per agent, `[scenes, agents, hidden]`.
    pub hidden: Tensor<3>,
    /// Last observed position per agent, `[scenes, agents, 2]`.
    pub last: Tensor<3>,
    /// Mean offset from `last`, `[scenes, agents, T_pred, 2]`.
    pub mean: Tensor<4>,
    /// Log standard deviation, `[scenes, agents, T_pred, 2]`.
    pub log_std: Tensor<4>,
    /// Real agents, `[scenes, agents]`.
    pub agent_mask: Tensor<2>,
}

impl GruFeatures {
    /// Scenes `start..start + len` of a batch.
    pub fn narrow_scenes(&self, start: usize, len: usize) -> Self {
        Self {
            hidden: self.hidden.clone().narrow(0, start, len),
            last: self.last.clone().narrow(0, start, len),
            mean: self.mean.clone().narrow(0, start, len),
            log_std: self.log_std.clone().narrow(0, start, len),
            agent_mask: self.agent_mask.clone().narrow(0, start, len),
        }
    }
}

impl GruPredictor {
    /// Encodes and decodes the Gaussian parameters.
    ///
    /// # Shapes
    /// - `past`: `[scenes, agents, T_obs, 2]`, absolute
    /// - `past_mask`: `[scenes, agents, T_obs]`
    pub fn features(
        &self,
        past: Tensor<4>,
        past_mask: Tensor<3>,
        agent_mask: Tensor<2>,
    ) -> GruFeatures {
        let [s, a, t, _] = past.dims();
        let last = past.clone().narrow(2, t - 1, 1).reshape([s, a, 2]);
        // Displacements (first = 0) and positions relative to the last point: translation-free.
        let prev = Tensor::cat(
            vec![
                past.clone().narrow(2, 0, 1),
                past.clone().narrow(2, 0, t - 1),
            ],
            2,
        );
        let rel = (past.clone() - prev) * past_mask.clone().unsqueeze_dim::<4>(3);
        let centred = (past - last.clone().unsqueeze_dim::<4>(2)) * past_mask.unsqueeze_dim::<4>(3);
        let x = Tensor::cat(vec![rel, centred], 3).reshape([s * a, t, 4]);
        let x = relu(self.input.forward(x));
        let h = self
            .gru
            .forward(x, None)
            .narrow(1, t - 1, 1)
            .reshape([s, a, self.hidden]);
        let out = self
            .dec2
            .forward(relu(self.dec1.forward(h.clone())))
            .reshape([s, a, self.t_pred, 4]);
        let mean = out.clone().narrow(3, 0, 2);
        // Bounded log-std keeps the NLL finite early in training.
        let log_std = out.narrow(3, 2, 2).clamp(-6.0, 3.0);
        GruFeatures {
            hidden: h,
            last,
            mean,
            log_std,
            agent_mask,
        }
    }
}
