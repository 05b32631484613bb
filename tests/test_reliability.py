"""Reliability of the command line: outputs checked first, exit codes, locks, permissions, temp files."""

from __future__ import annotations

import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

import mjleg.sim.rollout
from mjleg.cli import EXIT_CODES, main
from mjleg.errors import OutputError
from mjleg.files import OutputLock, atomic_write_text, check_output, new_file_mode


@pytest.fixture
def no_simulation(monkeypatch):
    """Fail the test if a rollout starts (the output checks must come first)."""
    def refuse(*args, **kwargs):
        raise AssertionError("a simulation started before the outputs were checked")

    monkeypatch.setattr(mjleg.sim.rollout, "simulate_design", refuse)
    monkeypatch.setattr(mjleg.sim.rollout, "simulate", refuse)


# ------------------------------------------------------------------------------------ fail before working


@pytest.mark.parametrize("flag", ["--json", "--out", "--rrd"])
def test_replay_output_that_is_a_folder_fails_before_simulating(tmp_path, capsys, no_simulation, flag):
    assert main(["replay", flag, str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{flag} {tmp_path}: is a folder" in err


def test_output_under_a_file_fails_before_simulating(tmp_path, capsys, no_simulation):
    (tmp_path / "afile").write_text("x")
    target = tmp_path / "afile" / "sub" / "out.json"
    assert main(["check-lock", "--json", str(target)]) == 2
    assert f"cannot write there: {tmp_path / 'afile'} is a file, not a folder" in capsys.readouterr().err


def test_read_only_output_is_refused_and_kept(tmp_path, capsys, no_simulation):
    ro = tmp_path / "summary.json"
    ro.write_text("keep me")
    ro.chmod(0o444)
    assert main(["replay", "--json", str(ro)]) == 2
    assert "is read-only (mode 0444)" in capsys.readouterr().err
    assert ro.read_text() == "keep me" and stat.S_IMODE(ro.stat().st_mode) == 0o444


def test_optimize_checks_result_checkpoint_and_log_first(tmp_path, capsys, no_simulation):
    (tmp_path / "ckpt").mkdir()
    code = main(["optimize", "--joint", "ankle", "--config", "sea", "--out", str(tmp_path / "r.json"),
                 "--checkpoint", str(tmp_path / "ckpt"), "--no-progress"])
    assert code == 2
    assert f"--checkpoint {tmp_path / 'ckpt'}: is a folder" in capsys.readouterr().err
    assert not list(tmp_path.glob("*.lock")) and not (tmp_path / "r.json").exists()


def test_study_report_folder_that_is_a_file_fails_first(tmp_path, capsys, no_simulation):
    (tmp_path / "report").write_text("x")
    assert main(["study", "--quick", "--out", str(tmp_path / "report"), "--no-progress"]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err


def test_unwritable_folder_is_named(tmp_path):
    with pytest.raises(OutputError, match=r"/proc.*cannot write"):
        check_output("/proc/mjleg-test.json", what="--json")


# ----------------------------------------------------------------------------------------------- exit codes


def test_help_documents_the_exit_codes(capsys):
    with pytest.raises(SystemExit):
        main(["replay", "--help"])
    out = capsys.readouterr().out
    for code in (0, 1, 2, 3):
        assert f"  {code} " in out
    assert set(EXIT_CODES) >= {0, 1, 2, 3}


def _crash(args):
    return 1 // 0


def test_internal_error_is_one_line_with_exit_3(monkeypatch, capsys):
    import mjleg.cli.replay

    monkeypatch.setattr(mjleg.cli.replay, "_run", _crash)
    assert main(["replay"]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "internal error: ZeroDivisionError" in err and "--debug" in err


@pytest.mark.parametrize("argv", [["--debug", "replay"], ["replay", "--debug"]])
def test_debug_prints_the_traceback(monkeypatch, capsys, argv):
    import mjleg.cli.replay

    monkeypatch.setattr(mjleg.cli.replay, "_run", _crash)
    assert main(argv) == 3
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and "ZeroDivisionError" in err


def test_os_error_while_working_is_exit_2(monkeypatch, capsys):
    import mjleg.cli.replay

    def disk_full(args):
        raise OSError(28, "No space left on device", "/data/trace.npz")

    monkeypatch.setattr(mjleg.cli.replay, "_run", disk_full)
    assert main(["replay"]) == 2
    assert "mjleg: error: /data/trace.npz: No space left on device" in capsys.readouterr().err


# --------------------------------------------------------------------------------------- concurrent runs

_HOLDER = """
import sys, time
from mjleg.files import OutputLock
lock = OutputLock(sys.argv[1]).acquire()
print("ready", flush=True)
time.sleep(120)
"""


def _hold_lock(path: Path) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-c", _HOLDER, str(path)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    return proc


def test_second_run_on_the_same_output_is_refused_with_the_pid(tmp_path, capsys, no_simulation):
    out = tmp_path / "summary.json"
    holder = _hold_lock(out)
    try:
        assert main(["replay", "--json", str(out)]) == 2
        err = capsys.readouterr().err
        assert f"another mjleg run (pid {holder.pid}) is writing this output" in err
        code = main(["optimize", "--joint", "ankle", "--config", "sea", "--out", str(tmp_path / "r.json"),
                     "--log", str(out), "--no-progress"])
        assert code == 2 and f"pid {holder.pid}" in capsys.readouterr().err
    finally:
        holder.kill()
        holder.wait()


def test_stale_lock_is_taken_over_with_a_note(tmp_path):
    out = tmp_path / "result.json"
    holder = _hold_lock(out)
    os.kill(holder.pid, signal.SIGKILL)  # the run dies without cleaning up: its lock file stays
    holder.wait()
    lock_file = out.with_name(out.name + ".lock")
    assert lock_file.read_text().strip() == str(holder.pid)
    with OutputLock(out) as lock:
        assert lock.stale_pid == holder.pid
        assert lock_file.read_text().strip() == str(os.getpid())
    assert not lock_file.exists()


def test_cli_notes_a_stale_lock(tmp_path, capsys, monkeypatch):
    import mjleg.cli.replay

    out = tmp_path / "summary.json"
    holder = _hold_lock(out)
    os.kill(holder.pid, signal.SIGKILL)
    holder.wait()
    monkeypatch.setattr(mjleg.cli.replay, "_run", lambda args: 0)
    assert main(["replay", "--json", str(out)]) == 0
    assert f"took over the stale lock of pid {holder.pid}" in capsys.readouterr().err


# ------------------------------------------------------------------------------------------------ outputs


def test_replacing_a_file_keeps_its_mode(tmp_path):
    p = tmp_path / "out.json"
    p.write_text("old")
    for mode in (0o640, 0o664, 0o600):
        p.chmod(mode)
        atomic_write_text(p, "new")
        assert stat.S_IMODE(p.stat().st_mode) == mode and p.read_text() == "new"


def test_new_files_get_the_umask_mode(tmp_path):
    old = os.umask(0o027)
    try:
        assert new_file_mode() == 0o640
        atomic_write_text(tmp_path / "new.json", "x")
        assert stat.S_IMODE((tmp_path / "new.json").stat().st_mode) == 0o640
    finally:
        os.umask(old)


@pytest.mark.skipif(not hasattr(os, "setuid"), reason="POSIX only")
def test_a_file_the_user_cannot_write_is_refused_for_a_normal_user(tmp_path):
    """As a normal user would expect: another user's 0644 file in a shared folder is not replaced, although
    the folder is writable and an atomic rename would succeed. The tests run as root, who may write
    anything, so the check runs in a child process that drops to the ``nobody`` user."""
    if os.geteuid() != 0:
        pytest.skip("needs root to create a file owned by another user")
    shared = Path(tempfile.mkdtemp(prefix="mjleg-shared-", dir="/tmp"))
    try:
        shared.chmod(0o777)
        theirs = shared / "theirs.json"
        theirs.write_text("theirs")
        theirs.chmod(0o644)  # owned by root: writable by root only
        # Python itself lives under /root, so the child imports first and then becomes ``nobody``.
        code = ("import os, sys\nfrom mjleg.files import atomic_write_text\n"
                "from mjleg.errors import OutputError\n"
                "os.setgid(65534); os.setuid(65534)\n"
                "try:\n    atomic_write_text(sys.argv[1], 'mine')\nexcept OutputError as e:\n"
                "    print(e); sys.exit(2)\n")
        run = subprocess.run([sys.executable, "-c", code, str(theirs)], capture_output=True, text=True,
                             cwd=shared, timeout=60)
        assert run.returncode == 2, run.stderr
        assert "is read-only (mode 0644)" in run.stdout
        assert theirs.read_text() == "theirs"
        assert [p.name for p in shared.iterdir()] == ["theirs.json"]  # no temporary file left
    finally:
        shutil.rmtree(shared)


def _run_cli(args: list[str], tmpdir: Path, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "TMPDIR": str(tmpdir)}
    return subprocess.run([sys.executable, "-m", "mjleg", *args], env=env, cwd=cwd, capture_output=True,
                          text=True, timeout=900)


def test_commands_leave_nothing_in_the_temp_folder_and_exit_codes_hold(tmp_path):
    tmpdir, work = tmp_path / "tmp", tmp_path / "work"
    tmpdir.mkdir()
    work.mkdir()
    before = sorted(tmpdir.iterdir())
    runs = [
        ["replay", "--json", "s.json", "--out", "t.npz", "--timestep", "0.002"],
        ["optimize", "--joint", "ankle", "--config", "sea", "--swarm", "2", "--iterations", "1",
         "--workers", "2", "--timestep", "0.002", "--no-progress", "--out", "r.json",
         "--supply-voltage", "1"],  # a 1 V bus no design meets: "the answer is no"
        ["replay", "--json", str(tmp_path)],  # a refused output
    ]
    done = [_run_cli(a, tmpdir, work) for a in runs]
    assert [d.returncode for d in done] == [0, 1, 2], [d.stderr[-300:] for d in done]
    assert "NO FEASIBLE DESIGN" in done[1].stdout
    assert sorted(tmpdir.iterdir()) == before == []
    assert not list(work.glob("*.lock")) and not list(work.glob(".*.tmp"))
    # only what was asked for (and optimize's documented log/checkpoint beside its output): no report.log from
    # a pyswarms import in the working directory
    assert {p.name for p in work.iterdir() if not p.name.startswith("r.json")} == {"s.json", "t.npz"}
    assert json.loads((work / "r.json").read_text())["design"]


def test_lock_wait_is_not_needed_for_sequential_runs(tmp_path):
    out = tmp_path / "x.json"
    for _ in range(3):
        with OutputLock(out) as lock:
            assert lock.stale_pid is None
    t0 = time.perf_counter()
    check_output(out)
    assert time.perf_counter() - t0 < 1.0


def test_an_output_name_ending_in_a_separator_is_refused(capsys, no_simulation):
    with pytest.raises(SystemExit) as info:
        main(["replay", "--json", "out/"])
    assert info.value.code == 2 and "'out/' names a folder; give a file name" in capsys.readouterr().err


def _every_command_writing_a_file(tmp_path: Path, target: Path) -> dict[str, list[str]]:
    """argv of each command that writes a file, with ``target`` as (the stem of) its output."""
    gait = str(Path(mjleg.__file__).parent / "data" / "winter2009_stride.csv")
    return {
        "plot": ["plot", "--out", str(target)],
        "gait check": ["gait", "check", gait, "--json", str(target)],
        "validate-dynamics": ["validate-dynamics", "--json", str(target)],
        "config init": ["config", "init", "--out", str(target), "--force"],
        "pareto": ["pareto", "--joint", "ankle", "--actuator", "sea", "--out", str(target), "--no-progress"],
    }


@pytest.mark.parametrize("command", ["plot", "gait check", "validate-dynamics", "config init", "pareto"])
def test_every_command_checks_its_output_first(tmp_path, capsys, no_simulation, monkeypatch, command):
    import mjleg.sim.dynamics
    import mjleg.sim.gait

    def refuse(*args, **kwargs):
        raise AssertionError("work started before the outputs were checked")

    monkeypatch.setattr(mjleg.sim.gait, "load_gait", refuse)
    monkeypatch.setattr(mjleg.sim.dynamics, "validate", refuse)
    (tmp_path / "afile").write_text("x")
    target = tmp_path / "afile" / "out"
    assert main(_every_command_writing_a_file(tmp_path, target)[command]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{tmp_path / 'afile'} is a file, not a folder" in err
    # and a second run on a locked output is refused with the holder's pid
    out = tmp_path / "locked.csv"
    argv = _every_command_writing_a_file(tmp_path, out)[command]
    holder = _hold_lock(out)
    try:
        assert main(argv) == 2
        assert f"another mjleg run (pid {holder.pid}) is writing this output" in capsys.readouterr().err
    finally:
        holder.kill()
        holder.wait()
    assert not out.exists()


def test_sweep_checks_its_folder_first(tmp_path, capsys, monkeypatch):
    import mjleg.optimise.sweep

    def refuse(*args, **kwargs):
        raise AssertionError("the sweep started before its folder was checked")

    monkeypatch.setattr(mjleg.optimise.sweep, "run_sweep", refuse)
    (tmp_path / "report").write_text("x")
    argv = ["sweep", "--joint", "ankle", "--config", "sea", "--bound", "reduction=300:900", "--grid", "2",
            "--no-progress", "--out", str(tmp_path / "report")]
    assert main(argv) == 2
    assert f"--out {tmp_path / 'report'}: is a file, not a folder" in capsys.readouterr().err


def test_sweep_takes_the_configurations_limits_and_the_flags_on_top(tmp_path, capsys, monkeypatch):
    """``[limits]`` relaxations and the ``[supply]`` voltage of --config reach the sweep's problem, --relax
    and --supply-voltage override them (as in optimize and study): the sweep used to read --relax only."""
    import mjleg.optimise.sweep
    from mjleg.errors import MjlegError

    seen = {}

    def capture(spec, *args, **kwargs):
        seen["problem"] = spec.problem
        raise MjlegError("stopped by the test")

    monkeypatch.setattr(mjleg.optimise.sweep, "run_sweep", capture)
    cfg = tmp_path / "run.toml"
    cfg.write_text("[limits]\nrms_torque = 1.5\nmotor_speed = 1.1\n[supply]\nbattery_voltage_V = 36.0\n")
    argv = ["sweep", "--joint", "ankle", "--actuator", "sea", "--bound", "reduction=300:900", "--grid", "2",
            "--no-progress", "--out", str(tmp_path / "s"), "--config", str(cfg)]
    assert main(argv) == 2 and "stopped by the test" in capsys.readouterr().err
    p = seen["problem"]
    assert dict(p.relax) == {"rms_torque": 1.5, "motor_speed": 1.1} and p.supply_voltage == 36.0
    assert main([*argv, "--relax", "rms_torque=1.2", "--supply-voltage", "30"]) == 2
    p = seen["problem"]
    assert dict(p.relax) == {"rms_torque": 1.2, "motor_speed": 1.1} and p.supply_voltage == 30.0
    old_spelling = [a if a != "--actuator" else "--config" for a in argv[:-2]]  # --config sea, no file
    assert main(old_spelling) == 2 and seen["problem"].space.config.value == "sea"
    assert main([a for a in argv if a not in ("--actuator", "sea")]) == 2
    assert "--actuator sea|fss|lps is required" in capsys.readouterr().err
