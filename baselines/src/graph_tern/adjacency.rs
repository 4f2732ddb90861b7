//! The 4-relation pedestrian graph (`generate_adjacency_matrix` in `graphtern/model.py`) and
//! its per-call treatment (DropEdge, then `D^{-1/2}(A+I)D^{-1/2}`, in `graphtern/stmrgcn.py`).

use burn::prelude::*;

use super::draws::Draws;
use super::layout::Layout;

/// Relations of the graph, in channel order.
pub const RELATIONS: usize = 4;

/// The raw (un-dropped, un-normalised) adjacency of each group of equal-size windows.
///
/// Relation order: distance of positions, distance of displacements, and the element-wise
/// inverses of both (0 where the distance is 0: the diagonal and coincident points).
///
/// Layout `[B, G, T, R, N(w), N(v)]`: frame before relation, so that a graph convolution is one
/// batched matmul over the `(b, g, t, r)` blocks without a permuted copy of the graph.
#[derive(Clone, Debug)]
pub struct GroupAdjacency {
    /// One `[B, G, T, 4, N, N]` tensor per group of [`Layout::groups`].
    pub groups: Vec<Tensor<6>>,
}

impl GroupAdjacency {
    /// Builds the graph from positions and displacements. The result carries no gradient: the
    /// original detaches it.
    ///
    /// # Shapes
    /// - `abs`, `rel`: `[B, T, P, 2]`
    pub fn build(abs: Tensor<4>, rel: Tensor<4>, layout: &Layout) -> Self {
        let abs = abs.detach();
        let rel = rel.detach();
        let groups = layout
            .groups()
            .iter()
            .map(|g| {
                let d_abs = pairwise_distance(abs.clone().narrow(2, g.offset, g.len()), g.windows);
                let d_rel = pairwise_distance(rel.clone().narrow(2, g.offset, g.len()), g.windows);
                let (i_abs, i_rel) = (
                    inverse_or_zero(d_abs.clone()),
                    inverse_or_zero(d_rel.clone()),
                );
                Tensor::stack(vec![d_abs, d_rel, i_abs, i_rel], 3)
            })
            .collect();
        Self { groups }
    }

    /// Batch `B` of the graph (1 when it is shared by every sample).
    pub fn batch(&self) -> usize {
        self.groups.first().map_or(1, |a| a.dims()[0])
    }

    /// Frames `T` of the graph.
    pub fn frames(&self) -> usize {
        self.groups.first().map_or(0, |a| a.dims()[2])
    }
}

