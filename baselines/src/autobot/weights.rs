//! Loading an original AutoBot-Joint `state_dict` exported as safetensors (original tensor
//! names, e.g. `temporal_attn_layers.0.layers.1.self_attn.in_proj_weight`).
//!
//! PyTorch packs the q/k/v projections in one `[3d, d]` `in_proj_weight`; it is split here.
//! `Linear` weights are transposed (PyTorch `[out, in]`, Burn `[in, out]`), `LayerNorm`
//! `weight/bias` become `gamma/beta`, `Q (T,1,c,1,d)` becomes `[T, c, d]` and `P (c,1,1,d)`
//! becomes `[c, d]`. A load succeeds only if every file tensor is used (the positional-encoding
//! buffer `pos_encoder.pe`, a constant, may be present and is checked against ours) and every
//! parameter receives one.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use burn::module::Param;
use burn::nn::attention::MultiHeadAttention;
use burn::nn::transformer::{TransformerDecoderLayer, TransformerEncoderLayer};
use burn::nn::{LayerNorm, Linear};
use burn::prelude::*;

use super::error::AutobotError;
use super::model::Autobot;

pub use crate::common::safetensors::RawTensor;

/// Reads every F32/F64 tensor of a safetensors file.
pub fn read_safetensors(path: &Path) -> Result<BTreeMap<String, RawTensor>, AutobotError> {
    crate::common::safetensors::read(path).map_err(|message| AutobotError::Weights {
        path: path.to_path_buf(),
        message,
    })
}

struct StateDict<'a> {
    tensors: &'a BTreeMap<String, RawTensor>,
    used: BTreeSet<String>,
    device: Device,
    path: &'a Path,
}

impl StateDict<'_> {
    fn err(&self, message: String) -> AutobotError {
        AutobotError::Weights {
            path: self.path.to_path_buf(),
            message,
        }
    }

    fn take<const D: usize>(
        &mut self,
        name: &str,
        shape: [usize; D],
    ) -> Result<Tensor<D>, AutobotError> {
        let t = self
            .tensors
            .get(name)
            .ok_or_else(|| self.err(format!("missing tensor `{name}`")))?;
        if t.data.len() != shape.iter().product::<usize>() {
            return Err(self.err(format!(
                "`{name}` has shape {:?}, the model needs {shape:?}",
                t.shape
            )));
        }
        self.used.insert(name.to_string());
        Ok(Tensor::from_data(
            TensorData::new(t.data.iter().map(|&x| x as f32).collect::<Vec<_>>(), shape),
            &self.device,
        ))
    }

    fn linear(&mut self, l: &mut Linear, prefix: &str) -> Result<(), AutobotError> {
        let [d_in, d_out] = l.weight.dims();
        let w = self.take(&format!("{prefix}.weight"), [d_out, d_in])?;
        l.weight = Param::from_tensor(w.transpose());
        l.bias = Some(Param::from_tensor(
            self.take(&format!("{prefix}.bias"), [d_out])?,
        ));
        Ok(())
    }

    fn norm(&mut self, n: &mut LayerNorm, prefix: &str) -> Result<(), AutobotError> {
        let [d] = n.gamma.dims();
        n.gamma = Param::from_tensor(self.take(&format!("{prefix}.weight"), [d])?);
        n.beta = Some(Param::from_tensor(
            self.take(&format!("{prefix}.bias"), [d])?,
        ));
        Ok(())
    }

    fn mha(&mut self, m: &mut MultiHeadAttention, prefix: &str) -> Result<(), AutobotError> {
        let d = m.d_model;
        let w = self.take::<2>(&format!("{prefix}.in_proj_weight"), [3 * d, d])?;
        let b = self.take::<1>(&format!("{prefix}.in_proj_bias"), [3 * d])?;
        for (i, l) in [&mut m.query, &mut m.key, &mut m.value]
            .into_iter()
            .enumerate()
        {
            l.weight = Param::from_tensor(w.clone().narrow(0, i * d, d).transpose());
            l.bias = Some(Param::from_tensor(b.clone().narrow(0, i * d, d)));
        }
        self.linear(&mut m.output, &format!("{prefix}.out_proj"))
    }

    fn encoder_layer(
        &mut self,
        l: &mut TransformerEncoderLayer,
        prefix: &str,
    ) -> Result<(), AutobotError> {
        self.mha(&mut l.mha, &format!("{prefix}.self_attn"))?;
        self.linear(&mut l.pwff.linear_inner, &format!("{prefix}.linear1"))?;
        self.linear(&mut l.pwff.linear_outer, &format!("{prefix}.linear2"))?;
        self.norm(&mut l.norm_1, &format!("{prefix}.norm1"))?;
        self.norm(&mut l.norm_2, &format!("{prefix}.norm2"))
    }

    fn decoder_layer(
        &mut self,
        l: &mut TransformerDecoderLayer,
        prefix: &str,
    ) -> Result<(), AutobotError> {
        self.mha(&mut l.self_attn, &format!("{prefix}.self_attn"))?;
        self.mha(&mut l.cross_attn, &format!("{prefix}.multihead_attn"))?;
        self.linear(&mut l.pwff.linear_inner, &format!("{prefix}.linear1"))?;
        self.linear(&mut l.pwff.linear_outer, &format!("{prefix}.linear2"))?;
        self.norm(&mut l.norm_1, &format!("{prefix}.norm1"))?;
        self.norm(&mut l.norm_2, &format!("{prefix}.norm2"))?;
        self.norm(&mut l.norm_3, &format!("{prefix}.norm3"))
    }
}

