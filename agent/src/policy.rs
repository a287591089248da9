//! The policy network (paper eq. 1): an MLP with two hidden layers of 128 tanh units and a softmax
//! over the 8 actions, written by hand on ndarray, and its versioned weights file
//! (`marlas_shared::policy_file`: the header records the input layout and the rules the network
//! was trained under). A file whose magic, version, header, shapes or length do not match is
//! refused with a message that says which.

use std::path::Path;

use ndarray::{Array1, Array2, ArrayView1};
use rand::Rng as _;

use crate::features::FEATURES;
use marlas_shared::Action;
use marlas_shared::config::Rules;
pub use marlas_shared::policy_file::PolicyError;

pub const HIDDEN: usize = 128;
const _: () = assert!(FEATURES == marlas_shared::policy_file::INPUTS, "the file's layout is the features'");

/// One dense layer: y = x W + b.
#[derive(Debug, Clone, PartialEq)]
pub struct Layer {
    pub w: Array2<f32>,
    pub b: Array1<f32>,
}

/// The policy network, with the rules it was trained under when its file records them.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    pub layers: Vec<Layer>,
    /// The rules the network was trained under (none: a file that does not say, or a network
    /// built in memory).
    pub rules: Option<Rules>,
}

impl Mlp {
    /// The layer sizes MARLAS uses: 49 -> 128 -> 128 -> 8.
    pub fn shape() -> [usize; 4] {
        Self::shape_for(FEATURES)
    }

    /// The MARLAS layer sizes for `inputs` features.
    pub fn shape_for(inputs: usize) -> [usize; 4] {
        [inputs, HIDDEN, HIDDEN, Action::COUNT]
    }

    /// Glorot-uniform weights, zero biases, from a seeded stream.
    pub fn init(sizes: &[usize], rng: &mut marlas_shared::rng::Rng) -> Self {
        let layers = sizes
            .windows(2)
            .map(|p| {
                let limit = (6.0 / (p[0] + p[1]) as f64).sqrt() as f32;
                let w = Array2::from_shape_fn((p[0], p[1]), |_| rng.random_range(-limit..limit));
                Layer { w, b: Array1::zeros(p[1]) }
            })
            .collect();
        Self { layers, rules: None }
    }

    /// The network, recording that it was trained under `rules`.
    pub fn with_rules(self, rules: Rules) -> Self {
        Self { rules: Some(rules), ..self }
    }

    pub fn input_size(&self) -> usize {
        self.layers.first().map_or(0, |l| l.w.nrows())
    }

    pub fn output_size(&self) -> usize {
        self.layers.last().map_or(0, |l| l.w.ncols())
    }

    /// The logits for one input: tanh after every layer but the last.
    ///
    /// Each layer runs as a sum of the weight matrix's rows scaled by the inputs (contiguous, so
    /// it vectorises), output j adding `w[i][j] * x[i]` for i = 0, 1, ... in turn from 0: the
    /// additions of ndarray's `x.dot(&w)` in the same order, so the logits are its bits (test
    /// `logits_equal_ndarray_dot_bit_for_bit`), where ndarray walks the strided columns of `w`
    /// (about three times slower, `docs/PERFORMANCE.md`). A one-column layer with 8 or
    /// more inputs is left to ndarray: its column is contiguous, and ndarray then sums it in 8
    /// lanes (`unrolled_dot`), another order.
    pub fn logits(&self, x: ArrayView1<f32>) -> Array1<f32> {
        let mut a: Vec<f32> = x.to_vec();
        let last = self.layers.len() - 1;
        for (i, l) in self.layers.iter().enumerate() {
            let mut z = match l.w.as_slice() {
                Some(w) if l.w.nrows() == a.len() && (l.w.ncols() > 1 || a.len() < 8) => {
                    let mut z = vec![0.0f32; l.w.ncols()];
                    for (row, &xi) in w.chunks_exact(l.w.ncols().max(1)).zip(&a) {
                        for (zj, &wij) in z.iter_mut().zip(row) {
                            *zj += wij * xi;
                        }
                    }
                    z
                }
                // Not in standard layout, one column of 8 or more rows (see above), or a shape
                // mismatch ndarray reports: ndarray's product.
                _ => ArrayView1::from(&a[..]).dot(&l.w).to_vec(),
            };
            for (zj, &bj) in z.iter_mut().zip(&l.b) {
                *zj += bj;
            }
            if i < last {
                z.iter_mut().for_each(|v| *v = v.tanh());
            }
            a = z;
        }
        Array1::from(a)
    }

