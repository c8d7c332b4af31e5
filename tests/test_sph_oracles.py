"""Every jitted kernel against its plain-NumPy oracle (catchwater_sim.sph.reference) on small seeded inputs."""

from __future__ import annotations

import numpy as np
import pytest

from catchwater_sim.sph import reference
from catchwater_sim.sph.boundary import boundary_volumes, build_boundary, sample_triangles
from catchwater_sim.sph.collide import GroundZones, collide
from catchwater_sim.sph.density import (
    COLOURS,
    NeighbourLists,
    PairSums,
    colour_units,
    density_and_pressure,
    density_sums,
)
from catchwater_sim.sph.fluid import MIN_GRADIENT_MOMENT
from catchwater_sim.sph.forces import packed_pairs, pair_forces, surface_tension
from catchwater_sim.sph.grid import Grid, assign_cells, counting_sort, gather_float, gather_int, insert_sorted
from catchwater_sim.sph.integrate import symplectic_euler
from catchwater_sim.sph.kernels import poly6
from catchwater_sim.sph.params import SPHParams
from catchwater_sim.sph.triangle_bins import SOLID, build_surface_set, pack_triangles

P = SPHParams()
H = P.support_radius
MASS = P.particle_mass
LOW = np.zeros(3)
HIGH = np.array([0.4, 0.35, 0.3])
DIMS = np.ceil((HIGH - LOW) / H).astype(np.int64)
N_CELLS = int(np.prod(DIMS))
#: Agreement expected between kernel and oracle: the kernels reassociate sums (fastmath), so not bitwise.
RTOL = 1e-9


def sorted_cloud(count: int, seed: int, height: float = 1.0, overhang: float = 0.0) -> np.ndarray:
    """(3, count) positions (m) in the box (its lowest ``height`` share, widened by ``overhang`` m on every
    side: those beyond it are clamped into the border cells), sorted into grid order as the fluid holds them."""
    rng = np.random.default_rng(seed)
    extent = (HIGH - LOW) * np.array([1.0, 1.0, height]) + 2.0 * overhang
    positions = np.ascontiguousarray((LOW - overhang + rng.random((count, 3)) * extent).T)
    keys = np.zeros(count, dtype=np.int64)
    assign_cells(*positions, count, LOW, 1.0 / H, DIMS, keys)
    order = np.argsort(keys, kind="stable")
    return np.ascontiguousarray(positions[:, order])


def test_counting_sort_and_gather_match_stable_argsort():
    rng = np.random.default_rng(3)
    count = 500
    positions = np.ascontiguousarray((LOW + rng.random((count, 3)) * (HIGH - LOW) * 1.2 - 0.02).T)
    keys = np.zeros(count, dtype=np.int64)
    assign_cells(*positions, count, LOW, 1.0 / H, DIMS, keys)
    cells = np.clip(np.floor((positions.T - LOW) / H).astype(np.int64), 0, DIMS - 1)
    np.testing.assert_array_equal(keys, cells[:, 0] + DIMS[0] * (cells[:, 1] + DIMS[1] * cells[:, 2]))
    cell_start = np.zeros(N_CELLS + 1, dtype=np.int64)
    order = np.zeros(count, dtype=np.int64)
    counting_sort(keys, count, N_CELLS, cell_start, order)
    expected_start, expected_order = reference.counting_sort(keys, N_CELLS)
    np.testing.assert_array_equal(cell_start, expected_start)
    np.testing.assert_array_equal(order, expected_order)
    gathered = np.zeros_like(positions)
    gather_float(positions, order, count, gathered)
    np.testing.assert_array_equal(gathered, positions[:, expected_order])
    ids = rng.integers(0, 10**9, count)
    gathered_ids = np.zeros_like(ids)
    gather_int(ids, order, count, gathered_ids)
    np.testing.assert_array_equal(gathered_ids, ids[expected_order])


