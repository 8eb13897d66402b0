"""The paper's claims as tests that can fail (``../shared/EVALUATION.md``): generation, encoding, verdicts.

**Generation** (what a slider *does*): for slider k, ``base_points`` random settings of the other sliders
(N(0, 1) clipped to ±``base_range``), slider k swept over ``sweep_values`` (−2 … +2, crossing zero), every
setting decoded and measured by :func:`walkvae.analysis.gait.measure` (the same function as for the real
windows). Per base setting and factor the change from the lowest to the highest value is the least-squares
slope times the sweep's span (NaN points — a foot that does not step — left out); the *paper reading*
of a step slider uses the slope against |value| on each side of zero instead, averaged over both sides.

Per slider and factor, over the base settings where the change is defined (``n``): ``change_sd`` (mean
change, in SDs of that factor over the real evaluated windows), ``per_unit``, ``sign_agreement`` (fraction
whose change has the sign of the mean change), ``monotone`` (fraction whose successive changes never go
against that sign by more than ``monotone_tol_sd``; a base where a foot never steps along the sweep is
not judged, as a perfect code at that stride phase would fail it), ``cv`` (SD / |mean| of the change),
``spread_sd`` (SD of the change in factor SDs), ``curve_range_sd`` (how far the quadratic through the
base-averaged sweep curve moves, in factor SDs: the end-to-end change of a straight line, and also the
height of a bend that an end-to-end slope cannot see; :func:`curve_range`); for step sliders
``lead_flip`` (fraction of base settings × value pairs ±v, v ≥ 1, whose leading foot differs between +v
and −v) and ``phase_shift`` (mean |φ(+v) − φ(−v)| / π: 1 = half a stride).

An *off-target* change (the other leg for a leg slider, each step for the turning slider) is the larger
of the mean end-to-end change and ``curve_range_sd`` (:func:`off_target_change`).

**Encoding**: the slider values of the real held-out windows against the factors measured on them:
Spearman ρ, and for the step sliders the partial ρ of each leg controlling for the other.

**Roles**: which slider of a code is tested as "left step", "right step" and "turning" is chosen on the
*training* windows (Hungarian assignment on |ρ| of the slider — or its magnitude for the paper reading —
with each factor), never on the evaluated ones; the paper's order (1, 2, 3) is reported beside it.

Every number comes with a bootstrap interval: over base settings for generation, over clips for encoding.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from walkvae.analysis import gait
from walkvae.analysis import stats as st
from walkvae.analysis.codes import Code
from walkvae.analysis.pca import random_settings
from walkvae.sections import field_names, strict_section

ROLES = {"left": "step_left", "right": "step_right", "turning": "turning"}
OTHER_LEG = {"step_left": "step_right", "step_right": "step_left"}
DERIVED = ("step_mean", "step_asym")
SWEEP_FACTORS = (*gait.FACTORS, *DERIVED)


@dataclass(frozen=True)
class Thresholds:
    """The goals of ``../shared/EVALUATION.md`` (``analysis.evaluate.claims.thresholds``)."""

    change_sd: float
    sign_agreement: float
    monotone: float
    off_target_sd: float
    turning_rho: float
    leg_ratio: float
    lead_flip: float
    partial_rho_own: float
    partial_rho_other: float
    identifiable_r: float
    cv: float
    vae_over_ae_mpjpe: float
    recon_r: float
    recon_sd_ratio: tuple[float, float]
    skating_over_real: float
    bone_std_cm: float
    acceleration_rel: float

    @classmethod
    def from_config(cls, cfg: Mapping, where: str = "analysis.evaluate.claims.thresholds") -> Thresholds:
        thr = strict_section(cfg, field_names(cls), where)
        return cls(**{k: tuple(float(x) for x in v) if k == "recon_sd_ratio" else float(v) for k, v in thr.items()})


@dataclass(frozen=True)
class ClaimsConfig:
    """``analysis.evaluate.claims`` (see ``conf/analysis/default.yaml``); ``seed`` is ``analysis.seed``."""

    base_points: int
    base_range: float
    sweep_values: tuple[float, ...]
    monotone_tol_sd: float
    phase_dial: bool  # a code's phase sliders drawn on its dial (False: N(0, 1) like the other sliders)
    bootstrap: int
    null_permutations: int
    seed: int
    thresholds: Thresholds

    @classmethod
    def from_config(cls, cfg: Mapping, seed: int) -> ClaimsConfig:
        where = "analysis.evaluate.claims"
        cfg = strict_section(cfg, field_names(cls, "seed"), where)
        values = tuple(float(v) for v in cfg["sweep_values"])
        if len(values) < 5 or not (min(values) < 0 < max(values)) or list(values) != sorted(values):
            raise ValueError(
                f"analysis.evaluate.claims.sweep_values must be >= 5 ascending values crossing zero, got {values}"
            )
        out = cls(
            base_points=int(cfg["base_points"]),
            base_range=float(cfg["base_range"]),
            sweep_values=values,
            monotone_tol_sd=float(cfg["monotone_tol_sd"]),
            phase_dial=cfg["phase_dial"],
            bootstrap=int(cfg["bootstrap"]),
            null_permutations=int(cfg["null_permutations"]),
            seed=int(seed),
            thresholds=Thresholds.from_config(cfg["thresholds"], f"{where}.thresholds"),
        )
        if out.base_points < 2:
            raise ValueError("analysis.evaluate.claims.base_points must be >= 2")
        if not isinstance(out.phase_dial, bool):
            raise ValueError(f"analysis.evaluate.claims.phase_dial must be true or false, got {out.phase_dial!r}")
        numbers = {"base_range": out.base_range, "monotone_tol_sd": out.monotone_tol_sd, "sweep_values": values}
        numbers.update({f"thresholds.{k}": v for k, v in out.thresholds.__dict__.items()})
        for key, value in numbers.items():
            if not np.all(np.isfinite(np.asarray(value, dtype=np.float64))):
                raise ValueError(f"analysis.evaluate.claims.{key} must be finite, got {value}")
        return out


# ----------------------------------------------------------------------------------------------------------
# Factors with the derived pair (identifiable where the two legs are collinear)


def with_derived(factors: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The factors plus ``step_mean`` (mean of the legs) and ``step_asym`` (left − right)."""
    left, right = np.asarray(factors["step_left"]), np.asarray(factors["step_right"])
    return {**factors, "step_mean": 0.5 * (left + right), "step_asym": left - right}


