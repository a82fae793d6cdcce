//! Consumes point clouds (random, far from the origin, planted pairs at the
//! radius, points on cell faces, coincident points, an exact lattice) and
//! produces checks that the spatial hash and `NeighborLists` find exactly the
//! directed pairs of a brute-force O(N^2) search with the same `within`
//! predicate, for both cell sizes, every hash function, both probings,
//! several maximum loads and both key widths (clouds beyond the 64-bit
//! range with 128-bit keys alone), that the cell table maps every
//! occupied cell to its sorted particle range and nothing else, and that
//! lists searched again hold about what their pairs need.

use std::collections::HashSet;

use glam::{DVec3, I64Vec3};
use proptest::prelude::*;
use proptest::test_runner::{RngSeed, TestCaseError};
use sparsph::Particles;
use sparsph::hash::table::{HashFunction, MIN_CAPACITY, Probing, TableConfig};
use sparsph::hash::{CellGeometry, CellHash, CellKey, CellSize, KeyWidth, SpatialHash};
use sparsph::neighbors::{CHUNK, NeighborLists, skin_travel, within};
use sparsph::particles::Scratch;
use sparsph::random::SplitMix64;

/// A directed pair of original particle indices (ids).
type Pair = (u32, u32);

const CELL_SIZES: [CellSize; 2] = [CellSize::H, CellSize::TwoH];
const PROBINGS: [Probing; 2] = [Probing::Linear, Probing::Quadratic];
const MAX_LOADS: [f64; 3] = [0.1, 0.5, 0.95];
const KEY_WIDTHS: [KeyWidth; 2] = [KeyWidth::Narrow, KeyWidth::Wide];

/// Every combination of cell size and table configuration under test.
fn all_configs() -> Vec<(CellSize, TableConfig)> {
    let mut out = Vec::new();
    for cell_size in CELL_SIZES {
        for hash in HashFunction::ALL {
            for probing in PROBINGS {
                for max_load in MAX_LOADS {
                    out.push((
                        cell_size,
                        TableConfig {
                            hash,
                            probing,
                            max_load,
                        },
                    ));
                }
            }
        }
    }
    out
}

/// The same squared radius the library derives from `radius`.
fn radius_squared(radius: f64) -> f32 {
    (radius as f32).powi(2)
}

/// All directed pairs `(i, j)`, `i != j`, that `within` accepts, sorted.
fn brute_force_pairs(points: &[DVec3], radius: f64) -> Vec<Pair> {
    let r2 = radius_squared(radius);
    let mut pairs = Vec::new();
    for (i, &xi) in points.iter().enumerate() {
        for (j, &xj) in points.iter().enumerate() {
            if i != j && within(xi, xj, r2).is_some() {
                pairs.push((i as u32, j as u32));
            }
        }
    }
    pairs
}

/// Sorts `points` with `hash`, builds the table and the lists, and returns the
/// sorted particles and the directed pairs found, as sorted original ids
/// (duplicates kept, so that a pair listed twice shows up). With `reuse` the
/// lists are rebuilt in place there, else built afresh.
fn hash_pairs_with(
    hash: &mut SpatialHash,
    points: &[DVec3],
    reuse: Option<&mut NeighborLists>,
) -> (Particles, Vec<Pair>) {
    let mut particles = Particles::at_rest(points.to_vec());
    hash.sort(&mut particles);
    hash.build();
    let mut fresh;
    let lists = match reuse {
        Some(lists) => {
            lists.rebuild(hash, &particles.position);
            lists
        }
        None => {
            fresh = NeighborLists::build(hash, &particles.position);
            &mut fresh
        }
    };
    assert_eq!(lists.len(), points.len(), "one list per particle");
    assert_lists_in_stencil_then_particle_order(hash, &particles.position, lists);
    let mut pairs = Vec::with_capacity(lists.pair_count());
    for i in 0..particles.len() {
        for j in lists.of(i) {
            pairs.push((particles.id[i], particles.id[j as usize]));
        }
    }
    assert_eq!(pairs.len(), lists.pair_count());
    pairs.sort_unstable();
    (particles, pairs)
}

