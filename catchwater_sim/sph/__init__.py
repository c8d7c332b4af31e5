"""SPH water for Catchwater: a pure library (no ROS, no Rerun), numba kernels on structure-of-arrays data.

Physics after Müller, Charypar & Gross 2003: poly6 density and colour field, spiky-gradient
pressure from p = k max(ρ − ρ0, 0) in Monaghan's symmetric form, viscosity-Laplacian viscosity,
colour-field surface tension above a threshold, gravity and air drag on airborne particles; walls as
boundary particles (Akinci 2012) plus continuous collisions against one-sided triangles and the ground.
Every parameter, its unit and the reason for its value: :class:`SPHParams`.

Public API (SI units throughout; arrays are float64 unless stated)::

    fluid = Fluid(params=SPHParams(), bounds_min=(0, 0, 0), bounds_max=(8, 8, 6), capacity=20_000, seed=0)

    fluid.set_surfaces(triangles, normals)      # (M, 3, 3) m, (M, 3) towards the water side; one-sided
    fluid.set_sinks(triangles, sink_ids)        # (M, 3, 3) m, (M,) ints >= 0; remove + count crossings
    fluid.set_ground_zones(zone_grid, cell_size, origin=(0, 0))  # (gx, gy) ints: >= 0 zone id, < 0 solid
    fluid.set_ground_zones(None, 1.0)           # the whole ground solid again (the default)

    rain = fluid.add_box_emitter(low, high, velocity, particles_per_s=... | m3_per_s=...)   # -> id
    spout = fluid.add_disc_emitter(centre, direction, radius, speed, particles_per_s=... | m3_per_s=...)
    fluid.set_emitter_rate(rain, m3_per_s=0.002)
    fluid.remove_emitter(spout)
    fluid.add_particles(positions, velocities)  # (K, 3) each; counted as emitted; returns how many fit

    stats = fluid.step_frame(1 / 30)            # FrameStats: substeps, dt, alive, stage_ms, max_speed, ...
    fluid.positions, fluid.velocities           # (N, 3) read-only views of the live particles
    fluid.ids, fluid.densities, fluid.pressures # (N,) int64 ids stable for a particle's life; kg/m³; Pa
    fluid.ledger                                # Ledger: emitted, alive, absorbed{sink id}, delivered{zone id},
                                                #   out_of_bounds, refused (counts)
    fluid.take_sink_counts()                   # {sink id: particles absorbed since the last call}
    fluid.take_zone_counts()                   # {zone id: particles delivered since the last call}

Guarantees:

* Exact accounting: ``ledger.emitted == alive + Σ absorbed + Σ delivered + out_of_bounds + refused``
  after every step, as integers; a particle stands for ``params.particle_volume`` m³.
* No particle passes a solid triangle from its water side, at any speed up to ``params.max_speed``
  (velocities are clamped to it); replacing the surfaces keeps every particle in flight.
* A run is reproducible bit for bit from its seed and inputs, for any number of threads.
* Invalid arguments raise ValueError naming the argument and its allowed range; positions and
  velocities stay finite for any input the API accepts.

Modules: :mod:`params`, :mod:`kernels`, :mod:`grid` (counting-sort neighbour grid), :mod:`density`,
:mod:`forces`, :mod:`integrate`, :mod:`surfaces` and :mod:`collide` (triangles, bins, continuous
collisions), :mod:`boundary` (boundary particles), :mod:`emitters`, :mod:`ledger`, :mod:`fluid` (the
step loop), :mod:`reference` (NumPy oracles for the tests), :mod:`scenes` (test and benchmark shapes).
"""

from .fluid import Fluid, FrameStats
from .ledger import Ledger
from .params import SPHParams

__all__ = ["FrameStats", "Fluid", "Ledger", "SPHParams"]
