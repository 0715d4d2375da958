"""The ``autoski`` command line: runs, courses, config (DESIGN.md sections 6 and 8).

Every command validates what it reads; bad input ends with one line on stderr naming the file,
the key and the allowed range, exit code 2, no traceback. ``main`` does the I/O; the work lives in
the modules it calls.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import importlib
import importlib.util
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

from autoski.config import (
    EXIT_BAD_INPUT,
    EXIT_IO_ERROR,
    SEED_MAX,
    Config,
    ConfigError,
    check_output_file,
    check_seed,
    config_reference,
    io_error_line,
    load_config,
    replace_path,
    to_mapping,
)
from sim.conditions import PRESETS as CONDITIONS_PRESETS

EXIT_INTERRUPTED = 130

# command groups that live in their own modules; each has register(subparsers, parser_class), and the
# function it sets as ``func`` takes the parsed args and returns the exit code (ConfigError -> exit 2)
_COMMAND_MODULES: tuple[str, ...] = ("autoski.batch.cli", "autoski.perceive")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{self.prog}: error: {message} (see --help)\n")
        raise SystemExit(EXIT_BAD_INPUT)


def _fail(message: str) -> NoReturn:
    sys.stderr.write(f"autoski: error: {message}\n")
    raise SystemExit(EXIT_BAD_INPUT)


def seed_type(text: str) -> int:
    """argparse type of every seed flag: an integer in [0, SEED_MAX] (the range a course file accepts)."""
    try:
        return check_seed(int(text), "")
    except ValueError as exc:  # ConfigError is a ValueError: out of range; int(): not an integer
        reason = exc.reason if isinstance(exc, ConfigError) else f"{text!r} is not an integer in [0, {SEED_MAX}]"
        raise argparse.ArgumentTypeError(reason) from None


def _course_arg(args: argparse.Namespace) -> object:
    from autoski.courses import course_path
    from sim.course import GeneratorSpec, generate_course, load_course

    if args.course is not None and args.seed is not None:
        _fail("give either --course FILE or --seed N, not both")
    if args.course is not None:
        return load_course(course_path(args.course))
    return generate_course(0 if args.seed is None else args.seed, GeneratorSpec())


def _config_arg(args: argparse.Namespace) -> Config:
    config = load_config(Path(args.config) if args.config else None)
    if getattr(args, "torso", None):
        config = replace_path(config, "controller.torso", args.torso, "--torso")
    if getattr(args, "perception", None):
        config = replace_path(config, "perception.mode", args.perception, "--perception")
    if getattr(args, "conditions", None):
        config = replace_path(config, "sim.conditions.preset", args.conditions, "--conditions")
    if config.sim.renderer == "egl":  # before anything is written: EGL missing here is one line, not an episode error
        from sim.egl import require_egl

        require_egl()
    return config


def _default_out(name: str) -> Path:
    from autoski.rundir import path_safe_name

    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{stamp}-{path_safe_name(name)}"


def _print_summary(metrics: dict[str, object], out: Path) -> None:
    rows = [
        ("status", metrics["status"]),
        ("gates passed", f"{metrics['gates_passed']} / {metrics['gates_total']}"),
        ("gates missed", metrics["gates_missed"] or "-"),
        ("obstacle collisions", metrics["obstacle_collisions"]),
        ("finish time [s]", metrics["finish_time_s"]),
        ("mean / max speed [m/s]", f"{metrics['mean_speed_mps']} / {metrics['max_speed_mps']}"),
        ("min stability index", metrics["min_stability_index"]),
        ("min ski load fraction", metrics["min_ski_load_fraction"]),
        ("real-time factor", metrics["real_time_factor"]),
    ]
    if metrics.get("end_reason"):
        rows.insert(1, ("reason", metrics["end_reason"]))
    if metrics.get("error"):
        rows.insert(1, ("error", metrics["error"]))
    telemetry = metrics.get("telemetry")
    if isinstance(telemetry, dict) and telemetry.get("send_errors"):
        tried = int(telemetry["send_errors"]) + int(telemetry["packets_sent"])
        rows.append(("telemetry", f"{telemetry['send_errors']} of {tried} packets not sent "
                     f"({telemetry['first_error']})"))
    width = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"  {k:<{width}}  {v}")
    print(f"results: {out}")


# ---- commands ---------------------------------------------------------------------------


def _kappa_sine(text: str) -> tuple[float, float]:
    try:
        amp_s, period_s = text.split(":")
        amp, period = float(amp_s), float(period_s)
    except ValueError:
        raise ConfigError("--kappa-sine", "", f"{text!r}: expected AMP_1PM:PERIOD_S, e.g. 0.1:6") from None
    if not (0.0 <= amp <= 0.2 and 0.5 <= period <= 120.0):
        raise ConfigError("--kappa-sine", "",
                          f"{text!r}: amplitude must lie in [0, 0.2] 1/m and period in [0.5, 120] s")
    return amp, period


def cmd_run(args: argparse.Namespace) -> int:
    from autoski.autonomy import Autonomy, SineCurvature
    from autoski.config import for_course
    from autoski.episode import EpisodeHook, run_autonomy
    from autoski.openloop import ConstantEdging
    from autoski.rundir import prepare_out_dir
    from autoski.runner import Driver, EpisodeInterrupted, EpisodeResult
    from sim.course import Course, check_closed_loop_course

    config = _config_arg(args)
    course = _course_arg(args)
    assert isinstance(course, Course)
    config = for_course(config, course)  # the snow the course names, if it names one: what runs and is written
    driver: Driver
    if not args.open_loop:
        if args.kappa_sine is not None or args.edging_deg != 0.0:
            _fail("--kappa-sine and --edging-deg need --open-loop")
        check_closed_loop_course(course, args.course or f"--seed {args.seed}")
        driver = Autonomy()
        label = ""  # the episode's default: the perception mode and the torso
    elif args.kappa_sine is not None:
        amp, period = _kappa_sine(args.kappa_sine)
        driver = SineCurvature(amp, period)
        label = f"open loop, kappa {amp:g} sin(2 pi t / {period:g} s), torso {config.controller.torso}"
    else:
        edging = args.edging_deg
        max_edging = math.degrees(config.robot.max_edging_rad)
        if not -max_edging <= edging <= max_edging:
            raise ConfigError("--edging-deg", "",
                              f"{edging:g} is outside the allowed range [{-max_edging:.1f}, {max_edging:.1f}] deg")
        driver = ConstantEdging(math.radians(edging))
        label = f"open loop, edging {edging:g} deg"
    # every option is checked before anything is written
    address: tuple[str, int] | None = None
    if args.udp:
        from autoski.telemetry import parse_address

        try:
            address = parse_address(args.udp, allow_remote=args.udp_allow_remote)
        except ValueError as exc:
            raise ConfigError("--udp", "", str(exc)) from None
    elif args.udp_allow_remote:
        _fail("--udp-allow-remote needs --udp HOST:PORT")
    rerun_path = Path(args.rerun) if args.rerun else None
    if rerun_path is not None:
        if importlib.util.find_spec("rerun") is None:
            raise ConfigError("--rerun", "", "needs rerun-sdk: pip install -e '.[viz]'")
        check_output_file(rerun_path, "--rerun", args.force)
    out = Path(args.out) if args.out else _default_out(course.name)
    prepare_out_dir(out, args.force)

    hooks: list[EpisodeHook] = []
    if args.video:
        from autoski.video import CameraRecorder

        hooks.append(CameraRecorder(out / "camera.mp4", config))
    if address is not None:
        from autoski.telemetry import TelemetryHook

        hooks.append(TelemetryHook(address, every=config.sim.control_hz // config.camera.hz))
    if rerun_path is not None:
        from autoski.rerun_log import RerunLog

        hooks.append(RerunLog(rerun_path, course, config))
    if course.snow is not None:
        snow = config.snow
        print(f"snow: {course.snow} from the course (friction {snow.friction_coefficient:g}, edge grip "
              f"{snow.edge_grip:g}, stiffness {snow.stiffness_npm:g} N/m; the config's snow section is not used)")
    code = 0
    result: EpisodeResult
    try:
        result, _ = run_autonomy(course, config, config.run.seed, out=out, hooks=hooks, driver=driver, label=label,
                                 progress=sys.stderr.isatty())
    except EpisodeInterrupted as stop:  # Ctrl-C: the episode so far is written
        result, code = stop.result, EXIT_INTERRUPTED
    _print_summary(result.metrics, out)
    if code == EXIT_INTERRUPTED:
        sys.stderr.write("autoski: interrupted (the episode so far is kept)\n")
    return code


def cmd_paper(args: argparse.Namespace) -> int:
    from autoski.courses import course_path
    from autoski.paper import TORSO_MODES, run_paper
    from autoski.rundir import prepare_out_dir
    from sim.course import check_closed_loop_course, load_course

    config = _config_arg(args)
    course = load_course(course_path(args.course))
    check_closed_loop_course(course, args.course)
    out = Path(args.out)
    prepare_out_dir(out, args.force)
    comp = run_paper(course, config, out, progress=sys.stderr.isatty())
    width = 40
    print(f"{'':<{width}}  {'locked':>10}  {'controlled':>10}")
    for key in ("min_stability_index", "outer_ski_min_load_fraction_first_turns", "gates_passed", "max_speed_mps",
                "zmp_rms_error_m", "status"):
        vals = comp[key]
        print(f"{key:<{width}}  {vals[TORSO_MODES[0]]!s:>10}  {vals[TORSO_MODES[1]]!s:>10}")
    print(f"{'max_track_deviation_m':<{width}}  {comp['max_track_deviation_m']!s:>10}")
    print(f"results: {out}")
    return 0


def cmd_frames_record(args: argparse.Namespace) -> int:
    from autoski.frames import record_frames
    from autoski.openloop import ConstantEdging
    from autoski.rundir import prepare_out_dir
    from perception.augment import parse_kinds
    from sim.course import Course

    config = _config_arg(args)
    course = _course_arg(args)
    assert isinstance(course, Course)
    if args.every < 1:
        raise ConfigError("--every", "", f"{args.every} is outside the allowed range [1, inf)")
    try:
        kinds = parse_kinds(args.augment) if args.augment else ()
    except ValueError as exc:
        raise ConfigError("--augment", "", str(exc)) from None
    if args.distractors is not None:
        config = replace_path(config, "sim.distractors", args.distractors, "--distractors")
    out = Path(args.out)
    prepare_out_dir(out, args.force)
    summary = record_frames(course, config, config.run.seed, out, ConstantEdging(0.0), every=args.every,
                            augment_kinds=kinds, coco=args.coco, progress=sys.stderr.isatty())
    print(f"{summary['frames_written']} frames ({summary['gate_labels']} gate labels) of {course.name} "
          f"written to {out}; run {summary['status']}")
    return EXIT_INTERRUPTED if summary["status"] == "interrupted" else 0


def cmd_course_generate(args: argparse.Namespace) -> int:
    from autoski.course_tiers import generate
    from sim.course import save_course

    if not 1 <= args.gates <= 60:
        raise ConfigError("--gates", "", f"{args.gates} is outside the allowed range [1, 60]")
    if not 0 <= args.obstacles <= max(0, args.gates - 1):
        most = max(0, args.gates - 1)
        raise ConfigError("--obstacles", "", f"{args.obstacles} is outside the allowed range [0, {most}]")
    out = Path(args.out)
    check_output_file(out, "--out", args.force)
    course = generate(args.seed, args.difficulty, gates=args.gates, obstacles=args.obstacles, config=Config(),
                      name=args.name)
    out.parent.mkdir(parents=True, exist_ok=True)
    save_course(course, out)
    snow = f", snow {course.snow}" if course.snow else ""
    print(f"course {course.name}: {len(course.gates)} gates, {len(course.obstacles)} obstacles, "
          f"{course.slope.length_m:g} m{snow}; written to {out}")
    return 0


def cmd_course_show(args: argparse.Namespace) -> int:
    from autoski.courses import course_path
    from autoski.plots import course_map
    from sim.course import load_course

    course = load_course(course_path(args.file))
    out = Path(args.out)
    check_output_file(out, "--out", args.force)
    out.parent.mkdir(parents=True, exist_ok=True)
    course_map(course, out)
    print(f"map of {course.name} written to {out}")
    return 0


def cmd_course_check(args: argparse.Namespace) -> int:
    from autoski.course_check import check_course
    from autoski.courses import course_path
    from sim.course import load_course

    config = load_config(Path(args.config) if args.config else None)
    course = load_course(course_path(args.file))
    return check_course(course, config, Path(args.out) if args.out else None, force=args.force)


CONFIG_PAGE_INTRO = """# Config

