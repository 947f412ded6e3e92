//! A bounding volume hierarchy over triangles, built with the binned surface area heuristic
//! and collapsed to a 4-wide tree with `f32` boxes, with any-hit (occlusion) and
//! closest-hit ray queries whose answers are exact `f64` Möller–Trumbore.
//!
//! # Build (SAH, binned)
//!
//! Each node splits its triangles at one of the boundaries of [`N_BINS`] equal bins of
//! the centroids' extent along each axis, choosing the axis and boundary of least expected
//! cost
//! (\[1\] §4.3.2, \[2\])
//!
//! $$ C = C_{trav} + \frac{A(B_L)\,N_L + A(B_R)\,N_R}{A(B)}, \qquad C_{trav} = \tfrac12, $$
//!
//! with $A$ the surface area of a bounding box and $N$ triangle counts (intersection cost
//! 1). A node becomes a leaf when it holds at most [`MAX_LEAF`] triangles and splitting
//! costs more than $N$, when all centroids coincide and it holds at most [`MAX_LEAF`]
//! (otherwise it is split at the median), or at depth [`MAX_DEPTH`] (so the traversal
//! stack is a fixed array). The tree is built iteratively (no recursion) and depends only
//! on the input, so every query is reproducible bit for bit.
//!
//! # Layout (4-wide, `f32` boxes)
//!
//! The binary tree is then collapsed into a 4-wide one (\[4\], \[5\]): each 4-wide node
//! takes the two children of a binary node and repeatedly replaces its interior child of
//! largest surface area by that child's two children, until it holds four or only leaves.
//! A node (128 bytes, cache-line aligned) stores its children's boxes in
//! structure-of-arrays form, `lo_x[4], lo_y[4], lo_z[4], hi_x[4], hi_y[4], hi_z[4]` in
//! `f32`, so that one ray meets all four boxes at once in 4-wide SIMD, plus per child
//! either a node index or a leaf's triangle range. Boxes are rounded outward from the
//! `f64` bounds (lower corners down, upper corners up), so an `f32` box contains its `f64`
//! box. Triangles are stored contiguously in leaf order as $(\mathbf p_0, \mathbf e_1 =
//! \mathbf p_1 - \mathbf p_0, \mathbf e_2 = \mathbf p_2 - \mathbf p_0)$ in `f64` (72 bytes),
//! so a leaf is one contiguous run with no index indirection; their input indices lie in
//! an array apart, read only for closest hits.
//!
//! # Queries
//!
//! Rays $\mathbf o + t\,\mathbf d$, $t \in (0, t_{max})$; $\mathbf d$ need not be unit length
//! ($t$ is then in units of $|\mathbf d|$). Boxes are tested with the slab method in `f32`
//! with the reciprocal direction $1/\mathbf d$ precomputed per ray, the planes met first
//! chosen per axis by the sign of $d_c$ (\[1\] §7.3.5). The test never culls a box that the
//! exact ray meets (\[1\] §6.8.2): the origin is rounded to `f32` away from each plane,
//! upwards for a near plane of a positive $d_c$ and downwards for its far plane (the other
//! way for a negative $d_c$), so each computed distance errs only by the relative rounding
//! of $1/d_c$, of the subtraction and of the product ($\le \tfrac32\epsilon_{32}$ in all);
//! the far distances (through a reciprocal $1/d_c$ multiplied once per ray) and $t_{max}$
//! (rounded up) are therefore enlarged by $1 + 8\epsilon_{32}$,
//! and an absolute $2^{-126}$ covers subnormal distances. Rays whose origin or $1/d_c$
//! leaves the comfortable `f32` range ($|o_c| \ge 10^{30}$, $|1/d_c| \notin (10^{-30},
//! 10^{30})$ unless infinite) take the same traversal with the slab test in `f64`, the
//! far distance enlarged by $1 + 2\gamma_3$. A NaN slab distance ($0\cdot\infty$: origin on
//! a slab plane of a parallel ray) leaves the interval as it is.
//!
//! Triangles are intersected in `f64`, two-sided, with Möller–Trumbore \[3\], which
//! returns the barycentrics $(u, v)$ of the hit $\mathbf p = (1-u-v)\mathbf p_0 +
//! u\mathbf p_1 + v\mathbf p_2$; the boxes only cull, so the answers (hit or miss, and $t$,
//! $u$, $v$ bit for bit) are those of the brute-force loop [`brute_force_intersect`].
//! Möller–Trumbore is not watertight: a ray through a shared edge can (rarely, at rounding
//! level) miss both triangles. [`Bvh::occluded`] tests a leaf's triangles as soon as its
//! box is hit and stops at the first hit found; [`Bvh::intersect`] visits the children
//! hit, nearest entry distance first, and skips entries beyond the closest hit so far.
//!
//! # Packets of rays from one origin
//!
//! A PRT bake casts hundreds of shadow rays from each vertex. [`Bvh::occluded_packet`]
//! traverses [`PACKET`] such rays together (\[6\]): a node is read once for the packet, and
//! its four boxes are tested against the eight rays in 8-wide SIMD (AVX2, or AVX-512
//! with two boxes at a time; chosen at run time, capped by the environment variable
//! `YLM_SIMD=avx2|portable`; $1/\mathbf d$ and the `f32` range conditions are taken eight
//! lanes at a time too). Sharing the origin makes the box test cheaper still: the plane offsets
//! $b - o$ are the same for every ray, so only the products with $1/d$ are per ray, and
//! the planes met first are chosen per ray by the sign of $1/d_c$. The lower planes always
//! take the origin rounded up and the upper planes the origin rounded down, which is the
//! single-ray rounding whatever the sign, so each ray's box mask is the one
//! [`Bvh::occluded`] computes, bit for bit. Triangles are tested per ray with the same
//! Möller–Trumbore arithmetic, the origin's terms $\mathbf s = \mathbf o - \mathbf p_0$,
//! $\mathbf q = \mathbf s \times \mathbf e_1$ and $\mathbf e_2 \cdot \mathbf q$ computed once
//! per triangle; with three or more rays still live, all eight lanes at once in 4-wide
//! `f64` AVX2 (always, in one 8-wide register, with AVX-512; the same multiplies, adds and
//! division in the same order, no fused multiply-add), so every answer equals
//! [`Bvh::occluded`]'s for that ray, whichever kernel runs (tested kernel against kernel). A packet pays
//! for its lanes' union of nodes; it pays off when its directions are close, as
//! [`coherent_order`] arranges.
//!
//! # References
//! 1. M. Pharr, W. Jakob, G. Humphreys, *Physically Based Rendering*, 4th ed. (pbrt-v4),
//!    §7.3 "Bounding volume hierarchies" and §6.8 "Managing rounding error".
//! 2. I. Wald, "On fast construction of SAH-based bounding volume hierarchies",
//!    IEEE Symposium on Interactive Ray Tracing 2007.
//! 3. T. Möller, B. Trumbore, "Fast, minimum storage ray-triangle intersection",
//!    Journal of Graphics Tools 2(1) (1997) 21–28.
//! 4. I. Wald, C. Benthin, S. Boulos, "Getting rid of packets: efficient SIMD single-ray
//!    traversal using multi-branching BVHs", IEEE Symposium on Interactive Ray Tracing 2008.
//! 5. I. Wald, S. Woop, C. Benthin, G. S. Johnson, M. Ernst, "Embree: a kernel framework
//!    for efficient CPU ray tracing", ACM Transactions on Graphics 33(4) (2014) 143.
//! 6. I. Wald, P. Slusallek, C. Benthin, M. Wagner, "Interactive rendering with coherent
//!    ray tracing", Computer Graphics Forum 20(3) (2001) 153–165 (ray packets).

use crate::error::RenderError;

/// Number of SAH bins per split.
pub const N_BINS: usize = 16;
/// Rays in a packet of [`Bvh::occluded_packet`].
pub const PACKET: usize = 8;
/// Most triangles in a leaf (except at [`MAX_DEPTH`]).
pub const MAX_LEAF: usize = 4;
/// Deepest node; nodes there are leaves whatever their size.
pub const MAX_DEPTH: usize = 60;

/// A ray–triangle hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Index of the triangle in the array the BVH was built from.
    pub triangle: u32,
    /// Ray parameter of the hit.
    pub t: f64,
    /// Barycentric weight of the triangle's second vertex.
    pub u: f64,
    /// Barycentric weight of the triangle's third vertex (the first has `1 - u - v`).
    pub v: f64,
}

