//! The scene attention branch (`PhysicalAttention` in the original, SoPhie-style).

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::{relu, softmax};

/// Channels of the scene vector that is concatenated to the 2 trajectory channels. Fixed: the ST
/// block's channel count, and with it the 5 outputs of the bivariate head, is `2 + 3`.
pub const SCENE_VECTOR_CHANNELS: usize = 3;

/// Configuration of [`SceneAttention`]. Defaults are the official ones.
#[derive(Config, Debug)]
pub struct SceneAttentionConfig {
    /// Locations of the scene feature map (14×14 in the original).
    #[config(default = 196)]
    pub locations: usize,
    /// Channels per location (VGG conv5: 512).
    #[config(default = 512)]
    pub channels: usize,
    /// Width of the projected scene features (`pre_att_proj`).
    #[config(default = 16)]
    pub projection: usize,
    /// Width of the embedded last displacement (`spatial_embedding`).
    #[config(default = 10)]
    pub embedding: usize,
    /// Hidden width of the pre-attention MLP.
    #[config(default = 512)]
    pub hidden: usize,
}

impl SceneAttentionConfig {
    /// Builds the module with PyTorch-equivalent initialisation.
    pub fn init(&self, device: &Device) -> SceneAttention {
        SceneAttention {
            spatial_embedding: LinearConfig::new(2, self.embedding).init(device),
            pre_att_proj: LinearConfig::new(self.channels, self.projection).init(device),
            mlp_hidden: LinearConfig::new(self.projection + self.embedding, self.hidden)
                .init(device),
            mlp_out: LinearConfig::new(self.hidden, SCENE_VECTOR_CHANNELS).init(device),
            attn: LinearConfig::new(self.locations * SCENE_VECTOR_CHANNELS, self.locations)
                .init(device),
            locations: self.locations,
            channels: self.channels,
            projection: self.projection,
        }
    }
}

/// The scene features of a batch.
// The size difference is a tensor handle against a unit variant; boxing it buys nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
pub enum SceneInput {
    /// No scene map: all zeros (the default of this port, see the module deviations).
    Zeros,
    /// One map per scene, `[S, L, C]` (location-major, as the original's
    /// `vgg.view(-1, 512)` reads a `[14, 14, 512]` array).
    Map(Tensor<3>),
}

/// Soft attention of each pedestrian's last displacement over the scene map's locations,
/// giving a 3-channel scene vector per pedestrian.
#[derive(Module, Debug)]
pub struct SceneAttention {
    /// `Linear(2 → 10)` on the last observed displacement.
    pub spatial_embedding: Linear,
    /// `Linear(512 → 16)` on every location's features.
    pub pre_att_proj: Linear,
    /// First MLP layer, `Linear(16 + 10 → 512)`; its input is `[projected features, embedding]`.
    pub mlp_hidden: Linear,
    /// Second MLP layer, `Linear(512 → 3)`, followed by a ReLU as in the original.
    pub mlp_out: Linear,
    /// `Linear(196·3 → 196)`: attention logits over locations.
    pub attn: Linear,
    locations: usize,
    channels: usize,
    projection: usize,
}