def data_sds(factors: Mapping[str, np.ndarray]) -> dict[str, float]:
    """SD of each factor over the finite values of the real evaluated windows."""
    out = {}
    for key, v in factors.items():
        v = np.asarray(v, dtype=np.float64)
        v = v[np.isfinite(v)]
        out[key] = float(v.std()) if len(v) > 1 else float("nan")
    return out


# ----------------------------------------------------------------------------------------------------------
# Generation


def sweep(code: Code, slider: int, body: gait.Body, cfg: ClaimsConfig) -> dict[str, np.ndarray]:
    """Factors ``{name: [B, V]}`` of slider ``slider`` swept over ``cfg.sweep_values`` from random bases
    (:func:`walkvae.analysis.pca.random_settings`; the code's phase on its dial unless ``cfg.phase_dial`` is
    off)."""
    values = np.asarray(cfg.sweep_values)
    radius = code.phase_radius if cfg.phase_dial else None
    bases = random_settings(cfg.base_points, code.n_sliders, cfg.base_range, cfg.seed + 1000 * slider + 1,
                            code.phase, radius)  # fmt: skip
    settings = np.repeat(bases[:, None, :], len(values), axis=1)
    settings[:, :, slider] = values[None, :]
    feats = code.decode(settings.reshape(-1, code.n_sliders))
    measured = with_derived(gait.measure(feats, body))
    return {k: v.reshape(len(bases), len(values)) for k, v in measured.items()}


