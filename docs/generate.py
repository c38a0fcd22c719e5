"""Regenerate every number table of README.md and docs/, and docs/reproduce/, from fresh runs.

Usage, from the repository's root (auvtune importable, e.g. installed or ``PYTHONPATH=.``)::

    python docs/generate.py            # rewrite in place, print what changed
    python docs/generate.py --check    # write nothing; exit 1 if anything differs

Every generated table sits between two markers in a Markdown file::

    <!-- generated: NAME (docs/generate.py) -->
    ...
    <!-- end generated: NAME -->

and is rebuilt from the run folders of the commands its caption names, run here with the
command line's own code (``auvtune.cli.main.main``) into a temporary folder. docs/reproduce/
is ``auvtune reproduce``'s folder (report.md, report.json and the figures).

Texts are compared *numerically* (:func:`differences`): the words must be the same, each number
the same within one unit of its last printed digit (numbers differ in the last digits between
CPUs and BLAS kernels, see README, Reproducibility), integers below 1000 (counts, seeds, ids)
exactly, and numerical residues below 1e-6 count as equal. ``--check`` is what
tests/test_docs_generated.py runs.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import re
import shutil
import sys
import tempfile
from collections.abc import Callable
from decimal import Decimal, InvalidOperation
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MARKDOWN = ("README.md", "docs/*.md")
REPRODUCE = "docs/reproduce"
REPRODUCE_COMPARED = ("report.md", "report.json")
# copied from the runs into docs/ beside the tables they illustrate
FIGURES = {"docs/joint-roll.png": ("joint", "response_phi.png"),
           "docs/robust-tuning.png": ("robust-mean", "robust/robust.png")}
ATOL = 1e-6  # residues (a pole placement's miss of 1e-8) are noise, not results

_BLOCK = re.compile(r"(<!-- generated: (?P<name>[\w-]+) \(docs/generate\.py\) -->\n)"
                    r"(?P<body>.*?)(<!-- end generated: (?P=name) -->)", re.S)
_NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?![\w.])")


# ---------------------------------------------------------------------------------------
# numeric comparison


def _tolerance(a: str, b: str) -> float:
    """One unit of the coarser number's last printed digit (``46.5``: 0.1), at least ATOL."""
    def unit(text: str) -> float:
        try:
            return 10.0 ** Decimal(text).as_tuple().exponent
        except (InvalidOperation, TypeError):
            return 0.0
    return max(unit(a), unit(b), ATOL)


def _same_number(a: str, b: str) -> bool:
    x, y = float(a), float(b)
    if math.isnan(x) or math.isnan(y) or math.isinf(x) or math.isinf(y):
        return a == b
    exact = re.fullmatch(r"[-+]?\d+", a) and re.fullmatch(r"[-+]?\d+", b) and abs(x) < 1000
    if exact:
        return x == y
    return abs(x - y) <= _tolerance(a, b) * (1 + 1e-9)


def differences(old: str, new: str, limit: int = 10) -> list[str]:
    """How ``new`` differs from ``old``: the words exactly, the numbers within tolerance.

    Returns
    -------
    list of str
        One line per difference (at most ``limit``), empty when they agree.
    """
    old_words, new_words = _NUMBER.split(old), _NUMBER.split(new)
    old_numbers, new_numbers = _NUMBER.findall(old), _NUMBER.findall(new)
    found = []
    if old_words != new_words:
        for a, b in zip(old_words, new_words, strict=False):
            if a != b:
                at = next((i for i, (x, y) in enumerate(zip(a, b, strict=False))
                           if x != y), min(len(a), len(b)))
                start = max(at - 30, 0)
                found.append(f"text {a[start:at + 30]!r} -> {b[start:at + 30]!r}")
                break
        else:
            found.append(f"text: {len(old_words)} -> {len(new_words)} pieces")
        return found
    for index, (a, b) in enumerate(zip(old_numbers, new_numbers, strict=True)):
        if not _same_number(a, b):
            context = old_words[index][-40:].replace("\n", " ")
            found.append(f"...{context}{a} -> {b}")
            if len(found) >= limit:
                break
    return found


def only_noise(old: str, new: str) -> bool:
    """``new`` differs from ``old`` only in last digits (the same words, every number within
    tolerance and printed alike, or both residues): not worth rewriting a file for."""
    if differences(old, new):
        return False

    def printed(text: str) -> tuple:
        return Decimal(text).as_tuple().exponent, "e" in text.lower()

    return all(a == b or max(abs(float(a)), abs(float(b))) < ATOL or printed(a) == printed(b)
               for a, b in zip(_NUMBER.findall(old), _NUMBER.findall(new), strict=True))