#[derive(Debug, Clone, Copy)]
struct Node {
    lo: [f64; 3],
    hi: [f64; 3],
    /// Leaf: first triangle in `tris`; interior: index of the second child (the first is
    /// the next node).
    offset: u32,
    /// Number of triangles (0 for an interior node).
    count: u32,
}

/// A triangle as stored for intersection: first vertex and the two edges from it (72
/// bytes; the input index is kept apart, in [`Bvh::ids`], read only for closest hits).
#[derive(Debug, Clone, Copy)]
struct Tri {
    p0: [f64; 3],
    e1: [f64; 3],
    e2: [f64; 3],
}

/// A BVH over a triangle mesh (see the module docs). `Send + Sync`; queries take `&self`.
#[derive(Debug, Clone)]
pub struct Bvh {
    nodes: Vec<Node4>,
    /// The triangles in leaf order.
    tris: Vec<Tri>,
    /// Index of each triangle of `tris` in the input.
    ids: Vec<u32>,
}

/// A 4-wide node: the boxes of up to four children in structure-of-arrays `f32`, rounded
/// outward. `b[0..3]` are the lower corners' x, y, z, `b[3..6]` the upper corners'.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
struct Node4 {
    b: [[f32; 4]; 6],
    /// Leaf slot: first triangle in `tris`; interior slot: node index; empty: [`EMPTY`].
    child: [u32; 4],
    /// Number of triangles of a leaf slot (0 for an interior or empty slot).
    count: [u32; 4],
}

/// Child index of an unused slot of a [`Node4`].
const EMPTY: u32 = u32::MAX;

impl Node4 {
    const BLANK: Node4 = Node4 {
        b: [[f32::INFINITY; 4], [f32::INFINITY; 4], [f32::INFINITY; 4], [f32::NEG_INFINITY; 4], [f32::NEG_INFINITY; 4], [f32::NEG_INFINITY; 4]],
        child: [EMPTY; 4],
        count: [0; 4],
    };
}

/// Whether the `f32` box test may take origin coordinate `o` and reciprocal direction
/// component `inv`: both, and the slab distances, well inside the `f32` range (no overflow
/// of `o`, no underflow of `1/d`).
#[inline]
fn fits_f32(o: f64, inv: f64) -> bool {
    o.abs() < 1e30 && (inv.is_infinite() || (inv.abs() > 1e-30 && inv.abs() < 1e30))
}

/// Largest `f32` not above `x`.
fn f32_down(x: f64) -> f32 {
    let r = x as f32;
    if r as f64 > x { r.next_down() } else { r }
}
/// Smallest `f32` not below `x`.
fn f32_up(x: f64) -> f32 {
    let r = x as f32;
    if (r as f64) < x { r.next_up() } else { r }
}

/// Collapse the binary tree `bin` (node `i`'s children are `i + 1` and `offset`) into a
/// 4-wide one: each 4-wide node takes the children of a binary node and opens the
/// interior child of largest surface area until it has four (\[4\], \[5\]).
fn collapse(bin: &[Node]) -> Vec<Node4> {
    let mut out = vec![Node4::BLANK];
    let area = |n: &Node| Aabb { lo: n.lo, hi: n.hi }.area();
    let mut work: Vec<(usize, usize)> = Vec::new();
    let set = |node: &mut Node4, k: usize, n: &Node| {
        for c in 0..3 {
            node.b[c][k] = f32_down(n.lo[c]);
            node.b[3 + c][k] = f32_up(n.hi[c]);
        }
    };
    if bin[0].count > 0 {
        set(&mut out[0], 0, &bin[0]);
        out[0].child[0] = bin[0].offset;
        out[0].count[0] = bin[0].count;
        return out;
    }
    work.push((0, 0));
    while let Some((b, o)) = work.pop() {
        let mut cand = [b + 1, bin[b].offset as usize, 0, 0];
        let mut len = 2;
        while len < 4 {
            let mut best: Option<usize> = None;
            for k in 0..len {
                let n = &bin[cand[k]];
                if n.count == 0 && best.is_none_or(|j| area(n) > area(&bin[cand[j]])) {
                    best = Some(k);
                }
            }
            let Some(k) = best else { break };
            let c = cand[k];
            cand[k] = c + 1;
            cand[len] = bin[c].offset as usize;
            len += 1;
        }
        for (k, &c) in cand[..len].iter().enumerate() {
            let n = &bin[c];
            set(&mut out[o], k, n);
            if n.count > 0 {
                out[o].child[k] = n.offset;
                out[o].count[k] = n.count;
            } else {
                let ni = out.len();
                out.push(Node4::BLANK);
                out[o].child[k] = ni as u32;
                work.push((c, ni));
            }
        }
    }
    out
}

/// A ray prepared for the `f32` box test: per axis the slab planes met first (`near`: 0
/// for the lower corner, 3 for the upper) and last, the origin rounded so that each
/// distance errs towards the near side for near planes and the far side for far planes,
/// and the reciprocal direction, plain for the near distances and enlarged by
/// [`SLAB_SLACK`] for the far ones.
struct Ray32 {
    near: [usize; 3],
    far: [usize; 3],
    o_near: [f32; 3],
    o_far: [f32; 3],
    inv: [f32; 3],
    /// `inv` × [`SLAB_SLACK`], for the far distances.
    inv_far: [f32; 3],
}

/// Enlargement of the far slab distances, with room to spare over their relative error:
/// the rounding of $1/d$ to `f32`, of its product with this factor, of the subtraction and
/// of the product (each $\epsilon/2$, $2\epsilon$ in all).
const SLAB_SLACK: f32 = 1.0 + 8.0 * f32::EPSILON;

#[inline]
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline]
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
#[inline]
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[derive(Clone, Copy)]
struct Aabb {
    lo: [f64; 3],
    hi: [f64; 3],
}

impl Aabb {
    const EMPTY: Aabb = Aabb { lo: [f64::INFINITY; 3], hi: [f64::NEG_INFINITY; 3] };
    fn grow(&mut self, o: &Aabb) {
        for c in 0..3 {
            self.lo[c] = self.lo[c].min(o.lo[c]);
            self.hi[c] = self.hi[c].max(o.hi[c]);
        }
    }
    fn grow_point(&mut self, p: [f64; 3]) {
        self.grow(&Aabb { lo: p, hi: p });
    }
    /// Surface area (0 for an empty box).
    fn area(&self) -> f64 {
        let d = sub(self.hi, self.lo);
        if d.iter().any(|x| x.is_nan() || *x < 0.0) {
            return 0.0;
        }
        2.0 * (d[0] * d[1] + d[1] * d[2] + d[2] * d[0])
    }
}

struct PrimRef {
    bounds: Aabb,
    centroid: [f64; 3],
    id: u32,
}

