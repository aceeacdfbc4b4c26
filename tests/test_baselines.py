"""The baseline trackers behind the same planner: pure pursuit and nonlinear MPC."""

from __future__ import annotations

import pytest

from cosim.loop.scenario import Nmpc, PurePursuit, Simulation
from scenario_runs import run_scenario

MARGIN_M = 0.5


@pytest.mark.parametrize("controller", [PurePursuit(), Nmpc()], ids=["pure_pursuit", "nmpc"])
def test_each_baseline_completes_heol_nominal_geometry_without_collision(tmp_path, fmus, controller):
    log, metrics = run_scenario(tmp_path, "heol_nominal", fmus, label=controller.kind, controller=controller)
    assert not metrics.collision
    assert metrics.min_clearance_m >= MARGIN_M - 0.1
    modes = set(log["/planner"]["mode"])
    assert {"bypass_left", "bypass_right"} & modes and log["/planner"]["mode"][-1] == "tracking"
    assert metrics.rms_error_m < 0.1


def test_nmpc_reports_its_solve_time(tmp_path, fmus):
    log, _ = run_scenario(tmp_path, "heol_nominal", fmus, label="nmpc-time", controller=Nmpc(solve_every_steps=10),
                          simulation=Simulation(stop_time_s=2.0))
    solve = log["/controller"]["solve_ms"]
    assert (solve[::10] > 0).all() and (solve[1::10] == 0).all()  # a solve every 10 steps, none between