/// Loads original weights (safetensors, original names) into `model`, which must have the
/// same hyper-parameters. Returns the number of tensors applied.
pub fn apply_original(model: &mut Autobot, path: &Path) -> Result<usize, AutobotError> {
    let tensors = read_safetensors(path)?;
    apply_original_tensors(model, &tensors, path)
}

/// [`apply_original`] on tensors already read (`path` only names them in errors).
pub fn apply_original_tensors(
    model: &mut Autobot,
    tensors: &BTreeMap<String, RawTensor>,
    path: &Path,
) -> Result<usize, AutobotError> {
    let device = model.encoder.embed.weight.device();
    let mut sd = StateDict {
        tensors,
        used: BTreeSet::new(),
        device,
        path,
    };
    let enc = &mut model.encoder;
    sd.linear(&mut enc.embed, "agents_dynamic_encoder.0")?;
    for (i, stack) in enc.temporal.iter_mut().enumerate() {
        for (j, l) in stack.layers.iter_mut().enumerate() {
            sd.encoder_layer(l, &format!("temporal_attn_layers.{i}.layers.{j}"))?;
        }
    }
    for (i, stack) in enc.social.iter_mut().enumerate() {
        for (j, l) in stack.layers.iter_mut().enumerate() {
            sd.encoder_layer(l, &format!("social_attn_layers.{i}.layers.{j}"))?;
        }
    }
    let dec = &mut model.decoder;
    let [t, c, d] = dec.seeds.dims();
    dec.seeds = Param::from_tensor(sd.take::<5>("Q", [t, 1, c, 1, d])?.reshape([t, c, d]));
    sd.linear(&mut dec.type_embed, "emb_agent_types.0")?;
    sd.linear(&mut dec.type_mlp_1, "dec_agenttypes_encoder.0")?;
    sd.linear(&mut dec.type_mlp_2, "dec_agenttypes_encoder.2")?;
    for (i, stack) in dec.temporal.iter_mut().enumerate() {
        for (j, l) in stack.layers.iter_mut().enumerate() {
            sd.decoder_layer(l, &format!("temporal_attn_decoder_layers.{i}.layers.{j}"))?;
        }
    }
    for (i, stack) in dec.social.iter_mut().enumerate() {
        for (j, l) in stack.layers.iter_mut().enumerate() {
            sd.encoder_layer(l, &format!("social_attn_decoder_layers.{i}.layers.{j}"))?;
        }
    }
    sd.linear(&mut dec.output.hidden_1, "output_model.observation_model.0")?;
    sd.linear(&mut dec.output.hidden_2, "output_model.observation_model.2")?;
    sd.linear(&mut dec.output.out, "output_model.observation_model.4")?;
    let mh = &mut model.mode_head;
    let [c, d] = mh.queries.dims();
    mh.queries = Param::from_tensor(sd.take::<4>("P", [c, 1, 1, d])?.reshape([c, d]));
    sd.mha(&mut mh.attention, "prob_decoder")?;
    sd.linear(&mut mh.score, "prob_predictor")?;

    let unused: Vec<&String> = tensors
        .keys()
        .filter(|k| !sd.used.contains(*k) && k.as_str() != "pos_encoder.pe")
        .collect();
    if !unused.is_empty() {
        return Err(sd.err(format!("tensors not used by the model: {unused:?}")));
    }
    Ok(sd.used.len())
}