impl Bvh {
    /// Build the BVH of `triangles` over `positions`.
    ///
    /// # Shapes
    /// `positions`: (V, 3) `f64`; `triangles`: (F, 3) `u32` indices into `positions`.
    /// Degenerate triangles are allowed (they are never hit).
    ///
    /// # Errors
    /// [`RenderError::InvalidArgument`] for an index out of range or a non-finite position
    /// used by a triangle, or more than `u32::MAX` triangles.
    pub fn new(positions: &[[f64; 3]], triangles: &[[u32; 3]]) -> Result<Bvh, RenderError> {
        if triangles.len() > u32::MAX as usize {
            return Err(RenderError::InvalidArgument {
                name: "triangles",
                message: format!("{} triangles; at most 2^32 - 1", triangles.len()),
            });
        }
        let mut refs = Vec::with_capacity(triangles.len());
        for (f, t) in triangles.iter().enumerate() {
            let mut b = Aabb::EMPTY;
            for &i in t {
                let p = *positions.get(i as usize).ok_or_else(|| RenderError::InvalidArgument {
                    name: "triangles",
                    message: format!("triangle {f} refers to vertex {i}, but there are {} vertices", positions.len()),
                })?;
                if !p.iter().all(|x| x.is_finite()) {
                    return Err(RenderError::InvalidArgument {
                        name: "positions",
                        message: format!("vertex {i} (used by triangle {f}) is not finite: {p:?}"),
                    });
                }
                b.grow_point(p);
            }
            let centroid = [0, 1, 2].map(|c| 0.5 * (b.lo[c] + b.hi[c]));
            refs.push(PrimRef { bounds: b, centroid, id: f as u32 });
        }
        let mut nodes: Vec<Node> = Vec::with_capacity(2 * refs.len().max(1));
        // Work stack: (start, end, depth, parent whose `offset` is this node's index).
        let mut work: Vec<(usize, usize, usize, Option<usize>)> = vec![(0, refs.len(), 0, None)];
        while let Some((start, end, depth, parent)) = work.pop() {
            let idx = nodes.len();
            if let Some(p) = parent {
                nodes[p].offset = idx as u32;
            }
            let prims = &mut refs[start..end];
            let mut bounds = Aabb::EMPTY;
            let mut cb = Aabb::EMPTY;
            for r in prims.iter() {
                bounds.grow(&r.bounds);
                cb.grow_point(r.centroid);
            }
            let n = prims.len();
            let leaf = Node { lo: bounds.lo, hi: bounds.hi, offset: start as u32, count: n as u32 };
            if n <= 1 || depth >= MAX_DEPTH {
                nodes.push(leaf);
                continue;
            }
            let ext = sub(cb.hi, cb.lo);
            // bin of centroid c along `axis` (which has a positive extent)
            let bin_of = |axis: usize, c: [f64; 3]| {
                let b = (N_BINS as f64 * (c[axis] - cb.lo[axis]) / ext[axis]) as usize;
                b.min(N_BINS - 1)
            };
            // The least-cost split over the three axes: (cost, axis, last bin on the left).
            let mut split: Option<(f64, usize, usize)> = None;
            for axis in (0..3).filter(|&a| ext[a] > 0.0) {
                let mut counts = [0usize; N_BINS];
                let mut boxes = [Aabb::EMPTY; N_BINS];
                for r in prims.iter() {
                    let b = bin_of(axis, r.centroid);
                    counts[b] += 1;
                    boxes[b].grow(&r.bounds);
                }
                // Sweep from the right, then from the left: cost of splitting after bin i.
                let mut right_area = [0.0f64; N_BINS];
                let mut right_count = [0usize; N_BINS];
                let (mut acc, mut cnt) = (Aabb::EMPTY, 0);
                for i in (1..N_BINS).rev() {
                    acc.grow(&boxes[i]);
                    cnt += counts[i];
                    right_area[i - 1] = acc.area();
                    right_count[i - 1] = cnt;
                }
                let (mut acc, mut cnt) = (Aabb::EMPTY, 0);
                let area = bounds.area();
                for i in 0..N_BINS - 1 {
                    acc.grow(&boxes[i]);
                    cnt += counts[i];
                    if cnt == 0 || right_count[i] == 0 {
                        continue;
                    }
                    let cost = 0.5
                        + if area > 0.0 {
                            (acc.area() * cnt as f64 + right_area[i] * right_count[i] as f64) / area
                        } else {
                            n as f64
                        };
                    if split.is_none_or(|(c, _, _)| cost < c) {
                        split = Some((cost, axis, i));
                    }
                }
            }
            let mid = match split {
                None => {
                    // All centroids coincide: no SAH split exists.
                    if n <= MAX_LEAF {
                        nodes.push(leaf);
                        continue;
                    }
                    n / 2
                }
                Some((cost, _, _)) if n <= MAX_LEAF && cost >= n as f64 => {
                    nodes.push(leaf);
                    continue;
                }
                Some((_, axis, best)) => partition(prims, |r| bin_of(axis, r.centroid) <= best),
            };
            nodes.push(Node { lo: bounds.lo, hi: bounds.hi, offset: 0, count: 0 });
            // Left child is popped next, so it becomes node idx + 1.
            work.push((start + mid, end, depth + 1, Some(idx)));
            work.push((start, start + mid, depth + 1, None));
        }
        let tris = refs
            .iter()
            .map(|r| {
                let [a, b, c] = triangles[r.id as usize].map(|i| positions[i as usize]);
                Tri { p0: a, e1: sub(b, a), e2: sub(c, a) }
            })
            .collect();
        let ids = refs.iter().map(|r| r.id).collect();
        let nodes = if refs.is_empty() { Vec::new() } else { collapse(&nodes) };
        Ok(Bvh { nodes, tris, ids })
    }

    /// Number of nodes.
    pub fn n_nodes(&self) -> usize {
        self.nodes.len()
    }

    /// Number of triangles.
    pub fn n_triangles(&self) -> usize {
        self.tris.len()
    }

    /// True if the ray $\mathbf o + t\mathbf d$ hits any triangle for $0 < t < t_{max}$
    /// (any-hit: stops at the first found).
    #[inline]
    pub fn occluded(&self, origin: [f64; 3], dir: [f64; 3], t_max: f64) -> bool {
        let mut hit = false;
        self.traverse::<true>(origin, dir, t_max, |_, tri, t_max| {
            if intersect_tri(tri, origin, dir, t_max).is_some() {
                hit = true;
                return Some(0.0); // stop
            }
            None
        });
        hit
    }

    /// Any-hit for up to [`PACKET`] rays from one origin: bit `k` of the result is set when
    /// ray $\mathbf o + t\,\mathbf d_k$ is active (bit `k` of `active`) and hits a triangle
    /// for $0 < t < t_{max}$. Each bit equals [`Bvh::occluded`] for that ray (see the module
    /// docs, "Packets"); inactive lanes are 0 and their directions are not read.
    ///
    /// # Shapes
    /// `dirs`: (8, 3) `f64`, any length, not necessarily unit.
    #[inline]
    pub fn occluded_packet(&self, origin: [f64; 3], dirs: &[[f64; 3]; PACKET], active: u8, t_max: f64) -> u8 {
        self.occluded_packet_with(packet_kernel(), origin, dirs, active, t_max)
    }

