//! Consumes the solids of a scene and the cell-sorted fluid positions and
//! produces the boundary's share of the density and the acceleration: the
//! boundary particles of Akinci et al. (2012), samples on the solids'
//! surfaces, each with the volume it stands for, held in a table of
//! occupied cells of their own.
//!
//! Akinci, Ihmsen, Akinci, Solenthaler & Teschner (2012), "Versatile
//! rigid-fluid coupling for incompressible SPH", ACM Trans. Graph. 31(4) 62:
//! - a sample's volume is `V_b = 1 / sum_k W_bk` over the samples `k` near
//!   it (eq. 4), so densely sampled regions do not weigh more, and
//!   `Psi_b = rho0 V_b` is the fluid mass it stands for (eq. 5);
//! - a fluid particle's density is `rho_i = m sum_j W_ij + sum_b Psi_b W_ib`
//!   (eq. 6), so a particle at a solid is not under-dense;
//! - the pressure force mirrors the particle's own pressure onto the sample
//!   (`p_b = p_i`, `rho_b = rho_i`): `a_i -= sum_b Psi_b 2 p_i / rho_i^2
//!   grad W_ib` (eq. 10 with the mirrored term of the symmetric form), and
//!   a no-slip solid adds the artificial viscosity of the pair against the
//!   solid's velocity (eq. 11).
//!
//! Samples are sorted once by the Morton key of their cell (of the width
//! the fluid's cells have) and their occupied cells stored in a
//! [`CellTable`] like the fluid's: memory follows the solids' surface, never
//! the domain.

use std::ops::Range;

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use super::{Boundary, BoundaryTerms, FluidPoint, SamplePoint};
use crate::geometry::{MirrorImages, Plane};
use crate::hash::table::{CellTable, TableConfig};
use crate::hash::{CellGeometry, CellKey, KeyWidth, table_runs};
use crate::kernel::Kernel;
use crate::solids::{Motion, Solid};
use crate::tension::SurfaceTension;

/// Fluid particles per parallel task of the boundary search.
const CHUNK: usize = 512;

/// Marks, in a sample's solid index, the mirror image of a sample across a
/// reflecting side of the domain.
const IMAGE: u32 = 1 << 31;

/// `x` and its mirror images across the `planes` within `reach` of it
/// ([`MirrorImages`]), tagged with `solid` (images with [`IMAGE`]): a
/// solid that touches a `wcsph` wall continues behind it as the fluid's
/// mirror images do, so the fluid in the corner between them sees a whole
/// solid.
fn with_images(x: DVec3, solid: u32, planes: &[Plane], reach: f64) -> Vec<(DVec3, u32)> {
    let images = MirrorImages::near(x, planes, reach);
    std::iter::once((x, solid))
        .chain(images.iter().map(|m| (m.position(x), solid | IMAGE)))
        .collect()
}

/// `W` of `kernel` at squared distance `r2` (m^-3), 0 at and beyond the
/// support.
#[inline]
fn weight<K: Kernel>(kernel: &K, r2: f32) -> f32 {
    if r2 >= kernel.radius_squared() {
        return 0.0;
    }
    kernel.value_squared(r2)
}

/// The boundary samples of a scene's solids and, after
/// [`Samples::search`], the samples near each fluid particle.
///
/// Invariants: `position`, `volume` and `solid` have one entry per sample,
/// in the order of their cell keys; cell `c` is `cells[c]` with samples
/// `starts[c]..starts[c + 1]`, and `table.find(cells[c])` returns that range.
#[derive(Clone, Debug)]
pub struct Samples {
    geometry: CellGeometry,
    position: Vec<DVec3>,
    volume: Vec<f32>,
    solid: Vec<u32>,
    /// Each sample's velocity (m/s); empty while every solid is static.
    velocity: Vec<Vec3>,
    no_slip: Vec<bool>,
    /// Each solid's adhesion ([`crate::tension`]).
    adhesion: Vec<f32>,
    /// The samples of the moving solids at time 0, for [`Samples::move_to`]
    /// (empty when every solid is static).
    moving: Moving,
    cells: SampleTable,
    /// The box holding every sample, widened by the search radius: fluid
    /// particles outside it have no boundary neighbour.
    reach: (DVec3, DVec3),
    rest_density: f32,
    /// A sample's share of its surface per unit of its volume (1/m), so
    /// that `area_per_volume * V_b` is the area it stands for
    /// ([`Samples::sample_area`]).
    area_per_volume: f64,
    lists: Vec<Lists>,
    len: usize,
}

