"""The monitor's health as small status functions (the ``diagnostic_updater`` pattern).

Each function looks at a :class:`~ridepsd.online.session.MonitorSession` and returns one
:class:`Status`: a level, a one-line message and key values. The ROS node publishes them
on ``/diagnostics``; offline analysis writes the prediction level of every update.

Levels (those of ``diagnostic_msgs/DiagnosticStatus``): the prediction is WARN above a
limit of :class:`~ridepsd.indicators.limits.Limits`, ERROR above
:data:`~ridepsd.indicators.limits.ERROR_FACTOR` times it (Sperling's index: above the limit
+ :data:`~ridepsd.indicators.limits.WZ_ERROR_MARGIN`), STALE without input for
``input_timeout_s``. The measured ride is ERROR on a vehicle fault, WARN when a channel's
spectrum misfits at the band false-alarm rate, OK otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

from ridepsd.indicators.limits import ERROR_FACTOR, WZ_ERROR_MARGIN, Limits
from ridepsd.model.channels import CHANNELS
from ridepsd.online.monitor import Action

__all__ = [
    "MEASURED",
    "PREDICTION",
    "Level",
    "Status",
    "measured_status",
    "prediction_level",
    "prediction_status",
]

PREDICTION = "ridepsd: ride prediction"
MEASURED = "ridepsd: measured ride"


class Level(IntEnum):
    """A status level (the byte of ``diagnostic_msgs/DiagnosticStatus``)."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


@dataclass(frozen=True)
class Status:
    """One status: ``values`` are key -> value (formatted as text when published)."""

    level: Level
    name: str
    message: str
    values: dict = field(default_factory=dict)


def prediction_level(result, limits: Limits, static_wheel_load_n: float) -> tuple[Level, str]:
    """The level of one prediction against ``limits``: the largest period std of the body
    acceleration, of a wheel force over the static load, Sperling's Wz and the expected
    unloading peak."""
    body = result.channels["body_acc"].period_std.max if "body_acc" in result.channels else 0.0
    ratio = max(
        (
            c.period_std.max / static_wheel_load_n
            for name, c in result.channels.items()
            if CHANNELS[name].kind == "contact_force"
        ),
        default=0.0,
    )
    wz = result.indicators.sperling_wz or 0.0
    unloading = max(result.indicators.unloading_peaks().values(), default=0.0)
    if (
        body > ERROR_FACTOR * limits.body_acc_mps2
        or ratio > ERROR_FACTOR * limits.wheel_force_ratio
        or wz > limits.sperling_wz + WZ_ERROR_MARGIN
        or unloading > ERROR_FACTOR * limits.unloading_ratio
    ):
        return Level.ERROR, "predicted vibration far above the limits"
    if (
        body > limits.body_acc_mps2
        or ratio > limits.wheel_force_ratio
        or wz > limits.sperling_wz
        or unloading > limits.unloading_ratio
    ):
        return Level.WARN, "predicted vibration above the limits"
    return Level.OK, "predicted vibration within the limits"


def _result_values(result) -> dict:
    values = {f"comfort {k}": f"{v:.4g}" for k, v in result.indicators.comfort_values().items()}
    values.update(
        {
            f"{k} expected peak dP/P0": f"{v:.4g}"
            for k, v in result.indicators.unloading_peaks().items()
        }
    )
    for name, c in result.channels.items():
        values[f"{name} std t0/mean/min/max"] = (
            f"{c.std:.6g}/{c.period_std.mean:.6g}/{c.period_std.min:.6g}/"
            f"{c.period_std.max:.6g} {c.unit}"
        )
    return values


def _precompute_text(done: int, total: int, prepared: bool) -> str:
    """``failed``, ``not started``, ``12/40 speeds`` while it runs, ``done (12 computed)``
    or ``done (all cached)``."""
    if done < 0:
        return "failed"
    if prepared:
        return f"done ({total} computed)" if total else "done (all cached)"
    return f"{done}/{total} speeds" if total else "not started"


