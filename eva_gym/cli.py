"""What every command line of the project shares: user errors, outputs, progress.

* A user's mistake (a bad argument, a bad scenario file, an output that would be replaced) is a
  :class:`UsageError` or a :class:`~eva_gym.scenario.ScenarioError`; :func:`command` turns it into
  one line on stderr, ``prog: error: message``, and exit status 2. Anything else is a bug and
  keeps its traceback.
* :class:`ArgumentParser` is argparse with its errors raised as :class:`UsageError` (so they are
  that same one line), :func:`integer` and :func:`number` type-check ranges while parsing.
* Outputs are written into a temporary folder next to the target and renamed over it when
  complete (:func:`atomic_dir`): an interrupted or failed command leaves nothing half-written and
  the old output intact. An existing output is refused unless ``--overwrite``
  (:func:`refuse_existing`, before any work starts).
* :func:`progress` is the progress bar of long commands: counts, rate and ETA on a terminal,
  nothing in a CI log (not a TTY) or with ``--quiet``.
"""
from __future__ import annotations

import argparse
import functools
import os
import shutil
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterable, Iterator, Sequence

from eva_gym.scenario import ScenarioError


class UsageError(ValueError):
    """A user's mistake on the command line; the message names the argument and what is allowed."""


USER_ERRORS = (UsageError, ScenarioError)
"""Errors every command line reports as one line with exit status 2."""


class ArgumentParser(argparse.ArgumentParser):
    """argparse, except that a bad argument raises :class:`UsageError` instead of printing the
    usage and exiting (``--help`` still prints and exits 0)."""

    def error(self, message: str):
        raise UsageError(message)


def command(prog: str, user_errors: Sequence[type[BaseException]] = ()) -> Callable:
    """Decorate a command line's ``main(argv) -> int``: a user error (:data:`USER_ERRORS` and
    ``user_errors``) prints ``prog: error: message`` as one line on stderr and returns 2; Ctrl-C
    prints ``prog: interrupted`` and returns 130; anything else propagates with its traceback."""
    caught = tuple(USER_ERRORS) + tuple(user_errors)

    def wrap(main: Callable) -> Callable:
        @functools.wraps(main)
        def wrapped(argv=None) -> int:
            try:
                return main(argv)
            except caught as e:
                print(f"{prog}: error: {one_line(e)}", file=sys.stderr)
                return 2
            except KeyboardInterrupt:
                print(f"{prog}: interrupted", file=sys.stderr)
                return 130

        return wrapped

    return wrap


def one_line(e: BaseException) -> str:
    """An exception's message on one line (YAML parser messages span several)."""
    return " ".join(str(e).split()) or type(e).__name__


# ----------------------------------------------------------------------------- argument types
def integer(lo: int | None = None) -> Callable[[str], int]:
    """An argparse ``type``: an integer, ``>= lo`` when given."""
    want = "an integer" + (f" >= {lo}" if lo is not None else "")

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {want}, got {text!r}") from None
        if lo is not None and v < lo:
            raise argparse.ArgumentTypeError(f"expected {want}, got {text!r}")
        return v

    parse.__name__ = "integer"
    return parse


def number(lo: float | None = None, lo_open: bool = False) -> Callable[[str], float]:
    """An argparse ``type``: a finite number, ``> lo`` (``lo_open``) or ``>= lo`` when given."""
    want = "a finite number" + ("" if lo is None else f" {'>' if lo_open else '>='} {lo:g}")

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {want}, got {text!r}") from None
        if v != v or v in (float("inf"), float("-inf")) or (lo is not None and (v < lo or (lo_open and v == lo))):
            raise argparse.ArgumentTypeError(f"expected {want}, got {text!r}")
        return v

    parse.__name__ = "number"
    return parse


# ----------------------------------------------------------------------------- outputs
NOT_A_FOLDER = "exists and is not a folder"


