"""Compile C sources to objects, in parallel, through a cache keyed by what the compiler reads.

The biped's QP kernel alone takes half a minute to compile, and the same file is
compiled with the same compiler and flags by several steps (the host library,
the run-target host reference, a deploy folder's cross build beside the
Cortex-M4 library). An object depends only on the compiler, the flags, the
source and the headers it includes, not on where those files sit, so each
object is stored under the hash of exactly these and reused by any step that
would produce the same bytes.

The key covers: the compiler's resolved path and its ``--version`` line, every
flag except the ``-I`` folders (the headers found through them are hashed
instead), the source, and every header it includes with quotes, found the way
the compiler finds it (the source's folder, then the ``-I`` folders in order)
and followed recursively. A quoted include found in none of them makes the
source uncacheable: it is compiled every time. Angle-bracket includes are the
toolchain's own, covered by the compiler's identity.

The cache is ``$ROUGHGEN_OBJ_CACHE`` if set, else ``build/objects``. Entries are
written to a private name and renamed, so concurrent builds never see half an
object; a cache that cannot be written is skipped, never an error.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import shutil
import subprocess
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from functools import cache
from pathlib import Path

from base import paths
from base.proc import run

_INCLUDE = re.compile(rb'^\s*#\s*include\s*"([^"]+)"', re.M)


def cache_dir() -> Path:
    env = os.environ.get("ROUGHGEN_OBJ_CACHE")
    return Path(env) if env else paths.build_dir() / "objects"


@cache
def compiler_id(cc: str) -> bytes:
    """The compiler's resolved path and version line (a different compiler never shares objects)."""
    real = shutil.which(cc) or cc
    proc = subprocess.run([real, "--version"], capture_output=True, text=True)
    first = (proc.stdout or proc.stderr).splitlines()[:1]
    return f"{os.path.realpath(real)}\n{first[0] if first else ''}".encode()


def include_dirs(flags: Sequence[str]) -> list[Path]:
    out, it = [], iter(flags)
    for f in it:
        if f == "-I":
            out.append(Path(next(it, "")))
        elif f.startswith("-I"):
            out.append(Path(f[2:]))
    return out


def _other_flags(flags: Sequence[str]) -> list[str]:
    out, skip = [], False
    for f in flags:
        if skip:
            skip = False
        elif f == "-I":
            skip = True
        elif not f.startswith("-I"):
            out.append(f)
    return out


def key(cc: str, flags: Sequence[str], src: Path) -> str | None:
    """The cache key of compiling ``src`` with ``cc flags``; ``None`` if an include cannot be found."""
    dirs = include_dirs(flags)
    h = hashlib.sha256(compiler_id(cc))
    h.update("\0".join(_other_flags(flags)).encode() + b"\0\0")
    seen: dict[Path, None] = {}
    todo = [(src.resolve(), src.read_bytes())]
    while todo:
        path, text = todo.pop()
        if path in seen:
            continue
        seen[path] = None
        h.update(path.name.encode() + b"\0" + hashlib.sha256(text).digest())
        for name in _INCLUDE.findall(text):
            rel = name.decode()
            found = next((d / rel for d in (path.parent, *dirs) if (d / rel).is_file()), None)
            if found is None:
                return None
            todo.append((found.resolve(), found.read_bytes()))
    return h.hexdigest()


def compile_one(cc: str, flags: Sequence[str], src: Path, out: Path) -> bool:
    """``cc flags -c src -o out``, from the cache when possible; True if the cache had it."""
    k = key(cc, flags, src)
    entry = cache_dir() / k[:2] / f"{k}.o" if k else None
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f"{out.name}.{os.getpid()}.{id(out)}.tmp")
    if entry is not None and entry.is_file():
        shutil.copyfile(entry, tmp)
        tmp.replace(out)
        return True
    run([cc, *flags, "-c", str(src), "-o", str(tmp)])
    if entry is not None:
        staged = entry.with_name(f"{entry.name}.{os.getpid()}.{id(out)}.tmp")
        try:
            entry.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(tmp, staged)
            staged.replace(entry)
        except OSError:  # a cache that cannot be written (read-only, full) only costs the next build time
            with contextlib.suppress(OSError):
                staged.unlink(missing_ok=True)
    tmp.replace(out)
    return False


def compile_many(cc: str, flags: Sequence[str], jobs: Sequence[tuple[Path, Path]]) -> int:
    """Compile every ``(src, out)`` with ``cc flags`` in parallel; see :func:`compile_each`."""
    return compile_each([(cc, flags, src, out) for src, out in jobs])


def compile_each(
    jobs: Sequence[tuple[str, Sequence[str], Path, Path]], progress: Callable[[str], None] | None = None
) -> int:
    """Compile every ``(cc, flags, src, out)`` in parallel (one job per core); returns how many came
    from the cache. ``progress`` hears each compile that was not in the cache, with its time.

    The longest sources start first, so one slow file does not finish alone at the end.
    """
    order = sorted(jobs, key=lambda j: -j[2].stat().st_size)

    def one(job: tuple[str, Sequence[str], Path, Path]) -> tuple[bool, float]:
        t0 = time.perf_counter()
        return compile_one(*job), time.perf_counter() - t0

    hits = 0
    with ThreadPoolExecutor(max_workers=max(1, min(len(order), os.cpu_count() or 1))) as pool:
        futures = {pool.submit(one, j): j for j in order}
        for k, fut in enumerate(as_completed(futures), 1):
            hit, seconds = fut.result()
            hits += hit
            if progress is not None and not hit:
                src = futures[fut][2]
                progress(f"  [{k}/{len(order)}] {src.name} ({src.stat().st_size // 1024} KB): {seconds:.1f} s")
    return hits