/// Asserts the order every sum over a list relies on: by stencil slot of
/// the neighbour's cell (offsets z, then y, then x fastest), then by
/// particle. Points with no cell (non-finite) are left out.
fn assert_lists_in_stencil_then_particle_order(
    hash: &SpatialHash,
    positions: &[DVec3],
    lists: &NeighborLists,
) {
    let geometry = hash.geometry();
    let slot = |i: usize, j: u32| {
        let d = geometry.cell_of(positions[j as usize]) - geometry.cell_of(positions[i]);
        (d.x + 1) + 3 * (d.y + 1) + 9 * (d.z + 1)
    };
    for (i, x) in positions.iter().enumerate() {
        if !x.is_finite() {
            continue;
        }
        let order: Vec<(i64, u32)> = lists.of(i).into_iter().map(|j| (slot(i, j), j)).collect();
        assert!(
            order.is_sorted(),
            "the list of particle {i} is not in stencil then particle order: {order:?}"
        );
    }
}

/// [`hash_pairs_with`] with fresh lists.
fn hash_pairs(hash: &mut SpatialHash, points: &[DVec3]) -> (Particles, Vec<Pair>) {
    hash_pairs_with(hash, points, None)
}

/// Asserts that `found` equals `expected` (both sorted), reporting the first
/// missing and extra pairs with their distances.
fn assert_same_pairs(expected: &[Pair], found: &[Pair], points: &[DVec3], radius: f64, what: &str) {
    if expected == found {
        return;
    }
    let e: HashSet<Pair> = expected.iter().copied().collect();
    let f: HashSet<Pair> = found.iter().copied().collect();
    let describe = |p: &Pair| {
        let d = points[p.0 as usize].distance(points[p.1 as usize]);
        format!("{p:?} at {d:.17e} = {:.9} h", d / radius)
    };
    let missing: Vec<String> = e.difference(&f).take(5).map(describe).collect();
    let extra: Vec<String> = f.difference(&e).take(5).map(describe).collect();
    panic!(
        "{what}: {} pairs expected, {} found ({} distinct); missing {missing:?}, extra \
         {extra:?}",
        expected.len(),
        found.len(),
        f.len()
    );
}

/// The smallest power of two that is at least `MIN_CAPACITY`, larger than
/// `cells`, and at least `cells / max_load`.
fn least_capacity(cells: usize, max_load: f64) -> usize {
    let mut c = MIN_CAPACITY;
    while c <= cells || (c as f64) < cells as f64 / max_load {
        c *= 2;
    }
    c
}

/// Checks the state the hash holds after sorting and building on `points`:
/// the particles are a permutation of `points` in key order, every occupied
/// cell is in the table with exactly its sorted range, the cells around them
/// that hold no particle are not, and the table is sized by its cells only.
fn check_hash_state(
    hash: &mut SpatialHash,
    particles: &mut Particles,
    points: &[DVec3],
    what: &str,
) {
    match hash {
        SpatialHash::Narrow(h) => check_keyed_state(h, particles, points, what),
        SpatialHash::Wide(h) => check_keyed_state(h, particles, points, what),
    }
}