impl SceneAttention {
    /// Scene vector per pedestrian.
    ///
    /// The first MLP layer is applied as `W_f·f + W_e·e + b` (its weight split by input rows),
    /// which equals `Linear(concat(f, e))` but never materialises the `[S, A, L, 26]` input.
    ///
    /// # Shapes
    /// - `end_disp`: `[S, A, 2]`, the last observed displacement (`V[:, :, -1, :]`).
    /// - `scene`: [`SceneInput::Map`] `[S, L, C]` or [`SceneInput::Zeros`].
    /// - returns `[S, A, 3]`, non-negative.
    pub fn forward(&self, end_disp: Tensor<3>, scene: &SceneInput) -> Tensor<3> {
        let [s, a, _] = end_disp.dims();
        let device = end_disp.device();
        let e = self.spatial_embedding.forward(end_disp); // [S,A,10]
        let w = self.mlp_hidden.weight.val(); // [26, hidden] (Burn layout: [in, out])
        let [d_in, hidden] = w.dims();
        let w_f = w.clone().narrow(0, 0, self.projection);
        let w_e = w.narrow(0, self.projection, d_in - self.projection);
        let e_dim = d_in - self.projection;
        let mut h_e = e
            .reshape([s * a, e_dim])
            .matmul(w_e)
            .reshape([s, a, hidden]);
        if let Some(b) = &self.mlp_hidden.bias {
            h_e = h_e + b.val().reshape([1, 1, hidden]);
        }
        match scene {
            SceneInput::Zeros => {
                // Every location has the same features, so every location gets the same h and
                // the attention-weighted sum over locations is h itself.
                let f = self
                    .pre_att_proj
                    .forward(Tensor::<3>::zeros([1, 1, self.channels], &device));
                let h_f = f
                    .reshape([1, self.projection])
                    .matmul(w_f)
                    .reshape([1, 1, hidden]);
                let h = relu(h_e + h_f);
                relu(self.mlp_out.forward(h))
            }
            SceneInput::Map(map) => {
                let l = self.locations;
                let f = self.pre_att_proj.forward(map.clone()); // [S,L,16]
                let h_f = f
                    .reshape([s * l, self.projection])
                    .matmul(w_f)
                    .reshape([s, l, hidden]);
                let h = relu(h_f.unsqueeze_dim::<4>(1) + h_e.unsqueeze_dim::<4>(2)); // [S,A,L,h]
                let h = relu(self.mlp_out.forward(h)); // [S,A,L,3]
                let logits =
                    self.attn
                        .forward(h.clone().reshape([s, a, l * SCENE_VECTOR_CHANNELS])); // [S,A,L]
                let alpha = softmax(logits, 2).reshape([s, a, l, 1]);
                (h * alpha)
                    .sum_dim(2)
                    .reshape([s, a, SCENE_VECTOR_CHANNELS])
            }
        }
    }

    /// Locations `L` of the expected scene map.
    pub fn locations(&self) -> usize {
        self.locations
    }

    /// Channels `C` of the expected scene map.
    pub fn channels(&self) -> usize {
        self.channels
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The zero-map shortcut must equal the full attention path on an all-zero map.
    ///
    /// On a zero map every agent gets the same scene vector, whose 3 entries are all 0 after
    /// the ReLU for about one initialisation in 8; such a draw would compare zeros with zeros,
    /// so the test takes the first of a few initialisations that is not degenerate. Flex's
    /// stream is global, and tests beside this one draw from it between `seed` and `init`.
    #[test]
    fn zeros_shortcut_equals_full_attention() {
        let d = Device::flex();
        let (a, b) = (0..16u64)
            .map(|seed| {
                d.seed(7 + seed);
                let m = SceneAttentionConfig::new().init(&d);
                let end = Tensor::<3>::random(
                    [2, 3, 2],
                    burn::tensor::Distribution::Normal(0.0, 0.5),
                    &d,
                );
                let short = m.forward(end.clone(), &SceneInput::Zeros);
                let full = m.forward(end, &SceneInput::Map(Tensor::zeros([2, 196, 512], &d)));
                assert_eq!(short.dims(), [2, 3, 3]);
                (
                    short.into_data().try_into_vec::<f32>().unwrap(),
                    full.into_data().try_into_vec::<f32>().unwrap(),
                )
            })
            .find(|(a, _)| a.iter().any(|x| *x > 0.0))
            .expect("16 initialisations, all with all-zero scene vectors");
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-5, "{x} vs {y}");
        }
    }

    #[test]
    fn parameter_count() {
        let d = Device::flex();
        // 30 + 8208 + 13824 + 1539 + 115444 (spec §2.4: 139,045).
        assert_eq!(SceneAttentionConfig::new().init(&d).num_params(), 139_045);
    }
}
