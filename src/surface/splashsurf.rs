//! Consumes particle positions and velocities with the reconstruction's
//! lengths and produces the surface mesh through splashsurf_lib: marching
//! cubes over its SPH density field, then its SPH interpolator carries the
//! velocities to the vertices. Compiled with the `surface` feature only.

use glam::{DVec3, Vec3};
use splashsurf_lib::nalgebra::Vector3;
use splashsurf_lib::sph_interpolation::SphInterpolator;
use splashsurf_lib::{Parameters, Real};

use crate::surface::{Geometry, Mesh, Settings};

/// Coordinates kept to this fraction of a spacing decide for `f32`.
const F32_TOLERANCE: f64 = 1e-3;

/// [`crate::surface::reconstruct`] of at least one particle.
pub(super) fn reconstruct(
    positions: &[DVec3],
    velocities: &[Vec3],
    geometry: &Geometry,
    settings: &Settings,
) -> Result<Mesh, String> {
    let (min, max) = positions
        .iter()
        .fold((positions[0], positions[0]), |(lo, hi), p| {
            (lo.min(*p), hi.max(*p))
        });
    let origin = 0.5 * (min + max);
    let reach = 0.5 * (max - min).max_element() + 4.0 * geometry.kernel_radius();
    let input = Input {
        positions,
        velocities,
        origin,
        geometry,
        settings,
    };
    if reach * f64::from(f32::EPSILON) <= F32_TOLERANCE * geometry.spacing {
        reconstruct_in::<f32>(&input)
    } else {
        reconstruct_in::<f64>(&input)
    }
}

/// What [`reconstruct`] works on, with the origin its coordinates are taken
/// from.
struct Input<'a> {
    positions: &'a [DVec3],
    velocities: &'a [Vec3],
    origin: DVec3,
    geometry: &'a Geometry,
    settings: &'a Settings,
}

/// `x` as splashsurf's scalar; every `f64` converts to `f32` and `f64`.
fn real<R: Real>(x: f64) -> R {
    R::from_f64(x).expect("f32 and f64 take any f64")
}

fn reconstruct_in<R: Real>(input: &Input) -> Result<Mesh, String> {
    let local: Vec<Vector3<R>> = input
        .positions
        .iter()
        .map(|p| {
            let d = *p - input.origin;
            Vector3::new(real(d.x), real(d.y), real(d.z))
        })
        .collect();
    let parameters = parameters::<R>(input.geometry, input.settings);
    let result = splashsurf_lib::reconstruct_surface::<i64, R>(&local, &parameters)
        .map_err(|e| error_chain(&e))?;
    let mut mesh = result.mesh;
    if input.settings.smoothing > 0 {
        use splashsurf_lib::mesh::Mesh3d;
        let connectivity = mesh.vertex_vertex_connectivity();
        let weights = vec![R::one(); mesh.vertices.len()];
        splashsurf_lib::postprocessing::par_laplacian_smoothing_inplace(
            &mut mesh,
            &connectivity,
            input.settings.smoothing as usize,
            real(0.5),
            &weights,
        );
    }
    let densities = result
        .particle_densities
        .expect("splashsurf returns the densities it computed");
    let interpolator = SphInterpolator::new(
        &local,
        &densities,
        parameters.rest_density * real(input.geometry.spacing.powi(3)),
        parameters.compact_support_radius,
    );
    let particle_velocities: Vec<Vector3<R>> = input
        .velocities
        .iter()
        .map(|v| Vector3::new(real(v.x.into()), real(v.y.into()), real(v.z.into())))
        .collect();
    let at_vertices =
        interpolator.interpolate_vector_quantity(&particle_velocities, &mesh.vertices, true);
    into_mesh(input.origin, mesh, at_vertices)
}

/// splashsurf's parameters for `geometry` and `settings`.
fn parameters<R: Real>(geometry: &Geometry, settings: &Settings) -> Parameters<R> {
    let mut parameters = Parameters::new(
        real(geometry.particle_radius()),
        real(geometry.kernel_radius()),
        real(settings.cube_size * geometry.spacing),
    );
    parameters.iso_surface_threshold = real(settings.iso);
    parameters
}

/// The mesh in the run's coordinates (`origin` added back), with finite
/// vertex velocities (a vertex beyond every particle's reach gets zero).
/// Fails when the vertices outnumber a `u32` index.
fn into_mesh<R: Real>(
    origin: DVec3,
    mesh: splashsurf_lib::mesh::TriMesh3d<R>,
    velocities: Vec<Vector3<R>>,
) -> Result<Mesh, String> {
    if u32::try_from(mesh.vertices.len()).is_err() {
        return Err(format!(
            "the surface has {} vertices, more than a file can index",
            mesh.vertices.len()
        ));
    }
    let f = |x: R| x.to_f64().expect("a float converts to f64");
    let vertices = mesh
        .vertices
        .iter()
        .map(|v| origin + DVec3::new(f(v.x), f(v.y), f(v.z)))
        .collect();
    let velocities = velocities
        .iter()
        .map(|v| Vec3::new(f(v.x) as f32, f(v.y) as f32, f(v.z) as f32))
        .map(|v| if v.is_finite() { v } else { Vec3::ZERO })
        .collect();
    let triangles = mesh.triangles.iter().map(|t| t.map(|i| i as u32)).collect();
    Ok(Mesh {
        vertices,
        triangles,
        velocities,
    })
}

/// `error` and its sources, joined by `: `.
fn error_chain(error: &dyn std::error::Error) -> String {
    let mut message = error.to_string();
    let mut source = error.source();
    while let Some(cause) = source {
        message.push_str(&format!(": {cause}"));
        source = cause.source();
    }
    message
}
