"""The seeded backstepping goal set covers goals behind, beside and a few centimetres away with a large turn, within 3 m."""

from __future__ import annotations

import math

import pytest

from mobman.scenarios.backstepping_set import (
    DEFAULT_COUNT,
    DEFAULT_SEED,
    RADIUS_M,
    classify,
    generate_goals,
    time_bound_s,
)


def test_default_set_covers_the_hard_cases() -> None:
    """20 goals within 3 m, headings in (−π, π], at least 3 each behind, beside and near with |Δθ| ≥ 90°, and spread in heading."""
    goals = generate_goals(DEFAULT_SEED, DEFAULT_COUNT)
    assert len(goals) == 20 and [g.index for g in goals] == list(range(20))
    assert all(g.distance_m <= RADIUS_M + 1e-12 for g in goals)
    assert all(-math.pi < g.theta_rad <= math.pi for g in goals)
    classes = [classify(g) for g in goals]
    for name in ("behind", "beside", "near_large_heading", "far"):
        assert sum(name in c for c in classes) >= 3, name
    near = [g for g, c in zip(goals, classes) if "near_large_heading" in c]
    assert all(0.02 <= g.distance_m <= 0.05 and abs(g.theta_rad) >= math.pi / 2 for g in near)
    # headings both ways, goals on both sides, and some beyond 2 m
    assert (
        min(g.theta_rad for g in goals) < -math.pi / 2
        and max(g.theta_rad for g in goals) > math.pi / 2
    )
    assert any(g.y_m < -0.5 for g in goals) and any(g.y_m > 0.5 for g in goals)


def test_same_seed_same_set_other_seed_other_set() -> None:
    """The set is a function of its seed."""
    a, b, c = generate_goals(7), generate_goals(7), generate_goals(8)
    assert a == b
    assert a != c
    assert [g.kind for g in a] == [g.kind for g in c]  # the structure does not depend on the seed


@pytest.mark.parametrize("seed", range(10))
def test_every_seed_keeps_its_guarantees(seed: int) -> None:
    """Whatever the seed, the structured goals are where they claim to be."""
    for g in generate_goals(seed, 12):
        c = classify(g)
        if g.kind == "near":
            assert "near_large_heading" in c
        elif g.kind in ("behind", "beside"):
            assert g.kind in c
        assert g.distance_m <= RADIUS_M + 1e-12
        assert time_bound_s(g) >= 30.0


def test_count_too_small_is_refused() -> None:
    """A set that cannot hold the structured goals is refused."""
    with pytest.raises(ValueError):
        generate_goals(1, 8)
