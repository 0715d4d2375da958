"""Defects found by probing the command line, each pinned by a test: files written only with --force, Ctrl-C
keeps the episode, course names made safe for paths, inputs limited in size and type, a full disk reported in
one line with nothing half written, one seed range, telemetry to loopback only with its final packet, courses a
closed loop cannot be scored on, YAML 1.2 numbers, ``off_course`` apart from ``fell``, shipped courses found
from any folder (DESIGN.md section 8: one line, exit 2, no traceback, nothing already written lost)."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import select
import signal
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml

from autoski.config import EXIT_IO_ERROR, SEED_MAX, Config, ConfigError, load_config, to_mapping
from autoski.courses import course_path, shipped_courses
from autoski.telemetry import PACKET_SIZE, TelemetryPacket
from sim.course import Course, generate_course, load_course, save_course

ROOT = Path(__file__).resolve().parents[2]


def autoski(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "autoski.cli", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=timeout, env=os.environ | {"PYTHONPATH": str(ROOT)})


def one_line(proc: subprocess.CompletedProcess[str], *needles: str, code: int = 2) -> str:
    """The one line a refused command prints (nothing else on stderr: no banner, no traceback)."""
    assert proc.returncode == code, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def short_course(tmp_path: Path, name: str = "probe", **changes: object) -> Path:
    """A 2-gate generated course cut to 40 m (an open-loop run of it takes a few seconds)."""
    data = to_mapping(generate_course(2))
    data["name"] = name
    data["gates"] = data["gates"][:2]
    data["obstacles"] = []
    data["finish_x_m"] = data["gates"][1]["x_m"] + 6.0
    data.update(changes)
    path = tmp_path / f"{abs(hash(name)) % 10**6}.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


# ---- files written only with --force ---------------------------------------------------------------------


def test_rerun_file_that_exists_is_refused_without_force(tmp_path: Path) -> None:
    pytest.importorskip("rerun")
    course = short_course(tmp_path)
    other = tmp_path / "other_run" / "trace.csv"
    other.parent.mkdir()
    other.write_text("t_s,x_m\n0,5\n")
    proc = autoski("run", "--open-loop", "--course", str(course), "--rerun", str(other), "--out",
                   str(tmp_path / "out"), cwd=tmp_path)
    one_line(proc, str(other), "--force")
    assert other.read_text() == "t_s,x_m\n0,5\n"
    assert not (tmp_path / "out").exists()  # refused before anything was written


# ---- Ctrl-C keeps the episode so far; telemetry's final packet ---------------------------------------------


@contextlib.contextmanager
def udp_receiver() -> Iterator[socket.socket]:
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    try:
        yield rx
    finally:
        rx.close()


def _default_sigint() -> None:
    """The child starts with Ctrl-C's default action, as from a terminal, whatever disposition the test worker's
    process has (an ignored SIGINT is inherited across exec)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def receive(rx: socket.socket, timeout_s: float) -> TelemetryPacket | None:
    ready, _, _ = select.select([rx], [], [], timeout_s)
    return TelemetryPacket.decode(rx.recv(PACKET_SIZE)) if ready else None


