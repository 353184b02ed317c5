"""Folders roughgen owns: a marker names what it wrote, and a folder is replaced only by a staged swap.

A folder roughgen creates (a deploy folder, ``generated/<model>/``, ``models/<name>/`` from a URDF)
holds a marker file: JSON whose ``"files"`` maps each file roughgen wrote (a path relative to the
folder) to its SHA-256. roughgen replaces a folder only when it does not exist, is empty, or holds its
marker and nothing but the files listed there, unedited; ``force`` also replaces a marked folder that
holds other or edited files. It never replaces ``/``, the home folder, the current folder, the
checkout or a folder holding any of them, whatever ``force`` says.

A :class:`Swap` writes each new folder beside its target under a hidden name, then renames the old
folders aside and the new ones in, with a journal that lists the pairs; a failure undoes the renames
done so far, and the old folders are removed only once every new one is in. A run killed mid-swap
leaves the journal behind: the next :meth:`Swap.stage` in that folder puts the old folders back
(the previous state) and removes the half-written ones. A swap locks its parent folder (``flock``)
from its first stage to its end, so two runs never take each other's folders for leftovers.
"""

from __future__ import annotations

import contextlib
import fcntl
import fnmatch
import hashlib
import json
import os
import secrets
import shutil
from collections.abc import Iterator
from pathlib import Path

from base.errors import RoughgenError

#: The marker of a folder roughgen writes itself (deploy folders, URDF model folders).
MARKER = ".roughgen.json"
_NEW, _OLD, _JOURNAL = ".rg-new-", ".rg-old-", ".rg-swap-"


class OwnershipError(RoughgenError, RuntimeError):
    """A folder roughgen refuses to replace, or a swap that failed and was undone; one line."""


def digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def marker_text(kind: str, folder: Path, products: tuple[str, ...] = ()) -> str:
    """A marker for ``folder`` as it is now: every file under it (the marker itself aside) with its hash,
    and ``products``: patterns (``fnmatch``, on paths relative to the folder) of what the folder's own
    build writes, which roughgen may replace too."""
    files = {str(p.relative_to(folder)): digest(p.read_bytes()) for p in sorted(folder.rglob("*")) if p.is_file()}
    files.pop(MARKER, None)
    data = {"written_by": f"roughgen {kind}", "files": files, "build_products": list(products)}
    return json.dumps(data, indent=2, sort_keys=True) + "\n"


def write_marker(folder: Path, kind: str, products: tuple[str, ...] = ()) -> None:
    (folder / MARKER).write_text(marker_text(kind, folder, products))


def protected() -> list[Path]:
    """Folders never replaced: ``/``, the home folder, the current folder and the checkout."""
    checkout = Path(__file__).resolve().parent.parent
    out = [Path("/"), Path.home().resolve(), Path.cwd().resolve(), checkout]
    env = os.environ.get("ROUGHGEN_ROOT")
    if env:
        out.append(Path(env).resolve())
    return out


def _listed(folder: Path, marker: str) -> tuple[dict[str, str], list[str]] | None:
    try:
        data = json.loads((folder / marker).read_text())
        files, products = data.get("files"), data.get("build_products", [])
    except (OSError, ValueError, AttributeError):
        return None
    if not isinstance(files, dict) or not isinstance(products, list):
        return None
    return files, [str(p) for p in products]


def foreign_files(folder: Path, marker: str = MARKER) -> tuple[list[str], list[str]] | None:
    """Files in ``folder`` roughgen did not write and files it wrote that were edited since, or
    ``None`` when the folder has no readable marker."""
    found = _listed(folder, marker)
    if found is None:
        return None
    listed, products = found
    other, edited = [], []
    for p in sorted(folder.rglob("*")):
        if p.is_dir() and not p.is_symlink():
            continue
        rel = str(p.relative_to(folder))
        if rel == marker or any(fnmatch.fnmatchcase(rel, pat) for pat in products):
            continue
        if rel not in listed or p.is_symlink():
            other.append(rel)
        elif digest(p.read_bytes()) != listed[rel]:
            edited.append(rel)
    return other, edited


def _few(names: list[str]) -> str:
    return ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")


def check_not_protected(target: Path, hint: str = "") -> None:
    """Raise :class:`OwnershipError` if ``target`` is, or holds, a folder never replaced (:func:`protected`)."""
    real = target.resolve()
    for p in protected():
        if real == p or p.is_relative_to(real):
            what = {Path("/"): "the file system's root", Path.home().resolve(): "the home folder"}.get(p, "")
            what = what or ("the current folder" if p == Path.cwd().resolve() else "the roughgen checkout")
            held = "is" if real == p else "holds"
            raise OwnershipError(f"refusing to replace {target}: it {held} {what}{hint}")