# ---------------------------------------------------------------------------------------
# the runs


class Runs:
    """The commands behind the tables, each run once, in process, into ``folder``."""

    def __init__(self, folder: Path, *, reuse: bool = False) -> None:
        self.folder, self.reuse, self.done = folder, reuse, set()

    def cli(self, name: str, *args: str) -> Path:
        """``auvtune ARGS --out FOLDER/NAME`` (once); the run folder."""
        out = self.folder / name
        if out in self.done or (self.reuse and out.exists()):
            return out
        command = [*args, "--out", str(out)]
        print(f"  auvtune {' '.join(args)}", file=sys.stderr, flush=True)
        from auvtune.cli.main import main

        printed = io.StringIO()
        with contextlib.redirect_stdout(printed):
            try:
                main(command)
            except SystemExit as exc:
                if exc.code:
                    raise RuntimeError(f"auvtune {' '.join(command)} exited {exc.code}:\n"
                                       f"{printed.getvalue()[-2000:]}") from None
        self.done.add(out)
        return out

    def velocity(self) -> Path:
        return self.cli("velocity", "velocity")

    def velocity_current(self) -> Path:
        return self.cli("velocity-current", "velocity", "--current", "0.1-4")

    def roll(self) -> Path:
        return self.cli("roll", "roll", "--wave")

    def pitch(self) -> Path:
        return self.cli("pitch", "pitch", "--wave")


def _csv(path: Path):
    """A result file with the plain column names (kp, not kp_N_s_per_m)."""
    import pandas as pd

    from auvtune.units import strip

    return pd.read_csv(path).rename(columns=strip)


