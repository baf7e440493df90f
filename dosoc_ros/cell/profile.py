"""Cell profiles: datasheet values, the OCV table and the aging/temperature model (YAML).

The effective parameters at a temperature and SOH follow Appendix B.9.1 of the paper, with
the piecewise-linear correction factors of :func:`dosoc_ros.cell.ecm.effective`. Every
coefficient is optional: absent ones mean no dependence, except ``k_q_age`` which defaults
to 1, so ``Q_eff = capacity_ah * SOH`` as the paper's causal SOH defines it.

SOH forecast (not in the paper; absent: none). The causal SOH of a record is its previous
record's capacity, but a lithium-ion cell's capacity is not that: it fades a little each
cycle and recovers after a long rest (NASA PCoE cells: +2 to +10 % after rests of days).
With the rest before the record known (``rest_s``), the filter uses::

    SOH_used = SOH * exp(soh_fade_per_record
                         + soh_recovery_per_log_rest * max(ln(rest_s / soh_rest_ref_s), 0))

``dosoc identify`` fits the two coefficients on consecutive records of the training data
(:mod:`dosoc_ros.training.soh_forecast`). Where the rest is unknown (a first record, a CSV
file without absolute time) the SOH is used as it is. A record whose SOH was never measured
(a cell's first record: Appendix B.2 puts 1.0 there) uses ``soh_prior`` instead, what cells
of this type hold when new (default 1.0; the NASA cells delivered 1.86 of their 2.0 Ah).

Arrhenius temperature law (absent: none). ``resistance_activation_k`` is ``B = E_a / R`` in
kelvin: R0 and R1 scale by ``exp(B (1 / T - 1 / T_ref))`` (absolute temperatures), the law of
a thermally activated conduction and charge transfer, for a profile fitted at one temperature
and used at others (``dosoc identify`` fits ``B`` where the records span temperatures, else
assumes :data:`DEFAULT_ACTIVATION_K`). It replaces the paper's linear ``k_r*_low_t`` /
``k_r*_high_t`` and the R0 and R1 tables: two laws for one parameter would be ambiguous.

Hysteresis (absent: none). ``hysteresis_v`` is half the gap between the OCV after charge and
after discharge, ``hysteresis_rate`` how fast the voltage crosses between them per unit of SOC
moved (:mod:`dosoc_ros.cell.ecm`); the OCV table is then the middle of the two branches.
Flat-OCV chemistries (LFP) need it: 10 mV of hysteresis on a 1 mV per % plateau is 10 % SOC.
``hysteresis_v_at_t`` gives the half-gap per table temperature instead (the rate is shared).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from dosoc_ros.cell import ecm
from dosoc_ros.cell.ecm import EffectiveParams
from dosoc_ros.cell.ocv import OcvSurface, OcvTable
from dosoc_ros.files import FileFormatError, dump_yaml, load_yaml_mapping

_REQUIRED = (
    "capacity_ah",
    "r0_ohm",
    "r1_ohm",
    "c1_farad",
    "temp_coeff_v_per_c",
    "t_ref_c",
    "ocv_soc",
    "ocv_v",
)
_COEFFICIENTS = {
    "k_r0_age": 0.0,
    "k_r1_age": 0.0,
    "k_c1_age": 0.0,
    "k_q_age": 1.0,
    "k_r0_low_t": 0.0,
    "k_r0_high_t": 0.0,
    "k_r1_low_t": 0.0,
    "k_r1_high_t": 0.0,
    "k_q_low_t": 0.0,
}
_FORECAST = ("soh_fade_per_record", "soh_recovery_per_log_rest", "soh_rest_ref_s", "soh_prior")
_HYSTERESIS = ("hysteresis_v", "hysteresis_rate")
#: Largest hysteresis half-gap a profile may hold, volts.
MAX_HYSTERESIS_V = 0.2
#: Parameters that may be given as tables over ``table_temperature_c``.
_TEMPERATURE_TABLES = ("r0_ohm_at_t", "r1_ohm_at_t", "c1_farad_at_t", "capacity_ah_at_t")
#: The temperature coefficients a table replaces (both at once would be ambiguous).
_TABLE_REPLACES = {
    "r0_ohm_at_t": ("k_r0_low_t", "k_r0_high_t"),
    "r1_ohm_at_t": ("k_r1_low_t", "k_r1_high_t"),
    "capacity_ah_at_t": ("k_q_low_t",),
}


#: How far (degC) a temperature may lie beyond the ones a profile was fitted at before it is said.
FIT_TEMPERATURE_MARGIN_C = 2.0
#: Largest ``resistance_activation_k`` a profile may hold (E_a / R, kelvin; about 83 kJ/mol).
MAX_ACTIVATION_K = 10_000.0
#: ``B = E_a / R`` (kelvin) of the resistances' Arrhenius law ``dosoc identify`` assumes where the
#: records cannot measure it (one temperature, or temperature tied to SOC): 3000 K, E_a = 25 kJ/mol,
#: what one profile fitted on the shared Panasonic cell's fit files at five temperatures finds.
#: Holding the resistances constant (B = 0) is an assumption too, and a worse one
#: (docs/training.md: ``scripts/one_temperature_study.py``).
DEFAULT_ACTIVATION_K = 3000.0
#: Molar gas constant, J / (mol K): E_a = R B.
GAS_CONSTANT_J_PER_MOL_K = 8.314462618
#: The linear temperature coefficients of R0 and R1 (the paper's), which either Arrhenius law replaces.
RESISTANCE_TEMPERATURE_KEYS = ("k_r0_low_t", "k_r0_high_t", "k_r1_low_t", "k_r1_high_t")


class ProfileError(FileFormatError):
    """A cell profile is missing a field or holds a value no cell can have."""


@dataclass(frozen=True)
class CellProfile:
    """A first-order ECM cell: nominal parameters, OCV table and correction coefficients."""

    capacity_ah: float
    r0_ohm: float
    r1_ohm: float
    c1_farad: float
    temp_coeff_v_per_c: float
    t_ref_c: float
    ocv_soc: tuple[float, ...]
    ocv_v: tuple[float, ...]
    k_r0_age: float = 0.0
    k_r1_age: float = 0.0
    k_c1_age: float = 0.0
    k_q_age: float = 1.0
    k_r0_low_t: float = 0.0
    k_r0_high_t: float = 0.0
    k_r1_low_t: float = 0.0
    k_r1_high_t: float = 0.0
    k_q_low_t: float = 0.0
    resistance_activation_k: float = 0.0
    extrapolation_activation_k: float = 0.0
    soh_fade_per_record: float = 0.0
    soh_recovery_per_log_rest: float = 0.0
    soh_rest_ref_s: float = 14400.0
    soh_prior: float = 1.0
    hysteresis_v: float = 0.0
    hysteresis_rate: float = 0.0
    table_temperature_c: tuple[float, ...] = ()
    r0_ohm_at_t: tuple[float, ...] = ()
    r1_ohm_at_t: tuple[float, ...] = ()
    c1_farad_at_t: tuple[float, ...] = ()
    capacity_ah_at_t: tuple[float, ...] = ()
    ocv_v_at_t: tuple[tuple[float, ...], ...] = ()
    hysteresis_v_at_t: tuple[float, ...] = ()
    #: ``(low, high)``: the cell temperatures of the samples the profile was fitted on (each table
    #: temperature is its group's median, the group spans more); empty: the table temperatures,
    #: or unknown without tables.
    fit_temperature_c: tuple[float, ...] = ()
    name: str = "cell"
    description: str = ""

    def __post_init__(self) -> None:
        for key in ("capacity_ah", "r1_ohm", "c1_farad"):
            _require(key, getattr(self, key), positive=True)
        _require("r0_ohm", self.r0_ohm, positive=False)
        for key in ("temp_coeff_v_per_c", "t_ref_c", *_COEFFICIENTS, *_FORECAST):
            _require_finite(key, getattr(self, key))
        _require("soh_rest_ref_s", self.soh_rest_ref_s, positive=True)
        if not 0.0 < self.soh_prior <= 2.0:
            raise ProfileError(f"cell profile field soh_prior must be in (0, 2], got {self.soh_prior}")
        if abs(self.soh_fade_per_record) > 0.1 or not 0.0 <= self.soh_recovery_per_log_rest <= 0.1:
            raise ProfileError(
                "cell profile fields soh_fade_per_record / soh_recovery_per_log_rest must be a few "
                f"percent at most (recovery >= 0), got {self.soh_fade_per_record}, "
                f"{self.soh_recovery_per_log_rest}"
            )
        self._check_hysteresis()
        self._check_activation()
        for key in _COEFFICIENTS:
            if key.endswith("_t") and getattr(self, key) < 0.0:
                raise ProfileError(f"cell profile field {key} must be >= 0, got {getattr(self, key)}")
        try:
            table = OcvTable(np.asarray(self.ocv_soc), np.asarray(self.ocv_v))
        except ValueError as exc:
            raise ProfileError(f"cell profile field ocv_soc/ocv_v: {exc}") from exc
        object.__setattr__(self, "ocv_soc", tuple(float(x) for x in self.ocv_soc))
        object.__setattr__(self, "ocv_v", tuple(float(x) for x in self.ocv_v))
        object.__setattr__(self, "_ocv", table)
        self._check_temperature_tables()
        self._check_fit_temperatures()
        self._check_extrapolation()
        rows, temps = (
            (self.ocv_v_at_t, self.table_temperature_c)
            if self.ocv_v_at_t
            else ((self.ocv_v,), (self.t_ref_c,))
        )
        try:
            surface = OcvSurface(np.asarray(self.ocv_soc), np.asarray(temps), np.asarray(rows))
        except ValueError as exc:
            raise ProfileError(f"cell profile field ocv_v_at_t: {exc}") from exc
        object.__setattr__(self, "_surface", surface)

    def _check_hysteresis(self) -> None:
        """A half-gap within physical reach needs a positive rate to move between branches."""
        for key in _HYSTERESIS:
            _require_finite(key, getattr(self, key))
            if getattr(self, key) < 0.0:
                raise ProfileError(f"cell profile field {key} must be >= 0, got {getattr(self, key)}")
        if self.hysteresis_v > MAX_HYSTERESIS_V:
            raise ProfileError(
                f"cell profile field hysteresis_v is half the charge/discharge OCV gap, at most "
                f"{MAX_HYSTERESIS_V} V; got {self.hysteresis_v}"
            )
        table = tuple(float(x) for x in self.hysteresis_v_at_t)
        object.__setattr__(self, "hysteresis_v_at_t", table)
        if table and not self.table_temperature_c:
            raise ProfileError(
                "cell profile field hysteresis_v_at_t is given without table_temperature_c (the "
                "temperatures its values belong to)"
            )
        if table and (
            len(table) != len(self.table_temperature_c)
            or not all(0.0 <= x <= MAX_HYSTERESIS_V for x in table)
        ):
            raise ProfileError(
                f"cell profile field hysteresis_v_at_t needs {len(self.table_temperature_c)} values (one per "
                f"table temperature) between 0 and {MAX_HYSTERESIS_V} V, got {list(table)}"
            )
        if self.has_hysteresis and self.hysteresis_rate <= 0.0:
            raise ProfileError(
                "cell profile field hysteresis_rate must be > 0 when hysteresis_v or hysteresis_v_at_t "
                "is set "
                f"(got {self.hysteresis_rate}); typical values are 10 to 300 per unit SOC"
            )

    def _check_activation(self) -> None:
        """An Arrhenius law within physical reach, the only temperature law of R0 and R1."""
        if self._arrhenius_b("resistance_activation_k"):
            self._refuse_beside(
                "resistance_activation_k",
                (*RESISTANCE_TEMPERATURE_KEYS, "r0_ohm_at_t", "r1_ohm_at_t"),
                "the temperature dependence of the resistances",
            )

    def _check_extrapolation(self) -> None:
        """A law beyond the fitted temperatures needs those temperatures, and no law over all of them."""
        if not self._arrhenius_b("extrapolation_activation_k"):
            return
        if not self.fit_temperature_c:
            raise ProfileError(
                "cell profile field extrapolation_activation_k continues the resistances beyond the "
                "temperatures the profile was fitted at, and it has no fit_temperature_c [low, high] to say "
                "where they end"
            )
        self._refuse_beside(
            "extrapolation_activation_k",
            ("resistance_activation_k", *RESISTANCE_TEMPERATURE_KEYS),
            "the resistances beyond the fitted temperatures",
        )

    def _arrhenius_b(self, key: str) -> float:
        """The B of field ``key``, refused outside 0 to :data:`MAX_ACTIVATION_K` kelvin."""
        b = getattr(self, key)
        _require_finite(key, b)
        if not 0.0 <= b <= MAX_ACTIVATION_K:
            raise ProfileError(
                f"cell profile field {key} is E_a / R in kelvin, 0 to {MAX_ACTIVATION_K:g} "
                f"(0 to {MAX_ACTIVATION_K * GAS_CONSTANT_J_PER_MOL_K / 1e3:.0f} kJ/mol); got {b}"
            )
        return b

    def _refuse_beside(self, key: str, others: tuple[str, ...], what: str) -> None:
        """Refuse ``key`` beside any of ``others`` set: two laws for one thing would be ambiguous."""
        clash = [k for k in others if getattr(self, k)]
        if clash:
            raise ProfileError(f"cell profile fields {key} and {', '.join(clash)} both set {what}; keep one")

    @property
    def extrapolates_resistances(self) -> bool:
        """Whether R0 and R1 follow ``extrapolation_activation_k`` beyond ``fit_temperature_c``."""
        return self.extrapolation_activation_k > 0.0

    @property
    def has_temperature_law(self) -> bool:
        """Whether R0 and R1 follow the Arrhenius law of ``resistance_activation_k``."""
        return self.resistance_activation_k > 0.0

    @property
    def has_hysteresis(self) -> bool:
        return self.largest_hysteresis_v > 0.0

    @property
    def largest_hysteresis_v(self) -> float:
        """The widest half-gap the profile holds, at any temperature (0: no hysteresis)."""
        return max((self.hysteresis_v, *self.hysteresis_v_at_t))

    def _check_fit_temperatures(self) -> None:
        span = tuple(float(x) for x in self.fit_temperature_c)
        object.__setattr__(self, "fit_temperature_c", span)
        if span and (len(span) != 2 or not np.all(np.isfinite(span)) or span[0] > span[1]):
            raise ProfileError(
                f"cell profile field fit_temperature_c must be [low, high] in degC, got {list(span)}"
            )

    @property
    def covered_temperature_c(self) -> tuple[float, float] | None:
        """The temperatures the profile was fitted at: ``fit_temperature_c`` widened to the table
        temperatures where it has tables; None where neither is known (a hand-written profile)."""
        if not self.has_temperature_tables:
            return tuple(self.fit_temperature_c) or None
        low, high = self.fit_temperature_c or (self.table_temperature_c[0], self.table_temperature_c[-1])
        return min(low, self.table_temperature_c[0]), max(high, self.table_temperature_c[-1])

    def beyond_fit(self, temperature_c: np.ndarray) -> np.ndarray:
        """Where a temperature lies more than :data:`FIT_TEMPERATURE_MARGIN_C` beyond
        :attr:`covered_temperature_c` (False everywhere where that is unknown)."""
        temperature_c = np.asarray(temperature_c, dtype=np.float64)
        covered = self.covered_temperature_c
        if covered is None:
            return np.zeros(temperature_c.shape, dtype=bool)
        low, high = covered
        return (temperature_c < low - FIT_TEMPERATURE_MARGIN_C) | (
            temperature_c > high + FIT_TEMPERATURE_MARGIN_C
        )

    def extrapolation(self) -> str:
        """What the parameters are at temperatures beyond those the profile was fitted at."""
        if self.extrapolates_resistances:
            low, high = self.fit_temperature_c
            rest = (
                "the other parameters those of the nearest table temperature"
                if self.has_temperature_tables
                else "its OCV its temperature coefficient"
            )
            return (
                f"there its resistances follow the Arrhenius law (B {self.extrapolation_activation_k:.0f} K) "
                f"from the nearer end of its fitted {low:g} to {high:g} degC, {rest}"
            )
        if self.has_temperature_tables:
            table = self.table_temperature_c
            return (
                f"beyond its tables ({table[0]:g} to {table[-1]:g} degC) the parameters of the nearest "
                "table temperature were used"
            )
        if self.has_temperature_law:
            return (
                f"there its resistances follow its Arrhenius law (B {self.resistance_activation_k:.0f} K) "
                "and its OCV its temperature coefficient"
            )
        return (
            "it has no temperature law for its resistances, so they were held as fitted "
            "(resistance_activation_k gives them an Arrhenius law; dosoc identify assumes "
            f"{DEFAULT_ACTIVATION_K:g} K where its records cannot measure one)"
        )

    def _check_temperature_tables(self) -> None:
        """Tables over ``table_temperature_c`` replace the temperature coefficients of their parameter."""
        grid = tuple(float(x) for x in self.table_temperature_c)
        object.__setattr__(self, "table_temperature_c", grid)
        tables = {key: getattr(self, key) for key in _TEMPERATURE_TABLES}
        present = (
            [key for key, values in tables.items() if len(values)]
            + (["ocv_v_at_t"] if self.ocv_v_at_t else [])
            + (["hysteresis_v_at_t"] if self.hysteresis_v_at_t else [])
        )
        if not present:
            if grid:
                raise ProfileError("cell profile field table_temperature_c is given but no table uses it")
            return
        if len(grid) < 2 or not np.all(np.isfinite(grid)) or np.any(np.diff(grid) <= 0.0):
            raise ProfileError(
                "cell profile field table_temperature_c must hold two or more increasing temperatures, "
                f"got {list(grid)}"
            )
        for key, values in tables.items():
            if not len(values):
                continue
            values = tuple(float(x) for x in values)
            if len(values) != len(grid) or not np.all(np.isfinite(values)):
                raise ProfileError(
                    f"cell profile field {key} needs {len(grid)} finite values (one per table temperature)"
                )
            if min(values) < 0.0 or (key != "r0_ohm_at_t" and min(values) <= 0.0):
                raise ProfileError(f"cell profile field {key} must be positive, got {list(values)}")
            object.__setattr__(self, key, values)
            for coeff in _TABLE_REPLACES.get(key, ()):
                if getattr(self, coeff) != 0.0:
                    raise ProfileError(
                        f"cell profile fields {key} and {coeff} both set the temperature dependence; keep one"
                    )
        if self.ocv_v_at_t:
            rows = tuple(tuple(float(x) for x in row) for row in self.ocv_v_at_t)
            if len(rows) != len(grid) or any(len(r) != len(self.ocv_soc) for r in rows):
                raise ProfileError(
                    f"cell profile field ocv_v_at_t needs {len(grid)} rows of {len(self.ocv_soc)} voltages "
                    "(one row per table temperature, on the ocv_soc grid)"
                )
            object.__setattr__(self, "ocv_v_at_t", rows)

    @property
    def ocv_surface(self) -> OcvSurface:
        """OCV over SOC and temperature (one row, the ``ocv_v`` table, without ``ocv_v_at_t``)."""
        return self._surface  # type: ignore[attr-defined]

    @property
    def has_temperature_tables(self) -> bool:
        return bool(self.table_temperature_c)

    @property
    def ocv(self) -> OcvTable:
        """The OCV table as an interpolator."""
        return self._ocv  # type: ignore[attr-defined]

    def effective(self, temperature_c: np.ndarray, soh: np.ndarray, xp=np) -> EffectiveParams:
        """R0, R1, C1 and Q_eff at the given temperatures and SOH (:func:`dosoc_ros.cell.ecm.effective`)."""
        return ecm.effective(self, temperature_c, soh, xp)

    def forecast_soh(
        self, soh: np.ndarray, rest_s: np.ndarray, measured: np.ndarray | bool = True
    ) -> np.ndarray:
        """The SOH the filter uses for a record: ``soh`` moved by the fade and rest-recovery model.

        ``rest_s`` is the rest before each record (NaN: unknown, ``soh`` unchanged); where
        ``measured`` is False the SOH is a placeholder and ``soh_prior`` replaces it.
        """
        soh = np.where(measured, np.asarray(soh, dtype=np.float64), self.soh_prior)
        rest_s = np.asarray(rest_s, dtype=np.float64)
        known = np.isfinite(rest_s)
        log_rest = np.log(np.where(known & (rest_s > 0.0), rest_s, self.soh_rest_ref_s) / self.soh_rest_ref_s)
        step = self.soh_fade_per_record + self.soh_recovery_per_log_rest * np.maximum(log_rest, 0.0)
        return np.where(known, soh * np.exp(step), soh)

    def terminal_voltage(
        self,
        soc: np.ndarray,
        vrc_v: np.ndarray,
        current_a: np.ndarray,
        temperature_c: np.ndarray,
        r0_ohm: np.ndarray,
        hysteresis_voltage_v: np.ndarray | float = 0.0,
    ) -> np.ndarray:
        """Measurement model at ``soc``, with ``hysteresis_voltage_v`` (``M h``) added to the OCV
        (:func:`dosoc_ros.cell.ecm.terminal_voltage`)."""
        return ecm.terminal_voltage(
            self.ocv_surface.value(soc, temperature_c) + hysteresis_voltage_v,
            vrc_v,
            current_a,
            r0_ohm,
            temperature_c,
            self.temp_coeff_v_per_c,
            self.t_ref_c,
        )

    def soc_at_voltage(
        self,
        voltage_v: np.ndarray,
        current_a: np.ndarray,
        temperature_c: np.ndarray,
        soh: np.ndarray,
        vrc_v: np.ndarray | float = 0.0,
    ) -> np.ndarray:
        """SOC whose model voltage, with the RC voltage ``vrc_v`` (0: a rested cell), equals a
        measured voltage (OCV lookup)."""
        r0 = self.effective(temperature_c, soh).r0_ohm
        ocv = ecm.rested_ocv(voltage_v, current_a, r0, temperature_c, self.temp_coeff_v_per_c, self.t_ref_c)
        return self.ocv_surface.inverse(ocv + vrc_v, temperature_c)

    def replace(self, **changes: object) -> CellProfile:
        """A copy with some fields changed (validated again)."""
        data = self.to_dict()
        data.update(changes)
        return CellProfile(**data)

    def to_dict(self) -> dict:
        """Plain-Python form, the same keys as the YAML file."""
        data = asdict(self)
        for key in ("ocv_soc", "ocv_v", "table_temperature_c", "fit_temperature_c", *_TEMPERATURE_TABLES):
            data[key] = list(getattr(self, key))
        data["ocv_v_at_t"] = [list(row) for row in self.ocv_v_at_t]
        data["hysteresis_v_at_t"] = list(self.hysteresis_v_at_t)
        for key in (
            "table_temperature_c",
            "fit_temperature_c",
            *_TEMPERATURE_TABLES,
            "ocv_v_at_t",
            "hysteresis_v_at_t",
        ):
            if not data[key]:
                del data[key]
        if not self.has_hysteresis and not self.hysteresis_rate:
            for key in _HYSTERESIS:
                del data[key]
        if not self.has_temperature_law:
            del data["resistance_activation_k"]
        if not self.extrapolates_resistances:
            del data["extrapolation_activation_k"]
        return data

    def save(self, path: str | Path, header: str = "") -> Path:
        """Write the profile as YAML, atomically."""
        data = {k: _tidy(v) for k, v in self.to_dict().items()}
        return dump_yaml(path, data, header=header)

    @classmethod
    def from_dict(cls, data: dict, source: str = "cell profile") -> CellProfile:
        """Build from a mapping; unknown or missing keys are named in the error."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown and {"theta", "p0"} <= set(data):
            raise ProfileError(
                f"{source}: a Q/R file (theta, p0, ...), not a cell profile; "
                "it goes where a Q/R file is asked for (--qr, qr_file)"
            )
        if unknown:
            raise ProfileError(f"{source}: unknown field(s) {unknown}; known: {sorted(known)}")
        missing = [key for key in _REQUIRED if key not in data]
        if missing:
            raise ProfileError(f"{source}: missing field(s) {missing}")
        values = {}
        for key, value in data.items():
            if key in ("name", "description"):
                values[key] = str(value)
            elif key in (
                "ocv_soc",
                "ocv_v",
                "table_temperature_c",
                "fit_temperature_c",
                "hysteresis_v_at_t",
                *_TEMPERATURE_TABLES,
            ):
                values[key] = _as_floats(key, value, source)
            elif key == "ocv_v_at_t":
                if not isinstance(value, (list, tuple)):
                    raise ProfileError(f"{source}: field ocv_v_at_t must be a list of rows of numbers")
                values[key] = tuple(
                    _as_floats(f"ocv_v_at_t[{i}]", row, source) for i, row in enumerate(value)
                )
            else:
                values[key] = _as_float(key, value, source)
        try:
            return cls(**values)
        except ProfileError as exc:
            raise ProfileError(f"{source}: {exc}") from exc

    @classmethod
    def load(cls, path: str | Path) -> CellProfile:
        """Load a profile from a YAML or JSON file."""
        return cls.from_dict(load_yaml_mapping(path, "cell profile"), source=f"cell profile {path}")


def _tidy(value: object) -> object:
    """Numbers as plain floats with 10 significant digits, lists element-wise."""
    if isinstance(value, list):
        return [_tidy(v) for v in value]
    if isinstance(value, (int, float, np.floating)) and not isinstance(value, bool):
        return float(f"{float(value):.10g}")
    return value


def _as_floats(key: str, value: object, source: str) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)):
        raise ProfileError(f"{source}: field {key} must be a list of numbers")
    return tuple(_as_float(f"{key}[{i}]", v, source) for i, v in enumerate(value))


def _as_float(key: str, value: object, source: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ProfileError(f"{source}: field {key} must be a number, got {value!r}")
    return float(value)


def _require_finite(key: str, value: float) -> None:
    if not np.isfinite(value):
        raise ProfileError(f"cell profile field {key} must be finite, got {value}")


def _require(key: str, value: float, positive: bool) -> None:
    _require_finite(key, value)
    if positive and value <= 0.0:
        raise ProfileError(f"cell profile field {key} must be > 0, got {value}")
    if not positive and value < 0.0:
        raise ProfileError(f"cell profile field {key} must be >= 0 (a negative resistance), got {value}")
