"""Every ``mjleg ...`` line of README.md and of docs/howto/*.md runs (in order, in an empty folder holding
the files the pages tell the reader to write) and prints what its page says. The tutorial's commands are
tests/test_docs.py's. The searches run with tiny budgets (a few particles, a quick study) unless the page's
claim needs the full one (the sweeps: seconds)."""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs" / "howto").glob("*.md"))]
#: Flags added to a search so that it runs in seconds (the page's own flags are kept).
TINY: dict[str, tuple[tuple[str, str | None], ...]] = {
    "optimize": (("--swarm", "4"), ("--iterations", "2"), ("--workers", "1"), ("--no-progress", None)),
    "pareto": (("--population", "4"), ("--generations", "1"), ("--workers", "1"), ("--no-progress", None)),
    "study": (("--quick", None), ("--no-sensitivity", None), ("--compare-limits", "none"),
              ("--motor", "EC30-4p"), ("--no-progress", None)),
    "sweep": (("--no-progress", None),),
}
#: What a page says a command prints (a substring of its output), by page and the command's first words.
CLAIMS = {
    ("README.md", "sweep --joint ankle --actuator lps"): "256 designs, 23 feasible",
    ("sweep.md", "sweep --joint ankle --actuator lps"): "256 designs, 23 feasible",
    ("sweep.md", "sweep --joint ankle --actuator sea"): "256 designs, 1 feasible",
    ("own-motor.md", "replay --motors my-motors.toml"): "ankle verdict: INFEASIBLE: driver_gain 2.575",
    ("README.md", "compare runs/replay.json ankle.json"): "ankle feasibility",
    ("own-gait.md", "gait check my-stride.csv"): "period 1.060 s",
    ("activities.md", "replay --gait gtech_2021_phase_clean.parquet#task=stair_ascent"):
        "ankle verdict: INFEASIBLE: rms_torque +38 %",
    ("activities.md", "replay --activities day.toml"): "autonomy 0.98 days per charge",
}


def page_commands(page: Path) -> list[list[str]]:
    """The ``mjleg ...`` lines of a page's ``bash`` (README) or ``console`` (``$ mjleg``) blocks, in order,
    continuation lines joined, comments dropped."""
    text = page.read_text(encoding="utf-8")
    out = []
    for block in re.findall(r"```(?:bash|console)\n(.*?)```", text, flags=re.S):
        joined = re.sub(r"\\\n\s*", " ", block)
        for line in joined.splitlines():
            line = line.removeprefix("$ ").strip()
            if line.startswith("mjleg "):
                out.append(shlex.split(line, comments=True)[1:])
    return out


def _budget(argv: list[str]) -> list[str]:
    """``argv`` with the :data:`TINY` flags of its command that it does not give itself."""
    out = list(argv)
    for flag, value in TINY.get(argv[0], ()):
        if flag not in argv:
            out += [flag] if value is None else [flag, value]
    return out


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_command_of_the_page_runs_and_says_what_the_page_says(page, tmp_path):
    shutil.copy(ROOT / "mjleg" / "data" / "winter2009_stride.csv", tmp_path / "my-stride.csv")
    shutil.copy(ROOT / "docs" / "examples" / "my-motors.toml", tmp_path / "my-motors.toml")
    if page.name == "activities.md":  # the datasets cannot be downloaded here: fixtures in their layouts
        from dataset_fixtures import write_day

        write_day(tmp_path)
    paths = (str(ROOT), os.environ.get("PYTHONPATH", ""))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in paths if p)}
    commands = page_commands(page)
    if page.name != "README.md" and not commands:
        pytest.skip(f"{page.name} shows no command")
    seen = set()
    for argv in commands:
        line = " ".join(argv)
        proc = subprocess.run([sys.executable, "-m", "mjleg", *_budget(argv)], cwd=tmp_path, env=env,
                              capture_output=True, text=True, timeout=600, check=False)
        allowed = (0, 1) if argv[0] in ("optimize", "pareto") else (0,)  # 1: no feasible design found
        assert proc.returncode in allowed, (f"{page.name}: mjleg {line} exited {proc.returncode}:\n"
                                            f"{proc.stderr[-1500:]}")
        for (name, start), words in CLAIMS.items():
            if name == page.name and line.startswith(start):
                assert words in proc.stdout, f"{page.name}: mjleg {line} does not print {words!r}"
                seen.add((name, start))
    assert {k for k in CLAIMS if k[0] == page.name} <= seen, "a claim's command is not on its page"
