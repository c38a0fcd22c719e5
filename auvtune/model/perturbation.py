"""Perturbed vehicles: the coefficient scheme of ``auvtune robust`` and of robust tuning.

Each sample multiplies every hydrodynamic and fin coefficient of :data:`PERTURBED` by an
independent factor drawn uniformly from ``[1 - spread, 1 + spread]`` by a seeded
generator; factors are drawn row by row, one row of ``len(PERTURBED)`` per vehicle, so the
same seed and spread give the same vehicles wherever they are drawn.
"""

from __future__ import annotations

import warnings

import numpy as np

from auvtune.model.vehicle import Vehicle

__all__ = ["PERTURBED", "draw_factors", "perturbation_seed", "perturbed_vehicle"]

PERTURBED = (
    "hull.mass", "hull.I_x", "hull.I_y", "hull.I_z", "hull.z_gb",
    "hull.X_udot", "hull.Y_vdot", "hull.Z_wdot", "hull.K_pdot", "hull.M_qdot", "hull.N_rdot",
    "hull.X_u", "hull.K_p", "hull.Y_v", "hull.N_r", "hull.Z_w", "hull.M_q",
    "caudal_fin.mass", "caudal_fin.inertia", "caudal_fin.pivot_offset",
    "caudal_fin.thrust_gain", "caudal_fin.roll_moment_gain",
)

# mixed with a run's seed so that its vehicles are not the stream of its GA or its waves
_PERTURBATION_STREAM = 0x726F62  # "rob"


def perturbation_seed(run_seed: int) -> int:
    """The seed of a tuning run's perturbed vehicles, derived from the run's seed.

    A function of the run's seed alone (NumPy's ``SeedSequence`` of the seed and a fixed
    stream number), in ``[0, 2**63)`` like every seed auvtune records.
    """
    sequence = np.random.SeedSequence([int(run_seed), _PERTURBATION_STREAM])
    return int(sequence.generate_state(1, np.uint64)[0] >> np.uint64(1))


def draw_factors(samples: int, spread: float, seed: int) -> np.ndarray:
    """Factors ``(samples, len(PERTURBED))``, uniform in ``[1 - spread, 1 + spread]``."""
    rng = np.random.default_rng(seed)
    return rng.uniform(1 - spread, 1 + spread, size=(samples, len(PERTURBED)))


def perturbed_vehicle(nominal: Vehicle, factors: np.ndarray) -> Vehicle:
    """``nominal`` with each coefficient of :data:`PERTURBED` times its factor."""
    overrides = {}
    for key, factor in zip(PERTURBED, factors, strict=True):
        section, name = key.split(".")
        overrides[key] = getattr(getattr(nominal, section), name) * factor
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return nominal.with_overrides(overrides)