def g(value, digits: int = 4) -> str:
    """A number as the tables print it: ``digits`` significant figures."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "—"
    return f"{float(value):.{digits}g}"


def f2(value, decimals: int = 2) -> str:
    """Ms and the like: two decimals (1.99 and 2.00 read apart, ``2`` would not)."""
    if value is None or not math.isfinite(float(value)):
        return "—" if value is None or math.isnan(float(value)) else str(float(value))
    return f"{float(value):.{decimals}f}"


def _yes(value) -> str:
    return "yes" if str(value).lower() in ("true", "1", "1.0") else "no"


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------
# the tables, by marker name


def _margins(run: Path) -> str:
    gains = _csv(run / "gains.csv")
    rows = [[r["source"], g(r["kp"]), g(r["ki"]), g(r["kd"]), g(r["cost"]),
             _yes(r["closed_loop_stable"]), f2(r["ms"]), f2(r["gain_margin_db"], 1),
             f2(r["phase_margin_deg"], 1), g(r["saturation_time_s"], 3)]
            for r in gains.to_dict("records")]
    return _table(["source", "Kp", "Ki", "Kd", "ITAE", "stable", "Ms", "GM [dB]", "PM [deg]",
                   "saturated [s]"], rows)


def results_velocity(runs: Runs) -> str:
    return _margins(runs.velocity_current())


def results_roll(runs: Runs) -> str:
    return _margins(runs.roll())


def validation(runs: Runs) -> str:
    cases = [("`velocity`", runs.velocity()),
             ("`velocity --current 0.1-4`", runs.velocity_current()),
             ("`roll --wave`", runs.roll()), ("`pitch --wave`", runs.pitch())]
    rows = []
    for case, run in cases:
        table = _csv(runs.cli(f"{run.name}-validate", "validate", str(run)) / "validate.csv")
        for source, part in table.groupby("source", sort=False):
            first = part.iloc[0]
            agree = int((part["disagreement"] == "agree").sum())
            rows.append([case, source, f"{g(first['kp'])}, {g(first['ki'])}, {g(first['kd'])}",
                         g(part["linear_itae"].mean()), g(part["nonlinear_itae"].mean()),
                         f"{agree}/{len(part)}"])
    return _table(["case", "gains", "Kp, Ki, Kd", "ITAE linear", "ITAE nonlinear", "agree"],
                  rows)


def _robust_summary(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text(encoding="utf-8"))


def robust_roll(runs: Runs) -> str:
    folder = runs.cli("roll-robust", "robust", str(runs.roll()), "--samples", "60",
                      "--spread", "5%")
    rows = [[name, f"{entry['stable_fraction']:.0%}", f2(entry["ms_median"]),
             f2(entry["ms_worst"]), g(entry["cost_median"]), g(entry["cost_worst"])]
            for name, entry in _robust_summary(folder)["sources"].items()]
    return _table(["source", "stable", "Ms median", "Ms worst", "ITAE median", "ITAE worst"],
                  rows)


def batch(runs: Runs) -> str:
    folder = runs.cli("batch", "batch", str(ROOT / "configs/batch/paper.toml"))
    summary = _csv(folder / "summary.csv")
    names = {("velocity", "none"): "velocity", ("velocity", "current"):
             "velocity, current 0.1-4 m/s", ("roll", "wave"): "roll, waves (`paper`)",
             ("pitch", "wave"): "pitch, waves (`paper`)"}
    rows = []
    for (loop, disturbance), part in summary.groupby(["loop", "disturbance"], sort=False):
        part = part.sort_values("seed")
        ga = [_csv(folder / run / "gains.csv").set_index("source").loc["ga"]
              for run in part["run"]]
        ms = [row["ms"] for row in ga]
        good = all(_yes(row["closed_loop_stable"]) == "yes" and _yes(row["feasible"]) == "yes"
                   for row in ga)
        rows.append([names.get((loop, disturbance), f"{loop}, {disturbance}"),
                     ", ".join(g(row["cost"]) for row in ga),
                     f"{f2(min(ms))}-{f2(max(ms))}", "all" if good else "not all"])
    return _table(["case", "GA cost, seeds " + ", ".join(str(s) for s in
                                                          sorted(set(summary["seed"]))),
                   "Ms", "stable, feasible"], rows)


def joint(runs: Runs) -> str:
    folder = runs.cli("joint", "joint", "velocity,roll")
    gains = _csv(folder / "gains.csv")
    coupling = _csv(folder / "coupling.csv").set_index("source")
    rows = []
    for source in ("joint", "sequential"):
        part = gains[gains["source"] == source].set_index("loop")
        vel, roll = part.loc["velocity"], part.loc["roll"]
        couple = coupling.loc[source]
        rows.append([source, g(vel["joint_cost"], 3),
                     f"{g(vel['cost'], 3)} ({g(vel['cost_alone'], 3)})",
                     f"{g(roll['cost'], 3)} ({g(roll['cost_alone'], 3)})",
                     f"{f2(vel['ms'])} / {f2(roll['ms'])}", g(vel["spectral_radius"], 3),
                     f"{g(couple['peak_roll_from_velocity_deg'], 3)} deg",
                     f"{g(couple['peak_speed_error_from_waves_m_per_s'], 2)} m/s"])
    return _table(["source", "joint ITAE", "velocity ITAE (alone)", "roll ITAE (alone)",
                   "Ms vel / roll", "rho", "peak roll from steps",
                   "peak speed error from waves"], rows)


def joint_rga(runs: Runs) -> str:
    rga = _csv(runs.cli("joint", "joint", "velocity,roll") / "rga.csv")
    rows = [[r["frequency"], g(r["omega_rad_s"], 3),
             f"{g(r['lambda_11_real'], 3)}{float(r['lambda_11_imag']):+.3g}j",
             g(r["lambda_11_abs"], 3)] for r in rga.to_dict("records")]
    return _table(["where", "omega [rad/s]", "lambda_11", "abs(lambda_11)"], rows)


def robust_tuning(runs: Runs) -> str:
    base = ("velocity", "--current", "0.1-4", "--inner", "lqr", "--robust-samples", "20",
            "--spread", "10%")
    rows = []
    for combine in ("mean", "worst"):
        run = runs.cli(f"robust-{combine}", *base, "--robust-combine", combine)
        fresh = runs.cli(f"robust-{combine}/robust", "robust", str(run), "--samples", "200",
                         "--spread", "10%", "--seed", "1")
        table = _csv(fresh / "robust.csv")
        summary = _robust_summary(fresh)["sources"]
        for source, label in (("ga", f"`ga`, `--robust-combine {combine}`"),
                              ("ga_nominal", "`ga_nominal` (nominal only)")):
            if source == "ga_nominal" and combine == "worst":
                continue  # the same nominal GA in both runs
            entry = summary[source]
            part = table[table["source"] == source]
            within = (part["stable"].astype(str).str.lower().isin(("true", "1"))
                      & (part["ms"] <= 2.0)).mean()
            rows.append([label, ", ".join(g(k) for k in entry["gains"]),
                         g(entry["nominal_cost"]), f"{entry['stable_fraction']:.0%}",
                         f"{within:.0%}",
                         ", ".join(f2(entry[k]) for k in ("ms_median", "ms_p95", "ms_worst")),
                         ", ".join(g(entry[k], 3) for k in ("cost_median", "cost_p95",
                                                              "cost_worst"))])
    return _table(["gains (`--inner lqr`)", "Kp, Ki, Kd", "ITAE nominal", "stable", "Ms <= 2",
                   "Ms median, p95, worst", "ITAE median, p95, worst"], rows)


TABLES: dict[str, Callable[[Runs], str]] = {
    "results-velocity": results_velocity,
    "results-roll": results_roll,
    "validation": validation,
    "robust-roll": robust_roll,
    "batch": batch,
    "joint": joint,
    "joint-rga": joint_rga,
    "robust-tuning": robust_tuning,
}


# ---------------------------------------------------------------------------------------
# regenerate, compare, write


def markdown_files(root: Path) -> list[Path]:
    return sorted({path for pattern in MARKDOWN for path in root.glob(pattern)})


def regenerate(root: Path, runs: Runs, only: set[str] | None = None) -> dict[Path, str]:
    """Every file's new text (generated tables rebuilt; docs/reproduce in ``runs``).

    Raises
    ------
    SystemExit
        For a marker naming no table.
    """
    texts = {}
    for path in markdown_files(root):
        text = path.read_text(encoding="utf-8")
        unknown = {m["name"] for m in _BLOCK.finditer(text)} - set(TABLES)
        if unknown:
            sys.exit(f"error: {path}: unknown generated table(s) {sorted(unknown)}")

        def rebuild(match: re.Match) -> str:
            name = match["name"]
            if only is not None and name not in only:
                return match[0]
            return f"{match[1]}{TABLES[name](runs)}\n{match[4]}"

        texts[path] = _BLOCK.sub(rebuild, text)
    if only is None or "reproduce" in only:
        folder = runs.cli("reproduce", "reproduce")
        for name in REPRODUCE_COMPARED:
            texts[root / REPRODUCE / name] = (folder / name).read_text(encoding="utf-8")
    return texts


def _write(path: Path, data: bytes) -> None:
    temporary = path.with_name(f".{path.name}.new")
    temporary.write_bytes(data)
    os.replace(temporary, path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 if a table or the report differs")
    parser.add_argument("--only", action="append", choices=[*TABLES, "reproduce"],
                        help="regenerate only these (repeatable; default: everything)")
    parser.add_argument("--runs", type=Path,
                        help="keep the run folders here (default: a temporary folder); "
                             "complete ones found there are reused, not run again")
    parser.add_argument("--root", type=Path, default=ROOT, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    only = set(args.only) if args.only else None
    with tempfile.TemporaryDirectory(prefix="auvtune-docs-") as scratch:
        folder = args.runs or Path(scratch)
        folder.mkdir(parents=True, exist_ok=True)
        runs = Runs(folder, reuse=args.runs is not None)
        texts = regenerate(args.root, runs, only)
        changed = 0
        for path, new in texts.items():
            old = path.read_text(encoding="utf-8") if path.exists() else ""
            found = differences(old, new)
            relative = path.relative_to(args.root)
            if found:
                changed += 1
                print(f"{relative}: differs" if args.check else f"{relative}: rewritten")
                for line in found:
                    print(f"    {line}")
            if not args.check and not only_noise(old, new):  # a format change is written
                if not found:
                    print(f"{relative}: reformatted (the same numbers)")
                _write(path, new.encode("utf-8"))
        if not args.check and (only is None or "reproduce" in only):
            for png in sorted((folder / "reproduce").glob("*.png")):
                shutil.copyfile(png, args.root / REPRODUCE / png.name)
        if not args.check and only is None:
            for target, (run, name) in FIGURES.items():
                shutil.copyfile(folder / run / name, args.root / target)
            from auvtune.plots import discretisation_png  # the default dt and N

            discretisation_png(args.root / "docs" / "discretisation.png", 0.05, 20.0)
    verb = "differ" if args.check else "changed"
    print(f"{changed} of {len(texts)} files {verb} (numbers beyond their last printed digit)"
          if changed else f"all {len(texts)} files agree with fresh runs")
    return 1 if args.check and changed else 0


if __name__ == "__main__":
    sys.exit(main())
