"""Soak test: random designs from the optimiser's bounds through rollout + every electrical stage + supply.

Run:  nice -n 10 python benchmarks/soak.py --n 1000 [--seed 0] [--bank 8] [--workers 2] [--json soak.json]

The N designs are spread evenly over every (joint, configuration, motor) case the optimiser offers (knee
sea/lps, ankle sea/fss/lps; EC30-4p, EC22-4p, BP3274-4p: 15 cases). Each is drawn uniformly from the case's
default bounds (:func:`mjleg.optimise.space.default_space`), simulated with the whole leg (the other joint at
the default design) on the default gait at 1 ms as ``mjleg replay`` does (rollouts batched ``--bank`` legs per
MuJoCo model, which gives the same strides; the cases take turns, one bank each, so a run stopped early
covers every case and its JSON, rewritten after each round, holds the figures so far; ``--workers`` runs the
banks in that many processes, with the same outcomes), then the default
pipeline (drivetrain, motor, thermal, supply, energy) runs on it, the validity flags are raised and the
summary is converted to JSON.

Reported (printed, and written with ``--json``):

* ``non_project_exceptions``: exceptions that are not :class:`mjleg.errors.MjlegError` (target 0), by type,
  with the first message of each;
* ``project_errors``: MjlegError refusals by type (e.g. a depleted capacitor, a divergence), with an example;
* ``nan_outputs``: designs whose JSON summary or trace holds a non-finite number that is not documented as
  "not applicable" (target 0);
* ``validity_flags``: how many designs raised each validity flag (results outside the model's validity);
* wall time (shared, loaded machine: see the note printed with it).
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import multiprocessing
import os
import time
import traceback
import warnings
from typing import Any

import numpy as np

from mjleg.electrical.energy import run_electrical, summary_dict
from mjleg.electrical.validity import engagement_flags, validity_flags
from mjleg.errors import MjlegError
from mjleg.optimise.space import default_space
from mjleg.params import default_design
from mjleg.sim.gait import default_gait
from mjleg.sim.model import build_model
from mjleg.sim.rollout import simulate

CASES = [(j, c, m) for j, cs in (("knee", ("sea", "lps")), ("ankle", ("sea", "fss", "lps")))
         for c in cs for m in ("EC30-4p", "EC22-4p", "BP3274-4p")]

#: Summary entries that are None ("not applicable") by documentation, not by a NaN in the model.
_NOT_APPLICABLE = {
    "supply.without_transfer.capacitor_min_voltage", "supply.without_transfer.capacitor_max_voltage",
    "supply.without_transfer.capacitor_peak_voltage_seen", "supply.options.boost_gain",
}


def _nones(obj: Any, prefix: str = "") -> list[str]:
    if isinstance(obj, dict):
        return [p for k, v in obj.items() for p in _nones(v, f"{prefix}{k}.")]
    if isinstance(obj, list):
        return [p for v in obj for p in _nones(v, prefix)]
    return [prefix[:-1]] if obj is None else []


def _get(summary: dict[str, Any], dotted: str) -> Any:
    for part in dotted.split("."):
        summary = summary[part]
    return summary


def _undocumented_nans(summary: dict[str, Any], flags: set[str], trace: Any) -> list[str]:
    out = []
    for key in _nones(summary):
        parent, leaf = key.rsplit(".", 1) if "." in key else ("", key)
        if leaf.startswith("depleted_") and not _get(summary, parent)["depleted"]:
            continue  # where/when a capacitor ran empty: None when it did not
        if key in _NOT_APPLICABLE or ".options." in key:  # an option left at None means "the default"
            continue
        runaway = "winding_temperature" in flags
        if key.endswith(("peak_winding_temperature", "periodicity_residual")) and runaway:
            continue  # a runaway: flagged
        with_transfer = key.startswith(("supply.with_transfer.", "autonomy.with_transfer."))
        if "capacitor_depleted" in flags and with_transfer:
            continue  # a depleted capacitor: the with-transfer figures are not computed (flagged)
        if key == "energy.global_efficiency" and summary["energy"]["total_electrical_energy"] <= 0:
            continue  # documented NaN when the stride draws no net electrical energy
        out.append(key)
    for name in ("knee", "ankle"):
        jt = trace.joint(name)
        for field in ("motor_torque", "motor_speed", "series_torque", "parallel_torque", "delivered_torque"):
            if not np.all(np.isfinite(getattr(jt, field))):
                out.append(f"trace.{name}.{field}")
    return out


def _run_chunk(chunk: list[Any]) -> list[dict[str, Any]]:
    """Simulate one bank of designs and run the pipeline on each: one outcome record per design
    (``error``: (type, stage, message, is_project) or ``None``; ``flags``: quantities; ``nan``: keys)."""
    gait = default_gait()
    try:
        traces = simulate(build_model(chunk, timestep=1e-3), gait)
    except Exception as exc:  # noqa: BLE001 - counted, that is the point
        return [{"error": _describe(exc, "rollout")} for _ in chunk]
    out = []
    for design, trace in zip(chunk, traces, strict=True):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                result = run_electrical(trace, design)
                flags = engagement_flags(design, gait, warn=False) + validity_flags(result)
                summary = json.loads(json.dumps(summary_dict(result, flags=flags), allow_nan=False))
        except Exception as exc:  # noqa: BLE001
            out.append({"error": _describe(exc, "electrical")})
            continue
        names = sorted({f.quantity for f in flags})
        out.append({"error": None, "flags": names, "nan": _undocumented_nans(summary, set(names), trace)})
    return out


def _describe(exc: BaseException, stage: str) -> tuple[str, str, bool]:
    key = f"{type(exc).__name__} ({stage})"
    if isinstance(exc, MjlegError):
        return key, str(exc)[:300], True
    return key, "".join(traceback.format_exception_only(exc)).strip()[:300], False


def soak(n: int, *, seed: int, bank: int, workers: int = 1, partial: Any = None) -> dict[str, Any]:
    """Run the soak (see the module docstring); ``workers`` > 1 runs the banks in that many processes
    (the same designs and outcomes: each bank is independent)."""
    rng = np.random.default_rng(seed)
    base = default_design()
    per_case = collections.Counter(CASES[i % len(CASES)] for i in range(n))
    non_project: collections.Counter[str] = collections.Counter()
    non_project_example: dict[str, str] = {}
    project: collections.Counter[str] = collections.Counter()
    project_example: dict[str, str] = {}
    nan_designs = 0
    nan_keys: collections.Counter[str] = collections.Counter()
    flag_counts: collections.Counter[str] = collections.Counter()
    flagged_designs = 0
    done = 0
    t0 = time.perf_counter()
    c0 = time.process_time()

    def report(done: int) -> dict[str, Any]:
        wall = time.perf_counter() - t0
        return {
            "n": n, "designs_done": done, "seed": seed, "bank": bank, "workers": workers,
            "cases": len(per_case),
            "non_project_exceptions": sum(non_project.values()), "non_project_by_type": dict(non_project),
            "non_project_examples": non_project_example,
            "project_errors": sum(project.values()), "project_errors_by_type": dict(project),
            "project_error_examples": project_example,
            "nan_outputs": nan_designs, "nan_keys": dict(nan_keys),
            "designs_flagged": flagged_designs, "validity_flags": dict(flag_counts),
            "wall_time_s": wall, "wall_time_per_design_s": wall / max(done, 1),
            "parent_cpu_s": time.process_time() - c0, "load_average_1_5_15": list(os.getloadavg()),
        }

    queues = []
    for (joint, config, motor), count in per_case.items():
        space = default_space(joint, config, motor)
        x = space.lower + rng.uniform(size=(count, space.dimensions)) * (space.upper - space.lower)
        queues.append([space.to_leg(row, base) for row in x])
    # Round-robin over the cases, one bank each, so a run stopped early still covers every case evenly.
    chunks = [designs[start:start + bank] for start in range(0, max(per_case.values()), bank)
              for designs in queues if designs[start:start + bank]]
    pool = multiprocessing.get_context("spawn").Pool(workers) if workers > 1 else None
    try:
        outcomes = pool.imap(_run_chunk, chunks) if pool else map(_run_chunk, chunks)
        for i, records in enumerate(outcomes, start=1):
            for rec in records:
                done += 1
                if rec["error"] is not None:
                    key, message, is_project = rec["error"]
                    counter, examples = (project, project_example) if is_project else (
                        non_project, non_project_example)
                    counter[key] += 1
                    examples.setdefault(key, message)
                    continue
                flag_counts.update(rec["flags"])
                flagged_designs += bool(rec["flags"])
                if rec["nan"]:
                    nan_designs += 1
                    nan_keys.update(rec["nan"])
            if i % len(queues) == 0 or i == len(chunks):
                print(f"  round {-(-i // len(queues))}: {done}/{n} done, {time.perf_counter() - t0:.0f} s",
                      flush=True)
                if partial is not None:
                    partial(report(done))
    finally:
        if pool is not None:
            pool.close()
            pool.join()
    final = report(done)
    t = os.times()
    final["cpu_s"] = t.user + t.system + t.children_user + t.children_system  # this process + its workers
    final["cpu_per_design_s"] = final["cpu_s"] / max(done, 1)
    return final


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000, help="designs in all (spread over the 15 cases)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--bank", type=int, default=8, help="legs per MuJoCo model (speed only)")
    ap.add_argument("--workers", type=int, default=1,
                    help="processes running the banks (the machine is shared: keep it small)")
    ap.add_argument("--json", default=None, help="write the figures here")
    args = ap.parse_args()
    from mjleg.files import atomic_write_text

    def write(rep: dict[str, Any]) -> None:
        if args.json:
            atomic_write_text(args.json, json.dumps(rep, indent=2))

    report = soak(args.n, seed=args.seed, bank=args.bank, workers=args.workers, partial=write)
    write(report)
    print(json.dumps(report, indent=2))
    print(f"wall time {report['wall_time_s']:.0f} s on a shared, loaded machine (other agents running)")
    if not math.isfinite(report["wall_time_s"]):
        raise SystemExit(3)


if __name__ == "__main__":
    main()
