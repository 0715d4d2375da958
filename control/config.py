"""The stability controller's config sections: ``controller`` (torso mode, edging, joint reference limits,
filters) and ``controller.fuzzy``, the fuzzy regulator of paper section 3.3 as data (membership functions and
Mamdani rules; ``FuzzyTermConfig``, ``FuzzyVariableConfig``, ``FuzzyRuleConfig``).

The control layer owns these records (DESIGN.md sections 2 and 5; the key names are the config file's). The
default rules are the paper's (section 3.3): index below 0.5, slow torso motion toward stability; above 0.5,
the trunk returns to zero and the legs keep stability; torso saturated, the legs reduce edging.
"""

from __future__ import annotations

import typing
from dataclasses import dataclass
from typing import Literal

from autoski.foundation.schema import ConfigError, fld, section


@dataclass(frozen=True)
class FuzzyTermConfig:
    """One membership function: the trapezoid (a, b, c, d), a <= b <= c <= d, a < d.

    Membership rises from 0 at a to 1 at b, stays 1 up to c, falls to 0 at d; a triangle has b == c, a
    shoulder at the universe's edge has a == b (left) or c == d (right).
    """

    name: str = fld("", doc="term label used by the rules")
    points: tuple[float, float, float, float] = fld((0.0, 0.0, 0.0, 1.0), doc="trapezoid corners a, b, c, d")


@dataclass(frozen=True)
class FuzzyVariableConfig:
    """A fuzzy input or output: its universe [lo, hi] (crisp inputs are clipped to it) and its terms."""

    name: str = fld("", doc="variable name used by the rules")
    lo: float = fld(0.0, doc="universe lower bound")
    hi: float = fld(1.0, doc="universe upper bound")
    terms: tuple[FuzzyTermConfig, ...] = fld((), doc="membership functions")

    def validate(self) -> None:
        if not self.name.isidentifier():
            raise ConfigError("", "name", f"{self.name!r} is not an identifier")
        if not self.hi > self.lo:
            raise ConfigError("", "hi", f"{self.hi:g} must exceed lo {self.lo:g}")
        if not self.terms:
            raise ConfigError("", "terms", "at least one term is needed")
        names = [t.name for t in self.terms]
        for i, term in enumerate(self.terms):
            a, b, c, d = term.points
            if not term.name.isidentifier() or names.count(term.name) > 1:
                raise ConfigError("", f"terms[{i}].name", f"{term.name!r} must be a unique identifier")
            if not (self.lo <= a <= b <= c <= d <= self.hi and a < d):
                raise ConfigError("", f"terms[{i}].points", f"{list(term.points)} must satisfy lo <= a <= b "
                                  f"<= c <= d <= hi with a < d (universe [{self.lo:g}, {self.hi:g}])")


@dataclass(frozen=True)
class FuzzyRuleConfig:
    """One Mamdani rule: every ``when`` clause must hold (min), then each ``then`` clause is clipped to it."""

    when: tuple[str, ...] = fld((), doc='antecedent clauses "input is term", combined with AND (min)')
    then: tuple[str, ...] = fld((), doc='consequent clauses "output is term"')


def _tri(name: str, a: float, b: float, c: float) -> FuzzyTermConfig:
    return FuzzyTermConfig(name, (a, b, b, c))


def _trap(name: str, a: float, b: float, c: float, d: float) -> FuzzyTermConfig:
    return FuzzyTermConfig(name, (a, b, c, d))


