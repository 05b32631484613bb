"""Copy a study's figures and tables into docs/study/ (the study shipped with the docs).

Usage::

    mjleg study --out /tmp/study          # the default, converged study with its sensitivity table
    python docs/make_figures.py /tmp/study

Writes ``docs/study/``: every ``fig*.png`` of the study resized to at most :data:`MAX_BYTES` each, the
Markdown tables (``comparison.md``, ``sensitivity.md``, ``table2_ankle.md``, ...), ``verdicts.md`` (the nine
headline rows with their verdict, cause and evidence, from ``study.json``), ``gait_work.md`` (the gait-work
candidates) and ``README.md`` (the command, the commit and the settings the files come from), and fills the
generated blocks of ``docs/paper.md`` (the verdicts, the gait-work candidates, the sensitivity table).
"""

from __future__ import annotations

import io
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

from PIL import Image

#: Largest PNG written into docs/study [bytes].
MAX_BYTES = 200_000
DOCS = Path(__file__).resolve().parent / "study"
TABLES = ("comparison", "sensitivity", "feasibility", "table2_ankle", "table3_knee", "supply", "autonomy",
          "fallback")


def _small_png(src: Path, dst: Path) -> int:
    """``src`` resized (and palette-quantised) until it is below :data:`MAX_BYTES`; returns its size."""
    img = Image.open(src).convert("RGB")
    width = img.width
    while True:
        scaled = img.resize((width, round(img.height * width / img.width)), Image.LANCZOS)
        buf = io.BytesIO()
        scaled.quantize(colors=128, method=Image.Quantize.MEDIANCUT).save(buf, format="PNG", optimize=True)
        if buf.tell() <= MAX_BYTES or width < 600:
            dst.write_bytes(buf.getvalue())
            return buf.tell()
        width = int(width * 0.85)


def _pct(v: float | None) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{100 * v:+.0f} %"


def _verdicts(data: dict) -> str:
    """The nine rows' verdicts; an explained row with how many rows its variant keeps within the band."""
    n = len(data["comparison"])
    lines = ["| figure | paper | mjleg | verdict | its variant: rows within 5 points | cause | evidence |",
             "|---|---|---|---|---|---|---|"]
    for r in data["comparison"]:
        kept = r.get("variant_rows_within")
        lines.append(f"| {r['figure']} | {_pct(r['paper_change'])} | {_pct(r['our_change'])} | "
                     f"**{r['verdict']}** | {'-' if kept is None else f'{kept} of {n}'} | "
                     f"{r['cause'] or '-'} | {r['evidence']} |")
    return "\n".join(lines) + "\n"


def _gait_work() -> str:
    from mjleg.study.sensitivity import gait_work_candidates

    lines = ["| processing of Winter's stride | ankle [J] | knee [J] | sum [J] |", "|---|---|---|---|",
             "| **the paper (its Fig. 1, 75 kg)** | **+16** | **-12** | **4** |"]
    lines += [f"| {r['processing']} | {r['ankle_J']:+.1f} | {r['knee_J']:+.1f} | {r['sum_J']:.1f} |"
              for r in gait_work_candidates()]
    return "\n".join(lines) + "\n"


def _fill(page: Path, blocks: dict[str, str]) -> None:
    """Replace each ``<!-- begin NAME ... -->`` … ``<!-- end NAME -->`` block of ``page`` by ``blocks[NAME]``.
    """
    text = page.read_text(encoding="utf-8")
    for name, body in blocks.items():
        begin = text.index(f"<!-- begin {name} ")
        begin = text.index("-->", begin) + 3
        end = text.index(f"<!-- end {name} -->")
        text = text[:begin] + "\n" + body + text[end:]
    page.write_text(text, encoding="utf-8")


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print(__doc__, file=sys.stderr)
        return 2
    src = Path(argv[0])
    data = json.loads((src / "study.json").read_text(encoding="utf-8"))
    DOCS.mkdir(parents=True, exist_ok=True)
    for png in sorted(src.glob("fig*.png")):
        size = _small_png(png, DOCS / png.name)
        print(f"{png.name}: {size / 1e3:.0f} kB")
    for name in TABLES:
        if (src / f"{name}.md").exists():
            shutil.copyfile(src / f"{name}.md", DOCS / f"{name}.md")
    blocks = {"verdicts": _verdicts(data), "gait_work": _gait_work()}
    if (src / "sensitivity.md").exists():
        blocks["sensitivity"] = (src / "sensitivity.md").read_text(encoding="utf-8")
    (DOCS / "verdicts.md").write_text(blocks["verdicts"], encoding="utf-8")
    (DOCS / "gait_work.md").write_text(blocks["gait_work"], encoding="utf-8")
    _fill(DOCS.parent / "paper.md", blocks)
    git = shutil.which("git") or "git"
    commit = subprocess.run([git, "rev-parse", "--short", "HEAD"], capture_output=True, text=True,  # noqa: S603
                            cwd=DOCS, check=False).stdout.strip() or "unknown"
    s = data["settings"]
    sens = data.get("sensitivity") or {}
    (DOCS / "README.md").write_text(
        "# The default study, as shipped with the docs\n\n"
        f"Produced by `mjleg study --out OUT` and `python docs/make_figures.py OUT` at commit {commit}: "
        f"{s['swarm_size']} particles x {s['iterations']} iterations, seed {s['seed']}, limit set "
        f"`{s['limits']}`, motor data `{s['motor_data']}`, {data['tasks_run']} optimisations, "
        + (f"and the sensitivity's ({sens['swarm_size']} x {sens['iterations']}) in one batch of tasks, "
           f"{sens['wall_time_s']:.0f} s for the optimisations, the supply and the sensitivity table"
           if sens.get("with_study") else
           f"{data['wall_time_s']:.0f} s for the optimisations and the supply"
           + (f"; sensitivity {sens['swarm_size']} x {sens['iterations']}, {sens['wall_time_s']:.0f} s"
              if sens else "")) + ".\n\n"
        "* [verdicts.md](verdicts.md): the nine headline figures, verdict, cause and evidence\n"
        "* [comparison.md](comparison.md), [sensitivity.md](sensitivity.md), [gait_work.md](gait_work.md)\n"
        "* Tables II/III: [table2_ankle.md](table2_ankle.md), [table3_knee.md](table3_knee.md); "
        "[feasibility.md](feasibility.md), [supply.md](supply.md), [autonomy.md](autonomy.md), "
        "[fallback.md](fallback.md)\n"
        + "".join(f"\n![{p.stem}]({p.name})\n" for p in sorted(DOCS.glob("fig*.png"))),
        encoding="utf-8")
    print(f"written to {DOCS}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
