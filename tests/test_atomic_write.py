"""Atomic writes: all or nothing, and the permissions a plain open() would give."""

import os
import stat

import pytest

from warp_nutbolt.io.atomic_write import _UMASK, atomic_file, write_text_atomic


def test_written_file_has_umask_permissions(tmp_path):
    path = tmp_path / "report.json"
    write_text_atomic(path, "{}\n")
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o666 & ~_UMASK
    assert path.read_text() == "{}\n"


def test_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "ckpt.bin"
    path.write_bytes(b"old")
    with pytest.raises(RuntimeError), atomic_file(path, "wb") as f:
        f.write(b"half")
        raise RuntimeError("interrupted")
    assert path.read_bytes() == b"old" and sorted(p.name for p in tmp_path.iterdir()) == ["ckpt.bin"]
