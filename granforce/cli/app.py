"""The ``granforce`` command. Each subcommand lives in its own module and registers itself on
``app``; ``main`` turns every bad-input error into one line on stderr and exit code 2."""
from __future__ import annotations

import functools
import importlib
import math
import sys
from typing import Optional

import typer

try:  # typer >= 0.20 vendors its own click, and keeps Abort/Exit in typer.exceptions
    from typer._click import exceptions as click_exceptions
    from typer.exceptions import Abort
except ImportError:  # pragma: no cover
    from click import exceptions as click_exceptions
    from click.exceptions import Abort

from granforce import __version__
from granforce.errors import Interrupted, UserError

app = typer.Typer(
    name="granforce",
    help="Design reconfigurable granular metamaterials: DEM, AFPO, TOPSIS, photoelastic fits.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)

# one module per command, named as the command; each does `@app.command(...)` on import
COMMAND_MODULES = [
    "simulate",
    "info",
    "topsis",
    "switch",
    "evolve",
    "random_search",
    "plot",
    "bench",
    "enumerate",
    "report",
    "photo_synth",
    "fit_photo",
    "fit_law",
    "compare",
    "vibrate",
    "thermal",
    "fit_thermal",
    "sensitivity",
    "fit_friction",
    "pack",
    "export",
]


def _version(value: bool):
    if value:
        typer.echo(f"granforce {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Optional[bool] = typer.Option(None, "--version", callback=_version, is_eager=True, help="Print the version."),
):
    """granforce: design reconfigurable granular metamaterials."""


# where the module is not named as its command: a module `enumerate` would shadow the builtin
MODULE_OF_COMMAND = {"enumerate": "enumerate_patterns"}

for _name in COMMAND_MODULES:
    importlib.import_module(f"granforce.cli.{MODULE_OF_COMMAND.get(_name, _name)}")


def fail(message: str, code: int = 2) -> None:
    sys.stderr.write(f"granforce: error: {message}\n")
    sys.stderr.flush()
    raise SystemExit(code)


def _finite_only(command) -> None:
    """Refuse NaN and infinity for every number option of every command (typer takes "nan" and
    "inf" as floats: `vibrate --omega inf` would give NaN gains)."""
    from granforce.cli.common import param_label

    for sub in getattr(command, "commands", {}).values():
        labels = {p.name: param_label(p) for p in sub.params}

        def checked(*args, _callback=sub.callback, _labels=labels, **kwargs):
            for name, value in kwargs.items():
                for v in value if isinstance(value, (list, tuple)) else [value]:
                    if isinstance(v, float) and not math.isfinite(v):
                        raise UserError(f"{_labels[name]} {v}: expected a finite number")
            return _callback(*args, **kwargs)

        sub.callback = functools.wraps(sub.callback)(checked)


def _option_message(exc) -> str | None:
    """A bad option value in the project's words: typer checks an option's type and its min=
    by pydantic, whose message ("Input should be greater than or equal to 0") names no option."""
    from pydantic import ValidationError

    from granforce.cli.common import param_label
    from granforce.config import expected_words

    if exc.param is None or not isinstance(exc.__cause__, ValidationError):
        return None
    err = exc.__cause__.errors()[0]
    words = expected_words(err)
    descriptor = getattr(exc.param, "type_descriptor", None)
    if getattr(descriptor, "annotation", None) is int:
        words = words.replace("a number", "a whole number")
    return f"{param_label(exc.param)} {err['input']}: expected {words}"


def main(argv: list[str] | None = None) -> None:
    from granforce.io import invocation

    invocation.ARGS = list(sys.argv[1:] if argv is None else argv)
    command = typer.main.get_command(app)
    _finite_only(command)
    # through a pipe, help comes out whole: click would cut each command's line with "..."
    # to 80 columns
    width = {} if sys.stdout.isatty() else {"terminal_width": 100_000, "max_content_width": 100_000}
    try:
        rv = command.main(args=argv, prog_name="granforce", standalone_mode=False, **width)
    except UserError as exc:
        fail(str(exc))
    except Interrupted as exc:
        fail(str(exc), 130)
    except click_exceptions.UsageError as exc:
        if type(exc).__name__ == "NoArgsIsHelpError":
            sys.stderr.write(exc.format_message() + "\n")
            raise SystemExit(2)
        if isinstance(exc, click_exceptions.BadParameter) and (message := _option_message(exc)):
            fail(message)
        ctx = exc.ctx.command_path + ": " if exc.ctx is not None else ""
        fail(ctx + exc.format_message().replace("\n", " "))
    except click_exceptions.ClickException as exc:
        fail(exc.format_message().replace("\n", " "))
    except (KeyboardInterrupt, Abort):
        fail("interrupted", 130)
    except BrokenPipeError:
        raise SystemExit(0)
    if rv == 130:  # typer turns an interrupt into exit code 130 before it reaches us
        fail("interrupted", 130)
    raise SystemExit(rv if isinstance(rv, int) else 0)

