"""SPH parameters: every value in SI units, with the reason it was chosen.

The numbers follow from the game's world and its time budget (docs/sph.md):
the world is 8 × 8 × 6 m of 1 m cells, pipes have an inner radius of 0.2 m,
and 10 000 live particles must advance 30 frames per second on 2 cores. The
step is set by the CFL limit of the artificial sound speed, 0.4 h / c = 4 ms
(9 substeps per frame): every validation test passes at it.

* ``spacing`` 0.05 m: eight particles across a pipe's 0.4 m bore, so water in
  a pipe or catcher is resolved by several layers, while a full catcher
  (1 m × 1 m × 1 m) holds 8 000 particles, within the budget.
* ``support_ratio`` 2.0: h = 0.1 m holds about 33 neighbours in a settled
  fluid (the usual 30–40 for Müller-style SPH).
* ``stiffness`` k = c², see its field; what each value gave when measured is in docs/sph.md.
* ``max_speed`` bounds every particle's speed and so the CFL step; it is above
  free fall from the world's top (√(2 g · 6 m) ≈ 10.8 m/s), and rain is slowed
  by air drag to ``terminal_speed`` long before.

:meth:`SPHParams.time_step_limit` turns these into the step that the CFL
(sound and particle speed), force and viscosity criteria allow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

#: Exact boundaries an SPHParams field must lie in: name → (low, high, low inclusive, high inclusive).
_RANGES: dict[str, tuple[float, float, bool, bool]] = {
    "spacing": (1.0e-3, 1.0, False, True),
    "support_ratio": (1.5, 3.0, True, True),
    "rest_density": (1.0, 1.0e5, True, True),
    "stiffness": (1.0, 1.0e6, True, True),
    "viscosity": (0.0, 1.0e4, True, True),
    "wall_viscosity": (0.0, 1.0e4, True, True),
    "wall_adhesion": (0.0, 100.0, True, True),
    "surface_tension": (0.0, 10.0, True, True),
    "surface_threshold": (0.0, 1.0, True, True),
    "gravity": (0.0, 100.0, True, True),
    "terminal_speed": (0.1, 1.0e3, True, True),
    "airborne_density_ratio": (0.2, 1.0, False, False),
    "max_speed": (0.1, 1.0e3, True, True),
    "cfl_number": (0.0, 1.0, False, True),
    "force_number": (0.0, 1.0, False, True),
    "max_time_step": (1.0e-6, 0.1, True, True),
    "min_time_step": (1.0e-7, 0.1, True, True),
    "restitution": (0.0, 1.0, True, True),
    "friction": (0.0, 1.0, True, True),
    "splash_speed": (0.0, 100.0, True, True),
    "impact_friction": (0.0, 10.0, True, True),
    "collision_offset": (1.0e-9, 0.1, True, True),
    "max_bounces": (1, 64, True, True),
}


@dataclass(frozen=True)
class SPHParams:
    """Physical and numerical parameters of the fluid; rejected with ValueError when out of range."""

    #: Rest distance between particles (m); each particle stands for a cube of this edge.
    spacing: float = 0.05
    #: Kernel support radius over spacing (1); 2.0 gives ~33 neighbours.
    support_ratio: float = 2.0
    #: Rest density of water (kg/m³).
    rest_density: float = 1000.0
    #: k in p = k max(ρ − ρ0, 0) (Pa·m³/kg = m²/s²): the sound speed c = √k = 10 m/s sets the step 0.4 h / c
    #: = 4 ms (real water's 1 500 m/s would need 0.007 ms) and compresses pooled water by g·d / c² ≈ 10 % per
    #: metre of depth, which a catcher 1 m deep tolerates.
    stiffness: float = 100.0
    #: Dynamic viscosity μ (Pa·s), far above water's 1e-3: the artificial viscosity that damps the pressure
    #: noise of weakly compressible SPH (μ/ρ0 ≈ α h c / 10, α = 0.05) without slowing the dam break.
    viscosity: float = 5.0
    #: Viscosity μ_w (Pa·s) between the water and the walls (at rest), through the boundary particles. Off:
    #: walls are free-slip at this resolution, and ``friction`` takes a little tangential speed on each contact.
    wall_viscosity: float = 0.0
    #: Adhesion of water to the walls (m/s²): the pull toward a wall of a lone particle touching a flat one
    #: (averaged along it; 0.82–1.23 of it with the position over the boundary layer), fading to none
    #: 0.075 m off the surface (:func:`forces.pair_forces`). It stands for wetting, which holds a film on a
    #: convex surface (on a horizontal pipe it wraps around and drips from the underside) where a particle
    #: 5 cm across, free to slip, would be flung off tangentially. 0.7 g: at most 8.6 m/s² anywhere, below
    #: g, so no water hangs from a ceiling or the inside top of a pipe (docs/sph.md, "Rain on walls").
    wall_adhesion: float = 6.0
    #: Surface tension coefficient σ (N/m): that of water at 20 °C. At h = 0.1 m it barely matters
    #: (Bond number ~10³) but keeps lone surface particles from drifting off.
    surface_tension: float = 0.0728
    #: Threshold on |∇c| (1/m), as a fraction of 1/h, below which no surface tension is applied: inside
    #: the fluid ∇c is noise and its direction is meaningless (Müller 2003 §4.4).
    surface_threshold: float = 0.3
    #: Magnitude of gravity (m/s²), acting along −z.
    gravity: float = 9.81
    #: Speed at which air drag balances gravity on a free-falling particle (m/s); large raindrops
    #: fall at about 9 m/s.
    terminal_speed: float = 9.0
    #: Density up to which, as a fraction of ρ0, a particle counts as airborne (1): it gets the full air
    #: drag, which fades out linearly to none at ρ0, so bulk water falls undragged (a dam break is not
    #: slowed by air). A drop alone reads 0.2 ρ0 (its own kernel share) and three merged drops 0.6 ρ0:
    #: rain that merges on the way down still falls at the terminal speed, as real rain does (drops
    #: beyond ~5 mm break up), instead of speeding up to free fall and shortening every time step.
    airborne_density_ratio: float = 0.6
    #: Speed cap (m/s): velocities are clamped to it, which bounds the CFL step and every displacement.
    max_speed: float = 16.0
    #: CFL number λ (1): a step moves no particle, and no sound wave, more than λ·h.
    cfl_number: float = 0.4
    #: Force number (1): dt ≤ force_number · √(h / |a|max) (Monaghan 1992).
    force_number: float = 0.25
    #: Upper bound on the time step (s), whatever the CFL allows: the sound CFL step 0.4 h / c.
    max_time_step: float = 4.0e-3
    #: Floor on the time step (s), so that one violent splash cannot stall the game with thousands of
    #: substeps; below the force limit, the speed cap and continuous collisions still keep every particle
    #: finite and inside the walls.
    min_time_step: float = 2.5e-4
    #: Fraction of the normal speed kept on a bounce (1); water hardly bounces off a wall.
    restitution: float = 0.1
    #: Fraction of the tangential speed removed on a bounce (1); small, so that pooled water slides.
    friction: float = 0.02
    #: Normal speed (m/s) above which a particle striking a wall is a drop impact (it splashes into the wall's
    #: film), not water in contact: resting and flowing water presses on a wall at g·dt ≈ 0.04 m/s a step
    #: (plus its pressure noise, well under 1 m/s), while rain arrives at up to the terminal speed. Drops
    #: striking a surface faster than ~1 m/s spread into a lamella and lose most of their kinetic energy
    #: (Rein 1993; Josserand & Thoroddsen 2016).
    splash_speed: float = 1.0
    #: Coulomb coefficient (1) of an impact: tangential speed taken, up to all of it, per unit of normal
    #: impulse (1 + restitution) · (v_n − splash_speed) beyond the threshold. The drop merges with the slow
    #: film on the wall instead of keeping its tangential speed; 2 stops a drop on a facet tilted up to ~60°.
    impact_friction: float = 2.0
    #: Distance a bounced particle is placed off the surface along its normal (m); far above rounding
    #: (1e-15 m at 8 m) and far below the spacing.
    collision_offset: float = 1.0e-5
    #: Bounces handled per particle per step (1); beyond that the particle stops on the last surface.
    max_bounces: int = 4

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            low, high, low_in, high_in = _RANGES[f.name]
            if f.name == "max_bounces":
                if not isinstance(value, int) or isinstance(value, bool):
                    raise ValueError(f"SPHParams.max_bounces must be an int in [{low}, {high}], got {value!r}")
            elif not isinstance(value, int | float) or isinstance(value, bool):
                raise ValueError(f"SPHParams.{f.name} must be a number, got {value!r}")
            ok = math.isfinite(value) and (low < value or (low_in and value == low))
            ok = ok and (value < high or (high_in and value == high))
            if not ok:
                lb, hb = "[" if low_in else "(", "]" if high_in else ")"
                raise ValueError(f"SPHParams.{f.name} must be in {lb}{low}, {high}{hb}, got {value!r}")
        if self.min_time_step > self.max_time_step:
            raise ValueError(
                f"SPHParams.min_time_step must be in [1e-07, max_time_step = {self.max_time_step}], "
                f"got {self.min_time_step!r}"
            )

    @property
    def support_radius(self) -> float:
        """h (m)."""
        return self.spacing * self.support_ratio

    @property
    def particle_volume(self) -> float:
        """Volume each particle stands for (m³): spacing³."""
        return self.spacing**3

    @property
    def particle_mass(self) -> float:
        """Mass of each particle (kg): ρ0 · spacing³."""
        return self.rest_density * self.particle_volume

    @property
    def sound_speed(self) -> float:
        """c = √k (m/s): the speed of pressure waves in the weakly compressible fluid."""
        return math.sqrt(self.stiffness)

    def time_step_limit(self, max_speed: float, max_acceleration: float) -> float:
        """Largest stable step (s) for the given fastest particle (m/s) and largest acceleration (m/s²).

        dt = min(max_time_step, λ h / c, λ h / v, force_number √(h / a), 0.125 h² ρ0 / μ): the sound
        and particle CFL conditions, the force condition, and the explicit-diffusion limit; never below
        min_time_step.
        """
        h = self.support_radius
        limit = min(self.max_time_step, self.cfl_number * h / self.sound_speed)
        speed = min(max(max_speed, 0.0), self.max_speed)
        if speed > 0.0:
            limit = min(limit, self.cfl_number * h / speed)
        if max_acceleration > 0.0 and math.isfinite(max_acceleration):
            limit = min(limit, self.force_number * math.sqrt(h / max_acceleration))
        if self.viscosity > 0.0:
            limit = min(limit, 0.125 * h * h * self.rest_density / self.viscosity)
        return max(limit, self.min_time_step)
