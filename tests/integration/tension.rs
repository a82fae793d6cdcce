//! Consumes drops of water with surface tension and produces checks of the
//! cohesion against analytic results at a coarse resolution: Laplace's
//! pressure jump, total momentum kept to round-off, and contact angles
//! that fall as the floor's adhesion rises (the full-resolution figures
//! come from `cargo run --release -p sparsph-tools --bin tension`).

use sparsph::measure::droplet;

const SPACING: f64 = 0.001;

/// A drop of 8 spacings' radius (2 176 particles) relaxed for 8 capillary
/// times: the core's pressure over the cohesion's bulk pressure is
/// `2 sigma / R` within 10 % (0.95 measured; 0.90 when averaged after 4
/// capillary times instead of 8).
#[test]
fn a_drop_at_rest_holds_laplaces_pressure_jump() {
    let l = droplet::laplace(8.0 * SPACING, SPACING, 8.0);
    let ratio = l.measured / l.expected;
    eprintln!("Laplace, R = 8 spacings: {l:?}, ratio {ratio:.3}");
    assert!((ratio - 1.0).abs() < 0.10, "{l:?}: ratio {ratio}");
}

/// A cube of 1 000 particles without gravity or walls, pulled by its
/// surface for one capillary time: every pair force is antisymmetric, so
/// the total momentum stays at the rounding of the sums, and no particle
/// leaves the drop.
#[test]
fn surface_tension_keeps_total_momentum_to_round_off() {
    let c = droplet::relax_cube(10.0 * SPACING, SPACING, 1.0);
    eprintln!("cube: {c:?}");
    assert!(c.momentum < 1e-5, "{c:?}");
    assert_eq!(c.lost, 0, "{c:?}");
    assert!(c.end > c.start, "the corners round off: {c:?}");
}

/// A drop of 5 spacings' radius on a floor of adhesion 0.2, 0.5 and 0.8:
/// the contact angle falls with the adhesion, and the least-wetting floor
/// lies within 10 degrees of the model's mean-field angle (128.3 against
/// 126.9 measured; the two others sit 17 degrees above theirs at this
/// resolution).
#[test]
fn the_contact_angle_falls_as_the_floors_adhesion_rises() {
    let angles: Vec<droplet::Wetting> = [0.2, 0.5, 0.8]
        .iter()
        .map(|&a| droplet::wetting(5.0 * SPACING, SPACING, a, 5.0))
        .collect();
    eprintln!("wetting: {angles:?}");
    assert!(
        angles
            .windows(2)
            .all(|w| w[1].measured < w[0].measured - 10.0),
        "{angles:?}"
    );
    assert!(
        (angles[0].measured - angles[0].claimed).abs() < 10.0,
        "{angles:?}"
    );
}
