"""The ``huntcrossley`` command line.

Every subcommand has ``--help``; those that report numbers take ``--json`` for machine-readable
output on stdout. Bad input, a fault (an ``--out`` that is a file, a full disk) or a run too large
prints one line ``huntcrossley: error: ...`` on stderr and exits 2; Ctrl-C exits 130, SIGTERM 143,
each stopping the command the same way (``reproduce`` first writes the report of the experiments
that finished). Outputs are written under a temporary
name and renamed, so an interrupted command never leaves a truncated file.
"""

from __future__ import annotations

import gc
import signal
import sys

from huntcrossley._validate import InputError
from huntcrossley.cli.battery import _battery_arguments
from huntcrossley.cli.bench import _bench_arguments
from huntcrossley.cli.chebyshev import _chebyshev_arguments
from huntcrossley.cli.common import PROG, _Parser, _UsageError, emit_json
from huntcrossley.cli.compare import _compare_arguments
from huntcrossley.cli.convert import _convert_arguments
from huntcrossley.cli.figure import _figure_arguments
from huntcrossley.cli.fit import _fit_arguments
from huntcrossley.cli.follower import _follower_arguments
from huntcrossley.cli.guape import _guape_arguments
from huntcrossley.cli.live import _live_arguments
from huntcrossley.cli.master import _master_arguments
from huntcrossley.cli.reproduce import _reproduce_arguments
from huntcrossley.cli.sweep import _sweep_arguments
from huntcrossley.cli.teleop import _teleop_arguments

__all__ = ["COMMANDS", "PROG", "build_parser", "emit_json", "entry_point", "main"]


#: the subcommands as ``--help`` lists them: name, one-line help, the function adding its arguments
COMMANDS = (
    ("reproduce", "run every experiment of the paper into one HTML report", _reproduce_arguments),
    ("chebyshev", "Chebyshev projection theta of a Hunt-Crossley law (II)", _chebyshev_arguments),
    ("figure", "draw one of the paper's figures (PNG and SVG)", _figure_arguments),
    ("compare", "section III: all estimators side by side (Table I, Figs. 2-3)", _compare_arguments),
    ("guape", "section IV: the follower alone under GuAPE", _guape_arguments),
    ("teleop", "sections V-VI: time-delayed teleoperation (Figs. 5-6)", _teleop_arguments),
    ("fit", "fit K, B, n to a recorded CSV or ROS bag, with identifiability", _fit_arguments),
    ("convert", "restitution to damping, Hertz constants to K, B, n, K to a modulus", _convert_arguments),
    ("bench", "benchmarks: latency, throughput, and peers side by side", _bench_arguments),
    ("battery", "the material battery: every estimator on 42 materials, depths, motions and "
                "events, judged pass or fail", _battery_arguments),
    ("sweep", "grids of compare or teleop runs on dask: resumable, a dataset", _sweep_arguments),
    ("follower", "live: the follower as a process serving a master over UDP", _follower_arguments),
    ("master", "live: the master as a process at 1 kHz against a follower", _master_arguments),
    ("live", "live: follower, link and master as three processes on 127.0.0.1", _live_arguments),
)


def build_parser(commands=None):
    """The argparse parser of the command line.

    Parameters
    ----------
    commands : str or collection of str, optional
        The subcommands whose arguments are built (default: all). The others are listed with
        their one-line help, which is all the top-level ``--help`` and the error for an unknown
        command need: building a subcommand's arguments imports what its help quotes (the
        estimator registry, the scenarios' limits), so :func:`main` builds only the one it runs.
    """
    from huntcrossley import __version__

    if isinstance(commands, str):
        commands = (commands,)
    parser = _Parser(
        prog=PROG,
        description="Hunt-Crossley parameter estimation and time-delayed teleoperation.",
    )
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name, text, add_arguments in COMMANDS:
        p = sub.add_parser(name, help=text)
        if commands is None or name in commands:
            add_arguments(p)
    return parser


def main(argv=None):
    """Entry point of the ``huntcrossley`` command; returns the exit status."""
    words = sys.argv[1:] if argv is None else list(argv)
    created = []  # --out folders made for this run: removed again if it writes nothing into them
    try:
        # the command is the first word that names one (only --help or --version come before it)
        names = {name for name, _, _ in COMMANDS}
        command = next((w for w in words if w in names), None)
        parser = build_parser(commands=() if command is None else (command,))
        args, unknown = parser.parse_known_args(argv)
        if unknown:
            raise _UsageError(f"unrecognized arguments: {' '.join(unknown)} "
                              f"(see '{PROG} {args.command} --help')")
        if getattr(args, "out", None) is not None:  # refuse a bad --out before any work
            from pathlib import Path

            from huntcrossley._files import output_dir

            wanted = Path(str(args.out)).absolute()
            created = [q for q in (wanted, *wanted.parents) if not q.exists()]
            args.out = output_dir(args.out)
        code = args.func(args)
        # a command that stops on Ctrl-C itself (writing what it has) returns 130; on SIGTERM: 143
        return 128 + signal.SIGTERM if code == 130 and _TERMINATED else code
    except (_UsageError, InputError) as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into e.g. `head`
        sys.stderr.close()
        return 0
    except OSError as exc:
        from huntcrossley._files import describe_os_error

        print(f"{PROG}: error: {describe_os_error(exc)}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"{PROG}: error: not enough memory for this run (try a shorter --duration or a smaller "
              "file)", file=sys.stderr)
        return 2
    except _Terminated:
        print(f"{PROG}: terminated", file=sys.stderr)
        return 128 + signal.SIGTERM
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    finally:
        for folder in created:  # the deepest first; one the run wrote into stays, with its parents
            try:
                folder.rmdir()
            except OSError:
                break


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the command is, as Ctrl-C's KeyboardInterrupt is: every temporary
    file being written is removed on the way out (``timeout``, ``kill`` and batch schedulers send
    it), and the exit status is 143."""


#: set once SIGTERM has arrived (:func:`_terminate`)
_TERMINATED = []


def _terminate(signum, frame):
    _TERMINATED.append(signum)
    raise _Terminated


def entry_point():
    """The ``huntcrossley`` command: :func:`main`, then exit with its status; SIGTERM stops it as
    Ctrl-C does (:class:`_Terminated`). What is alive is frozen out of the interpreter's last
    garbage collections first: over numba's and dask's objects they took 0.3 s of each command's
    exit, and the operating system frees the memory."""
    if signal.getsignal(signal.SIGTERM) == signal.SIG_DFL:  # an ignored SIGTERM stays ignored
        signal.signal(signal.SIGTERM, _terminate)
    code = main()
    gc.freeze()
    sys.exit(code)
