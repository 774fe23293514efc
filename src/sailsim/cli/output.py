"""Output directories: one run's files only, never an input overwritten.

Each command that writes into ``--out DIR`` calls :func:`prepare` before its run and :func:`record` after
it.  :func:`prepare` removes what an earlier run of sailsim wrote there (the names listed in
``DIR/.sailsim-outputs``, and the names the command itself may write), so that an old ``track.png`` never
lies beside a new ``trajectory.csv``; files sailsim did not write are left alone.  A file the run would
write that is one of its inputs (``sailsim simulate scenario.toml --out .``) is refused before anything
runs.
"""

from __future__ import annotations

from pathlib import Path

from ..io import InputError, write_text

__all__ = ["MANIFEST", "prepare", "record"]

#: The file listing, one per line, the names the last run wrote into its directory.
MANIFEST = ".sailsim-outputs"


def prepare(out: str | Path, names: list[str], inputs: list[str | Path] = ()) -> Path:
    """Make the directory ``out`` ready for a run that may write the files ``names`` and reads the files
    ``inputs``; returns it.  Raises :class:`InputError` (``--out``) when ``out`` is not a directory or
    when one of ``names`` in it is an input."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError("command line", "--out", str(out), "a directory (it is a file)")
    read = {Path(path).resolve() for path in inputs}
    for name in names:
        if (out / name).resolve() in read:
            raise InputError("command line", "--out", str(out), f"a directory other than that of the "
                             f"input {out / name} (the run writes {name})")
    out.mkdir(parents=True, exist_ok=True)
    manifest = out / MANIFEST
    earlier = manifest.read_text().split("\n") if manifest.is_file() else []
    for name in {*names, *earlier} - {""}:
        path = out / name
        if path.parent == out and path.is_file() and not path.is_symlink() and path.resolve() not in read:
            path.unlink()
    return out


def record(out: str | Path, paths: list[Path]) -> None:
    """List the files ``paths`` that the run wrote into ``out`` in its manifest."""
    out = Path(out)
    write_text(out / MANIFEST, "".join(f"{Path(p).name}\n" for p in paths if Path(p).parent == out))
