//! The packed layout that lets one forward pass serve many windows of different sizes.
//!
//! The original runs one window at a time, `N` pedestrians on the last axis. Here the
//! pedestrians of all windows of a batch are laid end to end on one axis `P = Σ N_w` ("packed"),
//! windows sorted by size so that windows with the same `N` are contiguous ("groups"):
//!
//! * Convolutions that slide over the pedestrian axis use replicate padding. Each such
//!   convolution is lowered to one gather, one matmul and one gather
//!   ([`Layout::replicate_conv_plan`]) whose unfold reads, for every pedestrian, its own
//!   window's neighbours with the window's edges repeated, so each window sees exactly the
//!   values its own replicate padding would give, whatever its neighbours on the packed axis
//!   hold (see [`super::layers::replicate_conv`]).
//! * The graph convolution and the adjacency only couple pedestrians of the same window: they
//!   run per group as a batched matmul over `[G, N, N]` blocks, with no padding at all, on data
//!   only (the graph and the layer's input carry no gradient; see
//!   [`super::adjacency::propagate`]), so the backward pass never sees the groups.
//!
//! Everything else (time convolutions, 1×1 convolutions, the GMM, sampling, losses) is
//! per pedestrian and runs on the packed axis directly.

use burn::prelude::*;

use crate::common::conv::ConvPlan;

/// Windows of the same size, contiguous on the packed axis.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Group {
    /// Pedestrians per window.
    pub n: usize,
    /// Number of windows.
    pub windows: usize,
    /// Index of the first window in packed order.
    pub first: usize,
    /// Position of the first pedestrian on the packed axis.
    pub offset: usize,
}

impl Group {
    /// Packed-axis length of the group, `windows * n`.
    pub fn len(&self) -> usize {
        self.windows * self.n
    }

    /// Whether the group holds no pedestrian.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// How the windows of a batch sit on the packed pedestrian axis.
#[derive(Clone, Debug)]
pub struct Layout {
    scenes: usize,
    width: usize,
    /// Pedestrians of each window, in packed order.
    counts: Vec<usize>,
    /// Batch (scene) index of each packed window.
    order: Vec<usize>,
    /// Start of each packed window on the packed axis.
    offsets: Vec<usize>,
    total: usize,
    groups: Vec<Group>,
    device: Device,
    gather: Tensor<1, Int>,
    scatter: Tensor<1, Int>,
    /// `shifts[d + MAX_HALF_KERNEL]`: for each pedestrian, the index of its neighbour `d`
    /// places along, clamped to its own window.
    shifts: Vec<Tensor<1, Int>>,
}

/// Largest `k/2` of a pedestrian-axis kernel in Graph-TERN (the 7×7 refinement conv).
pub const MAX_HALF_KERNEL: usize = 3;

impl Layout {
    /// Lays out a batch whose scene `s` holds `counts[s]` real agents, padded to `width`.
    pub fn new(counts: &[usize], width: usize, device: &Device) -> Self {
        let scenes = counts.len();
        let mut order: Vec<usize> = (0..scenes).collect();
        // Stable: equal sizes keep their batch order, so a batch of one-size windows is not
        // reordered at all.
        order.sort_by_key(|&s| counts[s]);
        let sorted: Vec<usize> = order.iter().map(|&s| counts[s]).collect();
        let mut offsets = Vec::with_capacity(scenes);
        let mut total = 0;
        for &n in &sorted {
            offsets.push(total);
            total += n;
        }
        let mut groups: Vec<Group> = Vec::new();
        for (i, &n) in sorted.iter().enumerate() {
            if n == 0 {
                continue;
            }
            match groups.last_mut() {
                Some(g) if g.n == n => g.windows += 1,
                _ => groups.push(Group {
                    n,
                    windows: 1,
                    first: i,
                    offset: offsets[i],
                }),
            }
        }
        let mut gather = Vec::with_capacity(total);
        let mut scatter = vec![total as i64; scenes * width];
        for (i, &s) in order.iter().enumerate() {
            for j in 0..sorted[i] {
                gather.push((s * width + j) as i64);
                scatter[s * width + j] = (offsets[i] + j) as i64;
            }
        }
        let m = MAX_HALF_KERNEL as isize;
        let shifts = (-m..=m)
            .map(|d| {
                let mut idx = Vec::with_capacity(total);
                for (i, &n) in sorted.iter().enumerate() {
                    let (first, last) = (offsets[i] as isize, (offsets[i] + n) as isize - 1);
                    idx.extend((first..=last).map(|p| (p + d).clamp(first, last) as i64));
                }
                int_tensor(idx, device)
            })
            .collect();
        Self {
            scenes,
            width,
            counts: sorted,
            order,
            offsets,
            total,
            groups,
            device: device.clone(),
            gather: int_tensor(gather, device),
            scatter: int_tensor(scatter, device),
            shifts,
        }
    }