@dataclass(frozen=True)
class FuzzyConfig:
    """The fuzzy regulator of paper section 3.3: membership functions and rules are data.

    Inputs (names fixed, the controller feeds them): ``index`` (stability index, eq. 14), ``index_rate``
    (its rate, 1/s), ``movement`` (|rate of the radial acceleration|, m/s^3), ``torso_saturation``
    (the balancing trunk lean as a fraction of the allowed range: 1, the torso alone cannot centre the ZMP;
    a locked torso counts as 1). Outputs: ``trunk`` (authority of the torso: 0 trunk back to zero, 1 trunk
    to the balancing lean) and ``legs`` (edging reduction, fraction of ``edging_correction_max_deg``);
    both are clipped to [0, 1].
    Paper rule: index below 0.5, slow torso motion toward stability; above 0.5, trunk returns to zero
    and the legs keep stability; torso saturated, the legs reduce edging.
    """

    INPUT_NAMES: typing.ClassVar[tuple[str, ...]] = ("index", "index_rate", "movement", "torso_saturation")
    OUTPUT_NAMES: typing.ClassVar[tuple[str, ...]] = ("trunk", "legs")

    inputs: tuple[FuzzyVariableConfig, ...] = fld((
        FuzzyVariableConfig("index", -1.0, 1.0, (_trap("critical", -1.0, -1.0, -0.1, 0.1),
                                                 _trap("low", -0.1, 0.1, 0.4, 0.6),
                                                 _trap("high", 0.4, 0.6, 1.0, 1.0))),
        FuzzyVariableConfig("index_rate", -4.0, 4.0, (_trap("falling", -4.0, -4.0, -0.8, 0.0),
                                                      _tri("steady", -0.8, 0.0, 0.8),
                                                      _trap("rising", 0.0, 0.8, 4.0, 4.0))),
        FuzzyVariableConfig("movement", 0.0, 10.0, (_trap("steady", 0.0, 0.0, 0.5, 2.0),
                                                    _trap("transition", 0.5, 2.0, 10.0, 10.0))),
        FuzzyVariableConfig("torso_saturation", 0.0, 1.0, (_trap("free", 0.0, 0.0, 0.8, 1.0),
                                                           _trap("saturated", 0.8, 1.0, 1.0, 1.0))),
    ), doc="input variables (names fixed)")
    outputs: tuple[FuzzyVariableConfig, ...] = fld((
        FuzzyVariableConfig("trunk", -0.5, 1.5, (_tri("zero", -0.5, 0.0, 0.5), _tri("half", 0.0, 0.5, 1.0),
                                                 _tri("full", 0.5, 1.0, 1.5))),
        FuzzyVariableConfig("legs", -0.5, 1.5, (_tri("none", -0.5, 0.0, 0.5), _tri("some", 0.0, 0.5, 1.0),
                                                _tri("strong", 0.5, 1.0, 1.5))),
    ), doc="output variables (names fixed); universes reach past [0, 1]: a lone term's centroid is its peak")
    rules: tuple[FuzzyRuleConfig, ...] = fld((
        FuzzyRuleConfig(("index is high",), ("trunk is zero", "legs is none")),
        FuzzyRuleConfig(("index is low", "index_rate is falling"), ("trunk is full",)),
        FuzzyRuleConfig(("index is low", "index_rate is steady"), ("trunk is full",)),
        FuzzyRuleConfig(("index is low", "index_rate is rising"), ("trunk is half",)),
        FuzzyRuleConfig(("index is high", "index_rate is falling", "movement is transition"),
                        ("trunk is half",)),
        FuzzyRuleConfig(("index is low", "torso_saturation is free"), ("legs is none",)),
        FuzzyRuleConfig(("index is low", "torso_saturation is saturated"), ("legs is strong",)),
        FuzzyRuleConfig(("index is low", "index_rate is falling", "movement is transition"),
                        ("legs is some",)),
        FuzzyRuleConfig(("index is critical",), ("trunk is full", "legs is strong")),
    ), doc="Mamdani rules (min AND, min implication, max aggregation)")
    grid_points: int = fld(201, lo=11, hi=10001,
                           doc="samples of each output universe (centroid defuzzification)")

    def validate(self) -> None:
        for key, variables, expected in (("inputs", self.inputs, self.INPUT_NAMES),
                                         ("outputs", self.outputs, self.OUTPUT_NAMES)):
            names = [v.name for v in variables]
            if sorted(names) != sorted(expected):
                raise ConfigError("", key, f"names {names} must be exactly {list(expected)}")
            for i, var in enumerate(variables):
                try:
                    var.validate()
                except ConfigError as exc:
                    raise ConfigError("", f"{key}[{i}].{exc.key}", exc.reason) from None
        terms_in = {v.name: {t.name for t in v.terms} for v in self.inputs}
        terms_out = {v.name: {t.name for t in v.terms} for v in self.outputs}
        if not self.rules:
            raise ConfigError("", "rules", "at least one rule is needed")
        for i, rule in enumerate(self.rules):
            for part, clauses, terms in (("when", rule.when, terms_in), ("then", rule.then, terms_out)):
                if not clauses:
                    raise ConfigError("", f"rules[{i}].{part}", "needs at least one clause")
                for clause in clauses:
                    words = clause.split()
                    if len(words) != 3 or words[1] != "is" or words[2] not in terms.get(words[0], ()):
                        allowed = "; ".join(f"{k}: {'|'.join(sorted(v))}" for k, v in terms.items())
                        raise ConfigError("", f"rules[{i}].{part}", f"{clause!r} is not 'variable is term' "
                                          f"({allowed})")