/// The samples' occupied cells, keyed with the fluid's key width.
#[derive(Clone, Debug)]
enum SampleTable {
    Narrow(SampleCells<u64>),
    Wide(SampleCells<u128>),
}

/// Cell `c` is `cells[c]` with samples `starts[c]..starts[c + 1]`, and
/// `table.find(cells[c])` returns that range.
#[derive(Clone, Debug)]
struct SampleCells<K: CellKey> {
    cells: Vec<K>,
    starts: Vec<u32>,
    table: CellTable<K>,
}

impl<K: CellKey> SampleCells<K> {
    fn new() -> Self {
        SampleCells {
            cells: Vec::new(),
            starts: Vec::new(),
            table: CellTable::new(TableConfig::default()),
        }
    }

    /// Sorts the samples (position, tag, origin) by the key of their cell,
    /// stably (samples of one cell keep their creation order), and builds
    /// the table of their cells.
    fn lay_out(
        &mut self,
        geometry: &CellGeometry,
        samples: Vec<(DVec3, u32, u32)>,
    ) -> Vec<(DVec3, u32, u32)> {
        let mut keyed: Vec<(K, (DVec3, u32, u32))> = samples
            .into_iter()
            .map(|s| (geometry.key_of::<K>(s.0), s))
            .collect();
        keyed.sort_by_key(|s| s.0);
        let keys: Vec<K> = keyed.iter().map(|s| s.0).collect();
        table_runs(&keys, &mut self.cells, &mut self.starts, &mut self.table);
        keyed.into_iter().map(|s| s.1).collect()
    }

    /// The sample ranges of the 27 cells around the cell of `x`, in the
    /// fixed z, y, x order (empty for cells without samples).
    #[inline]
    fn around(&self, geometry: &CellGeometry, x: DVec3) -> [Range<u32>; 27] {
        let key = geometry.key_of::<K>(x);
        std::array::from_fn(|n| {
            let o = [
                (n % 3) as i8 - 1,
                ((n / 3) % 3) as i8 - 1,
                (n / 9) as i8 - 1,
            ];
            self.table.find(key.offset_unchecked(o)).unwrap_or(0..0)
        })
    }

    fn allocated_bytes(&self) -> usize {
        self.cells.capacity() * size_of::<K>()
            + self.starts.capacity() * 4
            + self.table.allocated_bytes()
    }
}

/// What a boundary with moving solids needs to lay its samples out again
/// at another time: every sample of the solids at time 0 (before mirror
/// images), its solid and its volume, each solid's motion, and the planes
/// the images are taken across.
#[derive(Clone, Debug, Default)]
struct Moving {
    start: Vec<(DVec3, u32)>,
    volume: Vec<f32>,
    motions: Vec<Motion>,
    mirrors: Vec<Plane>,
}

/// The boundary neighbours of one task's fluid particles, in CSR form.
#[derive(Clone, Debug, Default)]
struct Lists {
    offsets: Vec<u32>,
    indices: Vec<u32>,
}

impl Lists {
    /// The samples near the task's `k`-th fluid particle.
    fn of(&self, k: usize) -> &[u32] {
        &self.indices[self.offsets[k] as usize..self.offsets[k + 1] as usize]
    }
}