    /// Number of windows (scenes) in the batch.
    pub fn scenes(&self) -> usize {
        self.scenes
    }

    /// Padded agent width of the batch tensors.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Total pedestrians `P` on the packed axis.
    pub fn total(&self) -> usize {
        self.total
    }

    /// Groups of equal-size windows, in packed order.
    pub fn groups(&self) -> &[Group] {
        &self.groups
    }

    /// Pedestrians of each window, in packed order.
    pub fn counts(&self) -> &[usize] {
        &self.counts
    }

    /// Batch index of each packed window.
    pub fn order(&self) -> &[usize] {
        &self.order
    }

    /// Start of each packed window on the packed axis.
    pub fn offsets(&self) -> &[usize] {
        &self.offsets
    }

    /// Device of the index tensors.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// Padded batch layout to packed.
    ///
    /// # Shapes
    /// - `x`: `[scenes, width, F]`
    /// - returns `[P, F]`
    pub fn pack(&self, x: Tensor<3>) -> Tensor<2> {
        let [s, a, f] = x.dims();
        x.reshape([s * a, f]).select(0, self.gather.clone())
    }

    /// Packed to the padded batch layout; padding rows are 0.
    ///
    /// # Shapes
    /// - `x`: `[P, F]`
    /// - returns `[scenes, width, F]`
    pub fn unpack(&self, x: Tensor<2>) -> Tensor<3> {
        let [_, f] = x.dims();
        let zero = Tensor::zeros([1, f], &x.device());
        Tensor::cat(vec![x, zero], 0)
            .select(0, self.scatter.clone())
            .reshape([self.scenes, self.width, f])
    }

    /// For each pedestrian, the packed index of the pedestrian `d` places along in the same
    /// window, clamped to the window's edges (what replicate padding reads).
    ///
    /// # Shapes
    /// - returns `[P]`
    pub fn shifted(&self, d: isize) -> Tensor<1, Int> {
        let m = MAX_HALF_KERNEL as isize;
        assert!(
            (-m..=m).contains(&d),
            "pedestrian-axis shift {d} outside ±{m}"
        );
        self.shifts[(d + m) as usize].clone()
    }

    /// The lowered convolution ([`ConvPlan`]) of a `kh×kw` kernel (odd sizes) with replicate
    /// padding over an `(H, P)` plane ([`super::layers::replicate_conv`]): rows padded by
    /// `kh/2` copies of the first and last row, and every window by `kw/2` copies of its own
    /// first and last pedestrian. The padding is folded into the plan's unfold, so no padded
    /// copy of the plane is made and no output is computed for a padded column.
    pub fn replicate_conv_plan(
        &self,
        rows: usize,
        c_in: usize,
        c_out: usize,
        [kh, kw]: [usize; 2],
    ) -> ConvPlan {
        assert!(kh % 2 == 1 && kw % 2 == 1, "odd kernels only");
        let (hr, hc) = ((kh / 2) as isize, (kw / 2) as isize);
        let p = self.total;
        // For each pedestrian, its kw source pedestrians: its window's, clamped at the edges.
        let mut cols = Vec::with_capacity(p * kw);
        for (&n, &off) in self.counts.iter().zip(&self.offsets) {
            let n = n as isize;
            for q in 0..n {
                cols.extend((q - hc..=q + hc).map(|j| off + j.clamp(0, n - 1) as usize));
            }
        }
        let hp = rows + 2 * hr as usize;
        let mut unfold = Vec::with_capacity(hp * p * kw);
        for r in 0..hp as isize {
            let src = (r - hr).clamp(0, rows as isize - 1) as usize;
            unfold.extend(cols.iter().map(|&c| src * p + c));
        }
        let mut taps = Vec::with_capacity(rows * p * kh);
        for r in 0..rows {
            for q in 0..p {
                taps.extend((0..kh).map(|t| (r + t) * p + q));
            }
        }
        ConvPlan::new(c_in, c_out, rows * p, [kh, kw], &unfold, &taps)
    }