/// [`check_hash_state`] for keys `K`.
fn check_keyed_state<K: CellKey>(
    hash: &mut CellHash<K>,
    particles: &mut Particles,
    points: &[DVec3],
    what: &str,
) {
    let n = points.len();
    let geometry = hash.geometry;
    let mut ids = particles.id.clone();
    ids.sort_unstable();
    assert!(
        ids.iter().copied().eq(0..n as u32),
        "{what}: ids are not a permutation"
    );
    for (x, &id) in particles.position.iter().zip(&particles.id) {
        assert_eq!(*x, points[id as usize], "{what}: particle {id} moved");
    }

    let keys = hash.keys().to_vec();
    assert_eq!(keys.len(), n, "{what}: one key per particle");
    assert!(keys.is_sorted(), "{what}: keys are not sorted");
    for (i, (&k, &x)) in keys.iter().zip(&particles.position).enumerate() {
        let cell = geometry.cell_of(x);
        assert_eq!(
            Some(k),
            K::encode(cell),
            "{what}: key of particle {i} is not the Morton key of its cell {cell}"
        );
    }

    // The runs of equal keys, found here independently of `build`.
    let mut runs: Vec<(K, u32, u32)> = Vec::new();
    for (i, &k) in keys.iter().enumerate() {
        match runs.last_mut() {
            Some(run) if run.0 == k => run.2 = i as u32 + 1,
            _ => runs.push((k, i as u32, i as u32 + 1)),
        }
    }
    let table = hash.table();
    assert_eq!(
        table.len(),
        runs.len(),
        "{what}: table holds other than the occupied cells"
    );
    let run_keys: Vec<K> = runs.iter().map(|r| r.0).collect();
    assert_eq!(
        hash.cells(),
        run_keys.as_slice(),
        "{what}: cells are not the runs"
    );
    let mut starts: Vec<u32> = runs.iter().map(|r| r.1).collect();
    starts.push(n as u32);
    assert_eq!(
        hash.starts(),
        starts.as_slice(),
        "{what}: starts are not the runs"
    );
    let occupied: HashSet<K> = run_keys.iter().copied().collect();
    for &(k, start, end) in &runs {
        assert_eq!(
            table.find(k),
            Some(start..end),
            "{what}: range of cell {k:?}"
        );
        let cell = k.decode();
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let Some(around) = K::encode(cell + I64Vec3::new(dx, dy, dz)) else {
                        continue;
                    };
                    if !occupied.contains(&around) {
                        assert_eq!(
                            table.find(around),
                            None,
                            "{what}: empty cell {around:?} found"
                        );
                    }
                }
            }
        }
    }
    let stored: HashSet<K> = table
        .slots()
        .iter()
        .map(|s| s.key)
        .filter(|&k| k != K::EMPTY)
        .collect();
    assert_eq!(
        stored, occupied,
        "{what}: slots hold other keys than the occupied cells"
    );

    let config = table.config();
    let capacity = table.capacity();
    assert!(capacity.is_power_of_two(), "{what}: capacity {capacity}");
    assert!(
        capacity as f64 >= runs.len() as f64 / config.max_load,
        "{what}: capacity {capacity} below {} cells / max_load {}",
        runs.len(),
        config.max_load
    );
    assert_eq!(
        capacity,
        least_capacity(runs.len(), config.max_load),
        "{what}: capacity is not the least power of two for {} cells",
        runs.len()
    );
    assert!(
        table.load() <= config.max_load,
        "{what}: load {}",
        table.load()
    );

    let before = particles.id.clone();
    assert!(
        !hash.sort(particles),
        "{what}: sorting sorted particles moved them"
    );
    assert_eq!(particles.id, before, "{what}: a second sort reordered");
}

/// Runs the hash with every configuration and both key widths on `points`
/// and compares with the brute force; then reuses one hash and one set of
/// lists of each cell size and hash function on the first half of the
/// points, which must keep nothing of the larger build, and again on all
/// of them after the lists gave back their buffers.
fn check_every_config(points: &[DVec3], radius: f64, anchor: DVec3) -> Vec<Pair> {
    check_configs(points, radius, anchor, &KEY_WIDTHS)
}

/// [`check_every_config`] with keys of the given widths only.
fn check_configs(points: &[DVec3], radius: f64, anchor: DVec3, widths: &[KeyWidth]) -> Vec<Pair> {
    let expected = brute_force_pairs(points, radius);
    let half = points.len() / 2;
    let expected_half: Vec<Pair> = expected
        .iter()
        .copied()
        .filter(|&(i, j)| (i as usize) < half && (j as usize) < half)
        .collect();
    let keyed = widths
        .iter()
        .flat_map(|&w| all_configs().into_iter().map(move |c| (w, c)));
    for (c, (width, (cell_size, config))) in keyed.enumerate() {
        let geometry = CellGeometry::new(anchor, radius, cell_size).with_key(width);
        let mut hash = SpatialHash::new(geometry, config);
        let what = format!("{width:?} {cell_size:?} {config:?} radius {radius} anchor {anchor}");
        let mut lists = NeighborLists::default();
        let reuse = c % (PROBINGS.len() * MAX_LOADS.len()) == 0;
        let (mut particles, found) =
            hash_pairs_with(&mut hash, points, reuse.then_some(&mut lists));
        assert_same_pairs(&expected, &found, points, radius, &what);
        check_hash_state(&mut hash, &mut particles, points, &what);
        if !reuse {
            continue;
        }

        assert_each_pair_once(&hash, &particles, &expected, &what);

        let what = format!("{what}, reused on {half} points");
        let (mut particles, found) = hash_pairs_with(&mut hash, &points[..half], Some(&mut lists));
        assert_same_pairs(&expected_half, &found, points, radius, &what);
        check_hash_state(&mut hash, &mut particles, &points[..half], &what);

        lists.release();
        assert!(lists.is_empty(), "{what}: released lists still hold some");
        let what = format!("{what}, released, then rebuilt on all points");
        let (_, found) = hash_pairs_with(&mut hash, points, Some(&mut lists));
        assert_same_pairs(&expected, &found, points, radius, &what);
    }
    expected
}