impl Samples {
    /// Samples every solid at `spacing` (with their mirror images across
    /// `mirrors`, the reflecting sides of a `wcsph` domain), sorts the
    /// samples into the cells of `geometry` (whose side must be at least
    /// its radius: the 27 cells around a point are searched), and gives
    /// each its volume under `kernel`.
    pub fn new(
        solids: &[Solid],
        spacing: f64,
        geometry: CellGeometry,
        mirrors: &[Plane],
        kernel: &impl Kernel,
        rest_density: f64,
    ) -> Self {
        debug_assert!(geometry.cell_side >= geometry.radius);
        let mut start = Vec::new();
        for (s, solid) in solids.iter().enumerate() {
            let points = solid
                .shape
                .boundary_samples(spacing, spacing / SAMPLES_PER_SPACING);
            start.extend(points.into_iter().map(|p| (p, s as u32)));
        }
        let mut boundary = Samples {
            geometry,
            position: Vec::new(),
            volume: Vec::new(),
            solid: Vec::new(),
            velocity: Vec::new(),
            no_slip: solids.iter().map(|s| s.no_slip).collect(),
            adhesion: solids.iter().map(|s| s.adhesion as f32).collect(),
            moving: Moving::default(),
            cells: match geometry.key {
                KeyWidth::Narrow => SampleTable::Narrow(SampleCells::new()),
                KeyWidth::Wide => SampleTable::Wide(SampleCells::new()),
            },
            reach: (DVec3::INFINITY, DVec3::NEG_INFINITY),
            rest_density: rest_density as f32,
            area_per_volume: area_per_volume(kernel, spacing),
            lists: Vec::new(),
            len: 0,
        };
        let origin = boundary.lay_out(start.iter().copied(), mirrors);
        boundary.volume = boundary.volumes(kernel, flat_wall_factor(kernel, spacing));
        if solids.iter().any(|s| !s.motion.is_static()) {
            // A sample's volume is that of the solid at rest: the motion is
            // rigid, so its neighbours on the solid stay where they were.
            let mut volume = vec![0.0; start.len()];
            for (k, &o) in origin.iter().enumerate() {
                if boundary.solid[k] & IMAGE == 0 {
                    volume[o as usize] = boundary.volume[k];
                }
            }
            boundary.moving = Moving {
                start,
                volume,
                motions: solids.iter().map(|s| s.motion).collect(),
                mirrors: mirrors.to_vec(),
            };
            boundary.move_to(0.0);
        }
        boundary
    }

    /// Lays the samples of the moving solids out where their motions put
    /// them at time `t` (s), with their velocities; the lists must be
    /// searched again after it.
    pub fn move_to(&mut self, t: f64) {
        let moving = std::mem::take(&mut self.moving);
        let placed = moving
            .start
            .iter()
            .map(|&(x0, s)| (moving.motions[s as usize].position(x0, t), s));
        let origin = self.lay_out(placed, &moving.mirrors);
        self.volume = origin.iter().map(|&o| moving.volume[o as usize]).collect();
        self.velocity = origin
            .iter()
            .zip(&self.position)
            .map(|(&o, &x)| {
                let (x0, s) = moving.start[o as usize];
                let v = moving.motions[s as usize].velocity(x0, t);
                // An image moves as the mirror image of its sample.
                let sample = moving.motions[s as usize].position(x0, t);
                DVec3::select((x - sample).abs().cmpgt(DVec3::splat(1e-12)), -v, v).as_vec3()
            })
            .collect();
        self.moving = moving;
    }

    /// Sorts `samples` (position, solid) and their mirror images across
    /// `mirrors` by cell key into the sample arrays and builds the table;
    /// returns, for each laid-out sample, the index of the sample in
    /// `samples` it came from.
    fn lay_out(
        &mut self,
        samples: impl Iterator<Item = (DVec3, u32)>,
        mirrors: &[Plane],
    ) -> Vec<u32> {
        let geometry = self.geometry;
        let mut samples_and_images = Vec::new();
        for (i, (p, s)) in samples.enumerate() {
            for (q, tag) in with_images(p, s, mirrors, geometry.radius) {
                samples_and_images.push((q, tag, i as u32));
            }
        }
        let laid = match &mut self.cells {
            SampleTable::Narrow(c) => c.lay_out(&geometry, samples_and_images),
            SampleTable::Wide(c) => c.lay_out(&geometry, samples_and_images),
        };
        self.position = laid.iter().map(|s| s.0).collect();
        self.solid = laid.iter().map(|s| s.1).collect();
        self.update_reach();
        laid.iter().map(|s| s.2).collect()
    }

