"""The `clapview` command line (SPEC section 11): parse, call one library function, print."""

import argparse
import io
import json
import sys

import numpy as np

from clapview.errors import ClapviewError
from clapview.render import antialiasing

DEFAULT_FPS = 75.0


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage mistake as one line on stderr, exit 2."""

    def error(self, message):
        raise ClapviewError(f"{self.prog}: {message} (see --help)")


def _frame_range(text):
    try:
        first, _, last = text.partition(":")
        first, last = int(first or 0), int(last) if last else None
    except ValueError:
        raise argparse.ArgumentTypeError(f"--frames wants A:B (whole numbers), got {text!r}")
    if first < 0 or (last is not None and last <= first):
        raise argparse.ArgumentTypeError(f"--frames wants 0 <= A < B, got {text!r}")
    return first, last


def _add_stimulus_options(parser, condition_required=False):
    parser.add_argument("--condition", required=condition_required, default="ii",
                        help="table-1 condition, i ... x (default ii)")
    parser.add_argument("--magnitude", default="medium",
                        help="small, medium or large (c_f = 7.5, 10.6, 15; default medium)")
    parser.add_argument("--cf", type=float, help="a custom c_f instead of the magnitude")
    parser.add_argument("--beta", type=float,
                        help="a custom exponent instead of the condition's (not for x)")


def _add_antialias_options(parser):
    parser.add_argument("--antialias", choices=antialiasing.MODES,
                        default=antialiasing.DEFAULT,
                        help="edge anti-aliasing: analytic (exact coverage, default), msaa, "
                             "fxaa or none")
    parser.add_argument("--samples", type=int, default=antialiasing.DEFAULT_SAMPLES,
                        help=f"MSAA samples with --antialias msaa (default "
                             f"{antialiasing.DEFAULT_SAMPLES})")


def _schedule(args):
    from clapview import stimuli

    return stimuli.schedule_for(args.condition, args.magnitude, args.cf, args.beta)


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

    clap_schedule = _schedule(args)
    total = schedule.frame_count(clap_schedule.duration_s, args.fps)
    first, last = args.frames if args.frames else (0, None)
    frames = np.arange(first, total if last is None else last)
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

    for path in stimuli.generate(args.dir, force=args.force):
        print(path)


def cmd_stimuli_check(args):
    from clapview import stimuli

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

    _write_output(args.out, plots.plot(args.kind))


def _views(args):
    from clapview.apps import offscreen

    ids = offscreen.parse_quad(args.quad) if args.quad else [args.condition]
    return offscreen.stimulus_views(ids, args.magnitude, args.cf, args.beta)


def _size(text):
    from clapview.render.gl import parse_size

    return parse_size(text)


def cmd_snapshot(args):
    from clapview.apps import offscreen

    if not args.quad and not args.condition:
        raise ClapviewError("snapshot needs --condition ID (or --quad ID,ID,ID,ID)")
    views = _views(args)
    time_s = offscreen.frame_time(args.frame, args.time, args.fps)
    offscreen.snapshot(views, time_s, _size(args.size), args.out, args.backend,
                       samples=args.samples, antialias=args.antialias)


def cmd_export(args):
    from clapview.apps import offscreen

    if not args.quad and not args.condition:
        raise ClapviewError("export needs --condition ID (or --quad ID,ID,ID,ID)")
    frames = offscreen.export(_views(args), args.out, _size(args.size), args.duration,
                              args.fps, args.png_dir, progress=not args.quiet,
                              samples=args.samples, antialias=args.antialias)
    print(f"{args.out}: {frames} frames at {args.fps:g} fps")


def cmd_reference(args):
    from clapview.apps import offscreen
    from clapview.model import schedule

    if args.jobs is not None and args.jobs < 1:
        raise ClapviewError(f"--jobs must be at least 1, got {args.jobs}")
    views = _views(args)
    total = schedule.frame_count(views[0].duration_s, args.fps)
    first, last = args.frames
    frames = range(first, total if last is None else last)
    rendered, skipped = offscreen.reference(views, frames, args.out, _size(args.size),
                                            args.fps, args.jobs, progress=not args.quiet)
    print(f"{args.out}: {rendered} frames traced, {skipped} already there")


def cmd_bench(args):
    from clapview.apps import offscreen

    result = offscreen.bench(_size(args.size), args.quad, args.frames,
                             samples=args.samples, antialias=args.antialias)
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
        quad=tuple(offscreen.parse_quad(args.quad)) if args.quad else player.DEFAULT_QUAD,
        start_in_quad=bool(args.quad), fullscreen=args.fullscreen, monitor=args.monitor,
        refresh_hz=args.refresh, duration_s=args.duration, frame_log=args.frame_log,
        blind=args.blind, force=args.force, size=_size(args.size), samples=args.samples,
        antialias=args.antialias)
    if options.refresh_hz <= 0:
        raise ClapviewError(f"--refresh must be positive, got {args.refresh:g}")
    player.play(options)


def cmd_experiment_run(args):
    from clapview.apps import experiment

    options = experiment.SessionOptions(
        protocol=args.protocol, participant=args.participant, database=args.data,
        simulate=args.simulate, speed=args.speed, lang=args.lang,
        force_new_session=args.force_new_session, seed=args.seed, size=_size(args.size),
        fullscreen=args.fullscreen, monitor=args.monitor, refresh_hz=args.refresh,
        force=args.force)
    if not args.participant.strip():
        raise ClapviewError("--participant must not be empty")
    answers = experiment.run(options)
    print(f"{args.participant}: session complete, {answers} answers in {args.data}")


def cmd_experiment_export(args):
    import csv
    from pathlib import Path

    from clapview.experiment.storage import Database

    if not Path(args.db).exists():
        raise ClapviewError(f"no database at {args.db}")
    db = Database(args.db)
    try:
        rows = db.tidy_rows(args.include_simulated)
        left_out = 0 if args.include_simulated else db.simulated_sessions()
    finally:
        db.close()
    if left_out:
        print(f"clapview: {left_out} simulated session(s) left out (--include-simulated)",
              file=sys.stderr)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["participant", "experiment", "magnitude", "condition", "phase", "item",
                     "score"])
    writer.writerows(rows)
    _write_output(args.out, buffer.getvalue().encode())
    print(f"{args.out}: {len(rows)} rows", file=sys.stderr)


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

    p = commands.add_parser("conditions", help="table 1: the ten conditions and magnitudes")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(run=cmd_conditions)

    p = commands.add_parser("trajectory", help="per-frame kinematics as CSV or JSON")
    _add_stimulus_options(p)
    p.add_argument("--fps", type=float, default=DEFAULT_FPS, help="frame rate (default 75)")
    p.add_argument("--frames", type=_frame_range,
                   help="A:B, frames A to B-1 (default: the whole stimulus)")
    p.add_argument("--format", choices=("csv", "json"), default="csv")
    p.add_argument("--out", help="write to this file instead of stdout")
    p.set_defaults(run=cmd_trajectory)

    stimuli_parser = commands.add_parser("stimuli", help="make or verify the noise series")
    stimuli_commands = stimuli_parser.add_subparsers(dest="action", required=True,
                                                     parser_class=_Parser)
    p = stimuli_commands.add_parser("generate", help="write the three series and manifest")
    p.add_argument("--dir", default="stimuli", help="output folder (default ./stimuli)")
    p.add_argument("--force", action="store_true", help="replace files that differ")
    p.set_defaults(run=cmd_stimuli_generate)
    p = stimuli_commands.add_parser("check", help="verify checksums, seeds and spectra")
    p.add_argument("--dir", help="folder to check (default: the shipped stimuli)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(run=cmd_stimuli_check)

    p = commands.add_parser("play", help="live presentation in a window at the refresh rate")
    p.add_argument("--condition", default="ii", help="table-1 condition, i ... x (default ii)")
    p.add_argument("--magnitude", default="medium", help="small, medium or large (default medium)")
    p.add_argument("--quad", help="start in 2x2 with these four: ID,ID,ID,ID (Q toggles)")
    p.add_argument("--fullscreen", action="store_true", help="fullscreen on --monitor")
    p.add_argument("--monitor", type=int, default=0, help="monitor index (default 0)")
    p.add_argument("--refresh", type=float, default=75.0, help="refresh rate, Hz (default 75)")
    p.add_argument("--duration", type=float, help="stop after this many seconds")
    p.add_argument("--frame-log", help="frame log CSV (default clapview-frames-<time>.csv)")
    p.add_argument("--blind", action="store_true", help="no labels, no HUD (participants)")
    p.add_argument("--force", action="store_true",
                   help="present even where the refresh is off or unstable")
    p.add_argument("--size", default="1280x1024", help="window size WIDTHxHEIGHT")
    _add_antialias_options(p)
    p.set_defaults(run=cmd_play)

    p = commands.add_parser("snapshot", help="one frame as a PNG, headless")
    _add_stimulus_options(p)
    p.set_defaults(condition=None)
    when = p.add_mutually_exclusive_group(required=True)
    when.add_argument("--frame", type=int, help="frame K, at t = K / fps")
    when.add_argument("--time", type=float, help="time in seconds")
    p.add_argument("--fps", type=float, default=DEFAULT_FPS, help="frame rate (default 75)")
    p.add_argument("--size", default="1280x1024", help="WIDTHxHEIGHT (default 1280x1024)")
    p.add_argument("--backend", choices=("gl", "povray"), default="gl",
                   help="gl (default) or povray (the ray-traced reference)")
    p.add_argument("--quad", help="four conditions ID,ID,ID,ID in 2x2, reading order")
    _add_antialias_options(p)
    p.add_argument("--out", required=True, help="PNG path")
    p.set_defaults(run=cmd_snapshot)

    p = commands.add_parser("export", help="an H.264 MP4 at the refresh rate, headless")
    _add_stimulus_options(p)
    p.set_defaults(condition=None)
    p.add_argument("--quad", help="four conditions ID,ID,ID,ID in 2x2, reading order")
    p.add_argument("--duration", type=float,
                   help="seconds (default: the whole stimulus, 149.8 s)")
    p.add_argument("--fps", type=float, default=DEFAULT_FPS, help="frame rate (default 75)")
    p.add_argument("--size", default="1280x1024", help="WIDTHxHEIGHT, even (default 1280x1024)")
    p.add_argument("--png-dir", help="also write every frame as a PNG into this folder")
    _add_antialias_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--out", required=True, help="MP4 path")
    p.set_defaults(run=cmd_export)

    p = commands.add_parser("reference", help="POV-Ray reference frames, in parallel")
    _add_stimulus_options(p)
    p.add_argument("--quad", help="four conditions ID,ID,ID,ID in 2x2, reading order")
    p.add_argument("--frames", type=_frame_range, required=True, help="A:B, frames A to B-1")
    p.add_argument("--fps", type=float, default=DEFAULT_FPS, help="frame rate (default 75)")
    p.add_argument("--size", default="1280x1024", help="WIDTHxHEIGHT (default 1280x1024)")
    p.add_argument("--jobs", type=int, help="parallel povray processes (default: all cores)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--out", required=True, help="folder for frame_NNNNNN.png")
    p.set_defaults(run=cmd_reference)

    p = commands.add_parser("bench", help="renderer frame-time benchmark")
    p.add_argument("--size", default="1280x1024", help="WIDTHxHEIGHT (default 1280x1024)")
    p.add_argument("--quad", action="store_true", help="the 2x2 mode (i, ii, iii, x)")
    p.add_argument("--frames", type=int, default=600, help="frames timed (default 600)")
    _add_antialias_options(p)
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(run=cmd_bench)

    experiment = commands.add_parser("experiment", help="run the rating experiments")
    actions = experiment.add_subparsers(dest="action", required=True, parser_class=_Parser)
    p = actions.add_parser("run", help="run or resume one participant's session")
    p.add_argument("protocol", help="exp1, exp2, or a protocol TOML file")
    p.add_argument("--participant", required=True, help="participant id")
    p.add_argument("--data", required=True, help="the SQLite database (made if missing)")
    p.add_argument("--simulate", type=int, metavar="SEED",
                   help="a simulated participant answers from this seed (marked simulated)")
    p.add_argument("--speed", type=float, default=1.0,
                   help="presentations shortened this many times (with --simulate)")
    p.add_argument("--lang", default="ja", help="sheet labels: ja (as in the paper) or en")
    p.add_argument("--seed", type=int, help="order seed (default: drawn and recorded)")
    p.add_argument("--force-new-session", action="store_true",
                   help="a new session for a participant who already finished")
    p.add_argument("--size", default="1280x1024", help="window size WIDTHxHEIGHT")
    p.add_argument("--fullscreen", action="store_true")
    p.add_argument("--monitor", type=int, default=0)
    p.add_argument("--refresh", type=float, default=75.0)
    p.add_argument("--force", action="store_true", help="present even where the refresh is off")
    p.set_defaults(run=cmd_experiment_run)
    p = actions.add_parser("export", help="the tidy ratings table as CSV")
    p.add_argument("db", help="a clapview database")
    p.add_argument("--out", required=True, help="CSV path")
    p.add_argument("--include-simulated", action="store_true",
                   help="also simulated participants' sessions (left out by default)")
    p.set_defaults(run=cmd_experiment_export)

    p = commands.add_parser("analyze", help="the paper's analysis of collected ratings")
    p.add_argument("inputs", nargs="+", help="clapview databases and/or tidy CSV files")
    p.add_argument("--out", required=True, help="report folder")
    p.add_argument("--factors", type=int, help="number of factors (default: eigenvalues >= 1)")
    p.add_argument("--method", choices=("wsd", "hsd"), default="wsd",
                   help="Tukey's WSD (default, as the paper) or HSD")
    p.add_argument("--alpha", type=float, default=0.01, help="level (default 0.01)")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--include-simulated", action="store_true",
                   help="count simulated participants' sessions in databases")
    p.set_defaults(run=cmd_analyze)

    p = commands.add_parser("plot", help="the paper's figures 3-5 as PNG")
    p.add_argument("kind", choices=("waveform", "series", "spectrum"))
    p.add_argument("--out", required=True, help="PNG path")
    p.set_defaults(run=cmd_plot)
    return parser


def main(argv=None):
    try:
        args = build_parser().parse_args(argv)
        args.run(args)
    except ClapviewError as error:
        message = str(error)
        print(message if message.startswith("clapview") else f"clapview: error: {message}",
              file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `clapview trajectory | head`
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("clapview: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
