"""Fuzzy regulator of the torso and legs, paper section 3.3: a Mamdani system whose membership functions and
rules are data (``control.config.FuzzyConfig``).

Paper rule: "At low radial forces, gravitational forces are dominant. In this case the stability index
is below 0.5 and the controller stabilizes the system with the slow torso movement ... When index is
above 0.5 the trunk will move to the zero position and the stability is provided with legs movement
only"; when the torso cannot compensate, "we have to use legs in order to stabilize the system".

Inputs, in this order: stability index (eq. 14), its rate (1/s), the skier's movement (|rate of the
radial acceleration|, m/s^3), torso saturation (0..1). Outputs: trunk authority, leg correction.

Inference: crisp inputs clipped to their universes, trapezoidal memberships, AND = min, implication =
min (clipping), aggregation = max, centroid defuzzification on a fixed grid of each output universe,
integrating the sampled aggregate as piecewise linear (the centroid scikit-fuzzy computes). Each rule list
is compiled once into straight-line Python (the memberships it reads, each rule's min, each consequent's
max: the loop's arithmetic, unrolled); the centroids (a few numpy calls on (terms x grid) arrays) are kept per
activation vector (the memberships mostly sit on their plateaus, so the same vector recurs tick after
tick); ``evaluate_many`` vectorises over a batch of inputs.
"""

from __future__ import annotations

from collections.abc import Callable
from enum import Enum
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from control.config import FuzzyConfig, FuzzyVariableConfig


class FuzzyStatus(Enum):
    OK = "ok"
    NO_RULE_FIRED = "no_rule_fired"  # an output's aggregate is empty: that output is 0 (no action)


class FuzzyOutput(NamedTuple):
    trunk: float
    legs: float
    status: FuzzyStatus


def _membership_array(x: NDArray[np.float64], a: float, b: float, c: float, d: float) -> NDArray[np.float64]:
    rise = (x - a) / (b - a) if b > a else np.where(x >= a, 1.0, 0.0)
    fall = (d - x) / (d - c) if d > c else np.where(x <= d, 1.0, 0.0)
    out: NDArray[np.float64] = np.clip(np.minimum(rise, fall), 0.0, 1.0)
    return out


def _by_name(variables: tuple[FuzzyVariableConfig, ...], names: tuple[str, ...]) -> list[FuzzyVariableConfig]:
    table = {v.name: v for v in variables}
    return [table[n] for n in names]


ActivationFn = Callable[[tuple[float, float, float, float], "list[float] | None"], list[float]]


def _compile_activations(in_vars: list[tuple[int, float, float, list[tuple[float, float, float, float]]]],
                         rules: list[tuple[tuple[int, ...], tuple[int, ...]]], n_out_terms: int) -> ActivationFn:
    """The activations of one rule list's output terms as a straight-line function of the crisp inputs (``acts``:
    the activations to raise, or None for zeros): each input clipped to its universe, each membership a rule
    reads (the trapezoid of ``_membership_array``, one value), each rule's min over its clauses and each
    consequent's max, unrolled (tests/control/test_control_fuzzy.py checks it against the loop over the rules,
    bit for bit)."""
    used = sorted({i for ante, _ in rules for i in ante})
    lines = ["def activations(xs, acts):"]
    k = 0
    for vi, lo, hi, terms in in_vars:
        ids = [k + t for t in range(len(terms)) if k + t in used]
        if ids:
            lines.append(f"    x = xs[{vi}]")
            lines.append(f"    x = {lo!r} if x < {lo!r} else ({hi!r} if x > {hi!r} else x)")
        for i in ids:
            a, b, c, d = terms[i - k]
            lines += [f"    if x < {a!r} or x > {d!r}:", f"        m{i} = 0.0",
                      f"    elif x < {b!r}:", f"        m{i} = (x - {a!r}) / ({b!r} - {a!r})",
                      f"    elif x <= {c!r}:", f"        m{i} = 1.0",
                      "    else:", f"        m{i} = ({d!r} - x) / ({d!r} - {c!r})"]
        k += len(terms)
    lines += ["    if acts is None:", f"        acts = [0.0] * {n_out_terms}"]
    for ante, cons in rules:
        lines.append("    level = 1.0")
        lines += [f"    if m{i} < level:\n        level = m{i}" for i in ante]
        lines.append("    if level > 0.0:")
        lines += [f"        if level > acts[{j}]:\n            acts[{j}] = level" for j in cons]
    lines.append("    return acts")
    namespace: dict[str, Any] = {}
    exec("\n".join(lines), namespace)  # generated from the validated config's numbers
    fn: ActivationFn = namespace["activations"]
    return fn