def test_counting_sort_of_a_sparse_grid_matches_stable_argsort():
    """Rain in a big world: most blocks of the running sum empty, keys at both ends and in one block's edge."""
    rng = np.random.default_rng(8)
    n_keys = 100 * 100 * 10 + 37  # not a whole number of blocks
    keys = np.concatenate([rng.integers(0, n_keys, 300), [0, n_keys - 1, 63, 64, 64, 127]]).astype(np.int64)
    cell_start = np.full(n_keys + 1, 12345, dtype=np.int32)  # whatever the last step left
    order = np.zeros(len(keys), dtype=np.int64)
    counting_sort(keys, len(keys), n_keys, cell_start, order)
    expected_start, expected_order = reference.counting_sort(keys, n_keys)
    np.testing.assert_array_equal(cell_start, expected_start)
    np.testing.assert_array_equal(order, expected_order)


@pytest.mark.parametrize("added", [1, 7, 60])
def test_particles_inserted_after_a_sort_land_where_a_sort_of_all_puts_them(added):
    """Particles appended to sorted ones (drops rejoining a substep) and merged in: positions, velocities, ids
    and cell_start as a stable counting sort of the whole array gives, including cells past the last one."""
    rng = np.random.default_rng(added)
    count = 400
    positions = np.ascontiguousarray((LOW + rng.random((count + added, 3)) * (HIGH - LOW) * 1.1 - 0.01).T)
    velocities = rng.normal(size=(3, count + added))
    ids = rng.permutation(count + added).astype(np.int64)
    keys = np.zeros(count + added, dtype=np.int64)
    order = np.zeros(count + added, dtype=np.int64)
    # The first ``count`` sorted as the fluid holds them, the rest appended unsorted.
    assign_cells(*positions, count, LOW, 1.0 / H, DIMS, keys)
    head = np.argsort(keys[:count], kind="stable")
    positions[:, :count], velocities[:, :count], ids[:count] = positions[:, head], velocities[:, head], ids[head]
    cell_start = np.zeros(N_CELLS + 1, dtype=np.int32)
    assign_cells(*positions, count, LOW, 1.0 / H, DIMS, keys)
    counting_sort(keys, count, N_CELLS, cell_start, order)
    # What one sort of all of them gives.
    expected_start = np.zeros(N_CELLS + 1, dtype=np.int32)
    assign_cells(*positions, count + added, LOW, 1.0 / H, DIMS, keys)
    counting_sort(keys, count + added, N_CELLS, expected_start, order)
    expected = positions[:, order].copy(), velocities[:, order].copy(), ids[order].copy()
    insert_sorted(count, count + added, positions, velocities, ids, LOW, 1.0 / H, DIMS, cell_start)
    np.testing.assert_array_equal(cell_start, expected_start)
    for got, want in zip((positions, velocities, ids), expected, strict=True):
        np.testing.assert_array_equal(got, want)


def floor_boundary(depth: float = 0.0):
    """Boundary particles on a floor at z = −s/2 below [LOW, HIGH], facing up, with their masses; ``depth`` (m):
    how far they lie behind the surface they stand for."""
    s = P.spacing
    xs = np.arange(LOW[0], HIGH[0] + 1e-9, s)
    ys = np.arange(LOW[1], HIGH[1] + 1e-9, s)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    points = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, LOW[2] + 0.01)], axis=1)
    normals = np.tile([0.0, 0.0, 1.0], (len(points), 1))
    return build_boundary(points, normals, P.rest_density, LOW, DIMS, H, 0.62, depth=depth)


def run_density(positions, boundary, width=96, boundary_width=64, groups=3):
    """The two density kernels on sorted positions (3, n): (outputs dict, lists and counts, cell_start)."""
    n = positions.shape[1]
    keys = np.zeros(n, dtype=np.int64)
    cell_start = np.zeros(N_CELLS + 1, dtype=np.int64)
    order = np.zeros(n, dtype=np.int64)
    assign_cells(*positions, n, LOW, 1.0 / H, DIMS, keys)
    counting_sort(keys, n, N_CELLS, cell_start, order)
    np.testing.assert_array_equal(order, np.arange(n))
    sums = PairSums(*(np.zeros(n) for _ in range(4)))
    lists = NeighbourLists(
        np.zeros((n, width), dtype=np.int32),
        np.zeros(n, dtype=np.int32),
        np.zeros((n, boundary_width), dtype=np.int32),
        np.zeros(n, dtype=np.int32),
    )
    grid = Grid(cell_start, LOW, 1.0 / H, DIMS)
    density_sums(positions, n, H, grid, groups, boundary, lists, sums)
    if width > 2:
        assert lists.fluid_count.max() <= width and lists.boundary_count.max() <= boundary_width, "lists too narrow"
    out = {name: np.zeros(n) for name in ("density", "pressure", "term", "volume", "water")}
    density_and_pressure(
        sums,
        n,
        H,
        MASS,
        P.rest_density,
        P.stiffness,
        MIN_GRADIENT_MOMENT,
        out["density"],
        out["pressure"],
        out["term"],
        out["volume"],
        out["water"],
    )
    return out, lists, grid