def test_ctrl_c_keeps_trace_and_metrics_with_status_interrupted(tmp_path: Path) -> None:
    out = tmp_path / "run"
    with udp_receiver() as rx:
        proc = subprocess.Popen([sys.executable, "-m", "autoski.cli", "run", "--seed", "1", "--perception", "oracle",
                                 "--udp", f"127.0.0.1:{rx.getsockname()[1]}", "--out", str(out)],
                                cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=os.environ | {"PYTHONPATH": str(ROOT)}, preexec_fn=_default_sigint)
        packets = []
        while len(packets) < 10:  # one second of skiing at the camera rate: the loop is running
            packet = receive(rx, 120.0)
            if packet is None:
                proc.kill()
                pytest.fail(f"no telemetry from the run: {proc.communicate()[1]}")
            packets.append(packet)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
        while (packet := receive(rx, 1.0)) is not None:
            packets.append(packet)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "interrupted"
    rows = (out / "trace.csv").read_text().splitlines()
    # the header, then at least every tick up to the 10th packet (one packet every 10 ticks, from tick 0)
    assert len(rows) - 1 >= 9 * 10 + 1
    assert float(rows[-1].split(",")[0]) == pytest.approx(metrics["sim_time_s"], abs=1e-6)
    assert (out / "config.yaml").exists() and (out / "course.yaml").exists()
    assert f"results: {out}" in stdout
    # the last packet says the episode is over and carries the final state (the trace's last time)
    assert [p.episode_over for p in packets].count(True) == 1 and packets[-1].episode_over
    assert packets[-1].t_s == pytest.approx(metrics["sim_time_s"], abs=1e-6)
    assert metrics["telemetry"]["packets_sent"] == len(packets)
    assert metrics["telemetry"]["send_errors"] == 0


def test_telemetry_goes_to_loopback_unless_remote_is_allowed(tmp_path: Path) -> None:
    course = short_course(tmp_path)
    for address in ("0.0.0.0:9000", "255.255.255.255:9000", "example.org:9000", "10.1.2.3:9000"):
        out = tmp_path / "out"
        proc = autoski("run", "--open-loop", "--course", str(course), "--udp", address, "--out", str(out),
                       cwd=tmp_path)
        line = one_line(proc, "--udp")
        assert "--udp: --udp" not in line
        assert not out.exists()  # no empty run directory left behind


# ---- course names, input size and type --------------------------------------------------------------------


def test_course_name_cannot_lead_outside_runs(tmp_path: Path) -> None:
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    course = short_course(work, name="../../../escape")
    proc = autoski("run", "--open-loop", "--course", str(course), cwd=work)
    assert proc.returncode == 0, proc.stderr
    (run_dir,) = (work / "runs").iterdir()
    assert run_dir.name.endswith("-escape") and (run_dir / "metrics.json").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]
    long_name = short_course(work, name="x" * 300)
    one_line(autoski("course", "show", str(long_name), "--out", str(work / "m.png"), cwd=work), "name", "120")


def test_inputs_that_are_not_regular_files_or_too_large_are_refused(tmp_path: Path) -> None:
    one_line(autoski("course", "show", "/dev/zero", "--out", str(tmp_path / "m.png"), cwd=tmp_path, timeout=60),
             "/dev/zero", "not a regular file")
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    one_line(autoski("run", "--open-loop", "--course", str(fifo), "--out", str(tmp_path / "o"), cwd=tmp_path,
                     timeout=60), str(fifo), "not a regular file")
    big = tmp_path / "big.yaml"
    big.write_text("version: 1\nname: " + "n" * 2_000_000 + "\n")
    one_line(autoski("course", "show", str(big), "--out", str(tmp_path / "m.png"), cwd=tmp_path, timeout=60),
             str(big), "limit of 1000000 bytes")
    config = tmp_path / "config.yaml"
    config.write_text("# " + "c" * 1_100_000 + "\n")
    one_line(autoski("config", "show", "--config", str(config), cwd=tmp_path, timeout=60), str(config), "limit")


# ---- a full disk --------------------------------------------------------------------------------------------