    /// The logits exactly as ndarray computes them (`x.dot(&w) + &b`, tanh between layers): the
    /// reference [`Mlp::logits`] is checked against.
    #[cfg(test)]
    pub(crate) fn logits_ndarray(&self, x: ArrayView1<f32>) -> Array1<f32> {
        let mut a = x.to_owned();
        let last = self.layers.len() - 1;
        for (i, l) in self.layers.iter().enumerate() {
            let mut z = a.dot(&l.w) + &l.b;
            if i < last {
                z.mapv_inplace(f32::tanh);
            }
            a = z;
        }
        a
    }

    /// Action probabilities for one input.
    pub fn probabilities(&self, x: &[f32]) -> [f32; 8] {
        softmax(self.logits(ArrayView1::from(x)).as_slice().expect("contiguous"))
    }

    /// Serialises to the versioned file format, with the rules it records.
    pub fn to_bytes(&self) -> Vec<u8> {
        marlas_shared::policy_file::join(self.rules.as_ref(), &self.network_bytes())
    }

    /// The layers as the file holds them, after its header.
    fn network_bytes(&self) -> Vec<u8> {
        let mut out = Vec::new();
        out.extend_from_slice(&(self.layers.len() as u16).to_le_bytes());
        for l in &self.layers {
            out.extend_from_slice(&(l.w.nrows() as u32).to_le_bytes());
            out.extend_from_slice(&(l.w.ncols() as u32).to_le_bytes());
        }
        for l in &self.layers {
            for v in l.w.iter().chain(l.b.iter()) {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        out
    }

    /// Parses the file format; `origin` names the source in errors. The network must be the
    /// MARLAS shape (49 -> 128 -> 128 -> 8).
    pub fn from_bytes(bytes: &[u8], origin: &str) -> Result<Self, PolicyError> {
        let bad = |problem: String| PolicyError::Format { path: origin.to_string(), problem };
        let (header, bytes) = marlas_shared::policy_file::split(bytes, origin)?;
        let Some(count) = bytes.get(..2) else {
            return Err(bad("truncated: the file ends before its layer count".into()));
        };
        let count = usize::from(u16::from_le_bytes([count[0], count[1]]));
        let mut pos = 2;
        let mut shapes = Vec::with_capacity(count);
        for i in 0..count {
            let Some(chunk) = bytes.get(pos..pos + 8) else {
                return Err(bad(format!("file ends inside the shape of layer {i}")));
            };
            let rows = u32::from_le_bytes(chunk[..4].try_into().expect("4 bytes")) as usize;
            let cols = u32::from_le_bytes(chunk[4..].try_into().expect("4 bytes")) as usize;
            shapes.push((rows, cols));
            pos += 8;
        }
        let want: Vec<(usize, usize)> = Self::shape().windows(2).map(|p| (p[0], p[1])).collect();
        if shapes != want {
            return Err(bad(format!(
                "layer shapes {shapes:?}, expected {want:?} ({FEATURES} features, {} actions)",
                Action::COUNT
            )));
        }
        let floats: usize = shapes.iter().map(|(r, c)| r * c + c).sum();
        if bytes.len() - pos != floats * 4 {
            return Err(bad(format!("{} bytes of weights, the shapes need {}", bytes.len() - pos, floats * 4)));
        }
        let mut next = || {
            let v = f32::from_le_bytes(bytes[pos..pos + 4].try_into().expect("4 bytes"));
            pos += 4;
            v
        };
        let mut layers = Vec::with_capacity(count);
        for &(rows, cols) in &shapes {
            let w = Array2::from_shape_fn((rows, cols), |_| next());
            let b = Array1::from_shape_fn(cols, |_| next());
            layers.push(Layer { w, b });
        }
        if layers.iter().any(|l| l.w.iter().chain(l.b.iter()).any(|v| !v.is_finite())) {
            return Err(bad("weights contain NaN or infinity".into()));
        }
        Ok(Self { layers, rules: header.rules })
    }

    pub fn load(path: &Path) -> Result<Self, PolicyError> {
        Self::from_bytes(&marlas_shared::policy_file::read(path)?, &path.display().to_string())
    }

    pub fn save(&self, path: &Path) -> std::io::Result<()> {
        marlas_shared::write_atomic(path, &self.to_bytes())
    }
}

/// Numerically stable softmax over 8 logits.
pub fn softmax(logits: &[f32]) -> [f32; 8] {
    let m = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let mut p = [0.0f32; 8];
    let mut s = 0.0;
    for (o, &l) in p.iter_mut().zip(logits) {
        *o = (l - m).exp();
        s += *o;
    }
    p.iter_mut().for_each(|v| *v /= s);
    p
}

#[cfg(test)]
mod tests {
    use super::*;
    use marlas_shared::rng::{Stream, stream};

    #[test]
    fn logits_equal_ndarray_dot_bit_for_bit() {
        let mut rng = stream(7, Stream::Init);
        let mut nets = vec![shipped(), shipped_independent(), Mlp::init(&Mlp::shape(), &mut rng)];
        // Shapes where ndarray changes strategy: one output column (contiguous, summed in 8
        // lanes from 8 rows on), a single input, narrow layers.
        for sizes in [&[16, 5, 1][..], &[7, 1], &[1, 3, 2], &[9, 1, 1], &[3, 2]] {
            nets.push(Mlp::init(sizes, &mut rng));
        }
        for net in &nets {
            for trial in 0..200 {
                // Inputs over many magnitudes and signs, zeros and exact ties included.
                let x: Vec<f32> = (0..net.input_size())
                    .map(|k| match (trial + k) % 5 {
                        0 => 0.0,
                        1 => -0.0,
                        _ => rng.random_range(-1.0f32..1.0) * 10f32.powi(rng.random_range(-6..3)),
                    })
                    .collect();
                let (fast, slow) = (net.logits(ArrayView1::from(&x[..])), net.logits_ndarray(ArrayView1::from(&x[..])));
                let bits = |a: &Array1<f32>| a.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&fast), bits(&slow), "input width {} trial {trial}", net.input_size());
            }
        }
    }