    /// [`Bvh::occluded_packet`] with `kernel` where it applies (the `f32` range conditions
    /// hold), one ray at a time otherwise. `kernel` must be one the CPU runs
    /// ([`packet_kernel`] or below).
    #[inline(always)]
    fn occluded_packet_with(&self, kernel: PacketKernel, origin: [f64; 3], dirs: &[[f64; 3]; PACKET], active: u8, t_max: f64) -> u8 {
        if self.nodes.is_empty() || self.tris.is_empty() || active == 0 {
            return 0;
        }
        // The SIMD kernels take 1/d and the f32 range conditions of `traverse` lane by lane
        // themselves; None: a lane fails them, and the rays go one at a time.
        #[cfg(target_arch = "x86_64")]
        {
            let simd = match kernel {
                // SAFETY: the caller passes Avx512 only where the CPU has AVX-512F and AVX2.
                PacketKernel::Avx512 => unsafe { self.occluded_packet_avx512(origin, dirs, active, t_max) },
                // SAFETY: the caller passes Avx2 only where the CPU has AVX2.
                PacketKernel::Avx2 => unsafe { self.occluded_packet_avx2(origin, dirs, active, t_max) },
                PacketKernel::Scalar => None,
            };
            if let Some(hit) = simd {
                return hit;
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = kernel;
        let mut hit = 0u8;
        for k in 0..PACKET {
            if active >> k & 1 == 1 && self.occluded(origin, dirs[k], t_max) {
                hit |= 1 << k;
            }
        }
        hit
    }

    /// The packet kernel in AVX2, or `None` where a lane fails the `f32` range conditions
    /// ([`fits_f32`]); see the module docs, "Packets".
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn occluded_packet_avx2(&self, o: [f64; 3], dirs: &[[f64; 3]; PACKET], active: u8, t_max: f64) -> Option<u8> {
        use std::arch::x86_64::*;
        if !o.iter().all(|x| x.abs() < 1e30) {
            return None;
        }
        // The directions in structure-of-arrays form, two halves of four lanes (zero in
        // the inactive lanes), for the leaf test of many lanes at once.
        let lane = |h: usize| {
            let bit = |k: usize| if active >> (4 * h + k) & 1 == 1 { -1i64 } else { 0 };
            _mm256_castsi256_pd(_mm256_setr_epi64x(bit(0), bit(1), bit(2), bit(3)))
        };
        let on = [lane(0), lane(1)];
        // (built in registers: four stores read back as one vector stall on store forwarding)
        let dsoa: [[__m256d; 2]; 3] = std::array::from_fn(|c| {
            let d = |k: usize| dirs[k][c];
            [_mm256_and_pd(_mm256_setr_pd(d(0), d(1), d(2), d(3)), on[0]), _mm256_and_pd(_mm256_setr_pd(d(4), d(5), d(6), d(7)), on[1])]
        });
        let one = _mm256_set1_pd(1.0);
        let abs = _mm256_castsi256_pd(_mm256_set1_epi64x(i64::MAX));
        let mut inv = [_mm256_setzero_ps(); 3];
        // Per axis, when every active lane has the same sign of 1/d_c: the indices (into
        // the node's planes) of the planes met first and last.
        let mut planes: [Option<(usize, usize)>; 3] = [None; 3];
        for c in 0..3 {
            let mut half = [_mm_setzero_ps(); 2];
            let mut neg = 0u8;
            for h in 0..2 {
                // 1/d_c of the active lanes (1 for the others), IEEE division as in the
                // scalar code
                let x = _mm256_div_pd(one, _mm256_blendv_pd(one, dsoa[c][h], on[h]));
                // fits_f32: 1/d_c infinite or of magnitude in (1e-30, 1e30)
                let a = _mm256_and_pd(x, abs);
                let ok = _mm256_or_pd(
                    _mm256_cmp_pd::<_CMP_EQ_OQ>(a, _mm256_set1_pd(f64::INFINITY)),
                    _mm256_and_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(a, _mm256_set1_pd(1e-30)), _mm256_cmp_pd::<_CMP_LT_OQ>(a, _mm256_set1_pd(1e30))),
                );
                if _mm256_movemask_pd(ok) != 0xf {
                    return None;
                }
                neg |= (_mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(x, _mm256_setzero_pd())) as u8) << (4 * h);
                // rounded to f32 as `x as f32` does (to nearest)
                half[h] = _mm256_cvtpd_ps(x);
            }
            inv[c] = _mm256_set_m128(half[1], half[0]);
            let neg = neg & active;
            planes[c] = if neg == 0 {
                Some((c, 3 + c))
            } else if neg == active {
                Some((3 + c, c))
            } else {
                None
            };
        }
        // 1/d × SLAB_SLACK for the far distances, as `Ray32::inv_far`
        let inv_far = inv.map(|v| _mm256_mul_ps(v, _mm256_set1_ps(SLAB_SLACK)));
        let (o_up, o_down) = (o.map(f32_up), o.map(f32_down));
        let t_hi = _mm256_set1_ps(f32_up(t_max) * SLAB_SLACK);
        let tiny = _mm256_set1_ps(f32::MIN_POSITIVE);
        // Lanes whose rays are known to be occluded.
        let mut done = 0u8;
        let test_leaf = |first: usize, count: usize, mut lanes: u8, done: &mut u8| {
            for i in first..first + count {
                let tri = &self.tris[i];
                let s = sub(o, tri.p0);
                let q = cross(s, tri.e1);
                let tq = dot(tri.e2, q);
                let hit = if lanes.count_ones() >= LEAF_SIMD_LANES {
                    // SAFETY: AVX2 is present (this function's contract).
                    (unsafe { tri_lanes_avx2(tri, s, q, tq, &dsoa, t_max) }) & lanes
                } else {
                    let mut hit = 0u8;
                    let mut m = lanes;
                    while m != 0 {
                        let k = m.trailing_zeros() as usize;
                        m &= m - 1;
                        if intersect_tri_from(tri, s, q, tq, dirs[k], t_max) {
                            hit |= 1 << k;
                        }
                    }
                    hit
                };
                *done |= hit;
                lanes &= !hit;
                if lanes == 0 {
                    return;
                }
            }
        };
        // Interior nodes to visit and the lanes that entered them. Left uninitialised, as in
        // `traverse_with`: entries below `sp` are always written before they are read.
        let mut stack = [std::mem::MaybeUninit::<(u32, u8)>::uninit(); 3 * MAX_DEPTH + 8];
        stack[0].write((0, active));
        let mut sp = 1usize;
        while sp > 0 {
            sp -= 1;
            // SAFETY: every slot below `sp` was written (the root above, pushes below).
            let (ni, entered) = stack[sp].assume_init();
            let live = entered & !done;
            if live == 0 {
                continue;
            }
            let n = &self.nodes[ni as usize];
            // Plane offsets b - o of the four children, 4-wide: lower planes with the
            // origin rounded up, upper planes with it rounded down (the single-ray rounding
            // for either sign of d_c).
            let mut diff = [[0.0f32; 4]; 6];
            for c in 0..3 {
                _mm_storeu_ps(diff[c].as_mut_ptr(), _mm_sub_ps(_mm_load_ps(n.b[c].as_ptr()), _mm_set1_ps(o_up[c])));
                _mm_storeu_ps(diff[3 + c].as_mut_ptr(), _mm_sub_ps(_mm_load_ps(n.b[3 + c].as_ptr()), _mm_set1_ps(o_down[c])));
            }
            // First the four box tests (independent of one another, so they overlap), then
            // the leaves and the pushes: the code measured in bench/RESULTS.md, session 16.
            let mut hits = [0u8; 4];
            for k in 0..4 {
                if n.child[k] == EMPTY {
                    continue;
                }
                hits[k] = {
                    let mut t0 = _mm256_setzero_ps();
                    let mut t1 = t_hi;
                    for c in 0..3 {
                        let (near, far) = if let Some((i, j)) = planes[c] {
                            // Every lane has the same sign of d_c: planes met first and last.
                            (_mm256_mul_ps(_mm256_broadcast_ss(&diff[i][k]), inv[c]), _mm256_mul_ps(_mm256_broadcast_ss(&diff[j][k]), inv_far[c]))
                        } else {
                            let (lo, hi) = (_mm256_broadcast_ss(&diff[c][k]), _mm256_broadcast_ss(&diff[3 + c][k]));
                            // Sign bit of 1/d_c set: the upper plane is met first.
                            let near = _mm256_mul_ps(_mm256_blendv_ps(lo, hi, inv[c]), inv[c]);
                            (near, _mm256_mul_ps(_mm256_blendv_ps(hi, lo, inv[c]), inv_far[c]))
                        };
                        // max/min return the second operand on NaN: the interval stays.
                        t0 = _mm256_max_ps(near, t0);
                        t1 = _mm256_min_ps(far, t1);
                    }
                    _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(t0, _mm256_add_ps(t1, tiny))) as u8 & live
                };
            }
            for k in 0..4 {
                let hit = hits[k] & !done;
                if hit == 0 {
                    continue;
                }
                let cnt = n.count[k];
                if cnt > 0 {
                    let s = n.child[k] as usize;
                    test_leaf(s, cnt as usize, hit, &mut done);
                    if done == active {
                        return Some(done);
                    }
                } else {
                    stack[sp].write((n.child[k], hit));
                    sp += 1;
                }
            }
        }
        Some(done)
    }

    /// [`Bvh::occluded_packet_avx2`] with AVX-512, or `None` where a lane fails the `f32`
    /// range conditions ([`fits_f32`]). $1/\mathbf d$ and the range conditions are taken
    /// eight lanes at a time; a node's four boxes are tested two at a time (16 `f32` lanes:
    /// two children × eight rays), and a triangle against all eight rays in one register of
    /// `f64` whatever the number of live lanes. The same operations in the same order as
    /// the AVX2 kernel and the scalar test, so the same bits.
    ///
    /// # Safety
    /// The CPU must have AVX-512F (and AVX2).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx2")]
    unsafe fn occluded_packet_avx512(&self, o: [f64; 3], dirs: &[[f64; 3]; PACKET], active: u8, t_max: f64) -> Option<u8> {
        use std::arch::x86_64::*;
        if !o.iter().all(|x| x.abs() < 1e30) {
            return None;
        }
        // The directions in structure-of-arrays form (zero in the inactive lanes).
        // (built in registers: eight stores read back as one vector stall on store forwarding)
        let dsoa: [__m512d; 3] = std::array::from_fn(|c| {
            let d = |k: usize| dirs[k][c];
            _mm512_maskz_mov_pd(active, _mm512_setr_pd(d(0), d(1), d(2), d(3), d(4), d(5), d(6), d(7)))
        });
        let one = _mm512_set1_pd(1.0);
        let mut inv32 = [_mm256_setzero_ps(); 3];
        let mut planes: [Option<bool>; 3] = [None; 3];
        let mut neg16: [__mmask16; 3] = [0; 3];
        for c in 0..3 {
            // 1/d_c of the active lanes (1 for the others), IEEE division as in the scalar code
            let inv = _mm512_div_pd(one, _mm512_mask_blend_pd(active, one, dsoa[c]));
            // fits_f32 for every lane: 1/d_c infinite or of magnitude in (1e-30, 1e30)
            let a = _mm512_abs_pd(inv);
            let ok = _mm512_cmp_pd_mask::<_CMP_EQ_OQ>(a, _mm512_set1_pd(f64::INFINITY))
                | (_mm512_cmp_pd_mask::<_CMP_GT_OQ>(a, _mm512_set1_pd(1e-30)) & _mm512_cmp_pd_mask::<_CMP_LT_OQ>(a, _mm512_set1_pd(1e30)));
            if ok != 0xff {
                return None;
            }
            // Rounded to f32 as `x as f32` does (to nearest); within the range above no lane
            // changes sign or becomes zero.
            inv32[c] = _mm512_cvtpd_ps(inv);
            // Per axis: whether every active lane has 1/d_c ≥ 0 (Some(false)), < 0
            // (Some(true)), or the signs are mixed (None), as in the AVX2 kernel.
            let neg = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(inv, _mm512_setzero_pd()) & active;
            planes[c] = if neg == 0 {
                Some(false)
            } else if neg == active {
                Some(true)
            } else {
                None
            };
            // sign bits of 1/d_c (of every lane), in both halves of 16
            let sign = _mm512_test_epi64_mask(_mm512_castpd_si512(inv), _mm512_set1_epi64(i64::MIN)) as u16;
            neg16[c] = sign | sign << 8;
        }
        // 1/d_c in both halves of 16 lanes (two children × eight rays).
        let inv16: [__m512; 3] = inv32.map(|v| _mm512_castpd_ps(_mm512_broadcast_f64x4(_mm256_castps_pd(v))));
        let inv_far16 = inv16.map(|v| _mm512_mul_ps(v, _mm512_set1_ps(SLAB_SLACK)));
        let (o_up, o_down) = (o.map(f32_up), o.map(f32_down));
        let t_hi = _mm512_set1_ps(f32_up(t_max) * SLAB_SLACK);
        let tiny = _mm512_set1_ps(f32::MIN_POSITIVE);
        // Spread children (2p, 2p + 1) of a 4-lane vector over lanes 0–7 and 8–15.
        let pair_idx = [
            _mm512_setr_epi32(0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1),
            _mm512_setr_epi32(2, 2, 2, 2, 2, 2, 2, 2, 3, 3, 3, 3, 3, 3, 3, 3),
        ];
        let mut done = 0u8;
        let test_leaf = |first: usize, count: usize, mut lanes: u8, done: &mut u8| {
            for i in first..first + count {
                let tri = &self.tris[i];
                let s = sub(o, tri.p0);
                let q = cross(s, tri.e1);
                let tq = dot(tri.e2, q);
                // SAFETY: AVX-512F is present (this function's contract).
                let hit = (unsafe { tri_lanes_avx512(tri, s, q, tq, &dsoa, t_max) }) & lanes;
                *done |= hit;
                lanes &= !hit;
                if lanes == 0 {
                    return;
                }
            }
        };
        let mut stack = [std::mem::MaybeUninit::<(u32, u8)>::uninit(); 3 * MAX_DEPTH + 8];
        stack[0].write((0, active));
        let mut sp = 1usize;
        while sp > 0 {
            sp -= 1;
            // SAFETY: every slot below `sp` was written (the root above, pushes below).
            let (ni, entered) = stack[sp].assume_init();
            let live = entered & !done;
            if live == 0 {
                continue;
            }
            let n = &self.nodes[ni as usize];
            // Plane offsets b - o of the four children (lanes 0–3), rounded as in the AVX2
            // kernel.
            let diff: [__m512; 6] = std::array::from_fn(|i| {
                let oc = if i < 3 { o_up[i] } else { o_down[i - 3] };
                _mm512_castps128_ps512(_mm_sub_ps(_mm_load_ps(n.b[i].as_ptr()), _mm_set1_ps(oc)))
            });
            let mut hits = [0u8; 4];
            for p in 0..2 {
                let mut t0 = _mm512_setzero_ps();
                let mut t1 = t_hi;
                for c in 0..3 {
                    let lo = _mm512_permutexvar_ps(pair_idx[p], diff[c]);
                    let hi = _mm512_permutexvar_ps(pair_idx[p], diff[3 + c]);
                    let (near, far) = match planes[c] {
                        Some(false) => (_mm512_mul_ps(lo, inv16[c]), _mm512_mul_ps(hi, inv_far16[c])),
                        Some(true) => (_mm512_mul_ps(hi, inv16[c]), _mm512_mul_ps(lo, inv_far16[c])),
                        // Sign bit of 1/d_c set: the upper plane is met first.
                        None => (
                            _mm512_mul_ps(_mm512_mask_blend_ps(neg16[c], lo, hi), inv16[c]),
                            _mm512_mul_ps(_mm512_mask_blend_ps(neg16[c], hi, lo), inv_far16[c]),
                        ),
                    };
                    // max/min return the second operand on NaN: the interval stays.
                    t0 = _mm512_max_ps(near, t0);
                    t1 = _mm512_min_ps(far, t1);
                }
                let m = _mm512_cmp_ps_mask::<_CMP_LE_OQ>(t0, _mm512_add_ps(t1, tiny));
                hits[2 * p] = m as u8 & live;
                hits[2 * p + 1] = (m >> 8) as u8 & live;
            }
            for k in 0..4 {
                let hit = hits[k] & !done;
                if hit == 0 || n.child[k] == EMPTY {
                    continue;
                }
                let cnt = n.count[k];
                if cnt > 0 {
                    test_leaf(n.child[k] as usize, cnt as usize, hit, &mut done);
                    if done == active {
                        return Some(done);
                    }
                } else {
                    stack[sp].write((n.child[k], hit));
                    sp += 1;
                }
            }
        }
        Some(done)
    }

    /// The closest hit of the ray $\mathbf o + t\mathbf d$, $0 < t < t_{max}$, if any.
    #[inline]
    pub fn intersect(&self, origin: [f64; 3], dir: [f64; 3], t_max: f64) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        self.traverse::<false>(origin, dir, t_max, |i, tri, t_max| {
            let (t, u, v) = intersect_tri(tri, origin, dir, t_max)?;
            best = Some(Hit { triangle: self.ids[i], t, u, v });
            Some(t)
        });
        best
    }

    /// Visit the leaves' triangles the ray may hit. `visit` returns `Some(t)` to shrink the
    /// ray to `t` (`Some(0.0)` stops the traversal). `ANY`: leaves are tested as soon as
    /// their box is hit and the order is the stored one; otherwise the children of a node
    /// are visited nearest box first and boxes beyond the current `t_max` are skipped.
    #[inline]
    fn traverse<const ANY: bool>(&self, o: [f64; 3], d: [f64; 3], t_max: f64, visit: impl FnMut(usize, &Tri, f64) -> Option<f64>) {
        if self.nodes.is_empty() || self.tris.is_empty() {
            return;
        }
        let inv = d.map(|x| 1.0 / x);
        let fits = (0..3).all(|c| fits_f32(o[c], inv[c]));
        if fits {
            let mut r = Ray32 { near: [0; 3], far: [3; 3], o_near: [0.0; 3], o_far: [0.0; 3], inv: [0.0; 3], inv_far: [0.0; 3] };
            for c in 0..3 {
                r.inv[c] = inv[c] as f32;
                r.inv_far[c] = r.inv[c] * SLAB_SLACK;
                if inv[c] < 0.0 {
                    (r.near[c], r.far[c]) = (3 + c, c);
                    (r.o_near[c], r.o_far[c]) = (f32_down(o[c]), f32_up(o[c]));
                } else {
                    (r.near[c], r.far[c]) = (c, 3 + c);
                    (r.o_near[c], r.o_far[c]) = (f32_up(o[c]), f32_down(o[c]));
                }
            }
            self.traverse_with::<ANY>(t_max, visit, |n, t_max, cull| { let _ = t_max; hit_box4(&r, n, cull) });
        } else {
            self.traverse_with::<ANY>(t_max, visit, |n, t_max, _| hit_box4_f64(o, inv, n, t_max));
        }
    }

    #[inline(always)]
    fn traverse_with<const ANY: bool>(
        &self,
        mut t_max: f64,
        mut visit: impl FnMut(usize, &Tri, f64) -> Option<f64>,
        hit_box: impl Fn(&Node4, f64, f32) -> ([f32; 4], u32),
    ) {
        // Each node replaces its own entry by at most four; depth <= MAX_DEPTH.
        // Left uninitialised (zeroing it would cost as much as a short ray): entries below
        // `sp` are always written before they are read.
        let mut stack = [std::mem::MaybeUninit::<(u32, u32, f32)>::uninit(); 3 * MAX_DEPTH + 8];
        stack[0].write((0, 0, 0.0));
        let mut sp = 1usize;
        // Boxes entered beyond this are skipped (the entry distance errs low by at most
        // the slab slack).
        let mut cull = f32_up(t_max) * SLAB_SLACK;
        while sp > 0 {
            sp -= 1;
            // SAFETY: every slot below `sp` was written (the root above, pushes below).
            let (ci, cnt, dist) = unsafe { stack[sp].assume_init() };
            if cnt > 0 {
                if !ANY && dist > cull {
                    continue;
                }
                let s = ci as usize;
                for i in s..s + cnt as usize {
                    if let Some(t) = visit(i, &self.tris[i], t_max) {
                        if t <= 0.0 {
                            return;
                        }
                        t_max = t;
                        cull = f32_up(t_max) * SLAB_SLACK;
                    }
                }
                continue;
            }
            if !ANY && dist > cull {
                continue;
            }
            let n = &self.nodes[ci as usize];
            let (near, mut mask) = hit_box(n, t_max, cull);
            if ANY {
                while mask != 0 {
                    let k = mask.trailing_zeros() as usize;
                    mask &= mask - 1;
                    let cnt = n.count[k];
                    if cnt > 0 {
                        let s = n.child[k] as usize;
                        for i in s..s + cnt as usize {
                            if visit(i, &self.tris[i], t_max).is_some() {
                                return;
                            }
                        }
                    } else {
                        stack[sp].write((n.child[k], 0, 0.0));
                        sp += 1;
                    }
                }
            } else {
                // Push the hit children farthest first, so the nearest is popped next.
                let base = sp;
                while mask != 0 {
                    let k = mask.trailing_zeros() as usize;
                    mask &= mask - 1;
                    let e = (n.child[k], n.count[k], near[k]);
                    let mut j = sp;
                    // SAFETY: slots base..sp were written by this loop.
                    while j > base && unsafe { stack[j - 1].assume_init().2 } < e.2 {
                        stack[j] = stack[j - 1];
                        j -= 1;
                    }
                    stack[j].write(e);
                    sp += 1;
                }
            }
        }
    }
}

