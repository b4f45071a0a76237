"""The ``epiopt`` command.

Each subcommand lives in its own module ``epiopt/commands/<name>.py`` with two
functions, ``add_arguments(parser)`` and ``run(args) -> int``; this module only
collects them. Errors a user's input can cause (:class:`epiopt.EpioptError`, and the
option errors of argparse) are printed as one line, ``epiopt: error: ...``, with exit
status 2; the usage is printed only with ``--help``.

Exit status: 0 success (a usable estimate, a converged run, every figure made), 1 a run
or an estimate that did not succeed, 2 bad input, 130 interrupted.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys

from . import __version__
from .errors import EpioptError

#: Subcommands in the order ``epiopt --help`` lists them: (name, module, help line).
COMMANDS = [
    ("render", "epiopt.commands.render", "render a camera image of a scene from a pose"),
    ("estimate", "epiopt.commands.estimate", "estimate the epipoles of two views"),
    ("simulate", "epiopt.commands.simulate", "run a visual-servoing scenario"),
    ("reproduce", "epiopt.commands.reproduce", "regenerate the paper's figures"),
]


class OneLineErrorParser(argparse.ArgumentParser):
    """An argument parser whose option errors are one line, ``epiopt: error: ...``.

    The line names the subcommand and points to its ``--help`` (argparse's default
    prints the whole usage block first). Subparsers are made of the same class.
    Negative numbers in scientific notation (``--pose 0 -1e-3 180``) are values, as in
    Python 3.13's argparse (before it, ``-1e-3`` was taken for an option).
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-\.?\d")

    def error(self, message: str):
        words = self.prog.split()
        where = f"{' '.join(words[1:])}: " if len(words) > 1 else ""
        self.exit(2, f"epiopt: error: {where}{message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineErrorParser(
        prog="epiopt",
        description="Epipole-based visual servoing for mobile robots from apparent "
        "contours (a reproduction and extension of the paper).",
    )
    parser.add_argument("--version", action="version", version=f"epiopt {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module_name, help_line in COMMANDS:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name != module_name:
                raise
            continue
        p = sub.add_parser(name, help=help_line, description=(module.__doc__ or help_line))
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, option errors: a status, not an exit
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    if getattr(args, "_run", None) is None:
        parser.print_help()
        return 0
    try:
        return int(args._run(args) or 0)
    except EpioptError as exc:
        print(f"epiopt: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into a command that stopped reading (head)
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except KeyboardInterrupt:
        print("epiopt: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