/// Lists that hold each pair once, built through `hash` (sorted and built
/// for `particles`), list exactly the pairs of `expected` (directed pairs
/// of ids) with the later particle after the earlier, each once.
fn assert_each_pair_once(hash: &SpatialHash, particles: &Particles, expected: &[Pair], what: &str) {
    let mut once = NeighborLists::default();
    once.set_each_pair_once(true);
    once.rebuild(hash, &particles.position);
    assert!(once.each_pair_once(), "{what}");
    let mut found = Vec::with_capacity(2 * once.pair_count());
    for i in 0..particles.len() {
        for j in once.of(i) {
            assert!(
                j as usize > i,
                "{what}: {i} lists {j}, which is not after it"
            );
            let (a, b) = (particles.id[i], particles.id[j as usize]);
            found.extend([(a, b), (b, a)]);
        }
    }
    found.sort_unstable();
    assert_eq!(found.len(), expected.len(), "{what}: each pair once");
    assert!(
        found == expected,
        "{what}: the pairs listed once differ from brute force"
    );
}

/// Which point the cells are anchored at.
fn anchor_of(kind: u8, centre: DVec3, min: DVec3) -> DVec3 {
    match kind {
        0 => centre,
        1 => min,
        _ => DVec3::ZERO,
    }
}

/// The side of the cube in which `n` uniform points have on average about
/// `neighbours` others within `radius` (boundaries aside).
fn box_side(n: usize, radius: f64, neighbours: f64) -> f64 {
    let ball = 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
    (n as f64 * ball / neighbours).cbrt()
}

fn unit_cloud(sizes: std::ops::RangeInclusive<usize>) -> impl Strategy<Value = Vec<DVec3>> {
    prop::collection::vec(
        (0.0..1.0f64, 0.0..1.0f64, 0.0..1.0f64).prop_map(|(x, y, z)| DVec3::new(x, y, z)),
        sizes,
    )
}

fn vec3(range: std::ops::Range<f64>) -> impl Strategy<Value = DVec3> {
    (range.clone(), range.clone(), range).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}

/// The 26 unit directions to the cells around a cell: 6 axes, 12 face
/// diagonals, 8 body diagonals.
fn directions() -> Vec<DVec3> {
    let mut out = Vec::new();
    for dz in -1..=1 {
        for dy in -1..=1 {
            for dx in -1..=1 {
                if (dx, dy, dz) != (0, 0, 0) {
                    out.push(DVec3::new(dx as f64, dy as f64, dz as f64).normalize());
                }
            }
        }
    }
    out
}

/// Distances of planted pairs, in radii: just inside and just outside what
/// the `f32` test can tell apart, and in between, where its rounding decides.
const PLANTED: [f64; 6] = [
    1.0 - 1e-6,
    1.0 - 1e-8,
    1.0,
    1.0 + 1e-8,
    1.0 + 5e-8,
    1.0 + 1e-6,
];

/// Distances (in radii) of the pairs planted between single-point cell
/// boxes: well inside, just inside, at, and just and well outside.
const BOXED: [f64; 7] = [0.5, 0.9, 1.0 - 1e-6, 1.0, 1.0 + 1e-6, 1.001, 1.1];

/// Fractions of a cell side where planted pairs start: on faces, just
/// either side of them, and on and around the centre plane that splits the
/// `2h` stencil.
const FRACTIONS: [f64; 8] = [
    0.0,
    1e-9,
    0.25,
    0.5 - 1e-9,
    0.5,
    0.5 + 1e-9,
    0.75,
    1.0 - 1e-9,
];

/// A planted pair: the cell of its first end, that end's fractions in it
/// (indices into [`FRACTIONS`]), the direction to the second end (index
/// into [`directions`]) and the distance (index into the distances given).
type Plant = (DVec3, (usize, usize, usize), usize, usize);

/// Up to `most` plants in the cells from -4 to 3 on each axis, with
/// distances among the first `distances`.
fn plants(distances: usize, most: usize) -> impl Strategy<Value = Vec<Plant>> {
    prop::collection::vec(
        (
            vec3(-4.0..4.0),
            (0usize..8, 0usize..8, 0usize..8),
            0usize..26,
            0..distances,
        ),
        1..=most,
    )
}

