"""Range redesign: how many ANSUR II wearers the default device fits, and the least enlargement.

The paper's field study found the adjustment range too small (Ott et al. 2025, Sect. 6.3).
This study asks how small, over the 6,068 people of ANSUR II (both shoulders per person, one
setting for both; the back height is shared): a person is accommodated when some setting on
the scales' notches puts both KCF origins within the tolerance of the shoulder CORs.

1. accommodation of the default device at 5 mm and 10 mm tolerance, all and by sex;
2. which bound stops whom (10 mm);
3. the least added travel (exact mixed-integer program on the notch lattice) that reaches
   90 %, 95 % and 99 %, at 5 mm and 10 mm, designed for everybody and for each sex alone;
4. the same with finer scales (half the notch steps), because with the default notches no
   range reaches 95 % at 5 mm: the notches alone leave up to 5 mm (height) and 2.5 mm (width,
   depth) per axis;
5. the accommodation / added-travel Pareto fronts and the growth curves (figures);
6. the designer's table (10 mm and 5 mm tolerance): notch pitch 10 / 5 / 2.5 mm x back height
   adjustable while worn or not x every bound grown by 0 / 10 / 20 / 30 mm -> accommodation
   (with and without taking the device off), 95th percentile misalignment, and accommodation
   when the device is set from a COR *estimate* with 1 mm or 3 mm error (SD per axis) instead
   of the true COR.

Run:
    python studies/range_redesign.py            # the whole population, about a minute
    python studies/range_redesign.py --quick    # 300 resampled people (what the test runs)

Writes range_redesign.md and range_redesign_{pareto,curves,cloud}.png into --out (default:
studies/results/). Deterministic: same bytes on every run.
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np
from matplotlib.figure import Figure

from exodesign import Device
from exodesign.exceptions import PopulationError
from exodesign.files import write_text_atomic
from exodesign.population import ansur_population
from exodesign.redesign import Accommodator
from exodesign.redesign.explore import growth_curves, pareto_front
from exodesign.redesign.measurement import measured_accommodation
from exodesign.redesign.onbody import misalignment_stats, on_body_accommodation
from exodesign.redesign.optimise import RangeDesign, optimise_ranges
from exodesign.redesign.stops import REACH, bound_stops, unbounded
from exodesign.redesign.whatif import what_if
from exodesign.viz import accommodation_curves_figure, cor_cloud_figure, save_figure

RESULTS = Path(__file__).resolve().parent / "results"
DPI = 110                   # figure resolution, dots per inch
TOLERANCES_MM = (5.0, 10.0)
TARGETS = (0.90, 0.95, 0.99)
GROUPS = ("all", "female", "male")
PITCHES_MM = (10.0, 5.0, 2.5)
GROWTH_MM = (0.0, 10.0, 20.0, 30.0)
COR_SD_MM = (1.0, 3.0)
DRAWS = 16                  # COR estimates per wearer (Monte Carlo, seeded)


def log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def finer_device(device: Device, folder: Path) -> Device:
    """The same device with every notch step halved (a copy of its URDF and spec in ``folder``)."""
    spec = Path(device.path).read_text(encoding="utf-8")
    halved = re.sub(r"(?m)^step_mm\s*=\s*([0-9.]+)",
                    lambda m: f"step_mm = {float(m.group(1)) / 2:g}", spec)
    (folder / Path(device.urdf_path).name).write_bytes(Path(device.urdf_path).read_bytes())
    path = folder / Path(device.path).name
    path.write_text(halved, encoding="utf-8")
    return Device.load(path)


def pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def range_cell(lo: float, hi: float) -> str:
    return f"[{lo * 1e3:+.0f}, {hi * 1e3:+.0f}]"


def least_designs(acc: Accommodator) -> dict[float, RangeDesign | None]:
    """The least enlargement for each target (``None`` where no ranges reach it)."""
    out: dict[float, RangeDesign | None] = {}
    for target in TARGETS:
        try:
            out[target] = optimise_ranges(acc, target)
        except PopulationError:
            out[target] = None
    return out


def design_rows(acc: Accommodator, designs: dict[float, RangeDesign | None],
                by_group: dict[str, Accommodator], label: str, tol_mm: float,
                axes: list[str]) -> list[str]:
    """Table rows: the least enlargement for each target (or why there is none)."""
    rows = []
    for target, d in designs.items():
        if d is None:
            most = acc.fraction(unbounded(acc, acc.ranges(), REACH))
            rows.append(f"| {tol_mm:g} mm | {label} | {pct(target)} | unreachable: at most "
                        f"{pct(most)} with these notches | – | – | – | "
                        + " | ".join("–" for _ in axes) + " |")
            continue
        fr = {g: a.fraction(d.ranges) for g, a in by_group.items()}
        idx = [d.ranges.names.index(a) for a in axes]
        cells = [range_cell(d.ranges.lower[j], d.ranges.upper[j]) for j in idx]
        proof = "proven least" if d.optimal else "not proven"
        rows.append(f"| {tol_mm:g} mm | {label} | {pct(target)} | {d.added_travel * 1e3:.0f} | "
                    f"{pct(fr['all'])} | {pct(fr['female'])} / {pct(fr['male'])} | "
                    f"{d.method}, {proof} | " + " | ".join(cells) + " |")
    return rows


def designer_table(device: Device, people, tol_mm: float, seed: int) -> list[str]:  # type: ignore[no-untyped-def]
    """Section 6: pitch x on-body height x range growth -> accommodation, p95, COR error."""
    rows = [
        "| pitch (mm) | height on-body | growth (mm) | accommodated | without doffing | "
        "p95 (mm) | p95 without doffing (mm) | "
        + " | ".join(f"COR SD {sd:g} mm" for sd in COR_SD_MM) + " |",
        "|---|---|---|---|---|---|---|" + "---|" * len(COR_SD_MM),
    ]
    for pitch in PITCHES_MM:
        for on_body in (False, True):
            for grow in GROWTH_MM:
                g = grow * 1e-3
                dev = what_if(device, ranges={a.name: (a.lower - g, a.upper + g)
                                              for a in device.axes},
                              step={a.name: pitch * 1e-3 for a in device.axes},
                              on_body=["height"] if on_body else ())
                acc = Accommodator(dev, people, tol_mm * 1e-3)
                full, body = acc.evaluate(), on_body_accommodation(acc)
                measured = [measured_accommodation(acc, np.eye(3) * (sd * 1e-3) ** 2,
                                                   draws=DRAWS, seed=seed).fraction
                            for sd in COR_SD_MM]
                rows.append(f"| {pitch:g} | {'yes' if on_body else 'no'} | {grow:g} | "
                            f"{pct(full.fraction)} | {pct(body.fraction)} | "
                            f"{misalignment_stats(full)['p95']:.1f} | "
                            f"{misalignment_stats(body)['p95']:.1f} | "
                            + " | ".join(pct(m) for m in measured) + " |")
    return rows


def pareto_figure(fronts: dict[float, object], marks: dict[float, list]) -> Figure:
    """Accommodation against added travel for each tolerance, with the 90/95/99 % designs."""
    fig = Figure(figsize=(7.0, 4.6), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    for (tol_mm, front), colour in zip(fronts.items(), ("#d95f02", "#1b9e77"), strict=False):
        x, y = front.travel * 1e3, front.fraction * 100
        ax.step(x, y, where="post", color=colour, lw=1.0, alpha=0.6)
        ax.plot(x, y, "o", color=colour, ms=4, label=f"Pareto front, {tol_mm:g} mm tolerance")
        ax.axhline(front.max_fraction * 100, color=colour, ls=":", lw=1)
        for d in marks.get(tol_mm, []):
            ax.plot([d.added_travel * 1e3], [d.fraction * 100], "*", ms=12, color=colour,
                    markeredgecolor="black", markeredgewidth=0.5)
            ax.annotate(f"{100 * d.target:g} %", (d.added_travel * 1e3, d.fraction * 100),
                        textcoords="offset points", xytext=(6, -10), fontsize=7.5)
    ax.set_xlabel("added travel over all axes (mm)")
    ax.set_ylabel("accommodated (% of people, both shoulders)")
    ax.set_title("Least added travel for a given accommodation (dotted: most any range "
                 "reaches)", fontsize=10)
    ax.grid(True, color="0.9")
    ax.legend(fontsize=8, loc="lower right")
    return fig


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="300 resampled people (for the test)")
    ap.add_argument("--out", type=Path, default=RESULTS, help="output folder")
    ap.add_argument("--seed", type=int, default=2025, help="resampling seed (--quick only)")
    args = ap.parse_args(argv)
    n = 300 if args.quick else None                    # None: every ANSUR II person once
    t0 = time.perf_counter()
    device = Device.default()
    args.out.mkdir(parents=True, exist_ok=True)
    everybody = ansur_population(n=n, seed=args.seed)
    people = {"all": everybody, **{g: everybody.where("sex", g) for g in GROUPS[1:]}}
    axes = [a.name for a in device.axes]
    src = ("every ANSUR II person once" if n is None
           else f"{n} people resampled from ANSUR II, seed {args.seed}")
    lines = [
        "# Range redesign over ANSUR II",
        "",
        f"`python studies/range_redesign.py{' --quick' if args.quick else ''}`: {src} "
        f"({people['all'].n_subjects} people; {people['female'].n_subjects} female, "
        f"{people['male'].n_subjects} male); shoulder CORs from the ANSUR II model (Rab 2002 "
        f"GH centre, no scatter). A person is accommodated when one setting on the notches "
        f"puts both KCF origins within the tolerance of both shoulders. Ranges in mm relative "
        f"to the centred setting (width: + outward, depth: + forward, height: + up). Default "
        f"device: " + ", ".join(f"{a.name} {range_cell(a.lower, a.upper)} "
                                f"({a.to_display(a.step):g} mm notches)"
                                for a in device.axes if a.scope != "left")
        + "; the left axes as the right ones.",
        "",
        "## 1. Accommodation of the default device",
        "",
        "| tolerance | all | female | male |",
        "|---|---|---|---|",
    ]
    accs = {}
    for tol_mm in TOLERANCES_MM:
        accs[tol_mm] = {g: Accommodator(device, people[g], tol_mm * 1e-3) for g in GROUPS}
        ev = {g: a.evaluate() for g, a in accs[tol_mm].items()}
        m = ev["all"].misalignment * 1e3
        lines.append(f"| {tol_mm:g} mm | {pct(ev['all'].fraction)} | "
                     f"{pct(ev['female'].fraction)} | {pct(ev['male'].fraction)} |")
    lines.append(f"\nBest reachable misalignment (worse shoulder) per person: median "
                 f"{np.median(m):.1f} mm, 95th percentile {np.percentile(m, 95):.1f} mm, "
                 f"largest {m.max():.1f} mm.")
    log(f"accommodation ({time.perf_counter() - t0:.0f} s)")

    acc10 = accs[10.0]["all"]
    stops = bound_stops(acc10)
    lines += [
        "",
        "## 2. Which bound stops whom (10 mm tolerance, all)",
        "",
        "*Stopped*: not accommodated, and the best setting without limits lies beyond this "
        "bound. *Freed alone*: extending this bound alone would accommodate them; *with its "
        "mirror*: extending it together with the other side's same bound (both shoulders of "
        "a person usually need the same); *need*: the median extension that takes.",
        "",
        "| bound | stopped | freed alone | median need | freed with its mirror | median need |",
        "|---|---|---|---|---|---|",
    ]
    for s in stops.stops:
        if s.n_stopped == 0 and s.n_freed_alone == 0:
            continue
        need = f"{s.need_median * 1e3:.0f} mm" if s.n_freed_alone else "–"
        group = f"{s.group_need_median * 1e3:.0f} mm" if s.n_freed_with_group else "–"
        lines.append(f"| {s.axis} {s.bound} | {pct(s.fraction_stopped)} | "
                     f"{pct(s.fraction_freed_alone)} | {need} | "
                     f"{pct(s.fraction_freed_with_group)} | {group} |")
    lines.append(f"\n{stops.n_need_several} people need more than one bound extended; "
                 f"{stops.n_unreachable} cannot be reached by any ranges (the notches).")

    lines += [
        "",
        "## 3. The least enlargement (default notches)",
        "",
        "Least total added travel (both ends of every axis, both sides) whose ranges "
        "accommodate the target fraction of the group it was designed for; the accommodation "
        "it then gives everybody and each sex.",
        "",
        "| tolerance | designed for | target | added travel (mm) | all | female / male | "
        "method | " + " | ".join(axes) + " |",
        "|---|---|---|---|---|---|---|" + "---|" * len(axes),
    ]
    designs = {}
    for tol_mm in TOLERANCES_MM:
        for g in GROUPS[:1] if args.quick else GROUPS:      # --quick: for everybody only
            designs[tol_mm, g] = least_designs(accs[tol_mm][g])
            lines += design_rows(accs[tol_mm][g], designs[tol_mm, g], accs[tol_mm], g, tol_mm,
                                 axes)
    marks = {tol_mm: [d for d in designs[tol_mm, "all"].values() if d is not None]
             for tol_mm in TOLERANCES_MM}
    log(f"designs ({time.perf_counter() - t0:.0f} s)")

    with tempfile.TemporaryDirectory() as folder:
        fine = finer_device(device, Path(folder))
        fine_accs = {g: Accommodator(fine, people[g], 5e-3) for g in GROUPS}
        ev = {g: a.evaluate() for g, a in fine_accs.items()}
        lines += [
            "",
            "## 4. Finer scales: every notch step halved (height 5 mm, width and depth 2.5 mm)",
            "",
            f"Same ranges, 5 mm tolerance: the device accommodates {pct(ev['all'].fraction)} "
            f"(female {pct(ev['female'].fraction)}, male {pct(ev['male'].fraction)}).",
            "",
            "| tolerance | designed for | target | added travel (mm) | all | female / male | "
            "method | " + " | ".join(axes) + " |",
            "|---|---|---|---|---|---|---|" + "---|" * len(axes),
        ]
        lines += design_rows(fine_accs["all"], least_designs(fine_accs["all"]), fine_accs, "all",
                             5.0, axes)
    log(f"finer notches ({time.perf_counter() - t0:.0f} s)")

    targets = [0.8, 0.85, 0.9, 0.95] if args.quick else None
    fronts = {tol_mm: pareto_front(accs[tol_mm]["all"], targets) for tol_mm in TOLERANCES_MM}
    lines += [
        "",
        "## 5. Pareto fronts (all)",
        "",
        "| tolerance | added travel (mm) → accommodated |",
        "|---|---|",
    ]
    for tol_mm, front in fronts.items():
        pts = ", ".join(f"{c * 1e3:.0f} → {pct(f)}" for c, f in zip(front.travel,
                                                                    front.fraction, strict=True))
        lines.append(f"| {tol_mm:g} mm | {pts}; at most {pct(front.max_fraction)} |")
    log(f"Pareto fronts ({time.perf_counter() - t0:.0f} s)")

    lines += [
        "",
        "## 6. The designer's table (all)",
        "",
        "Every axis on one notch pitch; the back height adjustable while worn or not (the "
        "default device must be taken off for it, Ott et al. 2025); every bound grown by the "
        "same travel (both ends, every axis). *Accommodated*: some setting within the ranges "
        "fits both shoulders; *without doffing*: with the height left centred (equal to "
        "accommodated when the height is on-body). *p95*: 95th percentile over people of the "
        "worse shoulder's misalignment after the best setting. *COR SD*: accommodation when "
        "each wearer is set from an estimate of their CORs with that error per torso axis "
        "(independent per shoulder; the device set from the estimate, judged at the true COR; "
        f"{DRAWS} seeded draws per person). For scale: the KCR bound of the paper's circle "
        "over a 30° cap in 10 s is 0.2 mm RMS, over 15° 0.8 mm (protocols.md); real trials "
        "carry systematic errors beyond that.",
    ]
    for tol_mm in (10.0, 5.0):
        lines += ["", f"**{tol_mm:g} mm tolerance**", "",
                  *designer_table(device, people["all"], tol_mm, args.seed)]
    log(f"designer's table ({time.perf_counter() - t0:.0f} s)")

    design95 = designs[10.0, "all"][0.95]
    assert design95 is not None
    save_figure(pareto_figure(fronts, marks), args.out / "range_redesign_pareto.png", dpi=DPI)
    save_figure(accommodation_curves_figure(growth_curves(acc10), 0.95),
             args.out / "range_redesign_curves.png", dpi=DPI)
    save_figure(cor_cloud_figure(acc10, acc10.ranges(), design95.ranges),
             args.out / "range_redesign_cloud.png", dpi=DPI)
    lines += [
        "",
        "## Figures",
        "",
        "- `range_redesign_pareto.png`: the Pareto fronts, with the 90/95/99 % designs.",
        "- `range_redesign_curves.png`: accommodation (10 mm) as one bound group grows.",
        "- `range_redesign_cloud.png`: the shoulder CORs with the current range box and the "
        "least 95 % (10 mm) redesign.",
        "",
    ]
    write_text_atomic(args.out / "range_redesign.md", "\n".join(lines))
    log(f"done in {time.perf_counter() - t0:.0f} s -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
