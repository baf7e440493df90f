"""Accuracy targets, checked against a benchmark report: pass, fail, or missing (no DO-EKFRes)."""

from __future__ import annotations

from dosoc_ros.evaluation.benchmark import COULOMB, DO_EKF, DO_EKFRES, EKF

#: Synthetic: DO-EKFRes RMSE bound and reductions against the EKF and DO-EKF (percent).
SYNTHETIC_RMSE_PCT = 0.60
SYNTHETIC_REDUCTION_VS_EKF_PCT = 45.0
SYNTHETIC_REDUCTION_VS_DO_EKF_PCT = 25.0
SIGNIFICANCE = 1e-3
#: NASA LOBO macro RMSE bound (percent).
NASA_MACRO_RMSE_PCT = 0.30
COULOMB_PREVIOUS = f"{COULOMB} (previous-cycle capacity)"


def _target(text: str, value: float | None, ok: bool | None, unit: str = "%") -> dict:
    status = "missing" if ok is None else ("pass" if ok else "fail")
    shown = None if value is None else f"{value:.4g}{unit}"
    return {"target": text, "value": shown, "status": status}


def _mean(report: dict, method: str) -> float | None:
    entry = report["methods"].get(method, {})
    return entry["rmse"]["mean_pct"] if entry.get("available") else None


def synthetic_targets(report: dict) -> list[dict]:
    """The five synthetic targets."""
    res, do = _mean(report, DO_EKFRES), _mean(report, DO_EKF)
    red = report["table1"]["reductions_pct"].get(DO_EKFRES, {})
    red_ekf, red_do = red.get(EKF), red.get(DO_EKF)
    p_holm = [c["p_holm"] for c in report["table5"]["comparisons"]]
    worst_p = max(p_holm) if p_holm else None
    return [
        _target(
            f"DO-EKFRes RMSE <= {SYNTHETIC_RMSE_PCT} %",
            res,
            None if res is None else res <= SYNTHETIC_RMSE_PCT,
        ),
        _target(
            f"RMSE reduction vs EKF >= {SYNTHETIC_REDUCTION_VS_EKF_PCT:g} %",
            red_ekf,
            None if red_ekf is None else red_ekf >= SYNTHETIC_REDUCTION_VS_EKF_PCT,
        ),
        _target(
            f"RMSE reduction vs DO-EKF >= {SYNTHETIC_REDUCTION_VS_DO_EKF_PCT:g} %",
            red_do,
            None if red_do is None else red_do >= SYNTHETIC_REDUCTION_VS_DO_EKF_PCT,
        ),
        _target(
            f"Holm-adjusted Wilcoxon p < {SIGNIFICANCE:g} against every baseline",
            worst_p,
            None if worst_p is None else worst_p < SIGNIFICANCE,
            unit=" (largest p)",
        ),
        _target("DO-EKFRes RMSE <= DO-EKF RMSE", res, None if res is None or do is None else res <= do),
    ]


def nasa_targets(report: dict) -> list[dict]:
    """The three NASA LOBO targets."""
    macro = report["table3"]["macro"]
    res = macro.get(DO_EKFRES, {}).get("rmse_mean_pct")
    do = macro.get(DO_EKF, {}).get("rmse_mean_pct")
    cells = report["table3"]["cells"]
    margins = []
    for rows in cells.values():
        mine, coulomb = rows.get(DO_EKFRES, {}), rows.get(COULOMB_PREVIOUS, {})
        if "rmse_mean_pct" in mine and "rmse_mean_pct" in coulomb:
            margins.append(coulomb["rmse_mean_pct"] - mine["rmse_mean_pct"])
    every_cell = None if len(margins) < len(cells) or not cells else min(margins) > 0.0
    return [
        _target(
            f"DO-EKFRes LOBO macro RMSE <= {NASA_MACRO_RMSE_PCT} %",
            res,
            None if res is None else res <= NASA_MACRO_RMSE_PCT,
        ),
        _target(
            "DO-EKFRes below Coulomb counting (previous-cycle capacity) on every held-out cell",
            min(margins) if margins and every_cell is not None else None,
            every_cell,
            unit=" pp (smallest margin)",
        ),
        _target(
            "DO-EKFRes macro RMSE <= DO-EKF macro RMSE", res, None if res is None or do is None else res <= do
        ),
    ]


