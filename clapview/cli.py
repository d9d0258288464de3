"""The `clapview` command line (SPEC section 11): the parser, and main, which turns a user's
mistake into one line and exit 2; what each command does is clapview.commands'."""

import argparse
import signal
import sys

from clapview import arguments as types
from clapview import commands, defaults, lab_commands
from clapview.errors import ClapviewError, error_line


class UsageError(ClapviewError):
    """A mistake argparse found: the line names the command and points to its --help."""


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage mistake as one line on stderr, exit 2."""

    def error(self, message):
        command = self.prog.removeprefix("clapview").strip()
        where = f"{command}: " if command else ""
        raise UsageError(f"{where}{message} (see {self.prog} --help)")


def build_parser():
    parser = _Parser(prog="clapview", description=(
        "Hand-clapping animation with 1/f^beta fluctuation (Yamada, Sato, Asoh): "
        "model, stimuli, rendering and experiments."))
    from clapview import __version__

    parser.add_argument("--version", action="version", version=f"clapview {__version__}")
    subcommands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    json_flag = "print JSON"

    p = subcommands.add_parser("conditions", help="table 1: the ten conditions and magnitudes")
    types.add_flag(p, "--json", json_flag)
    p.set_defaults(run=commands.cmd_conditions)

    p = subcommands.add_parser("motions", help="the motions --motion takes, or check one's "
                                               "clearances and joint ranges")
    p.add_argument("motion", nargs="*", metavar="NAME|TOML",
                   help="these motions only (a built-in name or a motion's .toml file)")
    p.add_argument("--check", action="store_true",
                   help="pose every cycle of every condition at --magnitude: the smallest "
                        "gap between parts and each joint's range (exit 2 where one fails)")
    p.add_argument("--magnitude", default="large", help="for --check (default large)")
    p.add_argument("--phases", type=types.whole(4, 1000), default=24, metavar="N",
                   help="for --check: poses at N phases of every cycle (default 24)")
    types.add_flag(p, "--json", json_flag)
    p.set_defaults(run=commands.cmd_motions)

    p = subcommands.add_parser("trajectory", help="per-frame kinematics as CSV or JSON")
    types.add_stimulus(p, defaults.CONDITION)
    types.add_fps(p)
    p.add_argument("--frames", type=types.frame_range,
                   help="A:B, frames A to B-1 (default: the whole stimulus)")
    p.add_argument("--format", choices=("csv", "json"), default="csv")
    types.add_out(p, "write to this file instead of stdout", required=False)
    p.set_defaults(run=commands.cmd_trajectory)

    p = subcommands.add_parser("motion-export", help="the figure's joints as markers (NPZ, "
                                                     "CSV, C3D), a BVH skeleton, or glTF")
    types.add_stimulus(p, defaults.CONDITION)
    types.add_fps(p)
    p.add_argument("--format", choices=("npz", "csv", "c3d", "bvh", "gltf"), required=True)
    p.add_argument("--duration", type=types.SECONDS, help="the first S seconds only")
    p.add_argument("--shoulder-width-mm", type=types.positive(10000.0, " mm"), default=379.0,
                   metavar="MM", help="the figure's shoulder width in mm (default 379, "
                                      "AIST's biacromial breadth)")
    types.add_out(p, "the file (.npz, .csv, .c3d, .bvh or .glb)")
    p.set_defaults(run=commands.cmd_motion_export)

    stimuli_parser = subcommands.add_parser("stimuli", help="make or verify the noise series")
    stimuli_commands = stimuli_parser.add_subparsers(dest="action", required=True,
                                                     parser_class=_Parser)
    p = stimuli_commands.add_parser("generate", help="write the three series and manifest")
    p.add_argument("--dir", default="stimuli", help="output folder (default ./stimuli)")
    types.add_flag(p, "--force", "replace files that differ")
    p.set_defaults(run=commands.cmd_stimuli_generate)
    p = stimuli_commands.add_parser("check", help="verify checksums, seeds and spectra")
    p.add_argument("--dir", help="folder to check (default: the shipped stimuli)")
    types.add_flag(p, "--json", json_flag)
    p.set_defaults(run=commands.cmd_stimuli_check)
    p = stimuli_commands.add_parser("build-set", help="build a stimulus set (a parameter "
                                                      "sweep) on Dask, with a manifest")
    p.add_argument("set", help="a set's TOML file, or a shipped set: paper, paper-povray")
    types.add_out(p, "the set's folder (made if missing; finished work in it is kept)")
    p.add_argument("--duration", type=types.positive(600.0, " s"), metavar="S",
                   help="every item shortened to its first S seconds")
    p.add_argument("--size", type=types.size, metavar="WxH", help="every item at this size")
    p.add_argument("--workers", type=types.whole(1, 1024), metavar="N",
                   help="the LocalCluster's worker processes (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="a running Dask scheduler (tcp://HOST:PORT) instead of a LocalCluster")
    types.add_flag(p, "--dry-run", "list the items and the work, do nothing")
    types.add_flag(p, "--quiet", "no progress bar")
    p.set_defaults(run=lab_commands.cmd_build_set)
    p = stimuli_commands.add_parser("verify-set", help="hash a built set's files again "
                                                       "against its manifest")
    p.add_argument("folder", help="a folder `stimuli build-set` wrote")
    p.set_defaults(run=lab_commands.cmd_verify_set)

    p = subcommands.add_parser("play", help="live presentation in a window at the refresh rate")
    p.add_argument("--condition", default=defaults.CONDITION,
                   help=f"table-1 condition, i ... x (default {defaults.CONDITION})")
    p.add_argument("--magnitude", default=defaults.MAGNITUDE,
                   help=f"small, medium or large (default {defaults.MAGNITUDE})")
    types.add_quad(p, "start in 2x2 with these four (Q toggles)")
    types.add_control(p)
    types.add_motion(p)
    types.add_stimuli_folder(p)
    types.add_window(p)
    p.add_argument("--duration", type=types.SECONDS, help="stop after this many seconds")
    p.add_argument("--frame-log", help="frame log CSV (default clapview-frames-<time>.csv)")
    p.add_argument("--drop-threshold", type=types.between(1.0, 10.0), default=1.2,
                   help="a frame interval over this many frame periods is a dropped frame "
                        "(PsychoPy's refreshThreshold; default 1.2)")
    types.add_flag(p, "--blind", "no labels, no HUD (participants)")
    types.add_antialias(p)
    types.add_photodiode(p)
    types.add_viewing(p)
    p.set_defaults(run=commands.cmd_play)

    p = subcommands.add_parser("snapshot", help="one frame as a PNG, headless")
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
    types.add_photodiode(p)
    types.add_viewing(p)
    types.add_gl_backend(p)
    types.add_out(p, "PNG path")
    p.set_defaults(run=commands.cmd_snapshot)

    p = subcommands.add_parser("export", help="a video (H.264 MP4 or VP9 WebM) at the refresh "
                                              "rate, headless")
    types.add_stimulus(p)
    types.add_quad(p)
    p.add_argument("--duration", type=types.SECONDS,
                   help="seconds (default: the whole stimulus, 149.8 s)")
    types.add_fps(p)
    types.add_size(p, note=", even")
    p.add_argument("--png-dir", help="also write every frame as a PNG into this folder")
    p.add_argument("--codec", choices=("h264", "vp9"), default="h264",
                   help="h264 (MP4, faststart; default) or vp9 (WebM, for browsers)")
    p.add_argument("--crf", type=types.whole(0, 63),
                   help="constant quality, lower is better (default 18 for h264, 24 for vp9)")
    p.add_argument("--preset", choices=("ultrafast", "superfast", "veryfast", "faster", "fast",
                                        "medium", "slow", "slower", "veryslow"),
                   help="x264's speed/size trade-off (default ultrafast)")
    types.add_antialias(p)
    types.add_photodiode(p)
    types.add_viewing(p)
    types.add_gl_backend(p)
    types.add_flag(p, "--quiet", "no progress bar")
    types.add_out(p, "MP4 path")
    p.set_defaults(run=commands.cmd_export)

    p = subcommands.add_parser("reference", help="POV-Ray reference frames, in parallel")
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
    p.set_defaults(run=commands.cmd_reference)

    p = subcommands.add_parser("bench", help="renderer frame-time benchmark")
    types.add_size(p)
    types.add_quad(p, "time the 2x2 of these four")
    p.add_argument("--frames", type=types.whole(1, types.MAX_BENCH_FRAMES), default=600,
                   help="frames timed (default 600)")
    types.add_antialias(p)
    types.add_gl_backend(p)
    types.add_flag(p, "--json", json_flag)
    p.set_defaults(run=commands.cmd_bench)

    experiment = subcommands.add_parser("experiment", help="run the rating experiments")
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
    p.add_argument("--lang", choices=("ja", "en"),
                   help="the screens' and sheet's language: ja (as in the paper, a new "
                        "session's default) or en; a session resumes in its own")
    p.add_argument("--seed", type=types.SEED, help="order seed (default: drawn and recorded)")
    types.add_flag(p, "--force-new-session",
                   "a new session for a participant who already finished")
    types.add_stimuli_folder(p)
    types.add_window(p)
    types.add_flag(p, "--take-over",
                   "run a session another host holds (only where that machine is down)")
    types.add_viewing(p)
    types.add_photodiode(p)
    p.set_defaults(run=lab_commands.cmd_experiment_run)
    p = actions.add_parser("export", help="the tidy ratings table as CSV")
    p.add_argument("db", help="a clapview database")
    types.add_out(p, "CSV path")
    p.add_argument("--participants", metavar="CSV",
                   help="the participant record as a tidy table (participant, experiment, "
                        "field, value); default: beside --out, NAME-participants.csv")
    p.add_argument("--presentations", metavar="CSV",
                   help="every presentation's frames, missed refreshes and dropped frames, "
                        "flagged and excluded; default: beside --out, "
                        "NAME-presentations.csv")
    types.add_flag(p, "--include-simulated",
                   "also simulated participants' sessions (left out by default)")
    p.set_defaults(run=lab_commands.cmd_experiment_export)

    p = actions.add_parser("check", help="validate a protocol and show a participant's plan, "
                                         "without a window")
    p.add_argument("protocol", help="exp1, exp2, or a protocol TOML file")
    p.add_argument("--seed", type=types.SEED, default=1,
                   help="the order's seed (a session draws and stores its own; default 1)")
    p.add_argument("--participant-index", type=types.whole(0, 10**6), default=0,
                   help="the participant's place in the database (0 = first), which picks "
                        "the block order where the protocol counterbalances (default 0)")
    types.add_flag(p, "--json", json_flag)
    p.set_defaults(run=lab_commands.cmd_experiment_check)
    p = actions.add_parser("status", help="who is in a database, how far each session got")
    p.add_argument("db", help="a clapview database (read, never written)")
    types.add_flag(p, "--json", json_flag)
    p.set_defaults(run=lab_commands.cmd_experiment_status)

    p = subcommands.add_parser("analyze", help="the paper's analysis of collected ratings")
    p.add_argument("inputs", nargs="+", help="clapview databases and/or tidy CSV files")
    types.add_out(p, "report folder (may be left out with --json: then nothing is written)",
                  required=False)
    p.add_argument("--factors", type=types.whole(1, 19),
                   help="number of factors (default: eigenvalues >= 1)")
    p.add_argument("--method", choices=("wsd", "hsd"), default="wsd",
                   help="Tukey's WSD (default, as the paper) or HSD")
    p.add_argument("--alpha", type=types.fraction, default=0.01, help="level (default 0.01)")
    p.add_argument("--lang", choices=("ja", "en"), default="ja",
                   help="the report's language (default ja, as the paper)")
    p.add_argument("--names", metavar="TOML",
                   help='factor names per analysis, e.g. exp1_medium = ["自然さ"]')
    types.add_flag(p, "--json", "print the results as JSON")
    types.add_flag(p, "--include-simulated",
                   "count simulated participants' sessions in databases")
    p.set_defaults(run=lab_commands.cmd_analyze)

    monitors = subcommands.add_parser("monitors", help="monitor profiles (for visual angle) "
                                                       "and the monitors connected")
    types.add_flag(monitors, "--json", json_flag)
    monitors.set_defaults(run=lab_commands.cmd_monitors)
    actions = monitors.add_subparsers(dest="action", parser_class=_Parser)
    p = actions.add_parser("save", help="save a monitor's profile (as PsychoPy's Monitor "
                                        "Center does)")
    p.add_argument("name", help="the profile's name (letters, digits, '_', '-', '.')")
    p.add_argument("--width-cm", required=True, type=types.positive(1000.0, " cm"),
                   help="the visible image's width, cm")
    p.add_argument("--distance-cm", required=True, type=types.positive(10000.0, " cm"),
                   help="from the participant's eyes to the screen, cm")
    p.add_argument("--resolution", required=True, type=types.size, metavar="WxH",
                   help="the monitor's resolution in pixels")
    p.add_argument("--refresh", required=True, type=types.RATE, help="its refresh rate, Hz")
    types.add_flag(p, "--replace", "change a profile saved under this name")
    p.set_defaults(run=lab_commands.cmd_monitors_save)
    p = actions.add_parser("remove", help="remove a saved profile")
    p.add_argument("name")
    p.set_defaults(run=lab_commands.cmd_monitors_remove)

    web = subcommands.add_parser("web", help="the online edition: the stimuli in a browser")
    actions = web.add_subparsers(dest="action", required=True, parser_class=_Parser)
    p = actions.add_parser("build", help="a protocol's self-contained static site (WebGL2)")
    p.add_argument("protocol", help="exp1, exp2, or a protocol TOML file")
    types.add_out(p, "the site's folder (new, empty, or a site built before)")
    p.add_argument("--lang", choices=("ja", "en"), default="ja", help="the page's language")
    types.add_flag(p, "--jatos", "also jatos.html and PROTOCOL.jzip, a JATOS study archive")
    types.add_flag(p, "--new-study", "with --jatos: new study uuids, a study of its own on "
                                     "JATOS (by default a rebuild keeps the folder's)")
    types.add_stimuli_folder(p)
    p.set_defaults(run=lab_commands.cmd_web_build)
    p = actions.add_parser("serve", help="serve a site and store each participant's trials "
                                         "as they arrive")
    p.add_argument("site", help="a folder `clapview web build` wrote")
    p.add_argument("--data", required=True, help="the SQLite database (made if missing)")
    p.add_argument("--host", default="127.0.0.1",
                   help="the address to listen on (default 127.0.0.1: this machine only)")
    p.add_argument("--port", type=types.whole(1, 65535), default=8000,
                   help="the port (default 8000)")
    p.set_defaults(run=lab_commands.cmd_web_serve)
    p = actions.add_parser("import", help="store a JATOS results export in a database (all "
                                          "or nothing)")
    p.add_argument("results", help="JATOS's results archive (.jrzip or .zip), the folder "
                                   "it unpacks to, or its data-only text file")
    p.add_argument("--data", required=True, help="the SQLite database (made if missing)")
    p.set_defaults(run=lab_commands.cmd_web_import)
    p = actions.add_parser("release", help="let a participant locked out of a web session go "
                                           "on in another browser")
    p.add_argument("db", help="the database `web serve` stores the session in")
    p.add_argument("who", metavar="PARTICIPANT", type=types.participant,
                   help="the participant's id, or the code their locked-out page shows")
    p.set_defaults(run=lab_commands.cmd_web_release)

    p = subcommands.add_parser("plot", help="the paper's figures 3-5 as PNG")
    p.add_argument("kind", choices=("waveform", "series", "spectrum"))
    types.add_out(p, "PNG path")
    p.set_defaults(run=commands.cmd_plot)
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
        if getattr(args, "stimuli", None) is not None:
            from clapview import stimuli

            stimuli.use(args.stimuli)
        args.run(args)
    except ClapviewError as error:
        print(error_line(error), file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `clapview trajectory | head`
        sys.stderr.close()
        return 0
    except KeyboardInterrupt as interrupt:
        signum = getattr(interrupt, "signum", signal.SIGINT)
        # what the command kept and how to go on, where it added them (PEP 678's notes)
        kept = "; ".join(getattr(interrupt, "__notes__", ())) or \
            "nothing half-written was left"
        print(f"clapview: interrupted ({signal.Signals(signum).name}); {kept}",
              file=sys.stderr)
        return 128 + signum
    return 0


if __name__ == "__main__":
    sys.exit(main())