/// The graph half of a multi-relational graph convolution, on data (no gradient flows to `x`
/// or to the graph):
///
/// `q[b, r, k, t, w] = Σ_v Â[b, r, t, w, v] · x̃[b, k, t, v]`, with `x̃ = [x; 1]` (the input
/// channels and a channel of ones) and `Â = D^{-1/2} (M ⊙ A + I) D^{-1/2}` per relation and
/// frame: `M` the DropEdge mask (training, each entry kept with probability `keep`, drawn
/// independently per batch entry, frame, relation and ordered pair, as in the original), `D`
/// the row sums of `M ⊙ A + I`.
///
/// A 1×1 convolution `W` with bias `b` followed by `Σ_r Â_r` (the original's order) equals
/// `Σ_r (W_r, b_r) · q_r`: the graph is applied to the few input channels (and to 1, for the
/// bias) instead of the `R · C_out` convolved ones, and the learnt part becomes one 1×1
/// convolution of `q` ([`crate::graph_tern::layers::MrGcn`]) with no graph in its backward.
/// `Â` is never materialised: `Â x̃ = d ⊙ ((M ⊙ A)(d ⊙ x̃) + d ⊙ x̃)` with `d = D^{-1/2}`.
///
/// # Shapes
/// - `x`: `[B_x, C, T, P]` (NCTV, packed; `B_x` is 1 or `batch`)
/// - `adj`: `[B_a, G, T, R, N, N]` per group (`B_a` is 1 or `batch`)
/// - returns `[B, R·(C+1), T, P]` with `B = batch` when DropEdge is on or either input has
///   batch `batch`, else 1 (the caller broadcasts it)
pub fn propagate<R: Draws>(
    adj: &GroupAdjacency,
    x: Tensor<4>,
    drop_edge_keep: Option<f64>,
    batch: usize,
    layout: &Layout,
    draws: &mut R,
) -> Tensor<4> {
    let x = x.detach();
    let [bx, c, t, _] = x.dims();
    let device = x.device();
    let c1 = c + 1;
    let x1 = Tensor::cat(
        vec![x, Tensor::ones([bx, 1, t, layout.total()], &device)],
        1,
    );
    let mut parts = Vec::with_capacity(layout.groups().len());
    let mut out_batch = 1;
    for (g, a) in layout.groups().iter().zip(&adj.groups) {
        let (gw, n) = (g.windows, g.n);
        let [ba, _, ta, r, _, _] = a.dims();
        debug_assert_eq!(ta, t, "graph and input frames differ");
        // [Bx, C+1, T, G·N] -> [Bx, G, T, 1, N, C+1]
        let xg = x1
            .clone()
            .narrow(3, g.offset, g.len())
            .reshape([bx, c1, t, gw, n])
            .permute([0, 3, 2, 4, 1])
            .unsqueeze_dim::<6>(3);
        let a = match drop_edge_keep {
            Some(keep) => {
                let a = if ba != batch {
                    a.clone().expand([batch, gw, t, r, n, n])
                } else {
                    a.clone()
                };
                // Original: `A[rand > keep] = 0`, i.e. kept where `U <= keep`.
                let u = draws.uniform([batch, gw, t, r, n, n], &device);
                a.mask_fill(u.greater_elem(keep), 0.0)
            }
            None => a.clone(),
        };
        let deg = a.clone().sum_dim(5).add_scalar(1.0); // [B', G, T, R, N, 1]
        let d = deg.powf_scalar(-0.5);
        let d = d.clone().mask_fill(d.is_inf(), 0.0);
        let z = xg * d.clone(); // [B, G, T, R, N, C+1]
        let zb = z.dims()[0];
        let a = if a.dims()[0] != zb {
            a.expand([zb, gw, t, r, n, n])
        } else {
            a
        };
        let q = (a.matmul(z.clone()) + z) * d; // [B, G, T, R, N(w), C+1]
        out_batch = out_batch.max(zb);
        parts.push((q, gw, n));
    }
    let parts = parts
        .into_iter()
        .map(|(q, gw, n)| {
            let b = q.dims()[0];
            let q = q
                .permute([0, 3, 5, 2, 1, 4]) // [B, R, C+1, T, G, N]
                .reshape([b, RELATIONS * c1, t, gw * n]);
            if b != out_batch {
                q.expand([out_batch, RELATIONS * c1, t, gw * n])
            } else {
                q
            }
        })
        .collect();
    Tensor::cat(parts, 3)
}

/// `D[b, g, t, i, j] = ||x[b, t, g·n + j] - x[b, t, g·n + i]||`.
///
/// # Shapes
/// - `x`: `[B, T, G·N, 2]`
/// - returns `[B, G, T, N, N]`
fn pairwise_distance(x: Tensor<4>, windows: usize) -> Tensor<5> {
    let [b, t, gn, c] = x.dims();
    let n = gn / windows;
    let x = x.reshape([b, t, windows, n, c]).permute([0, 2, 1, 3, 4]); // [B, G, T, N, 2]
    let xi: Tensor<6> = x.clone().unsqueeze_dim(4); // [B, G, T, N, 1, 2]
    let xj: Tensor<6> = x.unsqueeze_dim(3); // [B, G, T, 1, N, 2]
    (xj - xi)
        .powf_scalar(2.0)
        .sum_dim(5)
        .sqrt()
        .reshape([b, windows, t, n, n])
}