    #[test]
    fn round_trips_with_its_rules_and_gives_a_distribution() {
        let net = Mlp::init(&Mlp::shape(), &mut stream(1, Stream::Init));
        assert_eq!(Mlp::from_bytes(&net.to_bytes(), "mem").unwrap(), net);
        let paper = net.clone().with_rules(Rules::paper());
        let back = Mlp::from_bytes(&paper.to_bytes(), "mem").unwrap();
        assert_eq!((back.rules.clone(), &back.layers), (Some(Rules::paper()), &net.layers));
        let wrong = Mlp::init(&Mlp::shape_for(FEATURES + 1), &mut stream(1, Stream::Init));
        let e = Mlp::from_bytes(&wrong.to_bytes(), "mem").unwrap_err().to_string();
        assert!(e.contains("expected [(49, 128), (128, 128), (128, 8)] (49 features, 8 actions)"), "{e}");
        let p = net.probabilities(&[0.3; FEATURES]);
        assert!((p.iter().sum::<f32>() - 1.0).abs() < 1e-5);
        assert!(p.iter().all(|&v| v > 0.0));
    }

    #[test]
    fn a_version_one_file_loads_with_no_rules() {
        // Version 1: magic, version, then the layers, no header.
        let net = Mlp::init(&Mlp::shape(), &mut stream(2, Stream::Init));
        let mut v1 = marlas_shared::policy_file::MAGIC.to_vec();
        v1.extend_from_slice(&1u16.to_le_bytes());
        v1.extend_from_slice(&net.network_bytes());
        assert_eq!(Mlp::from_bytes(&v1, "old.bin").unwrap(), net);
    }