def check_replaceable(target: Path, *, marker: str = MARKER, force: bool = False, how: str = "") -> None:
    """Raise :class:`OwnershipError` unless roughgen may replace ``target`` (see the module's rules).

    ``how`` ends the message: what the user can do instead (e.g. "choose a new --out folder").
    """
    hint = f": {how}" if how else ""
    check_not_protected(target, hint)
    if not (target.exists() or target.is_symlink()):
        return
    if target.is_symlink() or not target.is_dir():
        raise OwnershipError(f"refusing to replace {target}: it is not a folder roughgen wrote{hint}")
    if not any(target.iterdir()):
        return
    found = foreign_files(target, marker)
    if found is None:
        names = sorted(p.name for p in target.iterdir())
        held = _few(names)
        raise OwnershipError(f"refusing to replace {target}: it holds files roughgen did not write ({held}){hint}")
    other, edited = found
    if (other or edited) and not force:
        parts = [f"files roughgen did not write ({_few(other)})"] if other else []
        parts += [f"files edited since roughgen wrote them ({_few(edited)})"] if edited else []
        raise OwnershipError(
            f"refusing to replace {target}: it holds {' and '.join(parts)}; move them out, or give --force to "
            f"replace the folder and lose them"
        )


def _rename(src: Path, dst: Path) -> None:
    """One step of a swap (a test injects failures here)."""
    os.rename(src, dst)


def _remove(path: Path) -> None:
    shutil.rmtree(path, ignore_errors=True)


def _put_back(target: Path, old: Path, new: Path) -> None:
    """Undo one pair of a swap, whichever of its two renames were done, and remove the new folder."""
    if not new.exists() and (target.exists() or target.is_symlink()):
        os.rename(target, new)  # the new folder was swapped in: take it out again
    if old.exists() and not target.exists():
        os.rename(old, target)
    _remove(new)


def recover(parent: Path) -> list[str]:
    """Undo a swap in ``parent`` that was killed before it finished; remove leftovers of finished ones;
    the names of the folders put back.

    A journal still present means the swap did not finish: every target named in it gets its old
    folder back. Hidden new or old folders without a journal are leftovers: removed.
    """
    if not parent.is_dir():
        return []
    restored: list[str] = []
    for journal in sorted(parent.glob(f"{_JOURNAL}*.json")):
        try:
            pairs = json.loads(journal.read_text())
        except (OSError, ValueError):
            pairs = []
        for target, old, new in reversed(pairs):
            _put_back(parent / target, parent / old, parent / new)
            restored.append(target)
        journal.unlink(missing_ok=True)
    for p in parent.iterdir():
        if p.name.startswith(".") and (_NEW in p.name or _OLD in p.name) and p.is_dir():
            _remove(p)
    return sorted(restored)


