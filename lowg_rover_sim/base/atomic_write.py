"""Write-then-rename: a file or a directory appears whole under its name, or not at all.

Every file the project writes for a reader (run files, genome files, videos, figures,
bags) is written beside its target under a hidden temporary name
(``.<name>.<random><suffix>``), made durable, then renamed onto the target with
``os.replace``: a reader, a crash or a full disk leaves the old version or the new one,
never a half-written file, and a failed write leaves no temporary file behind.

- :class:`AtomicFile`: a temporary file beside the target; write it by name (``np.savez``,
  imageio, ffmpeg), then :meth:`~AtomicFile.commit` or :meth:`~AtomicFile.discard`; as a
  context manager it commits on a normal exit and discards on an exception.
- :func:`atomic_open`: the same, yielding an open handle.
- :func:`atomic_directory`: a directory built in a staging directory beside the target and
  swapped in whole (rosbag2 bags).

A committed file has the user's usual permissions, ``0666 & ~umask`` (``mkstemp`` makes
``0600``; results are for sharing). No MuJoCo, no ROS: the controller uses it too.
"""
import contextlib
import os
from pathlib import Path
import shutil
import tempfile


def current_umask() -> int:
    """This process's umask, read without changing it where Linux says it
    (``/proc/self/status``: setting and restoring it races with other threads)."""
    try:
        with open('/proc/self/status', encoding='ascii') as status:
            for line in status:
                if line.startswith('Umask:'):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def fsync_path(path) -> None:
    """Flush the file at ``path`` to the disk (an OSError, e.g. ENOSPC, is raised)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def sync_directory(path) -> None:
    """Make the renames in directory ``path`` durable; not possible everywhere (ignored)."""
    try:
        fsync_path(path)
    except OSError:
        pass


class AtomicFile:
    """A temporary file beside ``target`` that becomes ``target`` on :meth:`commit`.

    The file ``path`` is created empty (its name is reserved) in ``target``'s directory,
    which must exist; ``suffix`` keeps an extension that a writer reads the format from.
    ``fsync``: flush the data before the rename. ``sync_dir``: flush the directory after
    it. ``overwrite=False``: never replace a ``target`` that exists by the commit
    (FileExistsError, the temporary file removed). The context manager yields the
    AtomicFile, commits on a normal exit and discards on any exception.
    """

    def __init__(self, target, *, suffix: str = '.tmp', fsync: bool = True,
                 sync_dir: bool = False, overwrite: bool = True):
        self.target = Path(target)
        self.fsync, self.sync_dir, self.overwrite = fsync, sync_dir, overwrite
        fd, name = tempfile.mkstemp(prefix=f'.{self.target.name}.', suffix=suffix,
                                    dir=self.target.parent)
        os.close(fd)
        self.path = Path(name)
        self.done = False

    def commit(self) -> Path:
        """Put the temporary file in place of ``target`` (see the class); ``target``."""
        try:
            if self.fsync:
                fsync_path(self.path)
            os.chmod(self.path, 0o666 & ~current_umask())
            if self.overwrite:
                os.replace(self.path, self.target)
            else:
                self._publish_without_clobbering()
        except BaseException:
            self.discard()
            raise
        self.done = True
        if self.sync_dir:
            sync_directory(self.target.parent)
        return self.target

    def _publish_without_clobbering(self) -> None:
        try:  # a hard link fails where the name is taken
            os.link(self.path, self.target)
        except FileExistsError:
            raise
        except OSError:  # no hard links on this file system: check, then rename
            if self.target.exists() or self.target.is_symlink():
                raise FileExistsError(f'{self.target} exists') from None
            os.replace(self.path, self.target)
            return
        self.path.unlink(missing_ok=True)

    def discard(self) -> None:
        """Remove the temporary file (the target is left as it was)."""
        self.done = True
        self.path.unlink(missing_ok=True)

    def __enter__(self) -> 'AtomicFile':
        return self

    def __exit__(self, kind, error, traceback) -> None:
        if self.done:
            return
        if kind is None:
            self.commit()
        else:
            self.discard()


@contextlib.contextmanager
def atomic_open(target, mode: str = 'wb', *, encoding: str | None = None, **options):
    """``with atomic_open(path) as handle:`` write ``handle``; on a normal exit the file
    replaces ``path`` (:class:`AtomicFile`'s ``options``), on an exception it is removed."""
    with AtomicFile(target, **options) as staged:
        with open(staged.path, mode, encoding=encoding) as handle:
            yield handle


@contextlib.contextmanager
def atomic_directory(target, *, before_replace=None):
    """``with atomic_directory(out) as path:`` build a directory at ``path`` (absent when
    the block starts, in a staging directory ``.<name>.<random>.tmp`` beside ``out``).

    On a normal exit every file in it and the directory itself are flushed; where
    something is at ``out`` by then, ``before_replace()`` is called (it may raise to keep
    it) and it is moved into the staging directory; the new directory is renamed onto
    ``out`` and the parent directory flushed. The staging directory (holding the old
    ``out``, or what the block left) is removed in every case.
    """
    target = Path(target)
    staging = Path(tempfile.mkdtemp(dir=target.parent, prefix=f'.{target.name}.',
                                    suffix='.tmp'))
    try:
        built = staging / target.name
        yield built
        for root, _, files in os.walk(built):
            for name in files:
                fsync_path(os.path.join(root, name))
        sync_directory(built)
        if target.exists() or target.is_symlink():
            if before_replace is not None:
                before_replace()
            os.replace(target, staging / '.replaced')
        os.replace(built, target)
        sync_directory(target.parent)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