@pytest.fixture()
def tiny_disk(tmp_path: Path) -> Iterator[Path]:
    """A 96 kB tmpfs: the plots and the trace of a run do not fit (root and mount needed, else skipped)."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=96k", "tmpfs", str(mnt)],
                                           capture_output=True).returncode != 0:
        pytest.skip("cannot mount a small tmpfs here")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", str(mnt)], check=False)


def test_full_disk_ends_the_run_in_one_line_and_leaves_no_half_file(tmp_path: Path, tiny_disk: Path) -> None:
    course = short_course(tmp_path)
    out = tiny_disk / "run"
    proc = autoski("run", "--open-loop", "--course", str(course), "--out", str(out), cwd=tmp_path)
    line = one_line(proc, "No space left on device", code=EXIT_IO_ERROR)
    assert str(out) in line
    assert not (out / "metrics.json").exists()  # written last: a run directory without it is incomplete
    leftovers = [p.name for p in out.iterdir() if p.name.startswith(".")]
    assert leftovers == []  # no temporary file left
    for written in out.iterdir():  # every file that is there is whole
        if written.suffix == ".yaml":
            assert yaml.safe_load(written.read_text()) is not None
        if written.suffix == ".png":
            assert written.read_bytes()[-8:] == b"IEND\xaeB`\x82"
        if written.suffix == ".csv":
            text = written.read_text()
            assert text.endswith("\n") and len({len(r.split(",")) for r in text.splitlines()}) == 1


def test_write_error_keeps_the_previous_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from autoski.config import write_text_atomic

    target = tmp_path / "metrics.json"
    target.write_text("previous\n")

    def full(fd: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OSError) as err:
        write_text_atomic(target, "new and longer text\n")
    assert err.value.errno == errno.ENOSPC and err.value.filename == str(target)
    assert target.read_text() == "previous\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metrics.json"]


# ---- one seed range ---------------------------------------------------------------------------------------------


def test_one_seed_range_everywhere(tmp_path: Path) -> None:
    too_big = str(SEED_MAX + 1)
    for args in (["run", "--open-loop", "--seed", too_big], ["frames", "record", "--seed", too_big, "--out", "f"],
                 ["course", "generate", "--seed", too_big, "--out", "c.yaml"], ["run", "--seed", "-1"]):
        line = one_line(autoski(*args, cwd=tmp_path), "--seed", f"[0, {SEED_MAX}]")
        assert "--seed: --seed" not in line
    # the largest seed is accepted and the course it writes loads again
    proc = autoski("course", "generate", "--seed", str(SEED_MAX), "--gates", "2", "--out", "c.yaml", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert load_course(tmp_path / "c.yaml").seed == SEED_MAX


# ---- courses a closed loop cannot be scored on ------------------------------------------------------------------


def test_course_without_gates_is_refused_by_a_closed_loop_run(tmp_path: Path) -> None:
    for gates in ([], None):
        course = short_course(tmp_path, name=f"empty-{gates}", gates=gates or [])
        if gates is None:
            data = yaml.safe_load(course.read_text())
            del data["gates"]
            course.write_text(yaml.safe_dump(data))
        one_line(autoski("run", "--course", str(course), "--perception", "oracle", "--out", str(tmp_path / "o"),
                         cwd=tmp_path), str(course), "gates", "at least one gate")
        assert not (tmp_path / "o").exists()
    # an open-loop run on an empty slope stays valid
    proc = autoski("run", "--open-loop", "--course", str(course), "--out", str(tmp_path / "open"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert json.loads((tmp_path / "open" / "metrics.json").read_text())["gates_total"] == 0


def test_obstacle_on_the_start_point_is_refused(tmp_path: Path) -> None:
    base = load_course(short_course(tmp_path))
    start = base.start
    course = short_course(tmp_path, name="rock", obstacles=[{"x_m": start.x_m + 0.8, "y_m": start.y_m,
                                                             "radius_m": 0.5, "kind": "rock"}])
    one_line(autoski("run", "--open-loop", "--course", str(course), "--out", str(tmp_path / "o"), cwd=tmp_path),
             str(course), "obstacles[0]", "start point")


def test_generated_courses_keep_obstacles_clear_of_the_start() -> None:
    for seed in range(40):
        generate_course(seed)  # validates: would raise if an obstacle reached the start point


# ---- YAML numbers and keys ----------------------------------------------------------------------------------


def test_yaml_12_exponents_are_numbers_and_nonfinite_values_are_refused(tmp_path: Path) -> None:
    cfg = tmp_path / "config.yaml"
    cfg.write_text("snow:\n  friction_coefficient: 5e-2\nsim:\n  max_time_s: 1.2e2\n")
    config = load_config(cfg)
    assert config.snow.friction_coefficient == 0.05 and config.sim.max_time_s == 120.0
    for text, needle in (("snow:\n  friction_coefficient: 1.0e308\n", "[0, 1]"),
                         ("snow:\n  friction_coefficient: 1e308\n", "[0, 1]"),
                         ("snow:\n  friction_coefficient: .inf\n", "finite"),
                         ("snow:\n  friction_coefficient: .nan\n", "finite")):
        cfg.write_text(text)
        with pytest.raises(ConfigError) as err:
            load_config(cfg)
        assert "snow.friction_coefficient" in str(err.value) and needle in str(err.value), str(err.value)


def test_every_default_printed_by_the_reference_loads_back(tmp_path: Path) -> None:
    proc = autoski("config", "show", "--reference", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    defaults = to_mapping(Config())
    checked = 0
    for line in (ln for ln in proc.stdout.splitlines() if ln.startswith("| `")):
        key, default = (cell.strip().strip("`") for cell in line.split("|")[1:3])
        section, *rest = key.split(".")
        try:
            value = yaml.safe_load(default)
        except yaml.YAMLError:
            continue
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            continue
        node: dict[str, object] = {}
        cursor = node
        for part in [section, *rest[:-1]]:
            cursor = cursor.setdefault(part, {})  # type: ignore[assignment]
        cursor[rest[-1]] = value
        cfg = tmp_path / "one.yaml"
        cfg.write_text(default.join(yaml.safe_dump(node).rsplit(str(value), 1)))  # the printed text, verbatim
        assert to_mapping(load_config(cfg)) == defaults, (key, default)
        checked += 1
    assert checked > 100


def test_duplicate_yaml_keys_are_refused(tmp_path: Path) -> None:
    cfg = tmp_path / "config.yaml"
    cfg.write_text("snow:\n  friction_coefficient: 0.05\n  friction_coefficient: 0.5\n")
    one_line(autoski("config", "show", "--config", str(cfg), cwd=tmp_path), str(cfg), "duplicate key",
             "friction_coefficient")


# ---- off_course is not a fall ------------------------------------------------------------------------------


def test_leaving_the_slope_is_off_course_not_a_fall(tmp_path: Path) -> None:
    course = short_course(tmp_path, name="narrow")
    data = yaml.safe_load(course.read_text())
    data["slope"]["width_m"] = 12.0
    data["gates"] = []
    data["finish_x_m"] = 120.0
    data["start"]["y_m"] = 3.0
    course.write_text(yaml.safe_dump(data))
    out = tmp_path / "run"
    proc = autoski("run", "--open-loop", "--edging-deg", "12", "--course", str(course), "--out", str(out),
                   cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "off_course" and metrics["end_reason"] == "left the slope"
    assert metrics["fell"] is False and metrics["fall_reason"] == ""


# ---- shipped courses from any folder ------------------------------------------------------------------------


def test_shipped_courses_are_found_from_any_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # a folder without a courses/ of its own
    assert set(shipped_courses()) >= {"default", "paper"}
    for text in ("paper", "paper.yaml", "courses/paper.yaml"):
        assert course_path(text) == shipped_courses()["paper"]
    assert isinstance(load_course(course_path("courses/default.yaml")), Course)
    proc = autoski("course", "show", "courses/paper.yaml", "--out", str(tmp_path / "paper.png"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    # the paper command's default names the shipped course
    from autoski.cli import build_parser

    args = build_parser().parse_args(["paper", "--out", str(tmp_path / "p")])
    assert course_path(args.course) == shipped_courses()["paper"]
    # a file of that name in the working folder wins over the shipped one
    local = tmp_path / "paper.yaml"
    save_course(generate_course(4), local)
    assert course_path("paper.yaml") == Path("paper.yaml")