Nested sections `sim`, `robot`, `ski`, `snow`, `air`, `camera`, `perception`, `planner`,
`controller`, `run`; a config file (`config.yaml`) gives only the keys it changes, the rest take
their defaults. An unknown key, a key given twice or a value out of range is an error naming the
file and the key (exit 2). Derived values (the sidecut radius, the camera intrinsics, ...) are
computed from these keys, never stored. `autoski config show` prints the resolved config of a file.

This page is generated from the schema itself: `autoski config show --reference > docs/config.md`
(a test keeps it so).
"""


def reference_table() -> str:
    """The config reference as a Markdown table: one row per key of the schema."""
    lines = ["| key | default | unit | allowed | meaning |", "| --- | --- | --- | --- | --- |"]
    for key, default, unit, rng, doc in config_reference():
        lines.append(f"| `{key}` | {default} | {unit} | {rng} | {doc} |".replace("|  |", "| |"))
    return "\n".join(lines)


def config_page() -> str:
    """``docs/config.md``: the introduction and the reference table."""
    return f"{CONFIG_PAGE_INTRO}\n{reference_table()}\n"


def cmd_config_show(args: argparse.Namespace) -> int:
    import yaml

    config = load_config(Path(args.config) if args.config else None)
    if args.reference:
        sys.stdout.write(config_page())
        return 0
    sys.stdout.write(yaml.safe_dump(to_mapping(config), sort_keys=False, default_flow_style=None))
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="autoski", description="Autonomous skiing robot: simulation, perception, planning, control.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    run = sub.add_parser("run", help="ski a course and write a run directory")
    src = run.add_argument_group("course")
    src.add_argument("--course", metavar="FILE", help="course file (course.yaml)")
    src.add_argument("--seed", type=seed_type, metavar="N", help="generate the course with this seed (default 0)")
    run.add_argument("--config", metavar="FILE", help="config file (config.yaml); defaults otherwise")
    run.add_argument("--out", metavar="DIR", help="run directory (default runs/<time>-<course>)")
    run.add_argument("--force", action="store_true", help="overwrite the run files in an existing --out")
    run.add_argument("--open-loop", action="store_true",
                     help="no perception or planner: a constant edging, or --kappa-sine through the controller")
    run.add_argument("--edging-deg", type=float, default=0.0, metavar="X",
                     help="open loop: edging angle held, positive turns left (default 0: straight)")
    run.add_argument("--kappa-sine", metavar="AMP_1PM:PERIOD_S",
                     help="open loop through the stability controller: curvature AMP sin(2 pi t / PERIOD)")
    run.add_argument("--torso", choices=["locked", "controlled"], help="controller.torso")
    run.add_argument("--perception", choices=["vision", "oracle"], help="perception.mode")
    run.add_argument("--conditions", metavar="PRESET", help=f"sim.conditions.preset ({'|'.join(CONDITIONS_PRESETS)})")
    run.add_argument("--video", action="store_true", help="write camera.mp4 (trunk camera with detections, tracks)")
    run.add_argument("--rerun", metavar="FILE.rrd", help="log frames, detections, tracks, track and scalars for Rerun")
    run.add_argument("--udp", metavar="HOST:PORT",
                     help="stream telemetry at the camera rate to a loopback address (PORT alone: 127.0.0.1)")
    run.add_argument("--udp-allow-remote", action="store_true", help="let --udp send to a host other than loopback")
    run.set_defaults(func=cmd_run)

    paper = sub.add_parser("paper", help="the paper's experiment: locked vs controlled torso on its test course")
    paper.add_argument("--course", default="paper", metavar="FILE",
                       help="course file or shipped course name (default: paper, the paper's test course)")
    paper.add_argument("--config", metavar="FILE")
    paper.add_argument("--perception", choices=["vision", "oracle"], default="oracle",
                       help="perception.mode (default oracle: the paper's simulation knew its gates)")
    paper.add_argument("--out", required=True, metavar="DIR")
    paper.add_argument("--force", action="store_true")
    paper.set_defaults(func=cmd_paper)

    frames = sub.add_parser("frames", help="saved-frame datasets")
    fsub = frames.add_subparsers(dest="frames_command", required=True, parser_class=_Parser)
    rec = fsub.add_parser("record", help="render frames along a run with ground-truth labels")
    rsrc = rec.add_argument_group("course")
    rsrc.add_argument("--course", metavar="FILE")
    rsrc.add_argument("--seed", type=seed_type, metavar="N")
    rec.add_argument("--config", metavar="FILE")
    rec.add_argument("--out", required=True, metavar="DIR")
    rec.add_argument("--every", type=int, default=1, metavar="K", help="keep every K-th camera frame")
    rec.add_argument("--augment", metavar="LIST", help="comma list of noise, exposure, blur")
    rec.add_argument("--distractors", type=int, metavar="N", help="red/blue skier-like distractors in the scene")
    rec.add_argument("--conditions", metavar="PRESET", help=f"sim.conditions.preset ({'|'.join(CONDITIONS_PRESETS)})")
    rec.add_argument("--coco", action="store_true",
                     help="also write coco.json (COCO detection boxes; objects beyond perception.detector.max_range_m "
                          "are iscrowd, the range in its info)")
    rec.add_argument("--force", action="store_true")
    rec.set_defaults(func=cmd_frames_record)

    course = sub.add_parser("course", help="generate or draw courses")
    csub = course.add_subparsers(dest="course_command", required=True, parser_class=_Parser)
    gen = csub.add_parser("generate", help="generate a slalom course the robot can ski")
    gen.add_argument("--seed", type=seed_type, required=True, metavar="N")
    gen.add_argument("--gates", type=int, default=8, metavar="K")
    gen.add_argument("--obstacles", type=int, default=0, metavar="M")
    gen.add_argument("--difficulty", choices=["easy", "medium", "hard"], default="easy",
                     help="easy: 5-9 deg; medium: a pitch to 12 deg; hard: to 16 deg, ice possible (default easy)")
    gen.add_argument("--name", default=None)
    gen.add_argument("--out", required=True, metavar="FILE")
    gen.add_argument("--force", action="store_true")
    gen.set_defaults(func=cmd_course_generate)
    show = csub.add_parser("show", help="draw a course map (gates, poles, obstacles, contour lines)")
    show.add_argument("file", metavar="FILE")
    show.add_argument("--out", required=True, metavar="PNG")
    show.add_argument("--force", action="store_true")
    show.set_defaults(func=cmd_course_show)
    check = csub.add_parser("check", help="the best line the robot could ski (all known): gates out of its reach "
                            "(exit 1 if any)")
    check.add_argument("file", metavar="FILE", help="course file or shipped course name")
    check.add_argument("--config", metavar="FILE")
    check.add_argument("--out", metavar="DIR", help="write check.json and check.png here (default: print only)")
    check.add_argument("--force", action="store_true")
    check.set_defaults(func=cmd_course_check)

    for module in _COMMAND_MODULES:
        import importlib

        importlib.import_module(module).register(sub, _Parser)

    cfg = sub.add_parser("config", help="inspect the configuration")
    cfgsub = cfg.add_subparsers(dest="config_command", required=True, parser_class=_Parser)
    cshow = cfgsub.add_parser("show", help="print the resolved config (defaults overlaid by --config)")
    cshow.add_argument("--config", metavar="FILE")
    cshow.add_argument("--reference", action="store_true", help="print the key reference (docs/config.md)")
    cshow.set_defaults(func=cmd_config_show)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code: int = args.func(args)
    except ConfigError as exc:
        _fail(str(exc))
    except OSError as exc:  # a full disk, a folder without write permission: one line, the file named
        sys.stderr.write(f"autoski: error: {io_error_line(exc)}\n")
        return EXIT_IO_ERROR
    except KeyboardInterrupt:
        sys.stderr.write("autoski: interrupted\n")
        return EXIT_INTERRUPTED
    return code


if __name__ == "__main__":
    raise SystemExit(main())
