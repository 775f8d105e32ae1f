//! The MLP: dense layers stored as `(n_in, n_out)` row-major kernels, and an allocation-free forward
//! pass over caller-owned scratch buffers.

use crate::activation::Activation;

/// One dense layer, `y = x @ kernel + bias`.
#[derive(Debug, Clone, PartialEq)]
pub struct Dense {
    n_in: usize,
    n_out: usize,
    /// Row `i` (length `n_out`) holds the weights from input `i`, as in the file.
    kernel: Vec<f32>,
    bias: Vec<f32>,
}

impl Dense {
    /// Builds a layer; `kernel.len()` must be `n_in * n_out` and `bias.len()` `n_out`.
    pub(crate) fn new(n_in: usize, n_out: usize, kernel: Vec<f32>, bias: Vec<f32>) -> Dense {
        assert_eq!(
            kernel.len(),
            n_in * n_out,
            "kernel size checked by the loader"
        );
        assert_eq!(bias.len(), n_out, "bias size checked by the loader");
        Dense {
            n_in,
            n_out,
            kernel,
            bias,
        }
    }

    /// Input width.
    pub fn n_in(&self) -> usize {
        self.n_in
    }

    /// Output width.
    pub fn n_out(&self) -> usize {
        self.n_out
    }

    /// The kernel, row-major `(n_in, n_out)`: element `(i, j)` is at `i * n_out + j`.
    pub fn kernel(&self) -> &[f32] {
        &self.kernel
    }

    /// The bias, length `n_out`.
    pub fn bias(&self) -> &[f32] {
        &self.bias
    }

    /// Computes `y = x @ kernel + bias`.
    ///
    /// Row-wise accumulation (`y += x_i * row_i`) keeps the inner loop contiguous so it vectorises.
    /// Zero inputs are skipped, which after a ReLU is about half of them; skipping them and fusing
    /// four rows per pass both keep the per-element summation order of the plain row loop, so the
    /// result is bit-identical to it.
    fn forward(&self, x: &[f32], y: &mut [f32], nonzero: &mut [u32]) {
        debug_assert_eq!(x.len(), self.n_in);
        debug_assert_eq!(y.len(), self.n_out);
        y.copy_from_slice(&self.bias);
        let mut k = 0;
        for (i, &xi) in x.iter().enumerate() {
            if xi != 0.0 {
                nonzero[k] = i as u32;
                k += 1;
            }
        }
        let n = self.n_out;
        let row = |i: u32| &self.kernel[i as usize * n..][..n];
        let mut groups = nonzero[..k].chunks_exact(4);
        for g in &mut groups {
            let (x0, x1, x2, x3) = (
                x[g[0] as usize],
                x[g[1] as usize],
                x[g[2] as usize],
                x[g[3] as usize],
            );
            let (r0, r1, r2, r3) = (row(g[0]), row(g[1]), row(g[2]), row(g[3]));
            for ((((yj, a), b), c), d) in y.iter_mut().zip(r0).zip(r1).zip(r2).zip(r3) {
                *yj = *yj + x0 * a + x1 * b + x2 * c + x3 * d;
            }
        }
        for &i in groups.remainder() {
            let xi = x[i as usize];
            for (yj, a) in y.iter_mut().zip(row(i)) {
                *yj += xi * a;
            }
        }
    }
}

/// A multilayer perceptron: hidden layers with an activation, linear output layer.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    layers: Vec<Dense>,
    activation: Activation,
}

/// Reusable buffers for a forward pass ([`crate::Policy::act_with`]), so that a forward pass does not allocate.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    pub(crate) h0: Vec<f32>,
    h1: Vec<f32>,
    nonzero: Vec<u32>,
}

impl Mlp {
    /// Builds the network; `layers` must be non-empty and chained (`n_out` of one = `n_in` of the next).
    pub(crate) fn new(layers: Vec<Dense>, activation: Activation) -> Mlp {
        assert!(!layers.is_empty());
        for w in layers.windows(2) {
            assert_eq!(w[0].n_out, w[1].n_in, "layer chain checked by the loader");
        }
        Mlp { layers, activation }
    }

    /// The dense layers, input first.
    pub fn layers(&self) -> &[Dense] {
        &self.layers
    }

    /// The hidden-layer activation.
    pub fn activation(&self) -> Activation {
        self.activation
    }

    /// Input width.
    pub fn n_in(&self) -> usize {
        self.layers[0].n_in
    }

    /// Output width.
    pub fn n_out(&self) -> usize {
        self.layers[self.layers.len() - 1].n_out
    }

    fn max_width(&self) -> usize {
        self.layers
            .iter()
            .map(|l| l.n_in.max(l.n_out))
            .max()
            .unwrap_or(0)
    }

    /// Buffers large enough for this network.
    pub fn scratch(&self) -> Scratch {
        let w = self.max_width();
        Scratch {
            h0: vec![0.0; w],
            h1: vec![0.0; w],
            nonzero: vec![0; w],
        }
    }

    /// Grows `s` if it was made for a smaller network; a no-op (no allocation) for a scratch from
    /// [`Mlp::scratch`].
    pub(crate) fn fit_scratch(&self, s: &mut Scratch) {
        let w = self.max_width();
        if s.h0.len() < w || s.h1.len() < w || s.nonzero.len() < w {
            *s = self.scratch();
        }
    }

    /// Runs the network on the input already placed in `s.h0[..n_in]`, writing the raw output to `out`.
    pub(crate) fn forward_in_place(&self, s: &mut Scratch, out: &mut [f32]) {
        let Scratch { h0, h1, nonzero } = s;
        let mut src: &mut [f32] = h0;
        let mut dst: &mut [f32] = h1;
        let last = self.layers.len() - 1;
        for (i, layer) in self.layers.iter().enumerate() {
            let x = &src[..layer.n_in];
            if i == last {
                layer.forward(x, out, nonzero);
            } else {
                let y = &mut dst[..layer.n_out];
                layer.forward(x, y, nonzero);
                self.activation.apply_slice(y);
                std::mem::swap(&mut src, &mut dst);
            }
        }
    }
}