    fn update_reach(&mut self) {
        let (lo, hi) = self
            .position
            .iter()
            .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), &p| {
                (lo.min(p), hi.max(p))
            });
        self.reach = (lo - self.geometry.radius, hi + self.geometry.radius);
    }

    /// `V_b = factor / sum_k W_bk` for every sample (itself included).
    fn volumes(&self, kernel: &impl Kernel, factor: f64) -> Vec<f32> {
        let r2 = (self.geometry.radius as f32).powi(2);
        (0..self.position.len())
            .into_par_iter()
            .map(|b| {
                let xb = self.position[b];
                let mut sum = weight(kernel, 0.0);
                for range in self.stencil(xb) {
                    for k in range {
                        let d = (xb - self.position[k as usize]).as_vec3().length_squared();
                        if k as usize != b && d < r2 {
                            sum += weight(kernel, d);
                        }
                    }
                }
                factor as f32 / sum
            })
            .collect()
    }

    /// The sample ranges of the 27 cells around the cell of `x`, in the
    /// fixed z, y, x order (empty when `x` is out of reach).
    fn stencil(&self, x: DVec3) -> impl Iterator<Item = Range<u32>> + '_ {
        let inside = x.cmpge(self.reach.0).all() && x.cmple(self.reach.1).all();
        let around = match (&self.cells, inside) {
            (_, false) => std::array::from_fn(|_| 0..0),
            (SampleTable::Narrow(c), true) => c.around(&self.geometry, x),
            (SampleTable::Wide(c), true) => c.around(&self.geometry, x),
        };
        around.into_iter().filter(|r| !r.is_empty())
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Finds, for every fluid particle, the samples closer than the search
    /// radius, in the fixed stencil order then sample order.
    fn find(&mut self, fluid: &[DVec3]) {
        let r2 = (self.geometry.radius as f32).powi(2);
        self.len = fluid.len();
        self.lists
            .resize_with(fluid.len().div_ceil(CHUNK), Lists::default);
        let this = &*self;
        let lists: Vec<Lists> = fluid
            .par_chunks(CHUNK)
            .map(|chunk| {
                let mut list = Lists::default();
                list.offsets.push(0);
                for &x in chunk {
                    for range in this.stencil(x) {
                        for b in range {
                            let d = (x - this.position[b as usize]).as_vec3();
                            if d.length_squared() < r2 {
                                list.indices.push(b);
                            }
                        }
                    }
                    list.offsets.push(list.indices.len() as u32);
                }
                list
            })
            .collect();
        self.lists = lists;
    }

    /// Calls `visit(i, samples_near_i)` for every fluid particle in
    /// parallel and combines the result into `out[i]` with `add`.
    fn gather<T: Send + Copy>(
        &self,
        out: &mut [T],
        visit: impl Fn(usize, &[u32]) -> Option<T> + Sync,
        add: impl Fn(&mut T, T) + Sync,
    ) {
        assert_eq!(
            out.len(),
            self.len,
            "boundary lists built for other particles"
        );
        out.par_chunks_mut(CHUNK)
            .zip(self.lists.par_iter())
            .enumerate()
            .for_each(|(c, (chunk, list))| {
                for (k, o) in chunk.iter_mut().enumerate() {
                    let near = list.of(k);
                    if near.is_empty() {
                        continue;
                    }
                    if let Some(v) = visit(c * CHUNK + k, near) {
                        add(o, v);
                    }
                }
            });
    }

    /// Sample `b` as the fluid particle `point` meets it.
    #[inline]
    fn sample(&self, point: &FluidPoint, b: usize) -> SamplePoint {
        SamplePoint {
            offset: (point.position - self.position[b]).as_vec3(),
            mass: self.rest_density * self.volume[b],
            // The fluid's velocity relative to the solid's surface.
            relative_velocity: point.velocity - self.velocity.get(b).copied().unwrap_or(Vec3::ZERO),
            no_slip: self.no_slip[(self.solid[b] & !IMAGE) as usize],
        }
    }

    /// The force (N) the fluid exerts on every sample, mirror images
    /// included: the reaction to the terms [`Samples::add_forces`] adds,
    /// for fluid particles of `model.mass()` (kg), summed in fluid order.
    /// With the lists of the last search.
    pub fn sample_forces(
        &self,
        model: &impl BoundaryTerms,
        (fluid, velocity, density): (&[DVec3], &[Vec3], &[f32]),
    ) -> Vec<DVec3> {
        assert_eq!(
            fluid.len(),
            self.len,
            "boundary lists built for other particles"
        );
        let mass = model.mass();
        let mut out = vec![DVec3::ZERO; self.position.len()];
        for (c, list) in self.lists.iter().enumerate() {
            for k in 0..list.offsets.len() - 1 {
                let i = c * CHUNK + k;
                let point = FluidPoint {
                    position: fluid[i],
                    velocity: velocity[i],
                    density: density[i],
                    pressure: model.pressure(density[i]),
                };
                for &b in list.of(k) {
                    let a = model.sample_pair(&point, &self.sample(&point, b as usize));
                    out[b as usize] -= (mass * a).as_dvec3();
                }
            }
        }
        out
    }

    /// Every sample's position (m), mirror images included, in the order
    /// of [`Samples::sample_forces`].
    pub fn positions(&self) -> &[DVec3] {
        &self.position
    }

    /// The area (m^2) of the solid's surface sample `b` stands for: its
    /// volume times the area a sample of a flat, evenly sampled face holds
    /// per unit of volume, so that on any face sampled more densely the
    /// area shrinks as the volume does.
    pub fn sample_area(&self, b: usize) -> f64 {
        self.area_per_volume * self.volume[b] as f64
    }

    /// Bytes held by the samples and their table alone (the part that grows
    /// with the solids' surface).
    pub fn sample_bytes(&self) -> usize {
        self.position.capacity() * size_of::<DVec3>()
            + (self.volume.capacity() + self.solid.capacity()) * 4
            + match &self.cells {
                SampleTable::Narrow(c) => c.allocated_bytes(),
                SampleTable::Wide(c) => c.allocated_bytes(),
            }
            + self.velocity.capacity() * size_of::<Vec3>()
            + self.moving.start.capacity() * size_of::<(DVec3, u32)>()
            + self.moving.volume.capacity() * size_of::<f32>()
    }
}