/// Plants the pairs, each end `copies` coincident points, at
/// `distances[..]` radii; runs every configuration against the brute force
/// and checks that a pair clearly inside the radius is found both ways and
/// one clearly outside is not (beyond the `f32` rounding of the test, about
/// `1e-7` relative; closer only the brute force decides).
fn check_planted(
    plants: Vec<Plant>,
    distances: &[f64],
    copies: usize,
    radius: f64,
    anchor: DVec3,
) -> Result<(), TestCaseError> {
    let side = CellGeometry::new(anchor, radius, CellSize::H).cell_side;
    let dirs = directions();
    let mut points = Vec::new();
    let mut planted = Vec::new();
    for (cell, (fx, fy, fz), dir, d) in plants {
        let frac = DVec3::new(FRACTIONS[fx], FRACTIONS[fy], FRACTIONS[fz]);
        let a = anchor + (cell.floor() + frac) * side;
        let b = a + dirs[dir] * (radius * distances[d]);
        planted.push((points.len() as u32, distances[d]));
        points.extend(std::iter::repeat_n(a, copies));
        points.extend(std::iter::repeat_n(b, copies));
    }
    let expected = check_every_config(&points, radius, anchor);
    let pairs: HashSet<Pair> = expected.into_iter().collect();
    for (a, distance) in planted {
        let b = a + copies as u32;
        let found = [pairs.contains(&(a, b)), pairs.contains(&(b, a))];
        if distance < 1.0 - 1e-7 {
            prop_assert!(
                found == [true; 2],
                "pair {a} at {distance} h is not a neighbour pair"
            );
        } else if distance > 1.0 + 1e-7 {
            prop_assert!(
                found == [false; 2],
                "pair {a} at {distance} h is a neighbour pair"
            );
        }
    }
    Ok(())
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 64,
        rng_seed: RngSeed::Fixed(0x5eed_2024),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn hash_pairs_equal_brute_force_pairs_on_random_clouds(
        unit in unit_cloud(100..=2000),
        radius in 0.01..=1.0f64,
        neighbours in 0.5..24.0f64,
        centre_in_radii in vec3(-40.0..40.0),
        anchor_kind in 0u8..3,
    ) {
        let side = box_side(unit.len(), radius, neighbours);
        let centre = centre_in_radii * radius;
        let min = centre - 0.5 * side;
        let points: Vec<DVec3> = unit.iter().map(|&u| min + u * side).collect();
        check_every_config(&points, radius, anchor_of(anchor_kind, centre, min));
    }

    #[test]
    fn hash_pairs_equal_brute_force_pairs_on_clouds_far_from_the_origin(
        unit in unit_cloud(100..=2000),
        radius in 0.01..=0.02f64,
        neighbours in 0.5..24.0f64,
        shift in vec3(-1.0..1.0),
        anchor_kind in 0u8..3,
    ) {
        let side = box_side(unit.len(), radius, neighbours);
        let centre = DVec3::new(-5000.0, 3000.0, 7000.0) + shift;
        let min = centre - 0.5 * side;
        let points: Vec<DVec3> = unit.iter().map(|&u| min + u * side).collect();
        check_every_config(&points, radius, anchor_of(anchor_kind, centre, min));
    }

    #[test]
    fn wide_keys_give_the_brute_force_pairs_near_their_limit_of_2_pow_30_cells(
        unit in unit_cloud(100..=1500),
        radius in 0.01..=1.0f64,
        neighbours in 0.5..24.0f64,
        direction in vec3(-1.0..1.0),
    ) {
        // A cloud up to 2^30 cells of side `h` from the anchor (the wide
        // keys' limit), far beyond the 2^20 of narrow keys.
        let side = box_side(unit.len(), radius, neighbours);
        let cell = CellGeometry::new(DVec3::ZERO, radius, CellSize::H).cell_side;
        let centre = direction * (cell * (1u64 << 30) as f64 - side);
        let min = centre - 0.5 * side;
        let points: Vec<DVec3> = unit.iter().map(|&u| min + u * side).collect();
        check_configs(&points, radius, DVec3::ZERO, &[KeyWidth::Wide]);
    }

    #[test]
    fn planted_pairs_just_inside_the_radius_are_found_and_just_outside_are_not(
        plants in plants(PLANTED.len(), 80),
        radius in 0.01..=1.0f64,
        far in any::<bool>(),
        anchor_shift in vec3(-100.0..100.0),
    ) {
        let anchor = if far {
            DVec3::new(-5000.0, 3000.0, 7000.0) + anchor_shift * 0.01
        } else {
            anchor_shift
        };
        check_planted(plants, &PLANTED, 1, radius, anchor)?;
    }

    #[test]
    fn pairs_near_the_radius_are_found_by_the_blocked_pass_when_one_point_is_its_cells_box(
        plants in plants(BOXED.len(), 40),
        radius in 0.01..=1.0f64,
        far in any::<bool>(),
    ) {
        // Each end of a pair is 4 coincident points, so cells hold at least
        // 4 on average (the blocked pass, which skips a cell by the box of
        // its particles) and a cell holding one end only has a single point
        // as its box: the gap to it is the pair's distance itself.
        let anchor = if far { DVec3::new(-5000.0, 3000.0, 7000.0) } else { DVec3::ZERO };
        check_planted(plants, &BOXED, 4, radius, anchor)?;
    }

    #[test]
    fn particles_on_cell_faces_and_coincident_particles_get_the_brute_force_pairs(
        lattice in prop::collection::vec((-8i64..8, -8i64..8, -8i64..8, prop::bool::ANY), 20..=250),
        off_lattice in prop::collection::vec((0usize..3, -8i64..8, vec3(-8.0..8.0)), 0..=60),
        copies in prop::collection::vec(any::<prop::sample::Index>(), 1..=40),
        radius in 0.01..=1.0f64,
        anchor in vec3(-50.0..50.0),
    ) {
        // Whole and half multiples of the `h` cell side from the anchor: faces
        // of the `h` cells, and faces and centre planes of the `2h` cells.
        let side = CellGeometry::new(anchor, radius, CellSize::H).cell_side;
        let mut points: Vec<DVec3> = lattice
            .iter()
            .map(|&(i, j, k, half)| {
                let step = if half { 0.5 * side } else { side };
                anchor + DVec3::new(i as f64, j as f64, k as f64) * step
            })
            .collect();
        // One coordinate on a face, the others anywhere.
        for &(axis, k, rest) in &off_lattice {
            let mut p = anchor + rest * side;
            p[axis] = anchor[axis] + k as f64 * side;
            points.push(p);
        }
        // Coincident points: copies of points already there.
        for index in &copies {
            let p = points[index.index(points.len())];
            points.push(p);
        }
        let expected = check_every_config(&points, radius, anchor);
        let pairs: HashSet<Pair> = expected.into_iter().collect();
        for (i, a) in points.iter().enumerate() {
            for (j, b) in points.iter().enumerate() {
                if i != j && a == b {
                    prop_assert!(
                        pairs.contains(&(i as u32, j as u32)),
                        "coincident particles {i} and {j} are not neighbours"
                    );
                }
            }
        }
    }

    #[test]
    fn cell_table_finds_exactly_the_sorted_range_of_every_occupied_cell(
        cells in prop::collection::vec(((-12i64..12, -12i64..12, -12i64..12), vec3(0.0..1.0)), 50..=600),
        stride in prop::sample::select(vec![1i64, 2, 3, 8]),
        radius in 0.01..=1.0f64,
        anchor in vec3(-50.0..50.0),
    ) {
        // Cells on a grid of `stride` cells: stride 8 makes every Morton key
        // share its low 9 bits, so the masked hash piles them onto few homes.
        let side = CellGeometry::new(anchor, radius, CellSize::H).cell_side;
        let points: Vec<DVec3> = cells
            .iter()
            .map(|&((i, j, k), frac)| {
                let c = DVec3::new(i as f64, j as f64, k as f64) * stride as f64;
                anchor + (c + frac) * side
            })
            .collect();
        check_every_config(&points, radius, anchor);
    }
}

