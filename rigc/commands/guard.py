"""The error guard every `rigc` command runs under: rigc's errors become located
messages and exit codes (2 bad input, 1 a failed check, 3 a bug), never tracebacks.

It lives below both rigc.cli and the command groups in rigc/commands, so both use
it without importing each other.
"""

from __future__ import annotations

import functools
import os
import sys

import click

from rigc.errors import RigcError


def guard(fn):
    """Turn rigc's errors into located messages and exit codes, never tracebacks."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except RigcError as exc:
            click.echo(exc.format(), err=True)
            sys.exit(exc.exit_code)
        except KeyboardInterrupt:
            click.echo("interrupted", err=True)
            sys.exit(130)
        except BrokenPipeError:  # `rigc build spec | head -1`: the reader left, not an error
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            sys.exit(0)
        except (click.exceptions.Exit, click.ClickException, SystemExit):
            raise
        except OSError as exc:  # the file system refused: a full disk, a path under a file
            where = f"{exc.filename}: " if exc.filename else ""
            click.echo(f"{where}error: cannot write: {exc.strerror or exc}", err=True)
            sys.exit(2)
        except Exception as exc:  # a bug: say so plainly
            if os.environ.get("RIGC_DEBUG"):
                raise
            click.echo(f"internal error: {type(exc).__name__}: {exc} "
                       "(set RIGC_DEBUG=1 for a traceback)", err=True)
            sys.exit(3)

    return wrapper
