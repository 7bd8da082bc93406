"""Write-then-rename (lowg_rover_sim.base.atomic_write): the target holds the old or the new
contents, never a part; a failure leaves no temporary file; the mode is 0666 & ~umask."""
import errno
import os
import stat

import pytest

from lowg_rover_sim.base.atomic_write import (
    atomic_directory,
    atomic_open,
    AtomicFile,
    current_umask,
)


def mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.fixture
def umask_027():
    previous = os.umask(0o027)
    yield
    os.umask(previous)


def test_open_writes_then_renames_with_the_users_mode(tmp_path, umask_027):
    target = tmp_path / 'a.bin'
    target.write_bytes(b'old')
    with atomic_open(target) as handle:
        handle.write(b'new')
        assert target.read_bytes() == b'old'  # nothing shows before the rename
        [staged] = [p for p in tmp_path.iterdir() if p != target]
        assert staged.name.startswith('.a.bin.') and staged.name.endswith('.tmp')
    assert target.read_bytes() == b'new'
    assert mode(target) == 0o640 and current_umask() == 0o027
    assert sorted(p.name for p in tmp_path.iterdir()) == ['a.bin']


def test_text_mode(tmp_path):
    with atomic_open(tmp_path / 'a.txt', 'w', encoding='utf-8') as handle:
        handle.write('héllo')
    assert (tmp_path / 'a.txt').read_text(encoding='utf-8') == 'héllo'


def test_an_error_in_the_block_keeps_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / 'a.bin'
    target.write_bytes(b'old')
    with pytest.raises(RuntimeError):
        with atomic_open(target) as handle:
            handle.write(b'half')
            raise RuntimeError('stop')
    assert target.read_bytes() == b'old'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['a.bin']


def test_a_failing_fsync_keeps_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    target = tmp_path / 'a.bin'
    target.write_bytes(b'old')

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, 'fsync', full)
    with pytest.raises(OSError, match='No space left'):
        with atomic_open(target) as handle:
            handle.write(b'new')
    monkeypatch.undo()
    assert target.read_bytes() == b'old'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['a.bin']


def test_a_file_written_by_name_keeps_its_suffix(tmp_path):
    with AtomicFile(tmp_path / 'v.gif', suffix='.gif', fsync=False) as staged:
        assert staged.path.suffix == '.gif' and staged.path.parent == tmp_path
        staged.path.write_bytes(b'GIF89a')
    assert (tmp_path / 'v.gif').read_bytes() == b'GIF89a'


def test_no_overwrite_refuses_a_target_that_appeared(tmp_path):
    target = tmp_path / 'v.mp4'
    staged = AtomicFile(target, overwrite=False)
    staged.path.write_bytes(b'new')
    target.write_bytes(b'someone else')
    with pytest.raises(FileExistsError):
        staged.commit()
    assert target.read_bytes() == b'someone else'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['v.mp4']
    fresh = AtomicFile(tmp_path / 'w.mp4', overwrite=False)
    fresh.path.write_bytes(b'new')
    assert fresh.commit().read_bytes() == b'new'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['v.mp4', 'w.mp4']


def test_discard_leaves_the_target(tmp_path):
    staged = AtomicFile(tmp_path / 'a')
    staged.discard()
    assert not list(tmp_path.iterdir())


def test_a_directory_is_swapped_in_whole(tmp_path):
    out = tmp_path / 'bag'
    with atomic_directory(out) as built:
        assert not built.exists() and built.name == 'bag'
        built.mkdir()
        (built / 'metadata.yaml').write_text('new')
        assert not out.exists()
    assert (out / 'metadata.yaml').read_text() == 'new'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bag']
    checked = []
    with atomic_directory(out, before_replace=lambda: checked.append(True)) as built:
        built.mkdir()
        (built / 'metadata.yaml').write_text('newer')
    assert checked == [True] and (out / 'metadata.yaml').read_text() == 'newer'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bag']


def test_a_refused_directory_swap_keeps_the_old_one_and_no_staging(tmp_path):
    out = tmp_path / 'bag'
    out.mkdir()
    (out / 'keep').write_text('old')

    def refuse():
        raise ValueError('not a bag')

    with pytest.raises(ValueError):
        with atomic_directory(out, before_replace=refuse) as built:
            built.mkdir()
    assert (out / 'keep').read_text() == 'old'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bag']