#: Panasonic 18650PF: the two Coulomb-counting rows (named here, where the targets need them).
COULOMB_ORACLE = f"{COULOMB} (oracle start)"
COULOMB_EKF_START = f"{COULOMB} (EKF start)"
#: Mean RMSE bounds from each start, the settling time from a mid start, the RMSE bound at
#: -20 degC, the 25 degC MAE of the LSTM result (0.573 %), and the band a 2-sigma coverage
#: should fall in (about 95 % for an honest standard deviation).
PANASONIC_FULL_RMSE_PCT = 1.0
PANASONIC_MID_RMSE_PCT = 1.5
PANASONIC_MID_SETTLE_S = 600.0
PANASONIC_COLD_RMSE_PCT = 2.5
PANASONIC_COLD_C = -20.0
PANASONIC_WARM_C = 25.0
PANASONIC_WARM_MAE_PCT = 0.57
PANASONIC_COVERAGE_PCT = (85.0, 99.0)
BOTH_STARTS = ("full", "mid")


def _bound(text: str, value: float | None, limit: float, unit: str = "%") -> dict:
    return _target(text, value, None if value is None else value <= limit, unit)


def _records_mean(
    report: dict, method: str, key: str, starts: tuple[str, ...], temperature_c: float | None = None
) -> float | None:
    """Mean of one score over the test records of ``starts`` (at one temperature, or all).

    None when no record has it, or a record's value is undefined (no covariance; never settled).
    """
    values = [
        r["methods"][method][key]
        for r in report["records"].values()
        if r["start"] in starts
        and method in r["methods"]
        and (temperature_c is None or r["ambient_c"] == temperature_c)
    ]
    return None if not values or None in values else sum(values) / len(values)


def _settling(report: dict, method: str) -> dict:
    """Mean time to within 2 % from a mid start; a record that never gets there fails it."""
    text = f"{method} MID mean time to within 2 % <= {PANASONIC_MID_SETTLE_S:g} s"
    times = [
        r["methods"][method]["time_to_2pct_s"]
        for r in report["records"].values()
        if r["start"] == "mid" and method in r["methods"]
    ]
    if not times:
        return _target(text, None, None)
    never = times.count(None)
    if never:
        shown = f"never within 2 % on {never} of {len(times)} records"
        return {"target": text, "value": shown, "status": "fail"}
    return _bound(text, sum(times) / len(times), PANASONIC_MID_SETTLE_S, unit=" s")


def _never_worse(report: dict, method: str, baseline: str, starts: tuple[str, ...]) -> dict:
    """``method``'s RMSE at most ``baseline``'s on every record of ``starts``; the smallest margin."""
    margins = [
        r["methods"][baseline]["rmse_pct"] - r["methods"][method]["rmse_pct"]
        for r in report["records"].values()
        if r["start"] in starts and method in r["methods"] and baseline in r["methods"]
    ]
    margin = min(margins) if margins else None
    label = " or ".join(s.upper() for s in starts)
    return _target(
        f"{method} never worse than {baseline} on any {label} record",
        margin,
        None if margin is None else margin >= 0.0,
        unit=" pp (smallest margin)",
    )


def panasonic_targets(report: dict) -> list[dict]:
    """The Panasonic targets, judged on ``report["subject"]`` (DO-EKFRes where it ran, else DO-EKF)."""
    method = report["subject"]
    lo, hi = PANASONIC_COVERAGE_PCT
    coverage = _records_mean(report, method, "coverage_2sigma_pct", BOTH_STARTS)
    return [
        _bound(
            f"{method} FULL mean RMSE <= {PANASONIC_FULL_RMSE_PCT} %",
            _records_mean(report, method, "rmse_pct", ("full",)),
            PANASONIC_FULL_RMSE_PCT,
        ),
        _bound(
            f"{method} MID mean RMSE <= {PANASONIC_MID_RMSE_PCT} %",
            _records_mean(report, method, "rmse_pct", ("mid",)),
            PANASONIC_MID_RMSE_PCT,
        ),
        _settling(report, method),
        _bound(
            f"{method} {PANASONIC_COLD_C:g} degC mean RMSE (FULL and MID) <= {PANASONIC_COLD_RMSE_PCT} %",
            _records_mean(report, method, "rmse_pct", BOTH_STARTS, PANASONIC_COLD_C),
            PANASONIC_COLD_RMSE_PCT,
        ),
        _bound(
            f"{method} {PANASONIC_WARM_C:g} degC mean MAE (FULL) <= {PANASONIC_WARM_MAE_PCT} % "
            "(published LSTM: 0.573 %)",
            _records_mean(report, method, "mae_pct", ("full",), PANASONIC_WARM_C),
            PANASONIC_WARM_MAE_PCT,
        ),
        _never_worse(report, method, COULOMB_EKF_START, BOTH_STARTS),
        _never_worse(report, method, COULOMB_ORACLE, ("full",)),
        _target(
            f"{method} mean 2-sigma coverage within {lo:g}-{hi:g} % (FULL and MID)",
            coverage,
            None if coverage is None else lo <= coverage <= hi,
        ),
    ]