impl Boundary for Samples {
    /// Moves the solids' samples to time `t` when some solid moves, then
    /// finds, for every fluid particle, the samples closer than the search
    /// radius, in the fixed stencil order then sample order.
    fn search(&mut self, fluid: &[DVec3], t: f64) {
        if self.moves() {
            self.move_to(t);
        }
        self.find(fluid);
    }

    /// True when some solid moves: then [`Samples::move_to`] must run
    /// before each search.
    fn moves(&self) -> bool {
        !self.moving.motions.is_empty()
    }

    /// Adds `sum_b Psi_b W_ib` to every fluid density (kg/m^3), with the
    /// model's `kernel`.
    fn add_density(&self, kernel: &impl Kernel, fluid: &[DVec3], density: &mut [f32]) {
        let rho0 = self.rest_density;
        self.gather(
            density,
            |i, list| {
                let mut sum = 0.0;
                for &b in list {
                    let d = (fluid[i] - self.position[b as usize]).as_vec3();
                    sum += self.volume[b as usize] * weight(kernel, d.length_squared());
                }
                Some(rho0 * sum)
            },
            |o, v| *o += v,
        );
    }

    /// Adds the samples' acceleration of every fluid particle, as the
    /// `model`'s pair term against a sample says ([`BoundaryTerms`]).
    fn add_forces(
        &self,
        model: &impl BoundaryTerms,
        (fluid, velocity, density): (&[DVec3], &[Vec3], &[f32]),
        acceleration: &mut [Vec3],
    ) {
        self.gather(
            acceleration,
            |i, list| {
                let point = FluidPoint {
                    position: fluid[i],
                    velocity: velocity[i],
                    density: density[i],
                    pressure: model.pressure(density[i]),
                };
                let mut a = Vec3::ZERO;
                for &b in list {
                    a += model.sample_pair(&point, &self.sample(&point, b as usize));
                }
                Some(a)
            },
            |o, v| *o += v,
        );
    }

    /// Adds `sum_b Psi_b (v_i - v_b) . grad_i W_ib` to every fluid
    /// particle's `d rho / dt` (kg/m^3/s): the continuity equation's share
    /// of the samples, which stand for fluid of mass `Psi_b` moving with
    /// the solid (the continuity form of [`Samples::add_density`]'s sum).
    fn add_density_rate(
        &self,
        kernel: &impl Kernel,
        (fluid, velocity): (&[DVec3], &[Vec3]),
        rate: &mut [f32],
    ) {
        let rho0 = self.rest_density;
        let radius_squared = kernel.radius_squared();
        self.gather(
            rate,
            |i, list| {
                let mut sum = 0.0;
                for &b in list {
                    let b = b as usize;
                    let d = (fluid[i] - self.position[b]).as_vec3();
                    let r2 = d.length_squared();
                    if r2 == 0.0 || r2 >= radius_squared {
                        continue;
                    }
                    let relative =
                        velocity[i] - self.velocity.get(b).copied().unwrap_or(Vec3::ZERO);
                    sum += self.volume[b] * kernel.gradient_factor(r2.sqrt()) * relative.dot(d);
                }
                Some(rho0 * sum)
            },
            |o, v| *o += v,
        );
    }

