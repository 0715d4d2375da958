"""Fuzzy regulator (paper section 3.3): the paper's rule table, agreement with scikit-fuzzy's Mamdani control."""

from __future__ import annotations

import functools
import itertools
from typing import Any

import numpy as np
import pytest
import skfuzzy as fuzz
from skfuzzy import control as ctrl

from autoski.config import (
    ConfigError,
    FuzzyConfig,
    FuzzyRuleConfig,
    FuzzyTermConfig,
    FuzzyVariableConfig,
    from_mapping,
    to_mapping,
)
from control.fuzzy import FuzzyRegulator, FuzzyStatus

# scikit-fuzzy 0.5 passes np.maximum three positional arguments (numpy deprecation), not our concern
pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

DEFAULT = FuzzyConfig()


def reference(cfg: FuzzyConfig) -> Any:
    """The same system in scikit-fuzzy's control API (antecedent universes sampled every 0.01)."""
    ants = {}
    for v in cfg.inputs:
        u = np.linspace(v.lo, v.hi, round((v.hi - v.lo) / 0.01) + 1)
        a = ctrl.Antecedent(u, v.name)
        for t in v.terms:
            a[t.name] = fuzz.trapmf(u, list(t.points))
        ants[v.name] = a
    cons = {}
    for v in cfg.outputs:
        u = np.linspace(v.lo, v.hi, cfg.grid_points)
        c = ctrl.Consequent(u, v.name, defuzzify_method="centroid")
        for t in v.terms:
            c[t.name] = fuzz.trapmf(u, list(t.points))
        cons[v.name] = c
    rules = []
    for r in cfg.rules:
        when = [ants[w.split()[0]][w.split()[2]] for w in r.when]
        then = [cons[w.split()[0]][w.split()[2]] for w in r.then]
        rules.append(ctrl.Rule(functools.reduce(lambda x, y: x & y, when), then))
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))