    /// Sums each window's entries of `x`, per row.
    ///
    /// # Shapes
    /// - `x`: `[B, P]`
    /// - returns `[B, windows]` in packed window order (windows with no pedestrian give 0)
    pub fn window_sums(&self, x: Tensor<2>) -> Tensor<2> {
        let [b, _] = x.dims();
        let empty = self.counts.iter().take_while(|&&n| n == 0).count();
        let mut parts = Vec::with_capacity(self.groups.len() + 1);
        if empty > 0 {
            parts.push(Tensor::zeros([b, empty], &x.device()));
        }
        for g in &self.groups {
            let xg = x
                .clone()
                .narrow(1, g.offset, g.len())
                .reshape([b, g.windows, g.n]);
            parts.push(xg.sum_dim(2).reshape([b, g.windows]));
        }
        Tensor::cat(parts, 1)
    }

    /// The inverse of [`Self::window_sums`]' reduction: each window's value repeated over its
    /// pedestrians.
    ///
    /// # Shapes
    /// - `x`: `[B, windows]` in packed window order
    /// - returns `[B, P]`
    pub fn window_broadcast(&self, x: Tensor<2>) -> Tensor<2> {
        let [b, _] = x.dims();
        let parts: Vec<Tensor<2>> = self
            .groups
            .iter()
            .map(|g| {
                let xg: Tensor<3> = x.clone().narrow(1, g.first, g.windows).unsqueeze_dim(2);
                xg.expand([b, g.windows, g.n]).reshape([b, g.len()])
            })
            .collect();
        if parts.is_empty() {
            return Tensor::zeros([b, 0], &x.device());
        }
        Tensor::cat(parts, 1)
    }
}

fn int_tensor(v: Vec<i64>, device: &Device) -> Tensor<1, Int> {
    let n = v.len();
    Tensor::from_data(TensorData::new(v, [n]), device)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn groups_and_shifts_follow_the_sorted_windows() {
        let device = Device::flex();
        let layout = Layout::new(&[3, 1, 3, 2], 3, &device);
        assert_eq!(layout.order(), &[1, 3, 0, 2]);
        assert_eq!(layout.counts(), &[1, 2, 3, 3]);
        assert_eq!(
            layout.groups(),
            &[
                Group {
                    n: 1,
                    windows: 1,
                    first: 0,
                    offset: 0
                },
                Group {
                    n: 2,
                    windows: 1,
                    first: 1,
                    offset: 1
                },
                Group {
                    n: 3,
                    windows: 2,
                    first: 2,
                    offset: 3
                },
            ]
        );
        // Window [3, 4, 5] at offset 3: its neighbours two places along, clamped to it.
        let right: Vec<i64> = layout
            .shifted(2)
            .into_data()
            .convert::<i64>()
            .try_into_vec()
            .unwrap();
        assert_eq!(right, vec![0, 2, 2, 5, 5, 5, 8, 8, 8]);
        let left: Vec<i64> = layout
            .shifted(-1)
            .into_data()
            .convert::<i64>()
            .try_into_vec()
            .unwrap();
        assert_eq!(left, vec![0, 1, 1, 3, 3, 4, 6, 6, 7]);
    }

    #[test]
    fn pack_and_unpack_are_inverse_and_zero_the_padding() {
        let device = Device::flex();
        let layout = Layout::new(&[2, 1], 2, &device);
        // scene 0: agents (10, 11), scene 1: agent 20 and padding 99.
        let x = Tensor::<3>::from_data(
            TensorData::new(vec![10.0f32, 11., 20., 99.], [2, 2, 1]),
            &device,
        );
        let packed: Vec<f32> = layout.pack(x).into_data().try_into_vec().unwrap();
        assert_eq!(packed, vec![20., 10., 11.]);
        let p = Tensor::<2>::from_data(TensorData::new(packed, [3, 1]), &device);
        let back: Vec<f32> = layout.unpack(p).into_data().try_into_vec().unwrap();
        assert_eq!(back, vec![10., 11., 20., 0.]);
        let sums: Vec<f32> = layout
            .window_sums(Tensor::<2>::from_data(
                TensorData::new(vec![1.0f32, 2., 4.], [1, 3]),
                &device,
            ))
            .into_data()
            .try_into_vec()
            .unwrap();
        assert_eq!(sums, vec![1., 6.]);
    }
}
