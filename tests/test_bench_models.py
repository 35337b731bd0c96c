"""The model-goals table of `python -m cso_codegen bench --models`: before beside now."""

from __future__ import annotations

from cso_codegen.bench.models import GOALS, model_goals_table


def _figures(kB: float, speedup: float) -> dict:
    return {"dof": 6, "model_c_kB": kB, "gcc_s": 1.5,
            "batch": {"H": {"generated_us": 0.2, "pinocchio_us": 0.2 * speedup,
                            "speedup": speedup}},
            "single": {"H": {"generated_us": 0.5, "pinocchio_us": 0.7, "ratio": 0.5 / 0.7}},
            "agreement": {"H": 3e-15}, "ops": {"coriolis": 888, "inertia": 197}}


def test_table_puts_before_beside_now_with_the_goal():
    results = {"states": 10000, "goals": GOALS, "robots": {"ur5": _figures(184.3, 4.2)},
               "before": {"ur5": _figures(489.0, 2.1)}}
    rows = [" ".join(line.split()) for line in model_goals_table(results)]
    assert "ur5 model.c, kB 489 184 <= 200" in rows
    assert "ur5 batch H, speed-up vs Pinocchio 2.1 4.2 >= 3x" in rows
    assert "ur5 single H, us (Pinocchio) 0.500 0.500 <= 0.700" in rows
    assert "ur5 largest SX functions (ops): coriolis 888, inertia 197" in rows


def test_table_without_a_baseline_shows_dashes():
    results = {"states": 10, "goals": GOALS, "robots": {"a465": _figures(180.0, 3.5)}}
    rows = [" ".join(line.split()) for line in model_goals_table(results)]
    assert "a465 model.c, kB - 180 <= 200" in rows