/// The exact lattice of `n^3` points at integer coordinates from `origin`,
/// in x-fastest order.
fn lattice(n: i64, origin: DVec3) -> Vec<DVec3> {
    let mut out = Vec::new();
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                out.push(origin + DVec3::new(i as f64, j as f64, k as f64));
            }
        }
    }
    out
}

#[test]
fn lattice_pairs_are_the_lattice_offsets_inside_the_radius_clipped_by_the_boundary() {
    const N: i64 = 20;
    let index = |i: i64, j: i64, k: i64| (i + N * (j + N * k)) as u32;
    // Radii whose squares are exact in f32, so that `r^2 < radius^2` is the
    // integer rule `dx^2 + dy^2 + dz^2 < radius^2`.
    for (radius, offsets_inside) in [(1.5, 18), (2.0, 26), (2.5, 80)] {
        let r2 = radius * radius;
        let offsets: Vec<[i64; 3]> = (-3..=3i64)
            .flat_map(|z| (-3..=3i64).flat_map(move |y| (-3..=3i64).map(move |x| [x, y, z])))
            .filter(|&d| d != [0, 0, 0] && ((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) as f64) < r2)
            .collect();
        assert_eq!(offsets.len(), offsets_inside, "offsets with |d|^2 < {r2}");
        // Each offset pairs the points of an (N - |dx|) x (N - |dy|) x (N - |dz|) block.
        let count: i64 = offsets
            .iter()
            .map(|d| d.iter().map(|c| N - c.abs()).product::<i64>())
            .sum();
        let mut expected = Vec::new();
        for k in 0..N {
            for j in 0..N {
                for i in 0..N {
                    for d in &offsets {
                        let (a, b, c) = (i + d[0], j + d[1], k + d[2]);
                        if (0..N).contains(&a) && (0..N).contains(&b) && (0..N).contains(&c) {
                            expected.push((index(i, j, k), index(a, b, c)));
                        }
                    }
                }
            }
        }
        expected.sort_unstable();
        assert_eq!(expected.len() as i64, count);

        let origin = DVec3::splat(-10.0);
        let points = lattice(N, origin);
        // Every configuration with the anchor on a lattice point; the default
        // table with the anchor at the lattice corner and between points.
        for (anchor, every_table) in [
            (DVec3::ZERO, true),
            (origin, false),
            (DVec3::splat(-0.5), false),
        ] {
            for (cell_size, config) in all_configs()
                .into_iter()
                .filter(|c| every_table || c.1 == TableConfig::default())
            {
                let mut hash =
                    SpatialHash::new(CellGeometry::new(anchor, radius, cell_size), config);
                let (_, found) = hash_pairs(&mut hash, &points);
                let what =
                    format!("lattice radius {radius}, {cell_size:?} {config:?} anchor {anchor}");
                assert_eq!(found.len() as i64, count, "{what}: directed pair count");
                assert_same_pairs(&expected, &found, &points, radius, &what);
            }
        }
    }
}