/// The `f32` slab test of the four boxes of `n`: entry distances and the mask of boxes hit
/// for $t$ up to `t_hi` (the rounded-up, enlarged $t_{max}$). Conservative: with the origin rounded away from each plane
/// ([`Ray32`]) and the far distance enlarged by [`SLAB_SLACK`], a box that the exact ray
/// meets is never missed (\[1\] §6.8.2). A NaN distance ($0\cdot\infty$: origin on a slab
/// plane of a parallel ray) leaves the interval as it is.
#[inline(always)]
fn hit_box4(r: &Ray32, n: &Node4, t_hi: f32) -> ([f32; 4], u32) {
    let mut t0 = [0.0f32; 4];
    let mut t1 = [t_hi; 4];
    for c in 0..3 {
        let (bn, bf) = (&n.b[r.near[c]], &n.b[r.far[c]]);
        for k in 0..4 {
            let near = (bn[k] - r.o_near[c]) * r.inv[c];
            let far = (bf[k] - r.o_far[c]) * r.inv_far[c];
            t0[k] = if near > t0[k] { near } else { t0[k] };
            t1[k] = if far < t1[k] { far } else { t1[k] };
        }
    }
    // The absolute term covers rounding of distances in the subnormal range. An empty slot
    // (lower corner +inf, upper -inf) always fails: its entry distance is +inf and its exit
    // -inf whatever the (non-zero, non-NaN: see `traverse`) reciprocal direction.
    let hit = [0, 1, 2, 3].map(|k| t0[k] <= t1[k] + f32::MIN_POSITIVE);
    let mask = hit[0] as u32 | (hit[1] as u32) << 1 | (hit[2] as u32) << 2 | (hit[3] as u32) << 3;
    (t0, mask)
}

