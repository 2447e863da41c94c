"""exo_rmrctc: RMRCTC for a 7-DOF lower-limb exoskeleton (model, controllers, ROS 2 graph).

Importing the package first points numba's on-disk cache at a folder keyed on the package's
sources (configure_numba_cache), before any module decorates a kernel.
"""
import hashlib
import os
import re
import shutil
import stat
import sys
import tempfile
import warnings

__version__ = '0.1.0'

_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))
NUMBA_CACHE_KEEP = 4
_HASH = re.compile(r'[0-9a-f]{16}')
_PREFIX = 'exo_rmrctc-'


def numba_source_hash(package_dir=_PACKAGE_DIR):
    """16 hex digits of the SHA-256 over every .py file under package_dir (relative path and
    content, in sorted path order)."""
    files = []
    for root, dirs, names in os.walk(package_dir):
        dirs[:] = [d for d in dirs if d != '__pycache__' and not d.startswith('.')]
        files += [os.path.join(root, n) for n in names if n.endswith('.py')]
    digest = hashlib.sha256()
    for rel, path in sorted((os.path.relpath(p, package_dir).replace(os.sep, '/'), p)
                            for p in files):
        with open(path, 'rb') as f:
            data = f.read()
        # The lengths make the stream unambiguous: no two trees hash the same bytes.
        digest.update(f'{rel}\0{len(data)}\0'.encode())
        digest.update(data)
    return digest.hexdigest()[:16]


def _is_ours(path):
    """The layout in which the package made path (user, default), or None: not its."""
    name = os.path.basename(path)
    if name.startswith(_PREFIX) and _HASH.fullmatch(name[len(_PREFIX):]):
        return 'user'
    parent = os.path.dirname(path)
    if (_HASH.fullmatch(name) and os.path.basename(parent) == 'numba'
            and os.path.basename(os.path.dirname(parent)).startswith('exo_rmrctc')):
        return 'default'
    return None


def numba_cache_candidates(digest, environ):
    """The folders to try, best first, as (parent, name): every hash folder of the package sits
    in parent, so parent is where older ones are pruned."""
    user = environ.get('NUMBA_CACHE_DIR', '')
    layout = _is_ours(user) if user else None
    if layout == 'user':
        # Set by the package in an ancestor process: the user's folder is its parent.
        user = os.path.dirname(user)
    elif layout == 'default':
        user = ''
    if user:
        first = (user, _PREFIX + digest)
    else:
        home = environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache')
        first = (os.path.join(home, 'exo_rmrctc', 'numba'), digest)
    uid = os.getuid() if hasattr(os, 'getuid') else 0
    temp = os.path.join(tempfile.gettempdir(), f'exo_rmrctc-{uid}')
    return [first, (os.path.join(temp, 'numba'), digest)]


def _private(folder):
    """Create folder for this user alone; False if it exists as anything else (a link, another
    user's, writable by others)."""
    os.makedirs(folder, mode=0o700, exist_ok=True)
    st = os.lstat(folder)
    own = not hasattr(os, 'getuid') or st.st_uid == os.getuid()
    return own and stat.S_ISDIR(st.st_mode) and not st.st_mode & 0o022


def _usable(parent, name, temp):
    path = os.path.join(parent, name)
    try:
        if temp and not _private(os.path.dirname(parent)):
            return False
        os.makedirs(path, exist_ok=True)
        # The same check numba makes before it uses a folder.
        tempfile.TemporaryFile(dir=path).close()
        os.utime(path)
    except OSError:
        return False
    return True


def prune_numba_caches(parent, name, keep=NUMBA_CACHE_KEEP):
    """Remove the package's hash folders in parent but the keep most recently used (name, the
    current one, among them)."""
    prefix = _PREFIX if name.startswith(_PREFIX) else ''
    folders = []
    try:
        entries = list(os.scandir(parent))
    except OSError:
        return
    for e in entries:
        if e.name == name or not e.name.startswith(prefix) \
                or not _HASH.fullmatch(e.name[len(prefix):]):
            continue
        try:
            if e.is_dir(follow_symlinks=False):
                folders.append((e.stat().st_mtime, e.path))
        except OSError:
            continue
    for _, path in sorted(folders, reverse=True)[keep - 1:]:
        shutil.rmtree(path, ignore_errors=True)


def configure_numba_cache(environ=os.environ):
    """Point numba's cache at this source tree's folder; returns it (None: numba's default).

    Numba keys a cached kernel on its own source file only (path, modification time, size). A
    kernel that calls a function of another file (the reference model's tick calls
    rigid_body.inverse_dynamics) holds the callee compiled in, so after an edit of the callee's
    file a fresh process would still load the caller with the old callee. This hashes every .py
    file under exo_rmrctc/ (content, sorted by relative path) and points numba's cache at a
    folder of that hash: any edit of the package starts from an empty folder, and going back to
    earlier sources finds their folder again. The package calls it as it is imported, so before
    any kernel module is (numba picks a kernel's folder as the kernel is decorated).

    Where the folder is:
    - $NUMBA_CACHE_DIR/exo_rmrctc-<hash>, if the user set NUMBA_CACHE_DIR;
    - else $XDG_CACHE_HOME/exo_rmrctc/numba/<hash> (XDG_CACHE_HOME defaults to ~/.cache);
    - if that cannot be made or written (a read-only home),
      <tempdir>/exo_rmrctc-<uid>/numba/<hash>, under a folder only this user may write, since
      numba's cache files are pickles it executes;
    - if neither can be, numba's default stays (keyed per file, so stale kernels again) and a
      warning says so.

    The folder goes into environ['NUMBA_CACHE_DIR'] as well as numba's config, so that a fork
    pool (which keeps the parent's modules and config) and a child process agree with the
    parent. A child that imports the package recognises the folder as one of the package's, not
    the user's setting, and takes the hash again from the sources it loads: the same hash for the
    same files, and the right folder if they changed since the parent started.

    Only the NUMBA_CACHE_KEEP most recently used hash folders are kept; older ones are removed.

    One window stays open: a kernel module first imported after the hash was taken, from a file
    edited in between, is compiled into the earlier hash's folder. The package's processes
    import their kernels as they start.
    """
    digest = numba_source_hash()
    tried = numba_cache_candidates(digest, environ)
    for i, (parent, name) in enumerate(tried):
        if _usable(parent, name, temp=i > 0):
            break
    else:
        folders = [os.path.join(*t) for t in tried]
        warnings.warn('the numba cache folder must be writable: numba keeps its per-file cache, '
                      f'which may load a stale kernel (folders: {folders})', stacklevel=2)
        return None
    path = os.path.join(parent, name)
    environ['NUMBA_CACHE_DIR'] = path
    config = sys.modules.get('numba.core.config')
    if config is not None:
        # Already imported (by the user's code), numba has read the environment: its config is
        # what a kernel's folder is taken from, as the kernel is decorated.
        config.CACHE_DIR = path
    prune_numba_caches(parent, name)
    return path


NUMBA_CACHE_DIR = configure_numba_cache()