#[test]
fn a_crowded_cell_beside_a_lattice_gets_the_brute_force_pairs_in_order() {
    // 300 points in one `2h` cell, five times the lattice's 64 a cell,
    // so one search meets cells of very different sizes.
    let radius = 1.0;
    let side = CellGeometry::new(DVec3::ZERO, radius, CellSize::TwoH).cell_side;
    let mut rng = SplitMix64::new(0x00c2_0ded);
    let mut points: Vec<DVec3> = (0..300)
        .map(|_| rng.point_in(DVec3::ZERO, DVec3::splat(0.98 * side)))
        .collect();
    points.extend(lattice(8, DVec3::splat(-3.0)).iter().map(|&p| p * 0.5));
    check_every_config(&points, radius, DVec3::ZERO);
}

#[test]
fn lists_searched_again_with_a_smaller_radius_give_back_what_they_no_longer_need() {
    // A lattice searched with radius 2.5 (80 neighbours inside), then with
    // radius 1.5 (18): what a skin's lists hold, and what they need once
    // it is dropped.
    // Cells of side `2h` take the blocked pass; of side `h` at radius 1.5
    // they hold too few points for it, and take the plain one.
    for cell_size in CELL_SIZES {
        lists_shrink_after_a_smaller_radius(cell_size);
    }
}

fn lists_shrink_after_a_smaller_radius(cell_size: CellSize) {
    let points = lattice(24, DVec3::splat(-12.0));
    let geometry = |radius| CellGeometry::new(DVec3::ZERO, radius, cell_size);
    let mut hash = SpatialHash::new(geometry(2.5), TableConfig::default());
    let mut particles = Particles::at_rest(points);
    hash.sort(&mut particles);
    hash.build();
    // The pass's coordinates in a scratch of the caller's, so that the
    // lists' bytes are their own.
    let mut scratch = Scratch::default();
    let mut lists = NeighborLists::default();
    lists.rebuild_through(&hash, &particles.position, &mut scratch);
    let wide = lists.allocated_bytes();
    hash.set_geometry(geometry(1.5));
    hash.sort(&mut particles);
    hash.build();
    lists.rebuild_through(&hash, &particles.position, &mut scratch);
    let pairs = lists.pair_count() * size_of::<u32>();
    let tasks = lists.len().div_ceil(CHUNK);
    // Each task's offsets (one more than its particles) and its entry in
    // the lists' vector of tasks.
    let offsets = (particles.len() + tasks) * size_of::<u32>() + tasks * 64;
    let held = lists.allocated_bytes() - offsets;
    assert!(
        wide > 3 * held,
        "lists of radius 2.5 {wide} B, of 1.5 {held} B"
    );
    // At most an eighth more than the pairs, and 64 entries a task.
    assert!(
        held <= pairs + pairs / 8 + 256 * tasks,
        "{cell_size:?}: lists hold {held} B for {pairs} B of pairs"
    );
}

