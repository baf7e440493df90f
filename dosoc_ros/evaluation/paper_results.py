"""The paper's published numbers (Tables 1, 3, 4, 5, 6 and section 3.4), for side-by-side reports.

Percentages are as printed in the paper; ``None`` where the paper gives no value. The two
NASA Coulomb-counting rows are not from the paper: they are the causal baselines measured
for this project (DESIGN.md), the bar the paper's NASA figures miss by a factor of 29.
:data:`PANASONIC` holds other authors' published results on the Panasonic 18650PF set.
"""

from __future__ import annotations

from dosoc_ros.evaluation.benchmark import COULOMB, DO_EKF, DO_EKFRES, EKF, MI_ELM, SAGE_HUSA

#: Synthetic benchmark: Table 1 (3-way ranks), Table 4 (5-way ranks) and Table 6.
SYNTHETIC = {
    EKF: {
        "rmse_pct": 1.569,
        "rmse_std_pct": 0.591,
        "mae_pct": 1.362,
        "rank_table1": 2.90,
        "rank_table4": 3.67,
        "ms_per_scenario": 1565.792,
        "us_per_sample": 1739.769,
        "trainable_parameters": 0,
    },
    DO_EKF: {
        "rmse_pct": 1.097,
        "rmse_std_pct": 0.482,
        "mae_pct": 1.002,
        "rank_table1": 1.93,
        "rank_table4": 2.40,
        "ms_per_scenario": 0.000607,
        "us_per_sample": 0.000674,
        "trainable_parameters": 3,
    },
    DO_EKFRES: {
        "rmse_pct": 0.803,
        "rmse_std_pct": 0.394,
        "mae_pct": 0.715,
        "rank_table1": 1.17,
        "rank_table4": 1.33,
        "ms_per_scenario": 84.163,
        "us_per_sample": 93.515,
        "trainable_parameters": 144578,
    },
    MI_ELM: {
        "rmse_pct": 1.271,
        "rmse_std_pct": 0.267,
        "mae_pct": 1.023,
        "rank_table1": None,
        "rank_table4": 2.83,
        "ms_per_scenario": 2.975,
        "us_per_sample": 3.306,
        "trainable_parameters": 200,
    },
    SAGE_HUSA: {
        "rmse_pct": 3.981,
        "rmse_std_pct": 1.888,
        "mae_pct": 3.185,
        "rank_table1": None,
        "rank_table4": 4.77,
        "ms_per_scenario": 1416.563,
        "us_per_sample": 1573.959,
        "trainable_parameters": 0,
    },
}

#: Table 4's five-way Friedman test (the paper prints p < 0.001).
FRIEDMAN_TABLE4 = {"chi2": 80.7733, "p_value_below": 0.001}

#: Table 5: DO-EKFRes against each method.
PAIRWISE = {
    EKF: {"reduction_pct": 48.8, "rank_biserial": 0.987, "p_holm": 6.52e-8},
    DO_EKF: {"reduction_pct": 26.8, "rank_biserial": 0.940, "p_holm": 1.02e-6},
    MI_ELM: {"reduction_pct": 36.8, "rank_biserial": 0.824, "p_holm": 5.47e-5},
    SAGE_HUSA: {"reduction_pct": 79.8, "rank_biserial": 1.000, "p_holm": 1.86e-8},
}

#: Section 3.4: offline costs in seconds.
OFFLINE_SECONDS = {"qr_optimisation": 2461.557, "residual_training": 72.465}

#: Table 3: per battery, RMSE mean and standard deviation and MAE, percent.
NASA = {
    "B0005": {
        EKF: (21.645, 2.386, 18.823),
        DO_EKF: (11.554, 1.820, 9.838),
        DO_EKFRES: (10.312, 1.792, 8.463),
    },
    "B0006": {
        EKF: (26.979, 4.687, 23.531),
        DO_EKF: (16.795, 4.777, 14.530),
        DO_EKFRES: (15.549, 4.745, 13.254),
    },
    "B0007": {
        EKF: (20.085, 2.594, 17.107),
        DO_EKF: (10.841, 1.220, 9.120),
        DO_EKFRES: (9.616, 1.207, 7.803),
    },
    "B0018": {
        EKF: (22.198, 1.749, 19.081),
        DO_EKF: (11.889, 1.601, 10.056),
        DO_EKFRES: (10.660, 1.559, 8.721),
    },
    "macro": {
        EKF: (22.727, 2.854, 19.636),
        DO_EKF: (12.770, 2.355, 10.886),
        DO_EKFRES: (11.534, 2.326, 9.560),
    },
}

#: NASA LOBO macro RMSE (percent) of the causal baselines measured for this project (DESIGN.md).
NASA_MEASURED_BASELINES = {
    f"{COULOMB} (previous-cycle capacity)": 0.399,
    f"{COULOMB} (nominal capacity)": 13.24,
}

#: Published results on the Panasonic 18650PF set (``dosoc_ros/data/panasonic_18650pf/SOURCE.md``),
#: SOC MAE in percent against the nominal 2.9 Ah. Their models, training data and test drives
#: are the authors' own, so they are figures for orientation, not the same experiment.
PANASONIC = [
    {
        "source": "Chemali et al., IEEE Trans. Ind. Electron. 65 (2018)",
        "model": "LSTM",
        "condition": "fixed ambient temperature (compared with 25 degC here)",
        "temperature_c": 25.0,
        "mae_pct": 0.573,
    },
    {
        "source": "Chemali et al., J. Power Sources 400 (2018)",
        "model": "deep feedforward network",
        "condition": "25 degC",
        "temperature_c": 25.0,
        "mae_pct": 1.10,
    },
    {
        "source": "Chemali et al., J. Power Sources 400 (2018)",
        "model": "deep feedforward network",
        "condition": "-20 degC",
        "temperature_c": -20.0,
        "mae_pct": 2.17,
    },
]
