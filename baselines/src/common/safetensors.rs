//! Reading the tensors of a `.safetensors` file (original state dicts, parity fixtures).

use std::collections::BTreeMap;
use std::path::Path;

use burn::prelude::*;

/// A tensor read from a safetensors file (values widened to f64).
#[derive(Clone, Debug, PartialEq)]
pub struct RawTensor {
    /// `F32` or `F64`, as stored.
    pub dtype: &'static str,
    /// Shape.
    pub shape: Vec<usize>,
    /// Row-major values.
    pub data: Vec<f64>,
}

impl RawTensor {
    /// As an f32 tensor of rank `D` on `device`.
    pub fn to_tensor<const D: usize>(&self, device: &Device) -> Tensor<D> {
        let v: Vec<f32> = self.data.iter().map(|&x| x as f32).collect();
        Tensor::from_data(TensorData::new(v, self.shape.clone()), device)
    }
}

/// Every F32/F64 tensor of `path`; an error text (without the path) names what is wrong.
pub fn read(path: &Path) -> Result<BTreeMap<String, RawTensor>, String> {
    let bytes = std::fs::read(path).map_err(|e| e.to_string())?;
    if bytes.len() < 8 {
        return Err("shorter than a safetensors header".into());
    }
    let n = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes")) as usize;
    let header = bytes
        .get(8..8usize.saturating_add(n))
        .ok_or("header length past the end of the file")?;
    let body = &bytes[8 + n..];
    let json: serde_json::Value =
        serde_json::from_slice(header).map_err(|e| format!("header: {e}"))?;
    let obj = json.as_object().ok_or("header is not an object")?;
    let mut out = BTreeMap::new();
    for (name, info) in obj {
        if name == "__metadata__" {
            continue;
        }
        let shape: Vec<usize> = info["shape"]
            .as_array()
            .ok_or_else(|| format!("{name}: no shape"))?
            .iter()
            .map(|v| v.as_u64().map(|x| x as usize))
            .collect::<Option<_>>()
            .ok_or_else(|| format!("{name}: bad shape"))?;
        let off = info["data_offsets"]
            .as_array()
            .and_then(|a| Some((a.first()?.as_u64()? as usize, a.get(1)?.as_u64()? as usize)))
            .ok_or_else(|| format!("{name}: bad data_offsets"))?;
        let raw = body
            .get(off.0..off.1)
            .ok_or_else(|| format!("{name}: data past the end of the file"))?;
        let count: usize = shape.iter().product();
        let dtype = info["dtype"].as_str().unwrap_or("");
        let (dtype, data): (&'static str, Vec<f64>) = match dtype {
            "F32" if raw.len() == 4 * count => (
                "F32",
                raw.chunks_exact(4)
                    .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")) as f64)
                    .collect(),
            ),
            "F64" if raw.len() == 8 * count => (
                "F64",
                raw.chunks_exact(8)
                    .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
                    .collect(),
            ),
            _ => return Err(format!("{name}: unsupported dtype {dtype} or size")),
        };
        out.insert(name.clone(), RawTensor { dtype, shape, data });
    }
    Ok(out)
}
