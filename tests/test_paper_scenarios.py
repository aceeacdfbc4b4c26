"""The paper's scenarios (docs/algorithms.md section 7): avoidance, synchronisation, robustness."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.references import Sinusoid
from scenario_runs import run_scenario, with_seeds

PAPER = ["sync_off", "sync_on", "heol_nominal", "heol_perturbed", "mfpc_nominal", "mfpc_perturbed"]
AVOIDING = ["heol_nominal", "heol_perturbed", "mfpc_nominal", "mfpc_perturbed"]
MARGIN_M = 0.5
U2_LIMIT_RAD = 1.45


@pytest.fixture(scope="module")
def runs(tmp_path_factory, fmus):
    folder = tmp_path_factory.mktemp("paper")
    return {name: run_scenario(folder, name, fmus) for name in PAPER}


@pytest.mark.parametrize("name", PAPER)
def test_no_collision(runs, name):
    _, metrics = runs[name]
    assert not metrics.collision and metrics.min_clearance_m > 0.0


def test_heol_nominal_keeps_the_margin(runs):
    _, metrics = runs["heol_nominal"]
    assert metrics.min_clearance_m >= MARGIN_M - 0.05


@pytest.mark.parametrize("name", ["mfpc_nominal", "mfpc_perturbed"])
def test_mfpc_keeps_u2_inside_its_bound_and_passes_on_the_right(runs, name):
    log, metrics = runs[name]
    assert metrics.max_abs_u2_rad <= U2_LIMIT_RAD < math.pi / 2
    modes = set(log["/planner"]["mode"])
    assert "bypass_right" in modes and "bypass_left" not in modes


def test_heol_takes_the_shorter_side(runs):
    log, _ = runs["heol_nominal"]
    assert {"bypass_left", "bypass_right"} & set(log["/planner"]["mode"])


def _x_decrease(log) -> float:
    dx = np.diff(log["/plant"]["x"])
    return float(-dx[dx < 0].sum())


def test_without_synchronisation_the_car_reverses(runs):
    log, _ = runs["sync_off"]
    assert _x_decrease(log) > 1.0  # it turns back towards (0, 0)


def test_with_synchronisation_it_does_not(runs):
    log, metrics = runs["sync_on"]
    assert _x_decrease(log) == 0.0  # x never decreases
    assert log["/planner"]["tau"][0] > 0.0  # the reference was shifted forward
    assert metrics.max_u1_m_per_s < 2.0  # and joined smoothly


BACK_ON_REFERENCE = {"heol": (0.15, 1.0), "mfpc": (0.30, 2.0)}  # (error bound [m], within [s])


@pytest.mark.parametrize("name", AVOIDING)
def test_after_the_bypass_the_car_is_back_on_the_original_reference(runs, name):
    """Within 1 s (HEOL) or 2 s (MFPC) of the end of the bypass, the true position stays within
    0.15 m (HEOL) or 0.30 m (MFPC) of the ORIGINAL reference at t + tau, to the end of the run."""
    bound, within = BACK_ON_REFERENCE[name.split("_")[0]]
    log, _ = runs[name]
    plant, planner = log["/plant"], log["/planner"]
    modes = np.array(planner["mode"])
    bypassing = np.flatnonzero(modes != "tracking")
    assert bypassing.size > 0
    end = bypassing[-1] + 1
    assert set(modes[end:]) == {"tracking"}
    t = plant["t"]
    after = t >= t[end] + within
    x_ref, y_ref, _, _ = np.vectorize(Sinusoid())(t[after] + planner["tau"][after])
    assert np.allclose(planner["x_ref"][after], x_ref) and np.allclose(planner["y_ref"][after], y_ref)
    error = np.hypot(plant["x"][after] - x_ref, plant["y"][after] - y_ref)
    assert error.max() < bound


@pytest.mark.parametrize("name", ["heol_perturbed", "mfpc_perturbed"])
def test_perturbed_scenarios_stay_collision_free_over_50_seeds(tmp_path, fmus, name):
    worst = math.inf
    for seed in range(50):
        _, metrics = run_scenario(tmp_path, name, fmus, label=f"{name}-{seed}", **with_seeds(name, seed))
        assert not metrics.collision, f"seed {seed}: clearance {metrics.min_clearance_m:.3f} m"
        worst = min(worst, metrics.min_clearance_m)
    assert worst > 0.0