class FuzzyRegulator:
    """Mamdani evaluation of ``FuzzyConfig`` (validated: the config's ``validate`` runs here)."""

    def __init__(self, cfg: FuzzyConfig) -> None:
        cfg.validate()
        self.config = cfg
        self._inputs = _by_name(cfg.inputs, FuzzyConfig.INPUT_NAMES)
        self._outputs = _by_name(cfg.outputs, FuzzyConfig.OUTPUT_NAMES)
        # flat term tables
        in_index: dict[tuple[str, str], int] = {}
        self._in_terms: list[tuple[int, float, float, float, float]] = []
        for vi, var in enumerate(self._inputs):
            for t in var.terms:
                in_index[(var.name, t.name)] = len(self._in_terms)
                self._in_terms.append((vi, *t.points))
        out_index: dict[tuple[str, str], int] = {}
        g = cfg.grid_points
        t_max = max(len(v.terms) for v in self._outputs)
        n_out = len(self._outputs)
        # output terms sampled on their grids, padded with empty rows to (outputs, t_max, grid)
        self._mf = np.zeros((n_out, t_max, g))
        # linear weights on the sampled aggregate y: [area, moment] / h of the piecewise-linear set,
        #   area = sum y - (y_0 + y_n)/2,  moment = sum x y - (x_0 y_0 + x_n y_n)/2 - h (y_n - y_0)/6
        self._w = np.zeros((n_out, g, 2))
        self._grid = np.zeros((n_out, g))
        for o, var in enumerate(self._outputs):
            grid = np.linspace(var.lo, var.hi, g)
            h = float(grid[1] - grid[0])
            self._grid[o] = grid
            for ti, t in enumerate(var.terms):
                out_index[(var.name, t.name)] = o * t_max + ti
                self._mf[o, ti] = _membership_array(grid, *t.points)
            self._w[o, :, 0] = 1.0
            self._w[o, 0, 0] = self._w[o, -1, 0] = 0.5
            self._w[o, :, 1] = grid
            self._w[o, 0, 1] = 0.5 * grid[0] + h / 6.0
            self._w[o, -1, 1] = 0.5 * grid[-1] - h / 6.0
        self._n_out_terms = n_out * t_max
        self._shape = (n_out, t_max, 1)
        self._buf = np.empty_like(self._mf)
        # compiled rules
        self._rules: list[tuple[tuple[int, ...], tuple[int, ...]]] = []
        for rule in cfg.rules:
            ante = tuple(in_index[(w.split()[0], w.split()[2])] for w in rule.when)
            cons = tuple(out_index[(w.split()[0], w.split()[2])] for w in rule.then)
            self._rules.append((ante, cons))
        self._lo = [v.lo for v in self._inputs]
        self._hi = [v.hi for v in self._inputs]
        self._in_vars = [(vi, v.lo, v.hi, [t.points for t in v.terms]) for vi, v in enumerate(self._inputs)]
        # the rules that set each output's terms (a rule concluding on both outputs is in both lists, each
        # keeping only its own output's consequents): ``evaluate_split`` evaluates each list at its inputs
        self._rules_by_output = [
            [(ante, tuple(j for j in cons if o * t_max <= j < (o + 1) * t_max)) for ante, cons in self._rules
             if any(o * t_max <= j < (o + 1) * t_max for j in cons)]
            for o in range(n_out)]
        # centroids by activation vector: within a tick's regime the memberships sit on their plateaus
        # (mostly 0 or 1) and the same vector comes back tick after tick (469 distinct in a 30 s run)
        self._centroids: dict[tuple[float, ...], FuzzyOutput] = {}
        # each rule list compiled to straight-line Python (``_compile_activations``)
        self._acts_all = _compile_activations(self._in_vars, self._rules, self._n_out_terms)
        self._acts_by_output = [_compile_activations(self._in_vars, rules, self._n_out_terms)
                                for rules in self._rules_by_output]

    # ---- scalar path (one control tick) ---------------------------------------------------------
    def activations(self, index: float, index_rate_1ps: float, movement_mps3: float,
                    torso_saturation: float) -> list[float]:
        """Activation of every output term (flat, in config order): max over rules of min over clauses."""
        return self._acts_all((index, index_rate_1ps, movement_mps3, torso_saturation), None)

    def evaluate(self, index: float, index_rate_1ps: float, movement_mps3: float,
                 torso_saturation: float) -> FuzzyOutput:
        """Crisp outputs (trunk, legs): centroids of the aggregated, clipped output sets."""
        return self._defuzzify(self.activations(index, index_rate_1ps, movement_mps3, torso_saturation))

    def evaluate_split(self, trunk_inputs: tuple[float, float, float, float],
                       legs_inputs: tuple[float, float, float, float]) -> FuzzyOutput:
        """The trunk output at ``trunk_inputs`` and the legs output at ``legs_inputs`` (same rules, one pass).

        Equal to ``evaluate(*trunk_inputs).trunk`` and ``evaluate(*legs_inputs).legs``: each output's
        aggregate only depends on its own terms' activations.
        """
        if legs_inputs == trunk_inputs:
            return self._defuzzify(self._acts_all(trunk_inputs, None))
        trunk_acts, legs_acts = self._acts_by_output
        return self._defuzzify(legs_acts(legs_inputs, trunk_acts(trunk_inputs, None)))

    def _defuzzify(self, activations: list[float]) -> FuzzyOutput:
        key = tuple(activations)
        cached = self._centroids.get(key)
        if cached is not None:
            return cached
        if len(self._centroids) >= 4096:
            self._centroids.clear()
        out = self._centroid(activations)
        self._centroids[key] = out
        return out

    def _centroid(self, activations: list[float]) -> FuzzyOutput:
        acts = np.array(activations)
        np.minimum(acts.reshape(self._shape), self._mf, out=self._buf)
        agg = self._buf.max(axis=1)                                   # (outputs, grid)
        sums: list[list[list[float]]] = np.matmul(agg[:, None, :], self._w).tolist()
        (area_t, moment_t), = sums[0]
        (area_l, moment_l), = sums[1]
        status = FuzzyStatus.OK
        if area_t <= 0.0 or area_l <= 0.0:
            status = FuzzyStatus.NO_RULE_FIRED
        return FuzzyOutput(moment_t / area_t if area_t > 0.0 else 0.0,
                           moment_l / area_l if area_l > 0.0 else 0.0, status)

    # ---- batch path (analysis, tests) -----------------------------------------------------------
    def evaluate_many(self, inputs: NDArray[np.float64]) -> NDArray[np.float64]:
        """(N, 4) inputs -> (N, 2) outputs (trunk, legs); an output with no rule fired is 0."""
        x = np.clip(np.asarray(inputs, dtype=np.float64), self._lo, self._hi)
        n = x.shape[0]
        mu = np.stack([_membership_array(x[:, vi], a, b, c, d) for vi, a, b, c, d in self._in_terms], axis=1)
        acts = np.zeros((n, self._n_out_terms))
        for ante, cons in self._rules:
            level = np.min(mu[:, list(ante)], axis=1)
            for j in cons:
                np.maximum(acts[:, j], level, out=acts[:, j])
        n_out, t_max, _ = self._mf.shape
        clipped = np.minimum(acts.reshape(n, n_out, t_max, 1), self._mf[None])   # (N, outputs, terms, grid)
        agg = clipped.max(axis=2)                                                # (N, outputs, grid)
        sums = np.einsum("nog,ogk->nok", agg, self._w)
        area = sums[:, :, 0]
        out: NDArray[np.float64] = np.where(area > 0.0, sums[:, :, 1] / np.where(area > 0.0, area, 1.0), 0.0)
        return out