def recover_locked(parent: Path) -> list[str]:
    """:func:`recover` under the folder's lock (a swap running in it is left alone: it holds the lock)."""
    if not parent.is_dir():
        return []
    fd = os.open(parent, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        return recover(parent)
    finally:
        os.close(fd)


class Swap:
    """Folders staged beside their targets, then swapped in all together or not at all.

    Use as a context manager: :meth:`stage` each folder and fill it, then :meth:`commit`. Leaving the
    block without a commit (an error) removes the staged folders; a commit that fails part-way undoes
    itself. ``keep_old`` keeps the old folders until :meth:`finish` (or :meth:`rollback`), so a caller
    can still undo after work that follows the swap.
    """

    def __init__(self) -> None:
        self._staged: list[tuple[Path, Path]] = []  # (target, new)
        self._done: list[tuple[Path, Path, Path]] = []  # (target, old, new) of the pairs begun
        self._journal: Path | None = None
        self._token = secrets.token_hex(4)
        self._lock: int | None = None  # the parent folder, locked while this swap is open

    def __enter__(self) -> Swap:
        return self

    def __exit__(self, kind: object, exc: object, tb: object) -> None:
        if kind is not None:
            self.rollback()
        else:
            self.finish()

    def stage(self, target: Path, *, marker: str = MARKER, force: bool = False, how: str = "") -> Path:
        """A new, empty hidden folder beside ``target`` to fill; ``target`` checked replaceable first."""
        check_not_protected(target, f": {how}" if how else "")  # before anything is touched
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OwnershipError(f"cannot create {target.parent}: {exc.strerror}") from None
        if self._lock is None:  # one swap at a time per folder: another run's journal is not a leftover
            self._lock = os.open(target.parent, os.O_RDONLY)
            fcntl.flock(self._lock, fcntl.LOCK_EX)
            recover(target.parent)  # before this swap stages anything: all hidden folders are leftovers
        check_replaceable(target, marker=marker, force=force, how=how)
        new = target.with_name(f".{target.name}{_NEW}{self._token}")
        try:
            new.mkdir()
        except OSError as exc:
            raise OwnershipError(f"cannot write in {target.parent}: {exc.strerror}") from None
        self._staged.append((target, new))
        return new

    def commit(self) -> None:
        """Swap every staged folder in; on any failure undo the renames done and raise one line."""
        if not self._staged:
            return
        parent = self._staged[0][0].parent
        journal = parent / f"{_JOURNAL}{self._token}.json"
        pairs = [
            (str(t.relative_to(parent)), f".{t.name}{_OLD}{self._token}", str(n.relative_to(parent)))
            for t, n in self._staged
        ]
        try:
            if any(t.parent != parent for t, _ in self._staged):
                raise OwnershipError("a swap's folders must share one parent folder")
            journal.write_text(json.dumps(pairs))
            self._journal = journal
            for target, new in self._staged:
                old = target.with_name(f".{target.name}{_OLD}{self._token}")
                if target.exists() or target.is_symlink():
                    _rename(target, old)
                self._done.append((target, old, new))
                _rename(new, target)
        except OSError as exc:
            self._undo()
            where = exc.filename or parent
            raise OwnershipError(f"cannot replace {where}: {exc.strerror or exc}; nothing was changed") from None
        self._staged = []

    def _undo(self) -> None:
        for target, old, new in reversed(self._done):
            with contextlib.suppress(OSError):
                _put_back(target, old, new)
        self._done = []
        self._drop_journal()

    def _drop_journal(self) -> None:
        if self._journal is not None:
            self._journal.unlink(missing_ok=True)
            self._journal = None

    def _unlock(self) -> None:
        if self._lock is not None:
            os.close(self._lock)  # closing releases the lock
            self._lock = None

    def rollback(self) -> None:
        """Put every swapped folder back as it was and remove the staged ones."""
        self._undo()
        for _, new in self._staged:
            _remove(new)
        self._staged = []
        self._unlock()

    def finish(self) -> None:
        """Keep what was swapped in: remove the old folders (and any staged folder never committed)."""
        done, self._done = self._done, []
        self._drop_journal()
        for _, old, new in done:
            _remove(old)
            _remove(new)
        for _, new in self._staged:
            _remove(new)
        self._staged = []
        self._unlock()


@contextlib.contextmanager
def replaced(
    target: Path, kind: str, *, force: bool = False, how: str = "", products: tuple[str, ...] = ()
) -> Iterator[Path]:
    """Fill a staged folder (the yielded path), marked as written by roughgen ``kind`` (with the folder's
    own build ``products``), then swap it in at ``target``; an error inside the block leaves ``target``
    as it was."""
    with Swap() as swap:
        new = swap.stage(target, force=force, how=how)
        yield new
        write_marker(new, kind, products)
        swap.commit()


#: The part of a folder's hidden name while :func:`filled` fills it (with the filling process's id).
_FILL = ".rg-fill-"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _drop_dead_fills(parent: Path) -> None:
    """Folders a killed :func:`filled` left half-filled in ``parent`` (their process is gone): removed."""
    for p in parent.glob(f".*{_FILL}*"):
        pid = p.name.rsplit(_FILL, 1)[1].split("-", 1)[0]
        if p.is_dir() and pid.isdigit() and not _alive(int(pid)):
            _remove(p)


@contextlib.contextmanager
def filled(target: Path, kind: str, *, how: str = "") -> Iterator[Path]:
    """A folder to fill for as long as the work takes (the yielded path), then swapped in at ``target``
    with its marker, as written by roughgen ``kind``.

    ``target`` must be new, empty or a folder roughgen wrote and nobody edited (checked first, and again
    at the swap). The filling runs in a hidden folder of this process's own beside ``target``, outside
    the swap's lock, so runs filling sibling folders in parallel wait for each other only while they
    swap; an error or Ctrl-C removes it and leaves ``target`` as it was, and one a kill leaves behind is
    removed by the next fill in that folder."""
    check_not_protected(target, f": {how}" if how else "")
    check_replaceable(target, how=how)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        _drop_dead_fills(target.parent)
        scratch = target.with_name(f".{target.name}{_FILL}{os.getpid()}-{secrets.token_hex(4)}")
        scratch.mkdir()
    except OSError as exc:
        raise OwnershipError(f"cannot write in {target.parent}: {exc.strerror}") from None
    try:
        yield scratch
        write_marker(scratch, kind)
        with Swap() as swap:
            new = swap.stage(target, how=how)
            new.rmdir()
            os.rename(scratch, new)  # the filled folder is the staged one
            swap.commit()
    finally:
        _remove(scratch)


@contextlib.contextmanager
def staged_file(path: Path) -> Iterator[Path]:
    """A hidden file of this process's own beside ``path`` to write (the yielded path), renamed over
    ``path`` once the block completes: a reader sees the old file or the new one, never half of one,
    and an error leaves ``path`` as it was. For the files roughgen keeps in its own folders (a report,
    a summary, a table, a cache)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}-{secrets.token_hex(4)}.tmp")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_file(path: Path, data: str | bytes) -> Path:
    """``path`` holding ``data``, written through :func:`staged_file`; returns ``path``."""
    with staged_file(path) as tmp:
        if isinstance(data, bytes):
            tmp.write_bytes(data)
        else:
            tmp.write_text(data)
    return path