/// [`hit_box4`] in `f64` (the pbrt-v4 test, \[1\] §6.8.2), for rays outside the `f32` range.
fn hit_box4_f64(o: [f64; 3], inv: [f64; 3], n: &Node4, t_max: f64) -> ([f32; 4], u32) {
    // gamma(3) of pbrt: relative error bound of the slab distances.
    const GAMMA3: f64 = 3.0 * f64::EPSILON * 0.5 / (1.0 - 3.0 * f64::EPSILON * 0.5);
    let mut near_out = [0.0f32; 4];
    let mut mask = 0u32;
    for k in 0..4 {
        if n.child[k] == EMPTY {
            continue;
        }
        let (mut t0, mut t1) = (0.0f64, t_max);
        for c in 0..3 {
            let (lo, hi) = (n.b[c][k] as f64, n.b[3 + c][k] as f64);
            let (lo, hi) = if inv[c] < 0.0 { (hi, lo) } else { (lo, hi) };
            let near = (lo - o[c]) * inv[c];
            let far = (hi - o[c]) * inv[c] * (1.0 + 2.0 * GAMMA3);
            t0 = if near > t0 { near } else { t0 };
            t1 = if far < t1 { far } else { t1 };
        }
        if t0 <= t1 {
            mask |= 1 << k;
            near_out[k] = f32_down(t0);
        }
    }
    (near_out, mask)
}

/// Stable-order partition: elements with `pred` first; returns their count.
fn partition(prims: &mut [PrimRef], pred: impl Fn(&PrimRef) -> bool) -> usize {
    let mut k = 0;
    for j in 0..prims.len() {
        if pred(&prims[j]) {
            prims.swap(k, j);
            k += 1;
        }
    }
    k
}

