//! Loading PyTorch state dicts of the original `GroupNet` (`model_dict` of a `.p` checkpoint,
//! converted to `.safetensors`), by the original's parameter names.
//!
//! The module tree mirrors the original's; only a few names differ (listed in
//! [`torch_key`]). Layout changes: every Linear weight is transposed (PyTorch `[out, in]`, Burn
//! `[in, out]`); the GRU keeps PyTorch's stacked `[r; z; n]` gates, so `weight_ih_l0` /
//! `weight_hh_l0` are transposed like Linear weights; the Conv1d weight `[32, 2, 3]` is
//! flattened to `[32, 6]` (index `channel·3 + tap`) and transposed. The positional table
//! `pos_encoder.pe` is a buffer, not a parameter, and is ignored.

use std::collections::BTreeMap;
use std::path::Path;

use burn::module::{ModuleMapper, ModuleVisitor, Param};
use burn::prelude::*;

use super::GroupNetError;
use super::model::GroupNet;

/// Tensors by PyTorch name: `(PyTorch shape, row-major f32 values)`.
pub type StateDict = BTreeMap<String, (Vec<usize>, Vec<f32>)>;

/// The PyTorch state-dict key of a Burn parameter path (segments joined by `.`).
///
/// Renames: `pos_fc` → `pos_encoder.fc`; `interaction_hyper.<i>` → `interaction_hyper`,
/// `interaction_hyper2`, …; the single-layer lists `node2edge_start_mlp`, `attention_mlp`,
/// `edge_aggregation` → `node2edge_start_mlp.0`, `attention_mlp.0`, `edge_aggregation_list.0`;
/// `init_mlp`/`mlp_distribution`/`mlp_factor` → `init_MLP`/`MLP_distribution`/`MLP_factor`;
/// the posterior's `encoder.` level is dropped; `out_mlp` → `out_mlp.affine_layers.0`; the GRU's
/// `ih.weight`/`ih.bias`/`hh.…` → `weight_ih_l0`/`bias_ih_l0`/`…_hh_l0`.
pub fn torch_key(path: &[String]) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < path.len() {
        let seg = path[i].as_str();
        let next = path.get(i + 1).map(String::as_str);
        match (seg, next) {
            ("pos_fc", _) => out.push("pos_encoder.fc".into()),
            ("interaction_hyper", Some(idx)) => {
                let k: usize = idx.parse().unwrap_or(0);
                out.push(if k == 0 {
                    "interaction_hyper".into()
                } else {
                    format!("interaction_hyper{}", k + 1)
                });
                i += 1;
            }
            ("node2edge_start_mlp", _) => out.push("node2edge_start_mlp.0".into()),
            ("attention_mlp", _) => out.push("attention_mlp.0".into()),
            ("edge_aggregation", _) => out.push("edge_aggregation_list.0".into()),
            ("init_mlp", _) => out.push("init_MLP".into()),
            ("mlp_distribution", _) => out.push("MLP_distribution".into()),
            ("mlp_factor", _) => out.push("MLP_factor".into()),
            ("encoder", _) if out.last().is_some_and(|s| s == "future_encoder") => {}
            ("out_mlp", _) => out.push("out_mlp.affine_layers.0".into()),
            ("ih" | "hh", Some(kind @ ("weight" | "bias"))) => {
                out.push(format!("{kind}_{seg}_l0"));
                i += 1;
            }
            _ => out.push(seg.to_string()),
        }
        i += 1;
    }
    out.join(".")
}

/// How a Burn parameter's values relate to the PyTorch tensor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Layout {
    Same,
    Transposed,
    /// Conv1d `[out, c, k]` flattened to `[out, c·k]`, then transposed.
    Conv,
}

fn layout_of(torch_key: &str, burn_dims: &[usize]) -> Layout {
    if torch_key.ends_with("conv_past.weight") {
        Layout::Conv
    } else if burn_dims.len() == 2 {
        Layout::Transposed
    } else {
        Layout::Same
    }
}

/// The PyTorch shape of a Burn parameter.
fn torch_shape(layout: Layout, burn_dims: &[usize]) -> Vec<usize> {
    match layout {
        Layout::Same => burn_dims.to_vec(),
        Layout::Transposed => vec![burn_dims[1], burn_dims[0]],
        Layout::Conv => vec![burn_dims[1], 2, burn_dims[0] / 2],
    }
}