@pytest.mark.parametrize(
    ("seed", "overhang", "depth"), [(1, 0.0, 0.0), (2, 0.0, 0.0), (3, 0.5 * H, 0.0), (4, 0.0, 0.03)]
)
def test_density_pass_matches_oracle(seed, overhang, depth):
    # 150 particles in a 0.4 × 0.35 × 0.3 m box: ~ the rest density, so pressures are not all zero. With an
    # overhang some lie beyond the grid, clamped into its border cells, which the search must still treat right.
    # With a depth, the floor's surface lies that far above its layer, and particles between them (behind the
    # surface) must not read the floor.
    positions = sorted_cloud(150, seed, height=0.35, overhang=overhang)
    boundary = floor_boundary(depth)
    out, lists, _ = run_density(positions, boundary)
    neighbours, count, b_neighbours, b_count = lists
    rho, pressure, term, volume, near, near_b = reference.density(
        positions.T, boundary.positions.T, boundary.normals.T, boundary.masses, H, MASS, P.rest_density,
        P.stiffness, MIN_GRADIENT_MOMENT, depth,
    )  # fmt: skip
    behind = (positions[2] >= boundary.positions[2, 0]) & (positions[2] < boundary.positions[2, 0] + depth)
    if depth > 0.0:
        assert behind.any(), "some particles should lie between the layer and its surface"
        assert not any(near_b[i] for i in np.flatnonzero(behind)), "a particle behind the surface reads the wall"
    np.testing.assert_allclose(out["density"], rho, rtol=RTOL)
    np.testing.assert_allclose(out["pressure"], pressure, rtol=1e-7, atol=1e-6)
    np.testing.assert_allclose(out["term"], term, rtol=1e-7, atol=1e-15)
    np.testing.assert_allclose(out["volume"], volume, rtol=RTOL)
    assert np.any(pressure > 0.0) and np.any(pressure == 0.0)
    # The water's share alone (air drag reads it): the same sums without the floor.
    no_walls = (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
    water = reference.density(positions.T, *no_walls, H, MASS, P.rest_density, P.stiffness, MIN_GRADIENT_MOMENT)[0]
    np.testing.assert_allclose(out["water"], water, rtol=RTOL)
    assert np.any(out["water"] < out["density"])
    # Each pair is listed once, under its lower index.
    for i in range(positions.shape[1]):
        assert set(neighbours[i, : count[i]].tolist()) == {j for j in near[i] if j > i}
        assert set(b_neighbours[i, : b_count[i]].tolist()) == near_b[i]
    assert b_count.max() > 0


@pytest.mark.parametrize("groups", [1, 2, 5, 40])
def test_density_does_not_depend_on_the_parallel_grouping(groups):
    positions = sorted_cloud(200, 7, height=0.35)
    reference_out = run_density(positions, floor_boundary(), groups=1)[0]
    out = run_density(positions, floor_boundary(), groups=groups)[0]
    for name, values in out.items():
        np.testing.assert_array_equal(values, reference_out[name])


def test_colour_units_cover_every_particle_once_and_never_share_a_write():
    """Every particle is in exactly one unit; within a colour, no two units write the same (layer, row):
    a unit writes to its own layer and the next, its own rows and one row either side."""
    rng = np.random.default_rng(0)
    nx, ny, nz = 3, 7, 6
    cell_start = np.concatenate([[0], np.cumsum(rng.integers(0, 4, nx * ny * nz))])
    for groups in (1, 3, 8):
        covered = np.zeros(cell_start[-1], dtype=int)
        for colour in range(COLOURS):
            _, first, end, bounds = colour_units(cell_start, nx, ny, nz, colour, groups)
            assert bounds[0] == 0 and bounds[-1] == len(first) and np.all(np.diff(bounds) >= 0)
            writes = set()
            for a, b in zip(first, end, strict=True):
                covered[a:b] += 1
                # The cells whose particles the unit holds, and where those particles may write.
                cells = [k for k in range(nx * ny * nz) if a <= cell_start[k] < cell_start[k + 1] <= b]
                footprint = {
                    (k // (nx * ny) + dz, (k // nx) % ny + dy) for k in cells for dz in (0, 1) for dy in (-1, 0, 1)
                }
                assert not footprint & writes, f"colour {colour}: two units write the same row"
                writes |= footprint
        np.testing.assert_array_equal(covered, 1)


def test_wall_search_cells_are_those_within_h_of_a_boundary_particle():
    """A cell is searched for walls exactly when some boundary particle is closer than h to its box (border
    boxes reach beyond the grid, where clamped particles live): checked against every particle of a dense
    random cloud, so a skipped cell with a real wall neighbour would show."""
    rng = np.random.default_rng(2)
    points = LOW + rng.random((3, 3)) * (HIGH - LOW) * 1.1 - 0.02
    normals = np.tile([0.0, 0.0, 1.0], (len(points), 1))
    near = build_boundary(points, normals, P.rest_density, LOW, DIMS, H, 0.62).near
    cloud = LOW + rng.random((20_000, 3)) * (HIGH - LOW)
    keys = np.zeros(len(cloud), dtype=np.int64)
    assign_cells(*np.ascontiguousarray(cloud.T), len(cloud), LOW, 1.0 / H, DIMS, keys)
    reached = np.zeros(N_CELLS, dtype=bool)
    close = ((cloud[:, None, :] - points[None, :, :]) ** 2).sum(axis=2).min(axis=1) < H * H
    reached[keys[close]] = True
    assert np.all(near[reached] == 1), "a cell with a wall neighbour inside is skipped"
    assert 0 < near.sum() < N_CELLS
    # The criterion is the box's distance, finer than "a boundary particle in one of the 27 cells".
    boundary_keys = np.zeros(len(points), dtype=np.int64)
    assign_cells(*np.ascontiguousarray(points.T), len(points), LOW, 1.0 / H, DIMS, boundary_keys)
    occupied = np.zeros(N_CELLS, dtype=bool)
    occupied[boundary_keys] = True
    padded = np.pad(occupied.reshape(DIMS[::-1]), 1)
    neighbourhood = np.zeros(DIMS[::-1], dtype=bool)
    for dz, dy, dx in np.ndindex(3, 3, 3):
        neighbourhood |= padded[dz : dz + DIMS[2], dy : dy + DIMS[1], dx : dx + DIMS[0]]
    assert near[occupied].all() and not near[~neighbourhood.ravel()].any()
    assert near.sum() < neighbourhood.sum()


def test_density_pass_reports_overflowing_lists():
    positions = sorted_cloud(150, 4)
    count = run_density(positions, floor_boundary(), width=2, boundary_width=1)[1].fluid_count
    full_count = run_density(positions, floor_boundary())[1].fluid_count
    np.testing.assert_array_equal(count, full_count)
    assert count.max() > 2


@pytest.mark.parametrize("seed", [5, 6])
def test_pair_forces_and_surface_tension_match_oracle(seed):
    positions = sorted_cloud(150, seed, height=0.35)
    boundary = floor_boundary()
    out, lists, grid = run_density(positions, boundary)
    n = positions.shape[1]
    velocities = np.random.default_rng(seed).normal(0.0, 0.5, (3, n))
    pressure_acc, viscosity_acc, gradient, surface_acc = (np.zeros((3, n)) for _ in range(4))
    laplacian = np.zeros(n)
    surface_threshold = P.surface_threshold / H
    surface_tension_coefficient = 50.0  # N/m, far above water's, so that the term is well above rounding
    wall_viscosity = 3.0  # Pa·s, so that wall friction is exercised
    adhesion = 2.0  # m/s² per unit of boundary weight, so that the wall adhesion is exercised
    pair_forces(
        positions,
        velocities,
        out["density"],
        out["term"],
        out["volume"],
        n,
        H,
        MASS,
        P.rest_density,
        P.viscosity,
        wall_viscosity,
        adhesion,
        grid,
        3,
        boundary,
        lists,
        pressure_acc,
        viscosity_acc,
        gradient,
        laplacian,
        packed_pairs(n),
    )
    surface_tension(gradient, laplacian, out["density"], n, surface_tension_coefficient, surface_threshold,
                    surface_acc)  # fmt: skip
    near_b = np.zeros((n, boundary.count), dtype=bool)
    for i in range(n):
        near_b[i, lists.boundary[i, : lists.boundary_count[i]]] = True
    expected = reference.pair_accelerations(
        positions.T, velocities.T, out["density"], out["term"], out["volume"], boundary.positions.T,
        boundary.masses, near_b, P.rest_density, H, MASS, P.viscosity, wall_viscosity,
        surface_tension_coefficient, surface_threshold, boundary.normals.T, adhesion,
    )  # fmt: skip
    for got, want in zip((pressure_acc, viscosity_acc, surface_acc), expected, strict=True):
        scale = np.abs(want).max()
        assert scale > 0.0
        np.testing.assert_allclose(got.T, want, rtol=1e-7, atol=1e-9 * scale)
    assert np.any(np.linalg.norm(surface_acc, axis=0) == 0.0), "the threshold should leave interior particles"


def test_symplectic_euler_matches_oracle():
    rng = np.random.default_rng(8)
    n = 300
    x = np.ascontiguousarray(rng.random((3, n)))
    v = np.ascontiguousarray(rng.normal(0.0, 8.0, (3, n)))
    rho = rng.uniform(150.0, 1100.0, n)
    accelerations = [np.ascontiguousarray(rng.normal(0.0, 30.0, (3, n))) for _ in range(3)]
    airborne, bulk = 600.0, 1000.0
    new = np.zeros((3, n))
    magnitude = np.zeros(n)
    v_kernel = v.copy()
    dt = 2.5e-3
    symplectic_euler(
        x,
        v_kernel,
        rho,
        *accelerations,
        n,
        dt,
        P.gravity,
        P.terminal_speed,
        airborne,
        bulk,
        P.max_speed,
        new,
        magnitude,
    )
    want_x, want_v, want_a = reference.symplectic_euler(
        x.T, v.T, rho, sum(a.T for a in accelerations), dt, P.gravity, P.terminal_speed, airborne, bulk,
        P.max_speed,
    )  # fmt: skip
    np.testing.assert_allclose(new.T, want_x, rtol=1e-12)
    np.testing.assert_allclose(v_kernel.T, want_v, rtol=1e-12)
    np.testing.assert_allclose(magnitude, want_a, rtol=1e-12)
    assert np.linalg.norm(v_kernel, axis=0).max() <= P.max_speed * (1 + 1e-12)


@pytest.mark.parametrize("drops", [1, 3])
def test_free_fall_reaches_terminal_speed(drops):
    """A drop alone (ρ = its own kernel share, m W(0) = 196 kg/m³), or three merged into one spot, falls at
    the terminal speed once drag balances gravity: merged rain does not speed up towards free fall."""
    x = np.zeros((3, 1))
    v = np.zeros((3, 1))
    zero = np.zeros((3, 1))
    rho = np.array([drops * P.particle_mass * poly6(0.0, P.support_radius)])
    airborne = P.airborne_density_ratio * P.rest_density
    new, magnitude = np.zeros((3, 1)), np.zeros(1)
    for _ in range(4000):
        symplectic_euler(
            x,
            v,
            rho,
            zero,
            zero,
            zero,
            1,
            2.5e-3,
            P.gravity,
            P.terminal_speed,
            airborne,
            P.rest_density,
            P.max_speed,
            new,
            magnitude,
        )
    assert -v[2, 0] == pytest.approx(P.terminal_speed, rel=1e-3)


def random_scene(seed: int):
    rng = np.random.default_rng(seed)
    m = 40
    centres = rng.random((m, 3)) * [1.0, 1.0, 0.8] + [0.0, 0.0, 0.1]
    triangles = centres[:, None, :] + rng.normal(0.0, 0.15, (m, 3, 3))
    normals = rng.normal(size=(m, 3))
    normals[np.abs(normals[:, 2]) < 0.1, 2] = 1.0
    rows, kept = pack_triangles(triangles, None, "t")
    kinds = np.where(rng.random(len(rows)) < 0.2, rng.integers(0, 3, len(rows)), SOLID).astype(np.int32)
    return rows, kinds, triangles[kept]


@pytest.mark.parametrize("seed", [9, 10, 11])
def test_collide_matches_oracle(seed):
    rng = np.random.default_rng(seed)
    rows, kinds, corners = random_scene(seed)
    lo, hi = np.array([-0.1, -0.1, -0.2]), np.array([1.1, 1.1, 1.1])
    surfaces = build_surface_set(rows, kinds, lo, hi, 0.2)
    n = 2000
    x0 = np.ascontiguousarray((lo + rng.random((n, 3)) * (hi - lo)).T)
    v = np.ascontiguousarray(rng.normal(0.0, 6.0, (3, n)))
    dt = 0.02  # long steps, so that segments cross several triangles and bounce repeatedly
    x1 = x0 + v * dt
    zone_grid = np.array([[0, -1], [1, 0]], dtype=np.int32)
    zone_origin, inverse_cell = np.array([0.0, 0.0]), 2.0

    def zone_of(x, y):
        i, j = int(np.floor(x * inverse_cell)), int(np.floor(y * inverse_cell))
        return int(zone_grid[i, j]) if 0 <= i < 2 and 0 <= j < 2 else -1

    want_x, want_v, want_status = reference.collide(
        x0.T, x1.T, v.T, dt, corners, rows[:, 9:12], kinds, zone_of, 3, 2, lo, hi,
        P.restitution, P.friction, P.splash_speed, P.impact_friction, P.collision_offset, P.max_bounces,
    )  # fmt: skip
    status = np.zeros(n, dtype=np.int32)
    ground = GroundZones(zone_grid, zone_origin, inverse_cell, 2)
    collide(
        x0,
        x1,
        v,
        n,
        dt,
        surfaces,
        3,
        ground,
        lo,
        hi,
        P.restitution,
        P.friction,
        P.splash_speed,
        P.impact_friction,
        P.collision_offset,
        P.max_bounces,
        status,
    )
    np.testing.assert_array_equal(status, want_status)
    np.testing.assert_allclose(x1.T, want_x, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(v.T, want_v, rtol=1e-9, atol=1e-12)
    assert len(set(status.tolist())) >= 4, "the scene should exercise alive, sinks, zones and bounds"


def test_boundary_volumes_match_oracle():
    rng = np.random.default_rng(12)
    points = LOW + rng.random((120, 3)) * (HIGH - LOW)
    normals = rng.normal(size=(120, 3))
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    boundary = build_boundary(points, normals, P.rest_density, LOW, DIMS, H, 1.0)
    volume = np.zeros(boundary.count)
    everywhere = np.ones(N_CELLS, dtype=np.uint8)
    grid = Grid(boundary.cell_start, LOW, 1.0 / H, DIMS)
    boundary_volumes(
        boundary.positions,
        boundary.normals,
        boundary.count,
        grid,
        H,
        everywhere,
        np.zeros(0),
        boundary.cell_start,
        volume,
    )
    np.testing.assert_allclose(volume, reference.boundary_volumes(boundary.positions.T, boundary.normals.T, H),
                               rtol=1e-12)  # fmt: skip
    np.testing.assert_allclose(boundary.masses, P.rest_density * volume, rtol=1e-12)


def test_a_surface_change_rebuilds_the_boundary_as_from_scratch():
    """Adding, moving and removing plates over a floor recomputes V_b and the near cells only around the
    cells that changed, and copies the rest from the previous set: every array must still equal a rebuild
    from scratch, bit for bit. The low plate faces the floor's way, so floor particles in the cells beside
    it get new volumes; the high one, two layers up, makes cells whose near mark comes from the floor two
    cells from any change. A copy of either, where it is stale, would show."""
    s, dims = P.spacing, np.array([10, 10, 6])
    xs = np.arange(0.0, 1.0, s) + 0.01
    gx, gy = np.meshgrid(xs, xs, indexing="ij")
    floor = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, 0.02)], axis=1)

    def plate(x0, y0, z):
        ps = np.arange(0.0, 0.3, s)
        px, py = np.meshgrid(x0 + ps, y0 + ps, indexing="ij")
        return np.stack([px.ravel(), py.ravel(), np.full(px.size, z)], axis=1)

    revisions = [
        [floor],
        [floor, plate(0.33, 0.27, 0.07)],
        [floor, plate(0.33, 0.27, 0.07), plate(0.61, 0.52, 0.25)],
        [floor, plate(0.33 + 1e-12, 0.27, 0.07), plate(0.61, 0.52, 0.25)],
        [floor, plate(0.61, 0.52, 0.25)],
        [floor],
    ]
    previous = None
    for parts in revisions:
        points = np.concatenate(parts)
        normals = np.tile([0.0, 0.2, 1.0], (len(points), 1)) / np.hypot(0.2, 1.0)
        fresh = build_boundary(points, normals, P.rest_density, LOW, dims, H, 0.62)
        updated = build_boundary(points, normals, P.rest_density, LOW, dims, H, 0.62, previous)
        for field in ("positions", "normals", "masses", "volumes", "cell_start", "near"):
            np.testing.assert_array_equal(getattr(updated, field), getattr(fresh, field), err_msg=field)
        previous = updated
    # A set on another grid of as many cells is not reused: its cells are not these cells (copied, the
    # near marks of cells that hold the same particles in both would be wrong).
    other = build_boundary(floor, normals, P.rest_density, LOW, np.array([10, 5, 12]), H, 0.62)
    again = build_boundary(floor, normals, P.rest_density, LOW, dims, H, 0.62, other)
    for field in ("volumes", "near"):
        np.testing.assert_array_equal(getattr(again, field), getattr(fresh, field), err_msg=field)