@dataclass(frozen=True)
class ControllerConfig:
    """The stability controller (control/, paper section 3; DESIGN.md section 5)."""

    torso: Literal["locked", "controlled"] = fld("controlled", doc="trunk held at zero, or fuzzy-controlled")
    max_edging_deg: float = fld(35.0, lo=1.0, hi=60.0, unit="deg")
    leg_speed_mps: float = fld(0.10, lo=0.001, hi=5.0, unit="m/s",
                               doc="leg reference speed limit (capped at robot.leg_speed_limit_mps)")
    leg_accel_mps2: float = fld(0.15, lo=0.01, hi=100.0, unit="m/s^2",
                                doc="leg reference acceleration limit (1 m/s^2 moves the ZMP about 0.1 m)")
    leg_jerk_mps3: float = fld(1.0, lo=0.01, hi=1.0e4, unit="m/s^3", doc="leg reference jerk limit")
    trunk_speed_radps: float = fld(1.0, lo=0.01, hi=50.0, unit="rad/s",
                                   doc="slow torso motion (capped at robot.trunk_speed_limit_radps)")
    trunk_accel_radps2: float = fld(3.0, lo=0.01, hi=1000.0, unit="rad/s^2",
                                    doc="trunk reference acceleration limit (its reaction moves the ZMP)")
    trunk_omega_radps: float = fld(4.0, lo=0.1, hi=100.0, unit="rad/s",
                                   doc="the trunk reference follows its target as a critically damped second-order "
                                       "system of this natural frequency (within the rate/accel/jerk limits)")
    trunk_jerk_radps3: float = fld(30.0, lo=0.01, hi=1.0e5, unit="rad/s^3", doc="trunk reference jerk limit")
    trunk_preview_s: float = fld(0.7, lo=0.0, hi=5.0, unit="s",
                                 doc="the trunk balances the state the legs reach this much later (their reference "
                                     "at its rate, up to the target): about the trunk's own response time")
    trunk_release_s: float = fld(1.0, lo=0.0, hi=10.0, unit="s",
                                 doc="the fuzzy trunk authority falls from 1 to 0 no faster than over this time")
    trunk_max_deg: float = fld(30.0, lo=0.0, hi=90.0, unit="deg",
                               doc="trunk lean the regulator may use (capped at robot.trunk_range_deg)")
    edging_correction_max_deg: float = fld(8.0, lo=0.0, hi=60.0, unit="deg",
                                           doc="edging the legs remove at full fuzzy leg output")
    edging_curvature_tolerance: float = fld(0.10, lo=0.0, hi=0.5,
                                            doc="in Howe's region the edging may carve up to this fraction "
                                                "tighter than commanded to balance the turn (0: least edging)")
    edge_contact_deg: float = fld(1.2, lo=0.01, hi=10.0, unit="deg",
                                  doc="edging over which a flat ski rolls onto its low edge (support region)")
    edging_index_floor: float = fld(0.25, lo=-1.0, hi=0.99,
                                    doc="standing-still stability index the edging target keeps at the "
                                        "current speed (inner side); -1 disables the cap")
    rate_filter_tau_s: float = fld(0.05, lo=0.0, hi=5.0, unit="s",
                                   doc="low-pass of the stability-index rate and of the radial jerk")
    accel_filter_tau_s: float = fld(0.03, lo=0.0, hi=5.0, unit="s",
                                    doc="low-pass of the joint accelerations estimated from measured rates")
    edging_mismatch_deg: float = fld(4.0, lo=0.1, hi=90.0, unit="deg",
                                     doc="base roll vs leg kinematics beyond which a ski is off the snow")
    roll_compliance_tau_s: float = fld(0.2, lo=0.0, hi=10.0, unit="s",
                                       doc="low-pass of the base roll's deficit on the leg kinematics (snow "
                                           "compliance under the more loaded ski), added to the leg targets")
    roll_deficit_max_deg: float = fld(1.5, lo=0.0, hi=10.0, unit="deg",
                                      doc="largest roll deficit the leg targets make up (0: none)")
    fuzzy: FuzzyConfig = section(FuzzyConfig)