def prediction_status(session, now_s: float) -> Status:
    """The prediction side at ``now_s``: STALE without recent input, OK while standing or
    waiting, else the level of the last prediction, with its figures."""
    monitor, predictor = session.monitor, session.predictor
    done, total = session.progress
    values = {
        "speed_mps": monitor.speed_mps,
        "track_class": monitor.track_class,
        "spectrum": session.config["spectrum"],
        "precompute": _precompute_text(done, total, session.prepared),
        "cache": predictor.cache_problem or "ok",
        "last_decision": getattr(session.last_decision, "action", "none"),
        **dict(sorted(monitor.counts.items())),
    }
    decision = session.last_decision
    if monitor.stale(now_s):
        return Status(Level.STALE, PREDICTION, "no input within the timeout", values)
    if decision is not None and decision.action == Action.STANDSTILL:
        return Status(Level.OK, PREDICTION, "standstill: no spectrum is published", values)
    if session.last_result is None:
        return Status(Level.OK, PREDICTION, "waiting for inputs or precomputation", values)
    level, text = prediction_level(
        session.last_result, session.limits, predictor.params.static_wheel_load_n
    )
    return Status(level, PREDICTION, text, {**values, **_result_values(session.last_result)})


def _section_values(estimate) -> dict:
    r, s = estimate.roughness, estimate.section
    low, high = r.intervals[0.95]
    values = {
        "section": f"{s.index} ({s.start_m:.0f}-{s.end_m:.0f} m, {3.6 * s.speed_mps:.1f} km/h)",
        "A_v cm2 rad/m (95 %)": f"{r.a_v:.4g} [{low:.4g}, {high:.4g}]",
        "track vs reference": f"{r.db:+.2f} dB, {r.track}",
        "most probable class": r.most_probable_class,
        **{f"P(class {c})": f"{p:.3f}" for c, p in r.class_probabilities.items()},
        "vehicle fault p": f"{estimate.fault_p_value:.3g}",
        "channels set aside": ",".join(estimate.excluded_channels) or "none",
        "element diagnosis": (
            estimate.diagnosis.text() if estimate.diagnosis is not None else "no reference"
        ),
        "deviating bands": sum(b.deviates for fit in estimate.channels.values() for b in fit.bands),
    }
    values.update({f"{n} fit p": f"{fit.p_value:.3g}" for n, fit in estimate.channels.items()})
    return values


def measured_status(session) -> Status:
    """The measured side: ERROR on a vehicle fault (naming the element when the diagnosis
    does), WARN when a channel's spectrum misfits at the band false-alarm rate (single
    bands deviate at that rate each: with ~90 bands one per section is expected, so a
    band alone does not warn), OK otherwise; the last section's figures as key values."""
    observation, estimate = session.observation, session.last_estimate
    values = {
        "class used by the predictions": (
            "track_class input" if session.monitor.class_from_input else "estimated"
        ),
        "sections waiting for grid speeds": len(observation.pending),
        **{k: v for k, v in sorted(observation.counts.items()) if v and not k.endswith(":batches")},
    }
    if estimate is None:
        return Status(Level.OK, MEASURED, "no section completed yet", values)
    values.update(_section_values(estimate))
    rate = observation.settings.estimator.band_false_alarm
    misfits = [n for n, fit in estimate.channels.items() if fit.p_value < rate]
    d = estimate.diagnosis
    if estimate.fault and d is not None and d.element:
        return Status(Level.ERROR, MEASURED, f"vehicle fault: {d.text()}", values)
    if estimate.fault:
        return Status(Level.ERROR, MEASURED, "the vehicle does not behave like the model", values)
    if misfits:
        text = f"measured spectrum of {', '.join(misfits)} deviates (p < {rate:g})"
        return Status(Level.WARN, MEASURED, text, values)
    return Status(Level.OK, MEASURED, "measured ride as predicted", values)