def _random_inputs(cfg: FuzzyConfig, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    cols = []
    for name in FuzzyConfig.INPUT_NAMES:
        v = next(x for x in cfg.inputs if x.name == name)
        span = v.hi - v.lo
        cols.append(rng.uniform(v.lo - 0.1 * span, v.hi + 0.1 * span, n))   # some beyond the universe
    return np.column_stack(cols)


@pytest.mark.parametrize(
    ("index", "rate", "movement", "saturation", "trunk", "legs", "meaning"),
    [
        (0.9, 0.0, 0.0, 0.0, (-0.02, 0.02), (-0.02, 0.02), "stable: trunk back to zero, legs alone"),
        (0.7, 0.0, 0.0, 1.0, (-0.02, 0.02), (-0.02, 0.02), "stable though the torso could not help"),
        (0.3, 0.0, 0.0, 0.0, (0.98, 1.0), (-0.02, 0.02), "index < 0.5: torso toward stability"),
        (0.3, -2.0, 0.0, 0.0, (0.98, 1.0), (-0.02, 0.02), "falling: torso, full"),
        (0.3, 2.0, 0.0, 0.0, (0.45, 0.55), (-0.02, 0.02), "recovering: torso, half"),
        (0.3, 0.0, 0.0, 1.0, (0.98, 1.0), (0.98, 1.0), "torso saturated: legs reduce edging"),
        (0.3, -2.0, 5.0, 0.0, (0.98, 1.0), (0.15, 0.35), "falling in a turn transition: legs help a little"),
        (-0.5, 0.0, 0.0, 0.0, (0.98, 1.0), (0.98, 1.0), "ZMP outside: everything"),
        (0.9, -2.0, 5.0, 0.0, (0.15, 0.35), (-0.02, 0.02), "transition at a high index: a little torso"),
        (0.5, 0.0, 0.0, 0.0, (0.45, 0.55), (-0.02, 0.02), "on the 0.5 threshold: halfway"),
    ],
)
def test_paper_rule_table(index: float, rate: float, movement: float, saturation: float,
                          trunk: tuple[float, float], legs: tuple[float, float], meaning: str) -> None:
    out = FuzzyRegulator(DEFAULT).evaluate(index, rate, movement, saturation)
    assert out.status is FuzzyStatus.OK
    assert trunk[0] <= out.trunk <= trunk[1], meaning   # centroids of lone terms: 0, 0.5, 1 (to 1e-15)
    assert legs[0] <= out.legs <= legs[1], meaning


def test_trunk_authority_falls_through_the_threshold() -> None:
    reg = FuzzyRegulator(DEFAULT)
    values = [reg.evaluate(x, 0.0, 0.0, 0.0).trunk for x in np.linspace(0.1, 0.95, 40)]
    assert all(b <= a + 1e-12 for a, b in itertools.pairwise(values))
    assert values[0] > 0.98 and values[-1] < 0.02


def test_agrees_with_scikit_fuzzy() -> None:
    reg = FuzzyRegulator(DEFAULT)
    sim = reference(DEFAULT)
    x = _random_inputs(DEFAULT, 400, 1)
    batch = reg.evaluate_many(x)
    worst = 0.0
    for i, row in enumerate(x):
        for k, name in enumerate(FuzzyConfig.INPUT_NAMES):
            sim.input[name] = row[k]
        sim.compute()
        one = reg.evaluate(*row)
        worst = max(worst, abs(one.trunk - sim.output["trunk"]), abs(one.legs - sim.output["legs"]),
                    abs(batch[i, 0] - one.trunk), abs(batch[i, 1] - one.legs))
    assert worst < 0.01


def test_other_term_counts_and_rules_agree_with_scikit_fuzzy() -> None:
    """Membership functions and rules are data: a different system (2 and 4 output terms, asymmetric
    shapes, triangles, shoulders) evaluates like scikit-fuzzy too."""
    t = FuzzyTermConfig
    cfg = FuzzyConfig(
        inputs=(
            FuzzyVariableConfig("index", -1.0, 1.0, (t("bad", (-1.0, -1.0, 0.2, 0.7)),
                                                     t("good", (0.2, 0.9, 1.0, 1.0)))),
            FuzzyVariableConfig("index_rate", -2.0, 2.0, (t("down", (-2.0, -2.0, -1.0, 0.5)),
                                                          t("up", (-0.5, 1.0, 2.0, 2.0)))),
            FuzzyVariableConfig("movement", 0.0, 5.0, (t("any", (0.0, 0.0, 5.0, 5.0)),)),
            FuzzyVariableConfig("torso_saturation", 0.0, 1.0, (t("low", (0.0, 0.0, 0.3, 0.8)),
                                                                t("high", (0.3, 0.7, 1.0, 1.0)))),
        ),
        outputs=(
            FuzzyVariableConfig("trunk", -1.0, 2.0, (t("off", (-1.0, 0.0, 0.0, 0.6)), t("on", (0.3, 1.0, 1.0, 2.0)))),
            FuzzyVariableConfig("legs", 0.0, 1.0, (t("a", (0.0, 0.0, 0.1, 0.3)), t("b", (0.1, 0.3, 0.3, 0.6)),
                                                   t("c", (0.4, 0.6, 0.6, 0.9)), t("d", (0.7, 0.9, 1.0, 1.0)))),
        ),
        rules=(
            FuzzyRuleConfig(("index is good",), ("trunk is off", "legs is a")),
            FuzzyRuleConfig(("index is bad", "index_rate is down"), ("trunk is on", "legs is c")),
            FuzzyRuleConfig(("index is bad", "index_rate is up"), ("trunk is on", "legs is b")),
            FuzzyRuleConfig(("index is bad", "torso_saturation is high", "movement is any"), ("legs is d",)),
        ),
        grid_points=301,
    )
    cfg.validate()
    reg = FuzzyRegulator(cfg)
    sim = reference(cfg)
    x = _random_inputs(cfg, 200, 2)
    batch = reg.evaluate_many(x)
    for i, row in enumerate(x):
        for k, name in enumerate(FuzzyConfig.INPUT_NAMES):
            sim.input[name] = row[k]
        sim.compute()
        one = reg.evaluate(*row)
        assert one.trunk == pytest.approx(sim.output["trunk"], abs=0.01)
        assert one.legs == pytest.approx(sim.output["legs"], abs=0.01)
        assert batch[i] == pytest.approx([one.trunk, one.legs], abs=1e-12)


def test_no_rule_fired_is_reported() -> None:
    t = FuzzyTermConfig
    cfg = FuzzyConfig(rules=(FuzzyRuleConfig(("index is high",), ("trunk is zero", "legs is none")),))
    out = FuzzyRegulator(cfg).evaluate(-0.5, 0.0, 0.0, 0.0)
    assert out.status is FuzzyStatus.NO_RULE_FIRED and out.trunk == 0.0 and out.legs == 0.0
    assert t("x", (0.0, 0.0, 0.0, 1.0)).name == "x"


@pytest.mark.parametrize(
    ("patch", "key"),
    [
        ({"rules": [{"when": ["index is hgh"], "then": ["trunk is zero"]}]}, "rules[0].when"),
        ({"rules": [{"when": ["index is high"], "then": ["index is high"]}]}, "rules[0].then"),
        ({"rules": [{"when": [], "then": ["trunk is zero"]}]}, "rules[0].when"),
        ({"inputs": [{"name": "index", "lo": 0, "hi": 1, "terms": [{"name": "a", "points": [0, 0.5, 0.2, 1]}]}]},
         "inputs"),
        ({"outputs": [{"name": "trunk", "lo": 0, "hi": 1, "terms": [{"name": "a", "points": [0, 0, 1, 1]}]}]},
         "outputs"),
    ],
)
def test_invalid_fuzzy_config_names_the_key(patch: dict[str, Any], key: str) -> None:
    data = to_mapping(DEFAULT)
    data.update(patch)
    with pytest.raises(ConfigError) as err:
        from_mapping(FuzzyConfig, data, "config.yaml", prefix="controller.fuzzy")
    assert err.value.key.startswith(f"controller.fuzzy.{key}")


def test_default_fuzzy_config_round_trips_through_yaml_mapping() -> None:
    DEFAULT.validate()
    assert from_mapping(FuzzyConfig, to_mapping(DEFAULT), "x") == DEFAULT


def test_evaluate_split_reads_each_output_at_its_own_inputs() -> None:
    reg = FuzzyRegulator(DEFAULT)
    rng = np.random.default_rng(5)
    for row in _random_inputs(DEFAULT, 200, 6).reshape(100, 2, 4):
        a, b = tuple(float(x) for x in row[0]), tuple(float(x) for x in row[1])
        split = reg.evaluate_split(a, b)
        assert split.trunk == pytest.approx(reg.evaluate(*a).trunk, abs=1e-12)
        assert split.legs == pytest.approx(reg.evaluate(*b).legs, abs=1e-12)
    same = tuple(float(x) for x in rng.uniform(0.0, 1.0, 4))
    assert reg.evaluate_split(same, same) == reg.evaluate(*same)


def _loop_activations(reg: FuzzyRegulator, xs: tuple[float, ...], rules: list[tuple[tuple[int, ...], tuple[int, ...]]],
                      acts: list[float] | None = None) -> list[float]:
    """The Mamdani activations by the book, a loop over every input term and every rule (the reference)."""
    mu: list[float] = []
    for vi, lo, hi, terms in reg._in_vars:
        x = min(max(xs[vi], lo), hi)
        for a, b, c, d in terms:
            if x < a or x > d:
                mu.append(0.0)
            elif x < b:
                mu.append((x - a) / (b - a))
            elif x <= c:
                mu.append(1.0)
            else:
                mu.append((d - x) / (d - c))
    acts = [0.0] * reg._n_out_terms if acts is None else acts
    for ante, cons in rules:
        level = min([1.0, *(mu[i] for i in ante)])
        if level > 0.0:
            for j in cons:
                acts[j] = max(acts[j], level)
    return acts


def test_compiled_activations_are_the_loops_bit_for_bit() -> None:
    """The straight-line activations (every tick) equal the generic loop over the rules exactly, also on the
    terms' corners and outside the universes, and the split path equals two loop passes."""
    reg = FuzzyRegulator(DEFAULT)
    corners = sorted({p for v in DEFAULT.inputs for t in v.terms for p in t.points} | {-5.0, 5.0})
    rows = [tuple(float(x) for x in r) for r in _random_inputs(DEFAULT, 300, 11)]
    rows += [(c, c, abs(c), min(max(c, 0.0), 1.0)) for c in corners]
    trunk_rules, legs_rules = reg._rules_by_output
    for a, b in zip(rows, rows[1:] + rows[:1]):
        assert reg.activations(*a) == _loop_activations(reg, a, reg._rules)
        trunk_acts, legs_acts = reg._acts_by_output
        assert legs_acts(b, trunk_acts(a, None)) == _loop_activations(reg, b, legs_rules,
                                                                       _loop_activations(reg, a, trunk_rules))
