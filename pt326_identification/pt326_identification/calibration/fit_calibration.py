"""Fit the sensor calibration T(V) from a table of (temperature, measured signal) points.

Plain Python (numpy); no ROS. The paper's eq. (1) is the least-squares cubic through its
Table 1::

    T = c0 V^3 + c1 V^2 + c2 V + c3,   (c0..c3) = argmin sum_i (T_i - T(V_i))^2
      = 0.0720 V^3 - 0.3033 V^2 + 2.2459 V + 38.1792                         (1)

The fit is refused (:class:`CalibrationFitError`) when it cannot serve as a calibration:

* fewer than ``order + 2`` points (a least-squares fit needs at least one point more than it
  has coefficients, or the residuals say nothing), or fewer distinct voltages than
  coefficients;
* a non-finite value in the table;
* a polynomial that is not strictly increasing over the measured range of V (one voltage
  would then stand for two temperatures); checked with
  :func:`pt326_driver.bench.calibration.is_increasing` and the node's own
  :class:`~pt326_driver.bench.calibration.Calibration`.

The command ``fit_calibration TABLE.csv`` prints the residual of every point and the RMS and
writes the ``calibration`` node's ``--params-file`` (``coefficients``, highest power first, and
``signal_range``, by default the measured range of the table).
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pt326_driver.bench.calibration import Calibration, CalibrationError, is_increasing
from pt326_driver.ros.params_files import section
from pt326_identification.cli_support import InputError, rounded, run_command, write_yaml

DEFAULT_ORDER = 3


#: a table beyond these is no calibration of a DAQ's input (and overflows the fit)
PLAUSIBLE_VOLTS, PLAUSIBLE_DEGC = 1e3, 1e4


class CalibrationFitError(InputError):
    """A table that cannot give a calibration; the message says why."""


@dataclass(frozen=True)
class CalibrationTable:
    temperatures: np.ndarray  # degC
    voltages: np.ndarray  # measured signal, V
    source: str = ""


@dataclass(frozen=True)
class CalibrationFit:
    """A least-squares polynomial T(V) and how well it matches the table."""

    coefficients: tuple[float, ...]  # highest power first (numpy.polyval order)
    voltages: np.ndarray
    temperatures: np.ndarray
    signal_range: tuple[float, float]

    @property
    def order(self) -> int:
        return len(self.coefficients) - 1

    @property
    def fitted(self) -> np.ndarray:
        return np.polyval(self.coefficients, self.voltages)

    @property
    def residuals(self) -> np.ndarray:
        """Table temperature minus fitted temperature at each point (degC)."""
        return self.temperatures - self.fitted

    @property
    def rms(self) -> float:
        return float(np.sqrt(np.mean(self.residuals ** 2)))

    def calibration(self) -> Calibration:
        return Calibration(self.coefficients, self.signal_range)


def read_table(path: str | Path) -> CalibrationTable:
    """A CSV of (temperature degC, measured signal V) rows, like params/calibration_table1.csv.

    Lines starting with ``#`` are comments. A header row is optional; with one, the columns
    are found by name (``temp...`` and ``...volt...``, ``...signal...`` or ``..._V``), else the
    first column is the temperature and the second the voltage.
    """
    path = Path(path)
    if not path.is_file():
        raise CalibrationFitError(f"no such file: {path}")
    rows = [r for r in csv.reader(line for line in path.read_text().splitlines()
                                  if line.strip() and not line.lstrip().startswith("#"))]
    if not rows:
        raise CalibrationFitError(f"{path}: no rows")
    t_col, v_col = 0, 1
    if not _is_number(rows[0][0]):
        header = [h.strip().lower() for h in rows[0]]
        t_col = _column(header, lambda h: "temp" in h or h in ("t", "t_degc"), path)
        v_col = _column(header, lambda h: ("volt" in h or "signal" in h or h == "v"
                                           or h.endswith("_v")), path)
        rows = rows[1:]
    temps, volts = [], []
    for number, row in enumerate(rows, start=1):
        try:
            temps.append(float(row[t_col]))
            volts.append(float(row[v_col]))
        except (ValueError, IndexError):
            raise CalibrationFitError(f"{path}: data row {number} is not two numbers: "
                                      f"{','.join(row)!r}") from None
    return CalibrationTable(np.array(temps), np.array(volts), str(path))


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _column(header: list[str], matches, path: Path) -> int:
    found = [i for i, name in enumerate(header) if matches(name)]
    if len(found) != 1:
        raise CalibrationFitError(f"{path}: cannot tell which column is which from the header "
                                  f"{header}; name them temperature_degC,measured_signal_V")
    return found[0]


def fit_calibration(voltages, temperatures, order: int = DEFAULT_ORDER,
                    signal_range: tuple[float, float] | None = None) -> CalibrationFit:
    """Least-squares polynomial T(V) of ``order``; refuses what cannot serve as a calibration.

    ``signal_range`` (default: the measured range of the table) is where the polynomial must
    be strictly increasing and what the calibration node is told it holds for.
    """
    v = np.asarray(voltages, dtype=float).ravel()
    t = np.asarray(temperatures, dtype=float).ravel()
    if not isinstance(order, int) or order < 1:
        raise CalibrationFitError(f"the order must be a whole number >= 1, got {order!r}")
    if len(v) != len(t):
        raise CalibrationFitError(f"{len(v)} voltages but {len(t)} temperatures")
    bad = [i + 1 for i in range(len(v)) if not (math.isfinite(v[i]) and math.isfinite(t[i]))]
    if bad:
        raise CalibrationFitError(f"non-finite value in point(s) {bad}: every temperature and "
                                  "voltage must be a finite number")
    if len(v) < order + 2:
        raise CalibrationFitError(
            f"too few points: an order-{order} least-squares fit needs at least {order + 2} "
            f"points (one more than its {order + 1} coefficients), got {len(v)}")
    if len(np.unique(v)) < order + 1:
        raise CalibrationFitError(f"only {len(np.unique(v))} distinct voltages; an "
                                  f"order-{order} fit needs {order + 1}")
    if np.max(np.abs(v)) > PLAUSIBLE_VOLTS or np.max(np.abs(t)) > PLAUSIBLE_DEGC:
        raise CalibrationFitError(f"values beyond any bench's: |V| must be at most "
                                  f"{PLAUSIBLE_VOLTS:g} V and |T| at most {PLAUSIBLE_DEGC:g} "
                                  "degC")
    try:
        coefficients = tuple(float(c) for c in np.polyfit(v, t, order))
    except np.linalg.LinAlgError as exc:
        raise CalibrationFitError(f"the least-squares fit failed: {exc}") from None
    lo, hi = (float(v.min()), float(v.max())) if signal_range is None else \
        (float(signal_range[0]), float(signal_range[1]))
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise CalibrationFitError(f"signal range must be two finite volts, low < high; got "
                                  f"{lo}..{hi}")
    if not is_increasing(coefficients, lo, hi):
        slope = np.poly1d(coefficients).deriv()
        where = [r.real for r in np.atleast_1d(slope.roots)
                 if abs(r.imag) < 1e-9 and lo <= r.real <= hi]
        at = f" (its slope is zero at V = {where[0]:.3f})" if where else \
            f" (its slope at {lo:g} V is {slope(lo):.3g})"
        raise CalibrationFitError(
            f"the order-{order} fit is not strictly increasing over {lo:g}..{hi:g} V{at}, so a "
            "measured voltage would not map to one temperature; use a lower --order or check "
            "the table")
    try:
        Calibration(coefficients, (lo, hi))  # the node's own checks, so the node accepts it
    except CalibrationError as exc:
        raise CalibrationFitError(str(exc)) from None
    return CalibrationFit(coefficients, v, t, (lo, hi))


def format_report(fit: CalibrationFit) -> str:
    terms = []
    for power, c in zip(range(fit.order, -1, -1), fit.coefficients):
        sign = "-" if c < 0 else "+"
        body = f"{abs(c):.4f}" + ("" if power == 0 else " V" if power == 1 else f" V^{power}")
        terms.append((sign, body))
    equation = ("-" if terms[0][0] == "-" else "") + terms[0][1] + "".join(
        f" {s} {b}" for s, b in terms[1:])
    lines = [f"T = {equation}", "",
             "  point  V (V)      T table  T fit    residual (degC)",
             "  " + "-" * 50]
    for i, (v, t, f, r) in enumerate(zip(fit.voltages, fit.temperatures, fit.fitted,
                                         fit.residuals), start=1):
        lines.append(f"  {i:5d}  {v:8.4f}  {t:7.2f}  {f:7.2f}  {r:+9.3f}")
    lines.append(f"  RMS residual {fit.rms:.3f} degC over {len(fit.voltages)} points, "
                 f"max |residual| {np.max(np.abs(fit.residuals)):.3f} degC")
    return "\n".join(lines)


def calibration_parameters(fit: CalibrationFit) -> dict:
    """The --params-file content for this fit: the calibration node's coefficients, and the
    same coefficients for the driver's over-temperature trip (one source of truth)."""
    coefficients = [rounded(c, 8) for c in fit.coefficients]
    return {**section("calibration", {
                "coefficients": coefficients,
                "signal_range": [rounded(v, 8) for v in fit.signal_range]}),
            **section("driver", {"calibration_coefficients": list(coefficients)})}  # no alias