#[test]
fn empty_and_single_particle_sets_have_no_pairs_and_an_empty_neighbourhood() {
    for (cell_size, config) in all_configs() {
        for width in KEY_WIDTHS {
            let geometry = CellGeometry::new(DVec3::new(-3.0, 2.0, 1.0), 0.1, cell_size);
            let mut hash = SpatialHash::new(geometry.with_key(width), config);
            for points in [vec![], vec![DVec3::new(-3.05, 2.0, 1.0)]] {
                let (_, found) = hash_pairs(&mut hash, &points);
                assert!(
                    found.is_empty(),
                    "{width:?} {cell_size:?} {config:?}: {found:?}"
                );
                assert_eq!(hash.cell_count(), points.len());
                assert_eq!(
                    hash.table_capacity(),
                    least_capacity(points.len(), config.max_load)
                );
            }
        }
    }
}

/// The pairs closer than `h` after each of `points` moves `scale` times
/// `skin_travel(h, skin)` (90-100 % of it, half of the points straight
/// towards another point), that lists searched with radius `h (1 + skin)`
/// before the move do not hold; and how many pairs closer than `h` the
/// move made.
fn pairs_missed_after_a_move(
    points: &[DVec3],
    h: f64,
    skin: f64,
    cell_size: CellSize,
    scale: f64,
    rng: &mut SplitMix64,
) -> (Vec<Pair>, usize) {
    let side = points.iter().fold(DVec3::ZERO, |m, &x| m.max(x));
    let geometry = CellGeometry::new(0.5 * side, h * (1.0 + skin), cell_size);
    let mut hash = SpatialHash::new(geometry, TableConfig::default());
    let (_, searched) = hash_pairs(&mut hash, points);
    let travel = skin_travel(h, skin) * scale;
    let moved: Vec<DVec3> = points
        .iter()
        .enumerate()
        .map(|(i, &x)| {
            let length = travel * (0.9 + 0.1 * rng.next_f64()).min(1.0 - 1e-12);
            let towards = points[(i * 7 + 1) % points.len()] - x;
            let direction = if i % 2 == 0 && towards.length() > 0.0 {
                towards.normalize()
            } else {
                rng.point_in(DVec3::splat(-0.5), DVec3::splat(0.5))
                    .normalize()
            };
            x + direction * length
        })
        .collect();
    let listed: HashSet<Pair> = searched.iter().copied().collect();
    let before: HashSet<Pair> = brute_force_pairs(points, h).into_iter().collect();
    let after = brute_force_pairs(&moved, h);
    let made = after.iter().filter(|p| !before.contains(p)).count();
    let missed = after.into_iter().filter(|p| !listed.contains(p)).collect();
    (missed, made)
}

/// Lists searched with radius `h (1 + skin)` and then kept while every
/// particle moves up to `skin_travel` (the simulator's rule for
/// `skin > 0`) hold every pair closer than `h` at the moved positions
/// (brute force), for both cell sizes and several skins; moves of three
/// times that distance do lose pairs, so the check can fail.
#[test]
fn lists_searched_with_a_skin_hold_every_pair_within_h_until_a_particle_travels_too_far() {
    let h = 0.1;
    let mut rng = SplitMix64::new(7);
    let side = box_side(3000, h, 30.0);
    let points: Vec<DVec3> = (0..3000)
        .map(|_| rng.point_in(DVec3::ZERO, DVec3::splat(side)))
        .collect();
    for skin in [0.05, 0.2, 0.5] {
        for cell_size in CELL_SIZES {
            let what = format!("skin {skin}, {cell_size:?}");
            let (missed, made) =
                pairs_missed_after_a_move(&points, h, skin, cell_size, 1.0, &mut rng);
            assert!(made > 100, "{what}: the moves made only {made} new pairs");
            assert!(
                missed.is_empty(),
                "{what}: {} pairs missed, e.g. {:?}",
                missed.len(),
                &missed[..missed.len().min(5)]
            );
            let (missed, _) = pairs_missed_after_a_move(&points, h, skin, cell_size, 3.0, &mut rng);
            assert!(
                !missed.is_empty(),
                "{what}: moves of 3 times the travel lost no pair"
            );
        }
    }
}