def test_wall_samples_cover_every_triangle_within_a_spacing():
    """Boundary particles on triangles of every shape and size from a millimetre to half a metre: every
    corner is sampled, every sample lies on its triangle, and no point of any triangle is a spacing or more
    from a sample (a gap would let water press into the wall there unopposed)."""
    rng = np.random.default_rng(5)
    s = P.spacing
    count = 200
    corners = rng.random((count, 3, 3)) * rng.choice([0.001, 0.05, 0.2, 0.5], size=(count, 1, 1))
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    keep = np.linalg.norm(normals, axis=1) > 1e-9
    corners, normals = corners[keep], normals[keep]
    rows, _ = pack_triangles(corners, normals, "triangles")
    points, point_normals = sample_triangles(rows, s)
    for t, (a, b, c) in enumerate(corners):
        unit = normals[t] / np.linalg.norm(normals[t])
        mine = points[np.all(point_normals == rows[t, 9:12], axis=1)]
        mine = mine[np.abs((mine - a) @ unit) < 1e-12]
        # Barycentric coordinates of the samples: all on the triangle (within rounding).
        basis = np.stack([b - a, c - a], axis=1)
        uv = np.linalg.lstsq(basis, (mine - a).T, rcond=None)[0]
        assert uv.min() > -1e-9 and uv.sum(axis=0).max() < 1.0 + 1e-9, f"triangle {t}: a sample off it"
        for corner in (a, b, c):
            assert np.min(np.linalg.norm(mine - corner, axis=1)) < 1e-12, f"triangle {t}: a corner not sampled"
        u, v = rng.random((2, 50))
        flip = u + v > 1.0
        u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
        probes = a + u[:, None] * (b - a) + v[:, None] * (c - a)
        gaps = np.sqrt(((probes[:, None, :] - mine[None, :, :]) ** 2).sum(axis=2)).min(axis=1)
        assert gaps.max() < s, f"triangle {t}: a point {gaps.max():.4f} m from the nearest sample"