/// Möller–Trumbore, two-sided: `(t, u, v)` for $0 < t < t_{max}$, $u, v \ge 0$, $u + v \le 1$.
#[inline]
fn intersect_tri(tri: &Tri, o: [f64; 3], d: [f64; 3], t_max: f64) -> Option<(f64, f64, f64)> {
    let p = cross(d, tri.e2);
    let det = dot(tri.e1, p);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv = 1.0 / det;
    let s = sub(o, tri.p0);
    let u = dot(s, p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = cross(s, tri.e1);
    let v = dot(d, q) * inv;
    if !(v >= 0.0 && u + v <= 1.0) {
        return None;
    }
    let t = dot(tri.e2, q) * inv;
    (t > 0.0 && t < t_max).then_some((t, u, v))
}

/// [`intersect_tri`]'s hit test with the origin's terms precomputed: `s` $= \mathbf o -
/// \mathbf p_0$, `q` $= \mathbf s \times \mathbf e_1$, `tq` $= \mathbf e_2 \cdot \mathbf q$.
/// The same operations in the same order, so the same answer bit for bit.
#[inline(always)]
fn intersect_tri_from(tri: &Tri, s: [f64; 3], q: [f64; 3], tq: f64, d: [f64; 3], t_max: f64) -> bool {
    let p = cross(d, tri.e2);
    let det = dot(tri.e1, p);
    if det == 0.0 || !det.is_finite() {
        return false;
    }
    let inv = 1.0 / det;
    let u = dot(s, p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return false;
    }
    let v = dot(d, q) * inv;
    if !(v >= 0.0 && u + v <= 1.0) {
        return false;
    }
    let t = tq * inv;
    t > 0.0 && t < t_max
}

/// Live lanes from which a packet's leaf test runs all eight lanes in SIMD
/// ([`tri_lanes_avx2`]); below it, lane by lane.
const LEAF_SIMD_LANES: u32 = 3;

/// [`intersect_tri_from`] for the eight directions of a packet at once (`d`: x, y, z, each
/// two halves of four lanes): bit `k` is set when lane `k` hits. The same `f64` operations
/// in the same order (separate multiplies and adds, no fused multiply-add; IEEE division),
/// so each bit equals [`intersect_tri_from`]'s answer for that lane.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn tri_lanes_avx2(
    tri: &Tri,
    s: [f64; 3],
    q: [f64; 3],
    tq: f64,
    d: &[[std::arch::x86_64::__m256d; 2]; 3],
    t_max: f64,
) -> u8 {
    use std::arch::x86_64::*;
    let e1 = tri.e1.map(|x| _mm256_set1_pd(x));
    let e2 = tri.e2.map(|x| _mm256_set1_pd(x));
    let s = s.map(|x| _mm256_set1_pd(x));
    let q = q.map(|x| _mm256_set1_pd(x));
    let (tq, t_max) = (_mm256_set1_pd(tq), _mm256_set1_pd(t_max));
    let (zero, one, inf) = (_mm256_setzero_pd(), _mm256_set1_pd(1.0), _mm256_set1_pd(f64::INFINITY));
    let abs = _mm256_castsi256_pd(_mm256_set1_epi64x(i64::MAX));
    let mul = |a, b| _mm256_mul_pd(a, b);
    let add = |a, b| _mm256_add_pd(a, b);
    let mut out = 0u8;
    for h in 0..2 {
        let (dx, dy, dz) = (d[0][h], d[1][h], d[2][h]);
        // p = d × e2, det = e1 · p (cross and dot as written in `cross` and `dot`)
        let p = [
            _mm256_sub_pd(mul(dy, e2[2]), mul(dz, e2[1])),
            _mm256_sub_pd(mul(dz, e2[0]), mul(dx, e2[2])),
            _mm256_sub_pd(mul(dx, e2[1]), mul(dy, e2[0])),
        ];
        let det = add(add(mul(e1[0], p[0]), mul(e1[1], p[1])), mul(e1[2], p[2]));
        // det ≠ 0 and finite (false for NaN)
        let ok = _mm256_and_pd(_mm256_cmp_pd::<_CMP_NEQ_OQ>(det, zero), _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_and_pd(det, abs), inf));
        let inv = _mm256_div_pd(one, det);
        let u = mul(add(add(mul(s[0], p[0]), mul(s[1], p[1])), mul(s[2], p[2])), inv);
        let ok = _mm256_and_pd(ok, _mm256_and_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(u, zero), _mm256_cmp_pd::<_CMP_LE_OQ>(u, one)));
        let v = mul(add(add(mul(dx, q[0]), mul(dy, q[1])), mul(dz, q[2])), inv);
        let ok = _mm256_and_pd(ok, _mm256_and_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(v, zero), _mm256_cmp_pd::<_CMP_LE_OQ>(add(u, v), one)));
        let t = mul(tq, inv);
        let ok = _mm256_and_pd(ok, _mm256_and_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(t, zero), _mm256_cmp_pd::<_CMP_LT_OQ>(t, t_max)));
        out |= (_mm256_movemask_pd(ok) as u8) << (4 * h);
    }
    out
}

/// [`tri_lanes_avx2`] with the eight lanes in one AVX-512 register: the same operations
/// in the same order, so each bit equals [`intersect_tri_from`]'s answer for that lane.
///
/// # Safety
/// The CPU must have AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn tri_lanes_avx512(tri: &Tri, s: [f64; 3], q: [f64; 3], tq: f64, d: &[std::arch::x86_64::__m512d; 3], t_max: f64) -> u8 {
    use std::arch::x86_64::*;
    let e1 = tri.e1.map(|x| _mm512_set1_pd(x));
    let e2 = tri.e2.map(|x| _mm512_set1_pd(x));
    let s = s.map(|x| _mm512_set1_pd(x));
    let q = q.map(|x| _mm512_set1_pd(x));
    let (tq, t_max) = (_mm512_set1_pd(tq), _mm512_set1_pd(t_max));
    let (zero, one, inf) = (_mm512_setzero_pd(), _mm512_set1_pd(1.0), _mm512_set1_pd(f64::INFINITY));
    let mul = |a, b| _mm512_mul_pd(a, b);
    let add = |a, b| _mm512_add_pd(a, b);
    let (dx, dy, dz) = (d[0], d[1], d[2]);
    // p = d × e2, det = e1 · p (cross and dot as written in `cross` and `dot`)
    let p = [
        _mm512_sub_pd(mul(dy, e2[2]), mul(dz, e2[1])),
        _mm512_sub_pd(mul(dz, e2[0]), mul(dx, e2[2])),
        _mm512_sub_pd(mul(dx, e2[1]), mul(dy, e2[0])),
    ];
    let det = add(add(mul(e1[0], p[0]), mul(e1[1], p[1])), mul(e1[2], p[2]));
    // det ≠ 0 and finite (false for NaN)
    let ok = _mm512_cmp_pd_mask::<_CMP_NEQ_OQ>(det, zero) & _mm512_cmp_pd_mask::<_CMP_LT_OQ>(_mm512_abs_pd(det), inf);
    let inv = _mm512_div_pd(one, det);
    let u = mul(add(add(mul(s[0], p[0]), mul(s[1], p[1])), mul(s[2], p[2])), inv);
    let ok = ok & _mm512_cmp_pd_mask::<_CMP_GE_OQ>(u, zero) & _mm512_cmp_pd_mask::<_CMP_LE_OQ>(u, one);
    let v = mul(add(add(mul(dx, q[0]), mul(dy, q[1])), mul(dz, q[2])), inv);
    let ok = ok & _mm512_cmp_pd_mask::<_CMP_GE_OQ>(v, zero) & _mm512_cmp_pd_mask::<_CMP_LE_OQ>(add(u, v), one);
    let t = mul(tq, inv);
    ok & _mm512_cmp_pd_mask::<_CMP_GT_OQ>(t, zero) & _mm512_cmp_pd_mask::<_CMP_LT_OQ>(t, t_max)
}

/// The packet kernels [`Bvh::occluded_packet`] may run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
enum PacketKernel {
    /// One ray at a time ([`Bvh::occluded`]).
    Scalar,
    /// [`Bvh::occluded_packet_avx2`].
    Avx2,
    /// [`Bvh::occluded_packet_avx512`].
    Avx512,
}