fn inverse_or_zero(d: Tensor<5>) -> Tensor<5> {
    let zero = d.clone().equal_elem(0.0);
    d.recip().mask_fill(zero, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph_tern::draws::HostDraws;

    #[test]
    fn relations_match_a_hand_computed_pair() {
        let device = Device::flex();
        let layout = Layout::new(&[2], 2, &device);
        // One frame, ped 0 at (0,0) moving (0,0); ped 1 at (3,4) moving (1,0).
        let abs = Tensor::<4>::from_data(
            TensorData::new(vec![0.0f32, 0., 3., 4.], [1, 1, 2, 2]),
            &device,
        );
        let rel = Tensor::<4>::from_data(
            TensorData::new(vec![0.0f32, 0., 1., 0.], [1, 1, 2, 2]),
            &device,
        );
        let adj = GroupAdjacency::build(abs, rel, &layout);
        let got: Vec<f32> = adj.groups[0].clone().into_data().try_into_vec().unwrap();
        #[rustfmt::skip]
        let want = [0., 5., 5., 0.,   0., 1., 1., 0.,   0., 0.2, 0.2, 0.,   0., 1., 1., 0.];
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-6, "{got:?}");
        }
        // DropEdge with keep = 0 removes every edge: only the self-loops remain, normalised to
        // 1, so the propagation returns its input and the channel of ones.
        let x = Tensor::<4>::from_data(
            TensorData::new(vec![2.0f32, -1., 7., 3.], [1, 2, 1, 2]),
            &device,
        );
        let q: Vec<f32> = propagate(&adj, x, Some(0.0), 1, &layout, &mut HostDraws::new(1))
            .into_data()
            .try_into_vec()
            .unwrap();
        // [1, R·3, 1, 2]: per relation (x0, x1, 1) for both pedestrians.
        assert_eq!(&q[..6], &[2., -1., 7., 3., 1., 1.]);
        assert_eq!(&q[18..], &[2., -1., 7., 3., 1., 1.]);
    }

    /// `propagate` equals the explicit computation: DropEdge on the graph, `D^{-1/2}(A+I)D^{-1/2}`
    /// materialised, then `Σ_v Â[w, v] x̃[v]` per window, with the same random stream.
    #[test]
    fn propagate_equals_the_explicitly_normalised_graph() {
        use crate::common::graph::sym_normalize_with_self_loops;
        let device = Device::flex();
        let layout = Layout::new(&[3, 2, 3, 1], 3, &device);
        let (s, t, p) = (3, 2, layout.total());
        let mut d = HostDraws::new(5);
        let abs = d.normal([1, t, p, 2], &device);
        let rel = d.normal([1, t, p, 2], &device);
        let x = d.normal([s, 2, t, p], &device);
        let adj = GroupAdjacency::build(abs, rel, &layout);
        for keep in [None, Some(0.8)] {
            let got = propagate(&adj, x.clone(), keep, s, &layout, &mut HostDraws::new(9));
            assert_eq!(got.dims(), [s, RELATIONS * 3, t, p]);
            let mut replay = HostDraws::new(9);
            for (g, a) in layout.groups().iter().zip(&adj.groups) {
                let (gw, n) = (g.windows, g.n);
                let a = a.clone().expand([s, gw, t, RELATIONS, n, n]);
                let a = match keep {
                    Some(k) => {
                        let u = replay.uniform([s, gw, t, RELATIONS, n, n], &device);
                        a.mask_fill(u.greater_elem(k), 0.0)
                    }
                    None => a,
                };
                let a_hat = sym_normalize_with_self_loops(a);
                let xg = Tensor::cat(
                    vec![
                        x.clone().narrow(3, g.offset, g.len()),
                        Tensor::ones([s, 1, t, g.len()], &device),
                    ],
                    1,
                )
                .reshape([s, 3, t, gw, n])
                .permute([0, 3, 2, 4, 1])
                .unsqueeze_dim::<6>(3); // [S, G, T, 1, N, 3]
                let want = a_hat
                    .matmul(xg.expand([s, gw, t, RELATIONS, n, 3]))
                    .permute([0, 3, 5, 2, 1, 4])
                    .reshape([s, RELATIONS * 3, t, gw * n]);
                let diff = (got.clone().narrow(3, g.offset, g.len()) - want)
                    .abs()
                    .max()
                    .into_scalar::<f32>();
                assert!(diff < 1e-5, "keep {keep:?}, group n={n}: {diff}");
            }
        }
    }
}
