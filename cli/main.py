"""The `legvision` command line: one subcommand per module, found in COMMANDS.

Each command module defines HELP (one line), add_arguments(parser) and run(args) -> int, and
keeps heavy imports (pydrake) inside run() so `legvision --help` stays fast. Any LegvisionError
becomes one line on stderr and its exit code (docs/cli_robustness.md): 0 done, 2 refused, 3 diverged,
4 Dask scheduler lost (rerun resumes), 130 interrupted.
"""
from __future__ import annotations

import argparse
import importlib
import re
import sys

from legvision.cli.common import release_output_folders
from legvision.models.errors import EXIT_INTERRUPTED, EXIT_REFUSED, LegvisionError

# (subcommand, module)
COMMANDS = [
    ("info", "legvision.cli.info"),
    ("simulate", "legvision.cli.simulate"),
    ("calibrate", "legvision.cli.calibrate"),
    ("reproduce", "legvision.cli.reproduce"),
    ("stability", "legvision.cli.stability"),
    ("singularity", "legvision.cli.singularity"),
    ("calibrate-mechanism", "legvision.cli.calibrate_mechanism"),
    ("image-noise", "legvision.cli.image_noise"),
    ("bench", "legvision.cli.bench"),
    ("compare", "legvision.cli.compare"),
    ("intrinsics", "legvision.cli.intrinsics"),
    ("track", "legvision.cli.track"),
    ("study", "legvision.cli.study"),
]


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse prints usage too; keep it short)
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="legvision",
        description=(
            "Simulate, calibrate and servo a Gough-Stewart robot through a camera that watches its legs "
            "(Andreff & Martinet, IEEE T-RO 2006; Renaud et al., IEEE T-RO 2005)."
        ),
        epilog="Run 'legvision COMMAND --help' for the options of a command.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, module_name in COMMANDS:
        module = importlib.import_module(module_name)
        p = sub.add_parser(name, help=module.HELP, description=getattr(module, "DESCRIPTION", module.HELP))
        p.add_argument("--config", metavar="FILE", help="TOML configuration (default: the built-in one; see 'legvision info --print-config')")
        p.add_argument("--set", metavar="SECTION.KEY=VALUE", action="append", default=[],
                       help="change one configuration value, e.g. --set controller.gain=2 (repeatable; after --config, "
                            "before the command's own shorthand flags)")
        module.add_arguments(p)
        if any(action.dest == "out" for action in p._actions):
            p.add_argument("--replace", action="store_true",
                           help="--out holds another run's results: remove them first (default: refuse the folder)")
        p.set_defaults(_run=module.run)
    return parser


# A comma-separated list of numbers starting with a minus sign ("-15,0,0"), which argparse takes for an option.
_NEGATIVE_LIST = re.compile(r"^-(\d|\.\d)[\d.eE+-]*(,[-+]?[\d.eE+-]*)+$")


def join_negative_lists(argv: list[str]) -> list[str]:
    """['--goal-rotation-deg', '-15,0,0'] -> ['--goal-rotation-deg=-15,0,0'] (argparse would refuse the first)."""
    out: list[str] = []
    for token in argv:
        if out and out[-1].startswith("--") and "=" not in out[-1] and _NEGATIVE_LIST.match(token):
            out[-1] = f"{out[-1]}={token}"
        else:
            out.append(token)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(join_negative_lists(sys.argv[1:] if argv is None else list(argv)))
    if not getattr(args, "_run", None):
        parser.print_help()
        return 0
    code = None
    try:
        code = int(args._run(args) or 0)
        return code
    except LegvisionError as exc:
        sys.stderr.write(f"legvision {args.command}: error: {exc}\n")
        return exc.exit_code
    except OSError as exc:  # unwritable --out, a file where a folder is expected, disk full, ...
        where = f": {exc.filename}" if exc.filename else ""
        sys.stderr.write(f"legvision {args.command}: error: {exc.strerror or exc}{where}\n")
        return EXIT_REFUSED
    except KeyboardInterrupt:
        sys.stderr.write(f"legvision {args.command}: interrupted; results written so far are kept\n")
        return EXIT_INTERRUPTED
    finally:
        release_output_folders(succeeded=code is not None and code != EXIT_REFUSED)


if __name__ == "__main__":
    sys.exit(main())
