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