    #[test]
    fn a_missing_file_names_the_os_error_once() {
        let e = Mlp::load(Path::new("/no/such/policy.bin")).unwrap_err();
        let chain = format!("{:#}", anyhow::Error::from(e));
        assert_eq!(chain.matches("No such file").count(), 1, "{chain}");
    }

    #[test]
    fn wrong_files_are_refused_with_reasons() {
        let net = Mlp::init(&Mlp::shape(), &mut stream(1, Stream::Init));
        let bytes = net.to_bytes();
        let err = |b: &[u8]| Mlp::from_bytes(b, "p.bin").unwrap_err().to_string();
        assert!(err(b"hello world!!").contains("magic"));
        assert!(err(b"").contains("magic"));
        let magic = marlas_shared::policy_file::MAGIC;
        let header = bytes.len() - net.network_bytes().len();
        for short in [&magic[..], &magic[..5], &bytes[..11], &bytes[..header + 1]] {
            let e = err(short);
            assert!(e.contains("truncated") && !e.contains("magic"), "{e}");
        }
        let mut v = bytes.clone();
        v[8] = 7;
        assert!(err(&v).contains("format version 7"));
        assert!(err(&bytes[..header + 4]).contains("file ends inside the shape of layer 0"));
        assert!(err(&bytes[..bytes.len() - 4]).contains("bytes of weights"));
        let small = Mlp::init(&[10, 4, 8], &mut stream(1, Stream::Init));
        let e = err(&small.to_bytes());
        assert!(e.contains("layer shapes") && e.contains("p.bin"), "{e}");
        let mut nan = bytes.clone();
        let n = nan.len();
        nan[n - 4..].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(err(&nan).contains("NaN"));
    }
}

/// The trained MARLAS policy, embedded in every binary (how it was made: docs/TRAINING.md).
pub const SHIPPED_MARLAS: &[u8] = include_bytes!("../policies/marlas.bin");
/// The single-robot policy of the independently trained baseline (docs/TRAINING.md).
pub const SHIPPED_INDEPENDENT: &[u8] = include_bytes!("../policies/independent.bin");

/// The policy the binaries use when no `--policy` is given.
pub fn shipped() -> Mlp {
    Mlp::from_bytes(SHIPPED_MARLAS, "embedded agent/policies/marlas.bin")
        .expect("the shipped policy is checked by a test")
}

/// The shipped single-robot policy of the independently trained baseline.
pub fn shipped_independent() -> Mlp {
    Mlp::from_bytes(SHIPPED_INDEPENDENT, "embedded agent/policies/independent.bin")
        .expect("the shipped policy is checked by a test")
}

#[cfg(test)]
mod shipped_tests {
    use super::*;

    #[test]
    fn shipped_policies_load_with_the_marlas_shape_and_rules() {
        for net in [shipped(), shipped_independent()] {
            // The run's default rules are the shipped files' (`RunSpec` resolves a run of the
            // shipped policy under them without reading the embedded file).
            assert_eq!(net.rules, Some(Rules::marlas()));
            let shapes: Vec<(usize, usize)> = net.layers.iter().map(|l| l.w.dim()).collect();
            assert_eq!(shapes, vec![(FEATURES, HIDDEN), (HIDDEN, HIDDEN), (HIDDEN, Action::COUNT)]);
            let p = net.probabilities(&[0.5; FEATURES]);
            assert!((p.iter().sum::<f32>() - 1.0).abs() < 1e-5);
        }
        // The files are exactly what this build writes for them.
        assert_eq!(shipped().to_bytes(), SHIPPED_MARLAS);
        assert_eq!(shipped_independent().to_bytes(), SHIPPED_INDEPENDENT);
        // Trained, not the initialisation of any seed the trainer uses by default.
        assert_ne!(
            shipped(),
            Mlp::init(&Mlp::shape(), &mut marlas_shared::rng::stream(1, marlas_shared::rng::Stream::Init))
        );
    }
}