/// The best packet kernel this CPU has, capped by the environment variable `YLM_SIMD`
/// (`avx2` or `portable`, as for the transforms; every kernel gives the same bits), read
/// once.
fn packet_kernel() -> PacketKernel {
    static KERNEL: std::sync::OnceLock<PacketKernel> = std::sync::OnceLock::new();
    *KERNEL.get_or_init(|| {
        #[cfg(target_arch = "x86_64")]
        {
            let avx2 = std::arch::is_x86_feature_detected!("avx2");
            let avx512 = avx2 && std::arch::is_x86_feature_detected!("avx512f");
            match std::env::var("YLM_SIMD").as_deref() {
                Ok("portable") => PacketKernel::Scalar,
                Ok("avx2") if avx2 => PacketKernel::Avx2,
                _ if avx512 => PacketKernel::Avx512,
                _ if avx2 => PacketKernel::Avx2,
                _ => PacketKernel::Scalar,
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        PacketKernel::Scalar
    })
}

/// An order of `dirs` (unit vectors) in which consecutive directions are close: sorted by
/// the Morton code of their octahedral map (Z. H. Cigolle et al., "A survey of efficient
/// representations for independent unit vectors", JCGT 3(2), 2014, §3.2), so each run of
/// [`PACKET`] makes a coherent packet for [`Bvh::occluded_packet`].
pub fn coherent_order(dirs: &[[f64; 3]]) -> Vec<u32> {
    fn spread(mut x: u64) -> u64 {
        x &= 0xffff_ffff;
        x = (x | (x << 16)) & 0x0000_ffff_0000_ffff;
        x = (x | (x << 8)) & 0x00ff_00ff_00ff_00ff;
        x = (x | (x << 4)) & 0x0f0f_0f0f_0f0f_0f0f;
        x = (x | (x << 2)) & 0x3333_3333_3333_3333;
        (x | (x << 1)) & 0x5555_5555_5555_5555
    }
    let key = |d: &[f64; 3]| {
        let l1 = d[0].abs() + d[1].abs() + d[2].abs();
        let (mut u, mut v) = if l1 > 0.0 { (d[0] / l1, d[1] / l1) } else { (0.0, 0.0) };
        if d[2] < 0.0 {
            (u, v) = ((1.0 - v.abs()) * u.signum(), (1.0 - u.abs()) * v.signum());
        }
        let q = |x: f64| (((x + 1.0) * 0.5).clamp(0.0, 1.0) * 65535.0) as u64;
        spread(q(u)) | spread(q(v)) << 1
    };
    let mut order: Vec<u32> = (0..dirs.len() as u32).collect();
    order.sort_by_key(|&i| (key(&dirs[i as usize]), i));
    order
}

/// Brute force over all triangles (the oracle of the tests): the closest hit, and whether
/// any hit exists, by the same Möller–Trumbore test.
pub fn brute_force_intersect(
    positions: &[[f64; 3]],
    triangles: &[[u32; 3]],
    origin: [f64; 3],
    dir: [f64; 3],
    t_max: f64,
) -> Option<Hit> {
    let mut best: Option<Hit> = None;
    for (f, t) in triangles.iter().enumerate() {
        let [a, b, c] = t.map(|i| positions[i as usize]);
        let tri = Tri { p0: a, e1: sub(b, a), e2: sub(c, a) };
        let lim = best.map_or(t_max, |h| h.t);
        if let Some((t, u, v)) = intersect_tri(&tri, origin, dir, lim) {
            best = Some(Hit { triangle: f as u32, t, u, v });
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The eight-lane leaf test gives each lane the scalar test's answer, on the cases where
    /// rounding decides: integer triangles and origins with integer directions, so that
    /// rays pass exactly through vertices, edge midpoints and centroids (u = 0, v = 0,
    /// u + v = 1), lie in the triangle's plane (det = 0), or end exactly at the hit
    /// (t = t_max); zero-area triangles; and non-finite direction components.
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn eight_lane_leaf_test_equals_the_scalar_test_lane_by_lane() {
        use std::arch::x86_64::_mm256_loadu_pd;
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut int = |lo: i64, hi: i64| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (lo + (state % (hi - lo + 1) as u64) as i64) as f64
        };
        let (mut hits, mut misses) = (0, 0);
        for r in 0..20_000 {
            let p: [[f64; 3]; 3] = std::array::from_fn(|_| std::array::from_fn(|_| int(-2, 2)));
            let tri = Tri { p0: p[0], e1: sub(p[1], p[0]), e2: sub(p[2], p[0]) };
            let o: [f64; 3] = std::array::from_fn(|_| int(-3, 3));
            let mut dirs = [[0.0f64; 3]; PACKET];
            for (k, d) in dirs.iter_mut().enumerate() {
                // Lanes 0–2 at random; the others aimed at a vertex (2 p_a − 2o), the middle of
                // an edge (p_a + p_b − 2o) or the centroid (Σ p − 3o), exactly.
                let (a, b) = ((k + r) % 3, (k + r + 1 + r / 3 % 2) % 3);
                *d = match k {
                    0..=2 => std::array::from_fn(|_| int(-2, 2)),
                    3 | 4 => std::array::from_fn(|c| 2.0 * p[a][c] - 2.0 * o[c]),
                    5 | 6 => std::array::from_fn(|c| p[a][c] + p[b][c] - 2.0 * o[c]),
                    _ => std::array::from_fn(|c| p[0][c] + p[1][c] + p[2][c] - 3.0 * o[c]),
                };
                if r % 97 == 0 && k == 3 {
                    d[r % 3] = [f64::INFINITY, f64::NAN, f64::NEG_INFINITY][r % 3];
                }
                if r % 5 == 0 {
                    // Scaled by a non-power of two: rounding in every product.
                    *d = d.map(|x| x * 0.1);
                }
            }
            let t_max = [f64::INFINITY, 1.0, 0.5, 2.0][r % 4];
            let s = sub(o, tri.p0);
            let q = cross(s, tri.e1);
            let tq = dot(tri.e2, q);
            let soa: [[_; 2]; 3] = std::array::from_fn(|c| {
                let v: [f64; PACKET] = std::array::from_fn(|k| dirs[k][c]);
                // SAFETY: AVX2 is present (checked above); v holds 8 values.
                unsafe { [_mm256_loadu_pd(v.as_ptr()), _mm256_loadu_pd(v.as_ptr().add(4))] }
            });
            // SAFETY: AVX2 is present (checked above).
            let got = unsafe { tri_lanes_avx2(&tri, s, q, tq, &soa, t_max) };
            if std::arch::is_x86_feature_detected!("avx512f") {
                let soa512 = std::array::from_fn(|c| {
                    let v: [f64; PACKET] = std::array::from_fn(|k| dirs[k][c]);
                    // SAFETY: AVX-512F is present (checked just above); v holds 8 values.
                    unsafe { std::arch::x86_64::_mm512_loadu_pd(v.as_ptr()) }
                });
                // SAFETY: AVX-512F is present (checked above).
                let wide = unsafe { tri_lanes_avx512(&tri, s, q, tq, &soa512, t_max) };
                assert_eq!(wide, got, "case {r}: the AVX-512 and AVX2 leaf tests differ");
            }
            for (k, d) in dirs.iter().enumerate() {
                let want = intersect_tri_from(&tri, s, q, tq, *d, t_max);
                assert_eq!(got >> k & 1 == 1, want, "case {r}, lane {k}: o {o:?}, d {d:?}, triangle {p:?}, t_max {t_max}");
                assert_eq!(want, intersect_tri(&tri, o, *d, t_max).is_some(), "case {r}, lane {k}: the two scalar tests");
                if want { hits += 1 } else { misses += 1 }
            }
        }
        assert!(hits > 20_000 && misses > 20_000, "{hits} hits, {misses} misses: the test would prove little");
    }

    /// Every packet kernel the CPU runs (scalar, AVX2, AVX-512) gives each lane the answer
    /// of [`Bvh::occluded`] for that ray, on a random soup, for coherent and random
    /// packets, mixed and one-sign axes, zero direction components, partial masks and
    /// finite `t_max`.
    #[test]
    fn packet_kernels_agree_with_one_ray_at_a_time() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut unit = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut pos, mut tris) = (Vec::new(), Vec::new());
        for f in 0..3000u32 {
            let c = [unit(), unit(), unit()];
            for _ in 0..3 {
                pos.push(c.map(|x| x + 0.1 * (unit() - 0.5)));
            }
            tris.push([3 * f, 3 * f + 1, 3 * f + 2]);
        }
        let bvh = Bvh::new(&pos, &tris).unwrap();
        let fib: Vec<[f64; 3]> = ylm_core::grid::fibonacci(256).chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
        let order = coherent_order(&fib);
        let mut kernels = vec![PacketKernel::Scalar];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                kernels.push(PacketKernel::Avx2);
            }
            if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("avx512f") {
                kernels.push(PacketKernel::Avx512);
            }
        }
        let (mut lanes, mut hits) = (0, 0);
        for r in 0..3000usize {
            let o = [unit(), unit(), unit()].map(|x| 1.4 * x - 0.2);
            let mut dirs = [[0.0; 3]; PACKET];
            let start = (r * 7 % 32) * PACKET;
            for (k, d) in dirs.iter_mut().enumerate() {
                *d = if r % 2 == 0 { fib[order[start + k] as usize] } else { [unit() - 0.5, unit() - 0.5, unit() - 0.5] };
            }
            if r % 5 == 0 {
                dirs[r % PACKET][r % 3] = 0.0;
                dirs[(r + 3) % PACKET][(r + 1) % 3] = -0.0;
            }
            if r % 11 == 0 {
                dirs[(r + 1) % PACKET][r % 3] = 1e-35; // 1/d beyond f32: one ray at a time
            }
            let active = if r % 3 == 0 { 0xff } else { (unit() * 256.0) as u8 };
            let t_max = if r % 4 == 1 { 0.05 + unit() } else { f64::INFINITY };
            let want = (0..PACKET).fold(0u8, |m, k| m | ((active >> k & 1 == 1 && bvh.occluded(o, dirs[k], t_max)) as u8) << k);
            for &kernel in &kernels {
                let got = bvh.occluded_packet_with(kernel, o, &dirs, active, t_max);
                assert_eq!(got, want, "packet {r}, {kernel:?}: {got:08b} against one ray at a time {want:08b}");
            }
            lanes += active.count_ones();
            hits += want.count_ones();
        }
        assert!(hits > 2000 && lanes - hits > 2000, "{hits} hits of {lanes} lanes: the test would prove little");
        eprintln!("packet kernels checked: {kernels:?}");
    }
}