def _parse(argv):
    p = argparse.ArgumentParser(
        prog="fit_calibration",
        description="Least-squares polynomial T(V) from a calibration table (temperature, "
                    "measured voltage), e.g. params/calibration_table1.csv (the paper's "
                    "Table 1, giving eq. 1). Prints residuals and RMS; writes the calibration "
                    "node's --params-file.")
    p.add_argument("table", help="CSV with temperature (degC) and measured signal (V) columns")
    p.add_argument("--order", type=int, default=DEFAULT_ORDER,
                   help="polynomial order (default: %(default)s, as eq. 1)")
    p.add_argument("--signal-range", type=float, nargs=2, metavar=("LOW", "HIGH"),
                   help="measured-signal range the calibration holds for (V); default: the "
                        "table's measured range")
    p.add_argument("-o", "--output", metavar="FILE",
                   help="write the calibration node's --params-file YAML here")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = _parse(sys.argv[1:] if argv is None else argv)

    def body() -> int:
        table = read_table(args.table)
        fit = fit_calibration(table.voltages, table.temperatures, args.order,
                              tuple(args.signal_range) if args.signal_range else None)
        print(f"calibration fit of {table.source}: order {fit.order}, {len(fit.voltages)} "
              "points")
        print(format_report(fit))
        if args.output:
            path = write_yaml(args.output, calibration_parameters(fit), header=(
                f"Calibration T(V) fitted by fit_calibration from {table.source}\n"
                f"order {fit.order}, {len(fit.voltages)} points, RMS residual {fit.rms:.3f} degC\n"
                "Load with: --ros-args --params-file THIS_FILE (node: calibration)"))
            print(f"wrote {path}")
        return 0

    return run_command(body)


if __name__ == "__main__":
    raise SystemExit(main())
