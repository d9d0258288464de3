"""`clapview`'s entry point: the parser, and main, which turns a user's mistake into one
line and exit 2, and a signal into the clean-up Ctrl-C gets."""

import signal
import sys

from clapview.cli.parsers import build_parser
from clapview.errors import ClapviewError, error_line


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
        if args.stimuli is not None:
            from clapview.stimulus import series_files

            series_files.use(args.stimuli)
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