    /// Adds the adhesion of the solids that have one
    /// ([`SurfaceTension::adhesion`] weighted by the fluid particles a sample's
    /// volume holds and its solid's adhesion).
    fn add_adhesion(&self, tension: &SurfaceTension, fluid: &[DVec3], acceleration: &mut [Vec3]) {
        if self.adhesion.iter().all(|&a| a == 0.0) {
            return;
        }
        self.gather(
            acceleration,
            |i, list| {
                let mut a = Vec3::ZERO;
                for &b in list {
                    let b = b as usize;
                    let adhesion = self.adhesion[(self.solid[b] & !IMAGE) as usize];
                    let weight = adhesion * tension.sample_weight(self.volume[b]);
                    a += tension.adhesion((fluid[i] - self.position[b]).as_vec3(), weight);
                }
                Some(a)
            },
            |o, v| *o += v,
        );
    }

    /// Bytes held by the samples, their table and the lists.
    fn allocated_bytes(&self) -> usize {
        self.sample_bytes()
            + self
                .lists
                .iter()
                .map(|l| (l.offsets.capacity() + l.indices.capacity()) * size_of::<u32>())
                .sum::<usize>()
    }
}

/// Boundary samples per fluid spacing along a surface: samples half a
/// spacing apart make the boundary's density at a fluid particle one
/// spacing away vary by 0.04 % of its value as the particle slides along
/// the surface, against 2 % for samples a spacing apart (Wendland, `H = 2`
/// spacings), which was 1.2 kPa of pressure noise in a tank 0.25 m deep and
/// kept the fluid over a submerged box from settling.
pub const SAMPLES_PER_SPACING: f64 = 2.0;

/// The factor on Akinci's volume `1 / sum_k W_bk` that makes a flat solid
/// hold the lattice of the fill at rest density: a fluid particle one
/// fluid `spacing` above a plane of samples `spacing / SAMPLES_PER_SPACING`
/// apart, with the lattice above it, sums to `rho0`. Akinci's volume alone
/// counts a single layer of samples as if it stood for the whole
/// half-space, and overshoots (Wendland, `H = 2 spacing`, samples a spacing
/// apart: `1.51 rho0` at half a spacing, `1.04 rho0` at one spacing, where
/// the factor is 0.75). With the density so matched, the boundary's
/// pressure gradient sum at that particle equals the missing fluid's too
/// (checked numerically to 1e-15 for that kernel and lattice).
pub fn flat_wall_factor(kernel: &impl Kernel, spacing: f64) -> f64 {
    let radius = kernel.radius_squared().sqrt() as f64;
    let w = |r2: f64| weight(kernel, r2 as f32) as f64;
    let reach = (radius / spacing).ceil() as i64 + 1;
    let (mut full, mut above) = (0.0, 0.0);
    for i in -reach..=reach {
        for j in -reach..=reach {
            for k in -reach..=reach {
                let term = w(spacing * spacing * (i * i + j * j + k * k) as f64);
                full += term;
                if k >= 0 {
                    above += term;
                }
            }
        }
    }
    let b = spacing / SAMPLES_PER_SPACING;
    // The fluid's share of rest density is `above / full`, the boundary's
    // `factor * plane_sum(spacing) / plane_sum(0)`.
    (1.0 - above / full) * plane_sum(kernel, b, 0.0) / plane_sum(kernel, b, spacing)
}

/// `sum_k W` over a flat square lattice of samples `b` apart, seen from a
/// point `height` above one of them.
fn plane_sum(kernel: &impl Kernel, b: f64, height: f64) -> f64 {
    let radius = kernel.radius_squared().sqrt() as f64;
    let reach = (radius / b).ceil() as i64 + 1;
    let mut sum = 0.0;
    for i in -reach..=reach {
        for j in -reach..=reach {
            let r2 = b * b * (i * i + j * j) as f64 + height * height;
            sum += weight(kernel, r2 as f32) as f64;
        }
    }
    sum
}

/// The area per unit of volume of a sample on a flat face sampled `b =
/// spacing / SAMPLES_PER_SPACING` apart: its area is `b^2` and its volume
/// `flat_wall_factor / plane_sum(b, 0)`.
fn area_per_volume(kernel: &impl Kernel, spacing: f64) -> f64 {
    let b = spacing / SAMPLES_PER_SPACING;
    b * b * plane_sum(kernel, b, 0.0) / flat_wall_factor(kernel, spacing)
}
