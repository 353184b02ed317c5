"""The object cache: keyed by what the compiler reads, never by where the files are."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from base.errors import UnknownNameError
from codegen import objcache
from codegen.build import BuildError
from codegen.targets import host

FLAGS = [*host.CFLAGS]


def _project(root: Path, value: str = "2.0") -> Path:
    (root / "inc").mkdir(parents=True)
    (root / "inc" / "k.h").write_text(f"#define K {value}\n")
    (root / "f.h").write_text('#include "k.h"\ndouble f(double x);\n')
    (root / "f.c").write_text('#include "f.h"\ndouble f(double x) { return K * x; }\n')
    return root


@pytest.fixture
def cache(tmp_path, monkeypatch) -> Path:
    path = tmp_path / "cache"
    monkeypatch.setenv("ROUGHGEN_OBJ_CACHE", str(path))
    return path


def test_the_key_follows_the_contents_not_the_paths(tmp_path):
    a, b = _project(tmp_path / "a"), _project(tmp_path / "b")
    key_a = objcache.key(host.CC, [*FLAGS, f"-I{a / 'inc'}"], a / "f.c")
    assert key_a is not None
    assert objcache.key(host.CC, [*FLAGS, f"-I{b / 'inc'}"], b / "f.c") == key_a
    c = _project(tmp_path / "c", value="3.0")  # a header two includes deep differs
    assert objcache.key(host.CC, [*FLAGS, f"-I{c / 'inc'}"], c / "f.c") != key_a
    assert objcache.key(host.CC, [*FLAGS, "-DX", f"-I{a / 'inc'}"], a / "f.c") != key_a
    (b / "f.c").write_text((b / "f.c").read_text() + "\n")
    assert objcache.key(host.CC, [*FLAGS, f"-I{b / 'inc'}"], b / "f.c") != key_a


def test_a_quoted_include_found_nowhere_makes_the_source_uncacheable(tmp_path):
    a = _project(tmp_path / "a")
    assert objcache.key(host.CC, FLAGS, a / "f.c") is None  # k.h is only reachable through -I inc


def test_a_second_compile_is_a_cache_hit_with_the_same_object(tmp_path, cache):
    a, b = _project(tmp_path / "a"), _project(tmp_path / "b")
    jobs_a = [(a / "f.c", a / "out" / "f.o")]
    assert objcache.compile_many(host.CC, [*FLAGS, f"-I{a / 'inc'}"], jobs_a) == 0
    assert objcache.compile_many(host.CC, [*FLAGS, f"-I{b / 'inc'}"], [(b / "f.c", b / "f.o")]) == 1
    assert (b / "f.o").read_bytes() == (a / "out" / "f.o").read_bytes()
    assert not list(cache.rglob("*.tmp")) and not list(tmp_path.rglob("*.tmp"))
    shutil.rmtree(cache)  # a cache that went away is rebuilt, not an error
    assert objcache.compile_many(host.CC, [*FLAGS, f"-I{a / 'inc'}"], jobs_a) == 0


def test_a_failing_compile_leaves_nothing_behind(tmp_path, cache):
    a = _project(tmp_path / "a")
    (a / "f.c").write_text("int f( {\n")
    with pytest.raises(BuildError, match="gcc failed"):
        objcache.compile_many(host.CC, FLAGS, [(a / "f.c", a / "f.o")])
    assert not (a / "f.o").exists() and not list(a.glob("*.tmp"))
    assert not cache.exists() or not list(cache.rglob("*.o"))


def test_a_cache_that_cannot_be_written_is_skipped(tmp_path, monkeypatch):
    a = _project(tmp_path / "a")
    blocker = tmp_path / "not-a-dir"
    blocker.write_text("")  # the cache path is a file: nothing can be created under it
    monkeypatch.setenv("ROUGHGEN_OBJ_CACHE", str(blocker))
    assert objcache.compile_many(host.CC, [*FLAGS, f"-I{a / 'inc'}"], [(a / "f.c", a / "f.o")]) == 0
    assert (a / "f.o").stat().st_size > 0


def test_one_pool_compiles_the_longest_source_first_whatever_its_flags(tmp_path, cache, monkeypatch):
    a, b = _project(tmp_path / "a"), _project(tmp_path / "b")
    (b / "f.c").write_text((b / "f.c").read_text() + "/* a longer source */\n" * 20)
    started: list[Path] = []
    compile_one = objcache.compile_one
    monkeypatch.setattr(
        objcache, "compile_one", lambda cc, fl, src, out: started.append(src) or compile_one(cc, fl, src, out)
    )
    monkeypatch.setattr(objcache.os, "cpu_count", lambda: 1)  # one worker: the start order is the queue's
    jobs = [
        (host.CC, [*FLAGS, f"-I{a / 'inc'}"], a / "f.c", a / "f.o"),
        (host.CC, [*FLAGS, "-DX", f"-I{b / 'inc'}"], b / "f.c", b / "f.o"),
    ]
    assert objcache.compile_each(jobs) == 0
    assert started == [b / "f.c", a / "f.c"]
    assert (a / "f.o").stat().st_size > 0 and (b / "f.o").stat().st_size > 0


def test_a_build_of_several_models_compiles_their_sources_together(monkeypatch, tmp_path):
    """``roughgen build`` hands every stale model's sources to one compile, so the longest of all starts
    first; a failed compile leaves no scratch folder behind."""
    from base import paths
    from codegen import build
    from codegen.targets import registry

    monkeypatch.setattr(paths, "build_dir", lambda: tmp_path / "build")
    seen: list[list[Path]] = []

    def refuse(jobs, progress=None):
        seen.append([src for _cc, _fl, src, _out in jobs])
        raise BuildError("stop here")

    monkeypatch.setattr(build, "compile_each", refuse)
    with pytest.raises(BuildError, match="stop here"):
        registry.build_models(["rover", "sixtrack"], "host", "double")
    assert len(seen) == 1
    assert sorted(seen[0]) == sorted([*build.model_c_files("rover"), *build.model_c_files("sixtrack")])
    assert not list((tmp_path / "build").rglob("*.objects.*"))
    with pytest.raises(UnknownNameError, match="unknown target 'gpu'"):
        registry.build_models(["rover"], "gpu", "double")


def test_a_build_says_each_compile_it_runs_and_none_it_finds_in_the_cache(tmp_path, cache):
    a, b = _project(tmp_path / "a"), _project(tmp_path / "b")
    (b / "g.c").write_text('#include "f.h"\ndouble g(double x) { return f(x) + 1.0; }\n')
    jobs = [
        (host.CC, [*FLAGS, f"-I{a / 'inc'}"], a / "f.c", a / "f.o"),
        (host.CC, [*FLAGS, f"-I{b / 'inc'}"], b / "g.c", b / "g.o"),
    ]
    said: list[str] = []
    assert objcache.compile_each(jobs, said.append) == 0
    assert sorted(s.split("]")[0] for s in said) == ["  [1/2", "  [2/2"]
    assert {s.split("] ")[1].split(" (")[0] for s in said} == {"f.c", "g.c"} and all(s.endswith(" s") for s in said)
    said.clear()
    assert objcache.compile_each(jobs, said.append) == 2 and said == []  # both from the cache: nothing to say