def existing_output(target: str | Path, owned: Sequence[str] | None = None) -> str | None:
    """What an output at ``target`` would replace, in words, or None when nothing would be lost.

    ``owned=None``: ``target`` is a folder of its own (a run, a dataset): anything in it counts.
    ``owned`` (glob patterns): ``target`` may hold other things too (the full report's folder
    holds the small report's); only its top-level files matching a pattern count."""
    target = Path(target)
    if not target.exists():
        return None
    if not target.is_dir():
        return NOT_A_FOLDER
    if owned is None:
        entries = sorted(p.name for p in target.iterdir())
    else:
        entries = sorted({p.name for pat in owned for p in target.glob(pat) if p.is_file()})
    if not entries:
        return None
    shown = ", ".join(entries[:3]) + (", ..." if len(entries) > 3 else "")
    return f"holds an earlier output ({shown})"


def refuse_existing(target: str | Path, overwrite: bool, flag: str = "--out", owned: Sequence[str] | None = None,
                    shown: str | None = None) -> None:
    """Raise :class:`UsageError` when ``target`` holds an output that would be replaced and
    ``overwrite`` is false, or when it is a file where a folder belongs (whatever ``overwrite``).
    The message names ``flag`` and ``shown`` (default: the path)."""
    what = existing_output(target, owned)
    if what is None:
        return
    if what == NOT_A_FOLDER:
        raise UsageError(f"{flag} {shown or target}: {what}; expected a folder or a new path")
    if not overwrite:
        raise UsageError(f"{flag} {shown or target}: {what}; pass --overwrite to replace it, or choose another {flag}")


def refuse_file(path: str | Path, flag: str) -> None:
    """Raise :class:`UsageError` when ``path`` exists and is not a folder (where one is written)."""
    if Path(path).exists() and not Path(path).is_dir():
        raise UsageError(f"{flag} {path}: {NOT_A_FOLDER}; expected a folder or a new path")


@contextmanager
def atomic_dir(target: str | Path, overwrite: bool = False, owned: Sequence[str] | None = None) -> Iterator[Path]:
    """Write an output folder atomically: yields a fresh temporary folder next to ``target``;
    when the block completes, its contents replace the output at ``target`` (``owned``: see
    :func:`existing_output`; the rest of the folder is kept), else it is removed and ``target``
    is left as it was (and so are folders this made on the way to it).

    Raises FileExistsError when ``target`` holds an output and not ``overwrite``, and
    NotADirectoryError when it is a file."""
    target = Path(target)
    what = existing_output(target, owned)
    if what == NOT_A_FOLDER:
        raise NotADirectoryError(f"{target}: {what}")
    if what is not None and not overwrite:
        raise FileExistsError(f"{target}: {what}; refusing to replace it without overwrite")
    made = [p for p in (target.parent, *target.parent.parents) if not p.exists()]
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)  # mkdtemp's 0o700 would hide the output from everyone else
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        for p in made:  # innermost first
            try:
                p.rmdir()
            except OSError:
                break
        raise
    if owned is not None and target.is_dir():
        for pat in owned:
            for old in target.glob(pat):
                if old.is_file():
                    old.unlink()
        for new in tmp.iterdir():
            os.replace(new, target / new.name)
        tmp.rmdir()
    elif target.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old", dir=target.parent))
        os.replace(target, old / target.name)
        os.replace(tmp, target)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, target)


# ----------------------------------------------------------------------------- progress
def progress(iterable: Iterable | None = None, *, total: int | None = None, desc: str = "", unit: str = "it",
             quiet: bool = False):
    """A tqdm bar on stderr (counts, rate, ETA); off with ``quiet`` and when stderr is not a
    terminal (CI logs), where the command's own summary lines say what was done."""
    from tqdm import tqdm

    return tqdm(iterable, total=total, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True,
                disable=True if quiet else None)


@contextmanager
def stage(bar, what: str) -> Iterator[None]:
    """One stage of a :func:`progress` bar (``bar`` may be None): named while it runs, counted
    when it completes."""
    if bar is not None:
        bar.set_postfix_str(what)
    yield
    if bar is not None:
        bar.update()
