"""Atomic writes (airship_gym.util.io): the file a plain ``open`` would give, or nothing new."""

from __future__ import annotations

import os
import stat

import pytest

from airship_gym.util.io import atomic_write, atomic_write_text


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_an_atomic_write_has_the_mode_a_plain_open_gives(tmp_path, umask, monkeypatch):
    """mkstemp creates 0600; the renamed file must have 0666 less the process's umask, as
    ``open(path, "w")`` does (0644 under the usual 022)."""
    from airship_gym.util import io as io_mod

    monkeypatch.setattr(io_mod, "_UMASK", umask)
    old = os.umask(umask)
    try:
        with open(tmp_path / "plain.txt", "w") as f:
            f.write("x")
        atomic_write_text(tmp_path / "atomic.txt", "x")
    finally:
        os.umask(old)
    assert _mode(tmp_path / "plain.txt") == 0o666 & ~umask
    assert _mode(tmp_path / "atomic.txt") == _mode(tmp_path / "plain.txt")


def test_a_failed_write_keeps_the_previous_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "report.md"
    atomic_write_text(target, "complete\n")

    def half_then_fail(tmp):
        with open(tmp, "w") as f:
            f.write("trunc")
        raise RuntimeError("killed mid-write")

    with pytest.raises(RuntimeError, match="killed mid-write"):
        atomic_write(target, half_then_fail)
    assert target.read_text() == "complete\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.md"]


def test_the_temporary_keeps_the_suffix_and_sits_beside_the_target(tmp_path):
    """Some writers (SB3's ``save``) append a suffix to names without one."""
    seen = []

    def record(tmp):
        seen.append(tmp)
        with open(tmp, "w") as f:
            f.write("ok")

    out = atomic_write(tmp_path / "sub" / "model.zip", record)
    assert out == tmp_path / "sub" / "model.zip" and out.read_text() == "ok"
    tmp = os.path.basename(seen[0])
    assert os.path.dirname(seen[0]) == str(tmp_path / "sub")
    assert tmp.startswith(".model.") and tmp.endswith(".zip")
