"""The `clapview` command line (SPEC section 11): parse, call one library function, print."""

import argparse
import io
import json
import signal
import sys

import numpy as np

from clapview import arguments as types
from clapview import defaults
from clapview.errors import ClapviewError, error_line
from clapview.files import check_input, check_output_file, check_output_folder



class UsageError(ClapviewError):
    """A mistake argparse found: the line names the command and points to its --help."""


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage mistake as one line on stderr, exit 2."""

    def error(self, message):
        command = self.prog.removeprefix("clapview").strip()
        where = f"{command}: " if command else ""
        raise UsageError(f"{where}{message} (see {self.prog} --help)")


def _samples(args):
    """--samples, which only MSAA uses: refused with another mode rather than ignored."""
    if args.samples is None:
        return defaults.SAMPLES
    if args.antialias != "msaa":
        raise ClapviewError(f"--samples applies to --antialias msaa only, not to "
                            f"--antialias {args.antialias}")
    return args.samples


def _schedule(args):
    from clapview import stimuli

    return stimuli.schedule_for(args.condition, args.magnitude, args.cf, args.beta)


def _check_out(path, inputs=()):
    """--out checked before any work ("-" or none: standard output)."""
    if path not in (None, "-"):
        check_output_file(path, "--out", inputs)


def _write_output(path, data):
    """Bytes to a file atomically (an unwritable path changes nothing), or to stdout."""
    from clapview.files import write_atomic

    if path in (None, "-"):
        sys.stdout.buffer.write(data)
        sys.stdout.flush()
    else:
        write_atomic(path, data)


def cmd_conditions(args):
    from clapview.model import conditions

    rows = conditions.table_rows()
    if args.json:
        print(json.dumps({"conditions": rows, "magnitudes": conditions.MAGNITUDES}, indent=2))
        return
    print(f"{'id':<6}{'target':<22}{'beta':<6}{'T_f':<5}{'A_f':<5}")
    for row in rows:
        beta = "-" if row["beta"] is None else f"{row['beta']:g}"
        target = f"({row['target']}) {row['target_name']}"
        print(f"{row['id']:<6}{target:<22}{beta:<6}{row['T_f']!s:<5}{row['A_f']!s:<5}")
    print("magnitudes: " + ", ".join(f"{k} c_f = {v:g}" for k, v in conditions.MAGNITUDES.items()))


def cmd_trajectory(args):
    from clapview.model import motion, schedule

    _check_out(args.out)
    clap_schedule = _schedule(args)
    total = schedule.frame_count(clap_schedule.duration_s, args.fps)
    first, last = args.frames if args.frames else (0, None)
    if last is None and first >= total:
        raise ClapviewError(f"--frames {first}: starts past the stimulus's last frame "
                            f"({total} frames at {args.fps:g} fps)")
    last = total if last is None else last
    if last - first > types.MAX_TRAJECTORY_FRAMES:
        raise ClapviewError(f"--frames {first}:{last} is over the limit of "
                            f"{types.MAX_TRAJECTORY_FRAMES} frames a trajectory")
    frames = np.arange(first, last)
    table = motion.trajectory_table(
        frames, motion.motion_at(clap_schedule, motion.frame_times(frames, args.fps))
    )
    integer = {"frame", "clap"}
    rows = [
        [int(value) if name in integer else value
         for name, value in zip(motion.TRAJECTORY_COLUMNS, row)]
        for row in table.tolist()
    ]
    if args.format == "csv":
        lines = [",".join(motion.TRAJECTORY_COLUMNS)] + [",".join(map(repr, row)) for row in rows]
        data = ("\n".join(lines) + "\n").encode()
    else:
        objects = [dict(zip(motion.TRAJECTORY_COLUMNS, row)) for row in rows]
        data = (json.dumps(objects) + "\n").encode()
    _write_output(args.out, data)


def cmd_stimuli_generate(args):
    from clapview import stimuli

    check_output_folder(args.dir, "--dir")
    for path in stimuli.generate(args.dir, force=args.force):
        print(path)


def cmd_stimuli_check(args):
    from clapview import stimuli

    if args.dir is not None:
        check_input(args.dir, "stimulus folder (--dir)", folder=True)
    results = stimuli.check(args.dir)
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        for r in results:
            fits = (f"literal {r['beta_fit_literal']:.4f}, exact {r['beta_fit_exact']:.4f}"
                    if "beta_fit_exact" in r else "unreadable")
            verdict = "ok" if r["ok"] else "FAILED: " + "; ".join(r["problems"])
            print(f"beta {r['beta']:g}: seed {r['seed']}, n {r['n']}, {fits}: {verdict}")
    if not all(r["ok"] for r in results):
        raise ClapviewError("stimulus check failed: " + "; ".join(
            p for r in results for p in r["problems"]))


def cmd_plot(args):
    from clapview import plots

    _check_out(args.out)
    _write_output(args.out, plots.plot(args.kind))


def _views(args):
    from clapview.apps import offscreen

    ids = offscreen.parse_quad(args.quad) if args.quad else [args.condition]
    return offscreen.stimulus_views(ids, args.magnitude, args.cf, args.beta)


def cmd_snapshot(args):
    from clapview.apps import offscreen

    if not args.quad and not args.condition:
        raise ClapviewError("snapshot needs --condition ID (or --quad ID,ID,ID,ID)")
    check_output_file(args.out)
    samples = _samples(args)
    if args.backend == "povray" and (args.antialias != defaults.ANTIALIAS
                                     or args.samples is not None):
        raise ClapviewError("--antialias and --samples are the GL renderer's: POV-Ray "
                            "traces with its own anti-aliasing")
    views = _views(args)
    time_s = offscreen.frame_time(args.frame, args.time, args.fps)
    offscreen.snapshot(views, time_s, args.size, args.out, args.backend,
                       samples=samples, antialias=args.antialias, gl_backend=args.gl_backend)


def cmd_export(args):
    from clapview.apps import offscreen

    if not args.quad and not args.condition:
        raise ClapviewError("export needs --condition ID (or --quad ID,ID,ID,ID)")
    check_output_file(args.out)
    if args.png_dir is not None:
        check_output_folder(args.png_dir, "--png-dir")
    samples = _samples(args)
    frames = offscreen.export(_views(args), args.out, args.size, args.duration,
                              args.fps, args.png_dir, progress=not args.quiet,
                              samples=samples, antialias=args.antialias,
                              gl_backend=args.gl_backend)
    print(f"{args.out}: {frames} frames at {args.fps:g} fps")


def cmd_reference(args):
    from clapview.apps import offscreen
    from clapview.model import schedule

    check_output_folder(args.out)
    views = _views(args)
    total = schedule.frame_count(views[0].duration_s, args.fps)
    first, last = args.frames
    frames = range(first, total if last is None else last)
    if not frames:
        raise ClapviewError(f"--frames {first}: holds no frame (the stimulus has {total})")
    rendered, skipped = offscreen.reference(views, frames, args.out, args.size,
                                            args.fps, args.jobs, progress=not args.quiet)
    print(f"{args.out}: {rendered} frames traced, {skipped} already there")


def cmd_bench(args):
    from clapview.apps import offscreen

    four = offscreen.parse_quad(args.quad) if args.quad else None
    result = offscreen.bench(args.size, bool(four), args.frames, samples=_samples(args),
                             condition_ids=four, antialias=args.antialias,
                             gl_backend=args.gl_backend)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"{result['renderer']}, {result['size']}{' 2x2' if args.quad else ''}, "
              f"{result['antialias_label']}, {result['frames']} frames: median "
              f"{result['frame_ms_median']:.2f} ms, p99 {result['frame_ms_p99']:.2f} ms, "
              f"max {result['frame_ms_max']:.2f} ms; CPU (all threads) median "
              f"{result['cpu_ms_median']:.2f} ms")


def cmd_play(args):
    from clapview.apps import offscreen, player

    options = player.PlayOptions(
        condition=args.condition, magnitude=args.magnitude,
        quad=tuple(offscreen.parse_quad(args.quad)) if args.quad else defaults.QUAD,
        start_in_quad=bool(args.quad), fullscreen=args.fullscreen, monitor=args.monitor,
        refresh_hz=args.refresh, duration_s=args.duration, frame_log=args.frame_log,
        blind=args.blind, force=args.force, size=args.size, samples=_samples(args),
        antialias=args.antialias)
    if args.frame_log is not None:
        check_output_file(args.frame_log, "--frame-log")
    player.play(options)


def cmd_experiment_run(args):
    from clapview.apps import experiment

    if args.simulate is None and args.speed is not None:
        raise ClapviewError("--speed shortens the presentations of a simulated participant "
                            "only: give --simulate SEED, or leave --speed out")
    options = experiment.SessionOptions(
        protocol=args.protocol, participant=args.participant, database=args.data,
        simulate=args.simulate, speed=1.0 if args.speed is None else args.speed,
        lang=args.lang, force_new_session=args.force_new_session, seed=args.seed,
        size=args.size, fullscreen=args.fullscreen, monitor=args.monitor,
        refresh_hz=args.refresh, force=args.force, take_over=args.take_over)
    answers = experiment.run(options)
    print(f"{args.participant}: session complete, {answers} answers in {args.data}")


def cmd_experiment_export(args):
    import csv

    from clapview.experiment.storage import ReadOnlyDatabase, database_files

    check_input(args.db, "database")
    _check_out(args.out, inputs=database_files(args.db))
    db = ReadOnlyDatabase(args.db)
    try:
        rows = db.tidy_rows(args.include_simulated)
        left_out = 0 if args.include_simulated else db.simulated_sessions()
    finally:
        db.close()
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["participant", "experiment", "magnitude", "condition", "phase", "item",
                     "score"])
    writer.writerows(rows)
    _write_output(args.out, buffer.getvalue().encode())
    note = f"; {left_out} simulated session(s) left out (--include-simulated)" if left_out \
        else ""
    print(f"clapview: {args.out}: {len(rows)} rows{note}", file=sys.stderr)


def cmd_analyze(args):
    from clapview.analysis import report

    results = report.analyze(args.inputs, args.out, args.factors, args.method, args.alpha,
                             args.include_simulated)
    if args.json:
        print(json.dumps(results, indent=1))
    else:
        for r in results:
            significant = sum(c["significant"] for c in r["comparisons"])
            print(f"experiment {r['experiment']}: {r['sheets']} sheets, {r['n_factors']} "
                  f"factors, {significant} of {len(r['comparisons'])} pairs significant")
        print(f"report: {args.out}/report.html")


def build_parser():
    parser = _Parser(prog="clapview", description=(
        "Hand-clapping animation with 1/f^beta fluctuation (Yamada, Sato, Asoh): "
        "model, stimuli, rendering and experiments."))
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    json_flag = "print JSON"

    p = commands.add_parser("conditions", help="table 1: the ten conditions and magnitudes")
    types.add_flag(p, "--json", json_flag)
    p.set_defaults(run=cmd_conditions)

    p = commands.add_parser("trajectory", help="per-frame kinematics as CSV or JSON")
    types.add_stimulus(p, defaults.CONDITION)
    types.add_fps(p)
    p.add_argument("--frames", type=types.frame_range,
                   help="A:B, frames A to B-1 (default: the whole stimulus)")
    p.add_argument("--format", choices=("csv", "json"), default="csv")
    types.add_out(p, "write to this file instead of stdout", required=False)
    p.set_defaults(run=cmd_trajectory)

    stimuli_parser = commands.add_parser("stimuli", help="make or verify the noise series")
    stimuli_commands = stimuli_parser.add_subparsers(dest="action", required=True,
                                                     parser_class=_Parser)
    p = stimuli_commands.add_parser("generate", help="write the three series and manifest")
    p.add_argument("--dir", default="stimuli", help="output folder (default ./stimuli)")
    types.add_flag(p, "--force", "replace files that differ")
    p.set_defaults(run=cmd_stimuli_generate)
    p = stimuli_commands.add_parser("check", help="verify checksums, seeds and spectra")
    p.add_argument("--dir", help="folder to check (default: the shipped stimuli)")
    types.add_flag(p, "--json", json_flag)
    p.set_defaults(run=cmd_stimuli_check)

    p = commands.add_parser("play", help="live presentation in a window at the refresh rate")
    p.add_argument("--condition", default=defaults.CONDITION,
                   help=f"table-1 condition, i ... x (default {defaults.CONDITION})")
    p.add_argument("--magnitude", default=defaults.MAGNITUDE,
                   help=f"small, medium or large (default {defaults.MAGNITUDE})")
    types.add_quad(p, "start in 2x2 with these four (Q toggles)")
    types.add_window(p)
    p.add_argument("--duration", type=types.SECONDS, help="stop after this many seconds")
    p.add_argument("--frame-log", help="frame log CSV (default clapview-frames-<time>.csv)")
    types.add_flag(p, "--blind", "no labels, no HUD (participants)")
    types.add_antialias(p)
    p.set_defaults(run=cmd_play)

    p = commands.add_parser("snapshot", help="one frame as a PNG, headless")
    types.add_stimulus(p)
    when = p.add_mutually_exclusive_group(required=True)
    when.add_argument("--frame", type=types.whole(0, int(types.MAX_SECONDS * types.MAX_RATE_HZ)),
                      help="frame K, at t = K / fps")
    when.add_argument("--time", type=types.non_negative(types.MAX_SECONDS, " s"),
                      help="time in seconds")
    types.add_fps(p)
    types.add_size(p)
    p.add_argument("--backend", choices=("gl", "povray"), default="gl",
                   help="gl (default) or povray (the ray-traced reference)")
    types.add_quad(p)
    types.add_antialias(p)
    types.add_gl_backend(p)
    types.add_out(p, "PNG path")
    p.set_defaults(run=cmd_snapshot)

    p = commands.add_parser("export", help="an H.264 MP4 at the refresh rate, headless")
    types.add_stimulus(p)
    types.add_quad(p)
    p.add_argument("--duration", type=types.SECONDS,
                   help="seconds (default: the whole stimulus, 149.8 s)")
    types.add_fps(p)
    types.add_size(p, note=", even")
    p.add_argument("--png-dir", help="also write every frame as a PNG into this folder")
    types.add_antialias(p)
    types.add_gl_backend(p)
    types.add_flag(p, "--quiet", "no progress bar")
    types.add_out(p, "MP4 path")
    p.set_defaults(run=cmd_export)

    p = commands.add_parser("reference", help="POV-Ray reference frames, in parallel")
    types.add_stimulus(p, defaults.CONDITION)
    types.add_quad(p)
    p.add_argument("--frames", type=types.frame_range, required=True,
                   help="A:B, frames A to B-1")
    types.add_fps(p)
    types.add_size(p)
    p.add_argument("--jobs", type=types.whole(1, types.MAX_JOBS),
                   help="parallel povray processes (default: all cores)")
    types.add_flag(p, "--quiet", "no progress bar")
    types.add_out(p, "folder for frame_NNNNNN.png")
    p.set_defaults(run=cmd_reference)

    p = commands.add_parser("bench", help="renderer frame-time benchmark")
    types.add_size(p)
    types.add_quad(p, "time the 2x2 of these four")
    p.add_argument("--frames", type=types.whole(1, types.MAX_BENCH_FRAMES), default=600,
                   help="frames timed (default 600)")
    types.add_antialias(p)
    types.add_gl_backend(p)
    types.add_flag(p, "--json", json_flag)
    p.set_defaults(run=cmd_bench)

    experiment = commands.add_parser("experiment", help="run the rating experiments")
    actions = experiment.add_subparsers(dest="action", required=True, parser_class=_Parser)
    p = actions.add_parser("run", help="run or resume one participant's session")
    p.add_argument("protocol", help="exp1, exp2, or a protocol TOML file")
    p.add_argument("--participant", required=True, type=types.participant,
                   help="participant id")
    p.add_argument("--data", required=True, help="the SQLite database (made if missing)")
    p.add_argument("--simulate", type=types.SEED, metavar="SEED",
                   help="a simulated participant answers from this seed (marked simulated)")
    p.add_argument("--speed", type=types.positive(types.MAX_SPEED),
                   help="presentations shortened this many times (only with --simulate)")
    p.add_argument("--lang", choices=("ja", "en"), default="ja",
                   help="sheet labels: ja (as in the paper) or en")
    p.add_argument("--seed", type=types.SEED, help="order seed (default: drawn and recorded)")
    types.add_flag(p, "--force-new-session",
                   "a new session for a participant who already finished")
    types.add_window(p)
    types.add_flag(p, "--take-over",
                   "run a session another host holds (only where that machine is down)")
    p.set_defaults(run=cmd_experiment_run)
    p = actions.add_parser("export", help="the tidy ratings table as CSV")
    p.add_argument("db", help="a clapview database")
    types.add_out(p, "CSV path")
    types.add_flag(p, "--include-simulated",
                   "also simulated participants' sessions (left out by default)")
    p.set_defaults(run=cmd_experiment_export)

    p = commands.add_parser("analyze", help="the paper's analysis of collected ratings")
    p.add_argument("inputs", nargs="+", help="clapview databases and/or tidy CSV files")
    types.add_out(p, "report folder")
    p.add_argument("--factors", type=types.whole(1, 19),
                   help="number of factors (default: eigenvalues >= 1)")
    p.add_argument("--method", choices=("wsd", "hsd"), default="wsd",
                   help="Tukey's WSD (default, as the paper) or HSD")
    p.add_argument("--alpha", type=types.fraction, default=0.01, help="level (default 0.01)")
    types.add_flag(p, "--json", "print the results as JSON")
    types.add_flag(p, "--include-simulated",
                   "count simulated participants' sessions in databases")
    p.set_defaults(run=cmd_analyze)

    p = commands.add_parser("plot", help="the paper's figures 3-5 as PNG")
    p.add_argument("kind", choices=("waveform", "series", "spectrum"))
    types.add_out(p, "PNG path")
    p.set_defaults(run=cmd_plot)
    return parser


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP: unwinds like Ctrl-C, so every clean-up that SIGINT gets (the
    temporary files, the encoder, a presentation marked interrupted) runs for them too."""

    def __init__(self, signum):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _terminate(signum, frame):
    raise Terminated(signum)


def main(argv=None):
    for signum in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(signum, _terminate)
    try:
        args = build_parser().parse_args(argv)
        args.run(args)
    except ClapviewError as error:
        print(error_line(error), file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `clapview trajectory | head`
        sys.stderr.close()
        return 0
    except KeyboardInterrupt as interrupt:
        signum = getattr(interrupt, "signum", signal.SIGINT)
        print(f"clapview: interrupted ({signal.Signals(signum).name}); nothing half-written "
              "was left", file=sys.stderr)
        return 128 + signum
    return 0


if __name__ == "__main__":
    sys.exit(main())
