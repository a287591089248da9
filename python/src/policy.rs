//! Policy files both ways: a file's header (layout, inputs, rules) and layers for numpy, and a
//! file written from them by the same code that writes the shipped policies
//! (`marlas_agent::policy::Mlp::to_bytes`), checked by the same reader the robots use.

use std::path::PathBuf;
use std::sync::Arc;

use marlas_agent::policy::{Layer, Mlp};
use marlas_shared::policy_file::{self, Header};
use ndarray::{Array1, Array2};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use crate::MarlasError;

/// One layer as Python hands it: (inputs, outputs, weights as float32 bytes row-major, biases).
type LayerBytes = (usize, usize, Vec<u8>, Vec<u8>);

/// One layer for Python: (inputs, outputs, weights, biases as float32 bytes).
type LayerOut<'py> = (usize, usize, Bound<'py, PyBytes>, Bound<'py, PyBytes>);

fn refuse(what: impl std::fmt::Display) -> PyErr {
    MarlasError::new_err(what.to_string())
}

/// The policy file at `path`: (its header as JSON, its layers).
#[pyfunction]
pub fn load_policy<'py>(py: Python<'py>, path: PathBuf) -> PyResult<(String, Vec<LayerOut<'py>>)> {
    let net = Mlp::load(&path).map_err(refuse)?;
    let header = Header { layout: policy_file::LAYOUT.into(), inputs: net.input_size(), rules: net.rules.clone() };
    let layers =
        net.layers.iter().map(|l| (l.w.nrows(), l.w.ncols(), floats(py, l.w.iter()), floats(py, l.b.iter()))).collect();
    Ok((serde_json::to_string(&header).expect("a header serialises"), layers))
}

/// Writes the policy file of `header` (JSON: layout, inputs, rules) and `layers` to `path`,
/// after reading it back as the robots would; `origin` names the policy in errors.
#[pyfunction]
pub fn save_policy(path: PathBuf, header: &str, layers: Vec<LayerBytes>) -> PyResult<()> {
    let origin = format!("policy for {}", path.display());
    let net = network(header, layers, &origin)?;
    let bytes = net.to_bytes();
    Mlp::from_bytes(&bytes, &origin).map_err(refuse)?;
    marlas_shared::write_atomic(&path, &bytes).map_err(|e| refuse(format!("cannot write {}: {e}", path.display())))
}

/// The network of `header` and `layers`, refused naming `origin` and what is wrong.
fn network(header: &str, layers: Vec<LayerBytes>, origin: &str) -> PyResult<Mlp> {
    let header: Header =
        serde_json::from_str(header).map_err(|e| refuse(format!("{origin}: not a policy header: {e}")))?;
    if header.layout != policy_file::LAYOUT || header.inputs != policy_file::INPUTS {
        return Err(refuse(format!(
            "{origin}: input layout '{}' with {} inputs; this build runs layout '{}' with {} inputs",
            header.layout,
            header.inputs,
            policy_file::LAYOUT,
            policy_file::INPUTS
        )));
    }
    if let Some(r) = &header.rules {
        r.validate().map_err(|e| refuse(format!("{origin}: rules: {e}")))?;
    }
    let mut out = Vec::with_capacity(layers.len());
    for (k, (rows, cols, w, b)) in layers.into_iter().enumerate() {
        let need = rows.checked_mul(cols).and_then(|n| n.checked_mul(4));
        if need != Some(w.len()) || b.len() != cols.saturating_mul(4) {
            return Err(refuse(format!(
                "{origin}: layer {k}: {} weight bytes and {} bias bytes for a {rows}x{cols} layer",
                w.len(),
                b.len()
            )));
        }
        let w =
            Array2::from_shape_vec((rows, cols), f32s(&w)).map_err(|e| refuse(format!("{origin}: layer {k}: {e}")))?;
        out.push(Layer { w, b: Array1::from(f32s(&b)) });
    }
    let net = Mlp { layers: out, rules: header.rules };
    // The reader's checks (shapes, finite weights) on exactly the bytes a file would hold.
    Mlp::from_bytes(&net.to_bytes(), origin).map_err(refuse)
}

/// A network as the robots run it, for exact probabilities and deployment moves in Python.
#[pyclass(module = "marlas._core", frozen)]
pub struct Network(Arc<Mlp>);

#[pymethods]
impl Network {
    #[new]
    fn new(header: &str, layers: Vec<LayerBytes>) -> PyResult<Self> {
        Ok(Self(Arc::new(network(header, layers, "policy")?)))
    }

    /// The action probabilities of each input (`x`: float32 bytes, inputs one after the other).
    fn probabilities<'py>(&self, py: Python<'py>, x: &[u8]) -> PyResult<Bound<'py, PyBytes>> {
        let rows = self.rows(x)?;
        let out: Vec<f32> = rows.iter().flat_map(|r| self.0.probabilities(r)).collect();
        Ok(crate::env::f32_bytes(py, &out))
    }

    /// The deployed move of each input: the most probable of the moves its mask allows (`masks`:
    /// 8 bytes 0/1 per input; probabilities renormalised over the allowed moves, first index on
    /// ties), as the robots choose under `act = "argmax"`.
    fn act(&self, x: &[u8], masks: &[u8]) -> PyResult<Vec<usize>> {
        let rows = self.rows(x)?;
        if masks.len() != rows.len() * 8 {
            return Err(refuse(format!("act(): {} mask bytes for {} inputs (8 each)", masks.len(), rows.len())));
        }
        Ok(rows
            .iter()
            .zip(masks.chunks_exact(8))
            .map(|(r, m)| {
                let allowed: [bool; 8] = std::array::from_fn(|k| m[k] != 0);
                marlas_agent::act::argmax(&marlas_agent::act::mask_walls(self.0.probabilities(r), allowed))
            })
            .collect())
    }
}

impl Network {
    fn rows(&self, x: &[u8]) -> PyResult<Vec<Vec<f32>>> {
        let n = self.0.input_size();
        if n == 0 || !x.len().is_multiple_of(4 * n) {
            return Err(refuse(format!("{} bytes are not float32 inputs of {n} values", x.len())));
        }
        Ok(f32s(x).chunks_exact(n).map(<[f32]>::to_vec).collect())
    }
}

fn floats<'py, 'a>(py: Python<'py>, v: impl Iterator<Item = &'a f32>) -> Bound<'py, PyBytes> {
    let bytes: Vec<u8> = v.flat_map(|x| x.to_le_bytes()).collect();
    PyBytes::new(py, &bytes)
}

fn f32s(b: &[u8]) -> Vec<f32> {
    b.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
}