/// One parameter of the model: PyTorch key and shape.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParamKey {
    /// The original's state-dict key.
    pub key: String,
    /// Its PyTorch shape.
    pub shape: Vec<usize>,
}

struct Lister {
    path: Vec<String>,
    out: Vec<ParamKey>,
}

impl ModuleVisitor for Lister {
    fn enter_module(&mut self, name: &str, _container: &str) {
        self.path.push(name.to_string());
    }
    fn exit_module(&mut self, _name: &str, _container: &str) {
        self.path.pop();
    }
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let key = torch_key(&self.path);
        let dims = param.lazy_shape().to_vec();
        let layout = layout_of(&key, &dims);
        self.out.push(ParamKey {
            shape: torch_shape(layout, &dims),
            key,
        });
    }
}

/// Every parameter of `model` by its PyTorch key, in module order.
pub fn param_keys(model: &GroupNet) -> Vec<ParamKey> {
    let mut l = Lister {
        path: Vec::new(),
        out: Vec::new(),
    };
    model.visit(&mut l);
    l.out
}

struct Loader<'a> {
    dict: &'a StateDict,
    path: Vec<String>,
    used: Vec<String>,
    errors: Vec<String>,
}

impl ModuleMapper for Loader<'_> {
    fn enter_module(&mut self, name: &str, _container: &str) {
        self.path.push(name.to_string());
    }
    fn exit_module(&mut self, _name: &str, _container: &str) {
        self.path.pop();
    }
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let key = torch_key(&self.path);
        let burn_dims: [usize; D] = param.lazy_shape().dims();
        let layout = layout_of(&key, &burn_dims);
        let want = torch_shape(layout, &burn_dims);
        let Some((shape, values)) = self.dict.get(&key) else {
            self.errors.push(format!("missing {key}"));
            return param;
        };
        if *shape != want {
            self.errors
                .push(format!("{key}: shape {shape:?}, the model needs {want:?}"));
            return param;
        }
        self.used.push(key);
        let values = match layout {
            Layout::Same => values.clone(),
            Layout::Transposed | Layout::Conv => {
                // PyTorch [rows, cols] (conv: [out, c·k]) → Burn [cols, rows].
                let rows = shape[0];
                let cols = values.len() / rows;
                let mut t = vec![0f32; values.len()];
                for r in 0..rows {
                    for c in 0..cols {
                        t[c * rows + r] = values[r * cols + c];
                    }
                }
                t
            }
        };
        let device = param.lazy_device();
        param.map(|_| Tensor::from_data(TensorData::new(values, burn_dims), &device))
    }
}

/// Replaces every parameter of `model` by the tensor of the same PyTorch name in `dict`.
/// Every parameter must be found with the right shape, and every tensor of `dict` except the
/// `pos_encoder.pe` buffers must be used.
pub fn load_state_dict(model: GroupNet, dict: &StateDict) -> Result<GroupNet, GroupNetError> {
    let mut l = Loader {
        dict,
        path: Vec::new(),
        used: Vec::new(),
        errors: Vec::new(),
    };
    let model = model.map(&mut l);
    let unused: Vec<&String> = dict
        .keys()
        .filter(|k| !k.ends_with("pos_encoder.pe") && !l.used.contains(k))
        .collect();
    if !l.errors.is_empty() || !unused.is_empty() {
        return Err(GroupNetError::Weights(format!(
            "state dict does not fit the model: {:?}; unused {:?}",
            l.errors, unused
        )));
    }
    Ok(model)
}

/// Reads the F32 tensors of a `.safetensors` file.
pub fn read_safetensors(path: &Path) -> Result<StateDict, GroupNetError> {
    let err = |m: String| GroupNetError::Weights(format!("{}: {m}", path.display()));
    let mut dict = StateDict::new();
    for (name, t) in crate::common::safetensors::read(path).map_err(err)? {
        if t.dtype != "F32" {
            return Err(err(format!(
                "{name}: dtype {}, only F32 is supported",
                t.dtype
            )));
        }
        let values = t.data.iter().map(|&x| x as f32).collect();
        dict.insert(name, (t.shape, values));
    }
    Ok(dict)
}