def _nanmean(a: np.ndarray, axis: int, keepdims: bool = False) -> np.ndarray:
    """``np.nanmean`` that gives NaN for an all-NaN slice without a warning."""
    count = np.isfinite(a).sum(axis=axis, keepdims=keepdims)
    total = np.where(np.isfinite(a), a, 0.0).sum(axis=axis, keepdims=keepdims)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def per_base_slope(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Least-squares slope ``[B]`` of each row of ``y [B, V]`` against ``x [V]`` over its finite points
    (NaN with fewer than three)."""
    y = np.asarray(y, dtype=np.float64)
    mask = np.isfinite(y)
    xs = np.where(mask, np.asarray(x, dtype=np.float64)[None, :], np.nan)
    dx = xs - _nanmean(xs, axis=1, keepdims=True)
    dy = y - _nanmean(np.where(mask, y, np.nan), axis=1, keepdims=True)
    cov = np.where(mask, dx * dy, 0.0).sum(axis=1)
    var = np.where(mask, dx**2, 0.0).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = cov / var
    slope[(mask.sum(axis=1) < 3) | ~(var > 0)] = np.nan
    return slope


def monotone_rows(y: np.ndarray, sign: float, tol: float) -> np.ndarray:
    """Bool ``[B]``: the finite points of each row never move against ``sign`` by more than ``tol``."""
    out = np.zeros(len(y), dtype=bool)
    for b, row in enumerate(np.asarray(y, dtype=np.float64)):
        row = row[np.isfinite(row)]
        out[b] = len(row) >= 3 and bool(np.all(np.diff(row) * sign >= -tol))
    return out


def changes(
    y: np.ndarray, values: np.ndarray, magnitude: bool
) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
    """Per-base change ``[B]`` over the sweep and the (x, y) pieces it was read from (for the monotone test).

    Linear: slope × span of the values. Magnitude (paper reading): on each side of zero the slope against
    |value| × the largest |value|, averaged over the two sides.
    """
    if not magnitude:
        return per_base_slope(values, y) * (values.max() - values.min()), [(values, y)]
    pieces = []
    for side in (values >= 0, values <= 0):
        x = np.abs(values[side])
        order = np.argsort(x)
        pieces.append((x[order], y[:, side][:, order]))
    slopes = np.stack([per_base_slope(x, piece) for x, piece in pieces])
    return _nanmean(slopes, axis=0) * np.abs(values).max(), pieces


def mean_curve_fit(y: np.ndarray, values: np.ndarray) -> tuple[float, float, float] | None:
    """``(c2, c1, c0)``: the least-squares quadratic through the base-averaged sweep curve of ``y [B, V]``
    over ``values [V]``, each base's row taken relative to its own mean over its finite points; ``None``
    with fewer than three sweep values seen. On a grid symmetric about 0, ``c1`` is the least-squares
    slope of that curve and ``c2`` its bend (per unit squared)."""
    y = np.asarray(y, dtype=np.float64)
    x = np.asarray(values, dtype=np.float64)
    curve = _nanmean(y - _nanmean(y, axis=1, keepdims=True), axis=0)
    seen = np.isfinite(curve)
    if seen.sum() < 3:
        return None
    c2, c1, c0 = np.polyfit(x[seen], curve[seen], 2)
    return float(c2), float(c1), float(c0)


def curve_range(y: np.ndarray, values: np.ndarray) -> float:
    """How far the base-averaged sweep curve of ``y [B, V]`` moves over ``values [V]``: the max − min over
    the sweep of the least-squares quadratic through it (each base's row taken relative to its own mean
    over its finite points, so bases at different levels do not blur the shape).

    For a straight line it is the end-to-end change (on a grid symmetric about 0 the quadratic's linear
    term is the line's slope); for an inverted U whose end-to-end change is 0 it is the height of the U.
    A quadratic rather than the raw curve's range, so that the noise of a mean over finitely many bases
    does not read as a change. NaN with fewer than three sweep values seen."""
    fit = mean_curve_fit(y, values)
    return float("nan") if fit is None else quadratic_range(fit, values)


def quadratic_range(fit: tuple[float, float, float], values: np.ndarray) -> float:
    """The max − min of the quadratic ``fit`` (``(c2, c1, c0)``, :func:`mean_curve_fit`) over the span of
    ``values``: at its ends and, where it lies inside, at its vertex."""
    x = np.asarray(values, dtype=np.float64)
    c2, c1, _ = fit
    vertex = -c1 / (2 * c2) if c2 != 0 else np.nan
    inside = [vertex] if x.min() < vertex < x.max() else []
    fitted = [c2 * v * v + c1 * v for v in (x.min(), x.max(), *inside)]
    return float(max(fitted) - min(fitted))


EFFECT_KEYS = ("change_sd", "per_unit", "sign_agreement", "monotone", "cv", "spread_sd", "curve_range_sd", "n")


def factor_effect(y: np.ndarray, values: np.ndarray, sd: float, magnitude: bool, tol_sd: float) -> dict[str, float]:
    """The generation statistics of one factor ``y [B, V]`` (see the module docstring)."""
    delta, pieces = changes(y, values, magnitude)
    observed = np.isfinite(delta)
    delta = delta[observed]
    if len(delta) < 2 or not sd > 0:
        return dict.fromkeys(EFFECT_KEYS, np.nan)
    mean = float(delta.mean())
    sign = np.sign(mean) or 1.0
    mono = np.ones(len(y), dtype=bool)
    for _, piece in pieces:
        mono &= monotone_rows(piece, sign, tol_sd * sd)
    mono = mono[observed]  # judged over the same base settings as the change: those where the factor is seen
    span = np.abs(values).max() if magnitude else values.max() - values.min()
    return {
        "change_sd": mean / sd,
        "per_unit": mean / span,
        "sign_agreement": float(np.mean(np.sign(delta) == sign)),
        "monotone": float(mono.mean()),
        "cv": float(delta.std() / abs(mean)) if mean != 0 else float("inf"),
        "spread_sd": float(delta.std() / sd),
        "curve_range_sd": curve_range(y[observed], values) / sd,
        "n": float(len(delta)),
    }


def lead_flip(lead: np.ndarray, phase: np.ndarray, values: np.ndarray, min_value: float = 1.0) -> dict[str, float]:
    """``lead_flip`` and ``phase_shift`` of a sweep's leading foot / φ ``[B, V]`` over pairs ±v, v ≥ min_value."""
    pairs = [
        (int(np.flatnonzero(np.isclose(values, v))[0]), int(np.flatnonzero(np.isclose(values, -v))[0]))
        for v in values
        if v >= min_value and np.isclose(values, -v).any()
    ]
    if not pairs:
        return {"lead_flip": float("nan"), "phase_shift": float("nan")}
    flips = np.concatenate([lead[:, i] * lead[:, j] == -1 for i, j in pairs])
    shift = np.concatenate([np.abs(np.angle(np.exp(1j * (phase[:, i] - phase[:, j])))) / np.pi for i, j in pairs])
    shift = shift[np.isfinite(shift)]
    return {"lead_flip": float(flips.mean()), "phase_shift": float(shift.mean()) if len(shift) else float("nan")}


def generation_block(
    sweep_factors: Mapping[str, np.ndarray],
    values: np.ndarray,
    sds: Mapping[str, float],
    reading: str,
    tol_sd: float,
    factors: Sequence[str] = SWEEP_FACTORS,
) -> dict[str, dict[str, float]]:
    """Per factor the effect of one slider's sweep; the step factors by magnitude in the paper reading."""
    out = {}
    for name in factors:
        if name in ("phase", "lead"):
            continue
        magnitude = reading == "paper" and name in ("step_left", "step_right", "step_mean")
        out[name] = factor_effect(sweep_factors[name], values, sds.get(name, np.nan), magnitude, tol_sd)
    out["lead"] = lead_flip(sweep_factors["lead"], sweep_factors["phase"], values)
    return out


# ----------------------------------------------------------------------------------------------------------
# Encoding and roles


def transform(values: np.ndarray, reading: str, factor: str) -> np.ndarray:
    """The slider value a factor is read from: |value| for a step factor in the paper reading."""
    return np.abs(values) if reading == "paper" and factor in ("step_left", "step_right", "step_mean") else values


def encoding_block(code_values: np.ndarray, factors: Mapping[str, np.ndarray], reading: str) -> dict[str, dict]:
    """Per slider: Spearman ρ with each factor (steps through :func:`transform`), partial ρ per leg."""
    out = {}
    for k in range(code_values.shape[1]):
        s = code_values[:, k]
        row = {
            f"rho_{name}": st.spearman(transform(s, reading, name), factors[name])
            for name in (*gait.CLAIMED_FACTORS, "cadence", "speed", *DERIVED)
        }
        row["rho_signed_lead"] = st.spearman(s, factors["lead"])
        for leg, other in OTHER_LEG.items():
            row[f"partial_{leg}"] = st.partial_spearman(transform(s, reading, leg), factors[leg], factors[other])
        out[f"slider_{k + 1}"] = row
    return out


def assign_roles(train_values: np.ndarray, train_factors: Mapping[str, np.ndarray], reading: str) -> dict[str, int]:
    """``{role: slider index}``: the Hungarian assignment of sliders to roles maximising Σ |ρ| on training windows."""
    from scipy.optimize import linear_sum_assignment

    k = train_values.shape[1]
    if k < len(ROLES):
        raise ValueError(f"a code with {k} slider(s) cannot take the {len(ROLES)} roles {list(ROLES)}")
    score = np.zeros((len(ROLES), k))
    for r, factor in enumerate(ROLES.values()):
        for j in range(k):
            rho = st.spearman(transform(train_values[:, j], reading, factor), train_factors[factor])
            score[r, j] = abs(rho) if np.isfinite(rho) else 0.0
    rows, cols = linear_sum_assignment(-score)
    return {list(ROLES)[r]: int(c) for r, c in zip(rows, cols, strict=True)}


# ----------------------------------------------------------------------------------------------------------
# The verdicts


def _test(value: float, op: str, limit, ci=None) -> dict:
    if not np.isfinite(value):
        ok = False
    elif op == ">=":
        ok = value >= limit
    elif op == "<=":
        ok = value <= limit
    elif op == "in":
        ok = limit[0] <= value <= limit[1]
    else:
        raise ValueError(op)
    out = {
        "value": float(value),
        "threshold": f"{op} {list(limit) if op == 'in' else limit:g}"
        if op != "in"
        else f"in [{limit[0]:g}, {limit[1]:g}]",
        "pass": bool(ok),
    }
    if ci is not None:
        out["ci"] = ci
    return out


def off_target_change(effect: Mapping[str, float]) -> float:
    """How far a slider moves a factor it does not claim, in factor SDs: the larger of its mean end-to-end
    change and the range of its base-averaged sweep curve, so a bend (the other step rising and falling
    again along a leg slider's sweep) counts as much as a slope. NaN where neither is measured."""
    seen = [v for v in (abs(effect["change_sd"]), effect["curve_range_sd"]) if np.isfinite(v)]
    return max(seen) if seen else float("nan")


def role_values(role: str, gen: Mapping, enc: Mapping, reading: str) -> dict[str, float]:
    """The numbers the verdict of one role (left / right / turning) reads, from its slider's blocks."""
    target = ROLES[role]
    t = gen[target]
    out = {
        "gen_change_sd": abs(t["change_sd"]),
        "gen_sign_agreement": t["sign_agreement"],
        "gen_monotone": t["monotone"],
        "gen_cv": t["cv"],
    }
    if role == "turning":
        out["gen_off_step_left_sd"] = off_target_change(gen["step_left"])
        out["gen_off_step_right_sd"] = off_target_change(gen["step_right"])
        out["enc_abs_rho"] = abs(enc["rho_turning"])
    else:
        other = OTHER_LEG[target]
        with np.errstate(divide="ignore", invalid="ignore"):
            out["gen_leg_ratio"] = float(np.divide(abs(t["change_sd"]), off_target_change(gen[other])))
            out["gen_leg_ratio_linear"] = float(np.divide(abs(t["change_sd"]), abs(gen[other]["change_sd"])))
        out["gen_off_turning_sd"] = off_target_change(gen["turning"])
        out["gen_lead_flip"] = gen["lead"]["lead_flip"]
        out["gen_phase_shift"] = gen["lead"]["phase_shift"]
        out["enc_partial_own"] = abs(enc[f"partial_{target}"])
        out["enc_partial_other"] = abs(enc[f"partial_{other}"])
    return out


def role_tests(role: str, values: Mapping[str, float], reading: str, thr: Thresholds, ci=None) -> dict[str, dict]:
    """The pass / fail of each test of a role's claim (C1 left, C2 right, C3 turning)."""
    ci = ci or {}

    def t(key, op, limit):
        return _test(values[key], op, limit, ci.get(key))

    tests = {"gen_change_sd": t("gen_change_sd", ">=", thr.change_sd)}
    if role == "turning":
        tests.update(
            gen_sign_agreement=t("gen_sign_agreement", ">=", thr.sign_agreement),
            gen_monotone=t("gen_monotone", ">=", thr.monotone),
            gen_off_step_left_sd=t("gen_off_step_left_sd", "<=", thr.off_target_sd),
            gen_off_step_right_sd=t("gen_off_step_right_sd", "<=", thr.off_target_sd),
            enc_abs_rho=t("enc_abs_rho", ">=", thr.turning_rho),
        )
    else:
        tests["gen_leg_ratio"] = t("gen_leg_ratio", ">=", thr.leg_ratio)
        if reading == "paper":
            tests["gen_lead_flip"] = t("gen_lead_flip", ">=", thr.lead_flip)
        else:
            tests["gen_monotone"] = t("gen_monotone", ">=", thr.monotone)
        tests["enc_partial_own"] = t("enc_partial_own", ">=", thr.partial_rho_own)
        tests["enc_partial_other"] = t("enc_partial_other", "<=", thr.partial_rho_other)
    return tests


def consistency_tests(values: Mapping[str, float], thr: Thresholds, ci=None) -> dict[str, dict]:
    """C4 for one role: the target's sign agreement and coefficient of variation over base settings."""
    ci = ci or {}
    return {
        "gen_sign_agreement": _test(
            values["gen_sign_agreement"], ">=", thr.sign_agreement, ci.get("gen_sign_agreement")
        ),
        "gen_cv": _test(values["gen_cv"], "<=", thr.cv, ci.get("gen_cv")),
    }


def verdict(tests: Mapping[str, Mapping], identifiable: bool = True) -> str:
    if not identifiable:
        return "not_identifiable"
    return "pass" if all(t["pass"] for t in tests.values()) else "fail"


@dataclass
class CodeEvidence:
    """What one code's claims are judged on: its sweeps per role and its encoding of the evaluated windows."""

    code: Code
    roles: dict[str, int]
    sweeps: dict[int, dict[str, np.ndarray]]
    enc_values: np.ndarray


def code_claims(
    ev: CodeEvidence,
    factors: Mapping[str, np.ndarray],
    clips: np.ndarray,
    sds: Mapping[str, float],
    cfg: ClaimsConfig,
    identifiable: bool,
) -> dict:
    """C1–C4 of one code, every number with its bootstrap interval (bases for generation, clips for encoding)."""
    values = np.asarray(cfg.sweep_values)
    reading = ev.code.reading

    def numbers(base_rows: np.ndarray | None, clip_rows: np.ndarray | None) -> dict[str, dict[str, float]]:
        out = {}
        for role, k in ev.roles.items():
            sw = ev.sweeps[k] if base_rows is None else {n: a[base_rows] for n, a in ev.sweeps[k].items()}
            f = factors if clip_rows is None else {n: np.asarray(a)[clip_rows] for n, a in factors.items()}
            e = ev.enc_values if clip_rows is None else ev.enc_values[clip_rows]
            gen = generation_block(
                sw, values, sds, reading, cfg.monotone_tol_sd, (*gait.CLAIMED_FACTORS, "lead", "phase")
            )
            enc = encoding_block(e[:, [k]], f, reading)["slider_1"]
            out[role] = role_values(role, gen, enc, reading)
        return out

    point = numbers(None, None)
    rng = np.random.default_rng(cfg.seed + 7)
    clip_samples = st.group_bootstrap_indices(clips, cfg.bootstrap, cfg.seed + 8)
    draws = [(rng.integers(0, cfg.base_points, cfg.base_points), rows) for rows in clip_samples]

    def flat(pair):
        nested = numbers(*pair)
        return {f"{role}.{key}": v for role, vals in nested.items() for key, v in vals.items()}

    ci_flat = st.bootstrap_ci(flat, draws) if cfg.bootstrap else {}
    ci = {role: {key.split(".", 1)[1]: v for key, v in ci_flat.items() if key.startswith(role + ".")} for role in ROLES}
    out: dict = {"reading": reading, "roles": {role: k + 1 for role, k in ev.roles.items()},
                 "effects": measured_effects(ev, values, sds, cfg)}  # fmt: skip
    for claim, role in (("C1", "left"), ("C2", "right"), ("C3", "turning")):
        tests = role_tests(role, point[role], reading, cfg.thresholds, ci[role])
        out[claim] = {
            "slider": ev.roles[role] + 1,
            "status": verdict(tests, identifiable or role == "turning"),
            "tests": tests,
        }
    c4 = {role: consistency_tests(point[role], cfg.thresholds, ci[role]) for role in ROLES}
    out["C4"] = {
        "status": "pass" if all(t["pass"] for tests in c4.values() for t in tests.values()) else "fail",
        "tests": {f"{role}.{name}": t for role, tests in c4.items() for name, t in tests.items()},
    }
    return out


def measured_effects(ev: CodeEvidence, values: np.ndarray, sds: Mapping[str, float], cfg: ClaimsConfig) -> dict:
    """Per swept slider (``"1"``, ``"2"`` …): its role and the mean change of each claimed factor per slider
    unit in the factor's own unit (m, deg/s), from the generation sweeps: what the app says a slider does."""
    out = {}
    for role, k in ev.roles.items():
        gen = generation_block(ev.sweeps[k], values, sds, ev.code.reading, cfg.monotone_tol_sd, gait.CLAIMED_FACTORS)
        out[str(k + 1)] = {"role": role, **{f: gen[f]["per_unit"] for f in gait.CLAIMED_FACTORS}}
    return out


def identifiability(factors: Mapping[str, np.ndarray], clips: np.ndarray, cfg: ClaimsConfig) -> dict:
    """r(left, right) of the evaluated windows with its clip-bootstrap interval; identifiable when |r| < limit."""
    r = st.pearson(factors["step_left"], factors["step_right"])
    samples = st.group_bootstrap_indices(clips, cfg.bootstrap, cfg.seed + 9) if cfg.bootstrap else []
    ci = (
        st.bootstrap_ci(
            lambda rows: {"r": st.pearson(factors["step_left"][rows], factors["step_right"][rows])}, samples
        ).get("r")
        if samples
        else None
    )
    keep = st.finite_rows(factors["step_left"], factors["step_right"])
    return {
        "r_left_right": r,
        "ci": ci,
        "n_windows": int(keep.sum()),
        "identifiable": bool(np.isfinite(r) and abs(r) < cfg.thresholds.identifiable_r),
    }


def comparison_claims(per_code: Mapping[str, Mapping], product: str = "vae_sliders", baseline: str = "pca5") -> dict:
    """C5: where the product's sliders pass a claim (C1–C4), the clip PCA must fail it."""
    if product not in per_code or baseline not in per_code:
        return {"status": "not_measured", "reason": f"needs codes {product} and {baseline}"}
    rows = {}
    for claim in ("C1", "C2", "C3", "C4"):
        mine, theirs = per_code[product][claim]["status"], per_code[baseline][claim]["status"]
        rows[claim] = {product: mine, baseline: theirs, "holds": mine == "pass" and theirs != "pass"}
    passed = [c for c, r in rows.items() if r[product] == "pass"]
    status = "pass" if passed and all(rows[c]["holds"] for c in passed) else "fail"
    return {"status": status, "per_claim": rows}


def reconstruction_claims(
    orig: Mapping[str, np.ndarray], rec: Mapping[str, np.ndarray], clips: np.ndarray, cfg: ClaimsConfig
) -> dict:
    """R: each claimed factor on the reconstructions vs on the windows (r and SD ratio, clip bootstrap)."""
    thr = cfg.thresholds

    def numbers(rows):
        out = {}
        for name in gait.CLAIMED_FACTORS:
            a, b = np.asarray(orig[name])[rows], np.asarray(rec[name])[rows]
            keep = st.finite_rows(a, b)
            out[f"{name}.r"] = st.pearson(a, b)
            out[f"{name}.sd_ratio"] = (
                float(b[keep].std() / a[keep].std()) if keep.sum() > 1 and a[keep].std() > 0 else np.nan
            )
        return out

    point = numbers(np.arange(len(clips)))
    samples = st.group_bootstrap_indices(clips, cfg.bootstrap, cfg.seed + 10) if cfg.bootstrap else []
    ci = st.bootstrap_ci(numbers, samples) if samples else {}
    tests = {}
    for key, value in point.items():
        op, limit = (">=", thr.recon_r) if key.endswith(".r") else ("in", thr.recon_sd_ratio)
        tests[key] = _test(value, op, limit, ci.get(key))
    return {"status": verdict(tests), "tests": tests}


def autoencoder_claim(vae_mpjpe_local: float | None, ae_mpjpe_local: float | None, thr: Thresholds) -> dict:
    """C6: body-local MPJPE of the VAE ≤ ``vae_over_ae_mpjpe`` × the plain autoencoder's on the same windows."""
    if vae_mpjpe_local is None or ae_mpjpe_local is None:
        return {"status": "not_measured", "reason": "no autoencoder given (analysis.evaluate.ae_model_dir)"}
    ratio = vae_mpjpe_local / ae_mpjpe_local
    tests = {"vae_over_ae_mpjpe_local": _test(ratio, "<=", thr.vae_over_ae_mpjpe)}
    return {
        "status": verdict(tests),
        "vae_mpjpe_local_cm": vae_mpjpe_local,
        "ae_mpjpe_local_cm": ae_mpjpe_local,
        "tests": tests,
    }


def quality_claims(quality: Mapping | None, thr: Thresholds) -> dict:
    """Q: generated foot skating, bone-length std and mean acceleration against the real windows."""
    if not quality:
        return {"status": "not_measured", "reason": "quality block failed"}
    gen, real = quality["generated"], quality["real"]
    tests = {
        "skating_over_real": _test(gen["foot_skating_cm_s"] / real["foot_skating_cm_s"], "<=", thr.skating_over_real),
        "bone_length_std_cm": _test(gen["bone_length_std_cm"], "<=", thr.bone_std_cm),
        "acceleration_over_real": _test(
            gen["acceleration_m_s2"] / real["acceleration_m_s2"],
            "in",
            (1 - thr.acceleration_rel, 1 + thr.acceleration_rel),
        ),
    }
    return {"status": verdict(tests), "tests": tests}


def gather_evidence(
    code: Code,
    body: gait.Body,
    cfg: ClaimsConfig,
    x_eval: np.ndarray,
    x_train: np.ndarray,
    train_factors: Mapping[str, np.ndarray],
    roles: Mapping[str, int] | None = None,
    log: Callable[[str], None] = print,
) -> CodeEvidence:
    """Encode the evaluated windows, assign roles on the training windows, sweep the role sliders."""
    enc = code.encode(x_eval)
    roles = dict(roles) if roles is not None else assign_roles(code.encode(x_train), train_factors, code.reading)
    log(
        f"evaluate: claims of {code.name}: roles { ({r: k + 1 for r, k in roles.items()}) }, sweeping "
        f"{len(set(roles.values()))} slider(s) x {cfg.base_points} bases x {len(cfg.sweep_values)} values"
    )
    sweeps = {k: sweep(code, k, body, cfg) for k in sorted(set(roles.values()))}
    return CodeEvidence(code, roles, sweeps, enc)
