"""numba cache invalidation across modules (exactness: a changed callee must never run stale).

numba keys a cached function by its own source file; gearfmu stamps every kernel with a
hash of all kernel sources (gearfmu._jit.kernel_source_stamp). Here a copy of the package
is imported in a subprocess, a callee in another module (mesh.dead_zone, called by
models.kernels.mesh5 through mesh_force) is changed, and the cached caller must see it.
"""
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import gearfmu

PROBE = textwrap.dedent("""
    import numpy as np
    from gearfmu.physics.gearpair import kernels as K
    p = np.zeros(K.P_SIZE); p[K.P_B] = 1.0; p[K.P_MODE] = -1; p[K.P_N1] = 1; p[K.P_OMEGA1] = 0.1
    y = np.zeros(10); y[2] = 3.0
    print(K.mesh5(p, 0.0, y, -1)[4])
""")


def _run(tmp):
    out = subprocess.run([sys.executable, "-c", PROBE], cwd=tmp, capture_output=True, text=True,
                         env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(tmp)}, timeout=300)
    assert out.returncode == 0, out.stderr
    return float(out.stdout.split()[-1])


def test_changed_callee_invalidates_cached_caller(tmp_path):
    src = Path(gearfmu.__file__).parent
    shutil.copytree(src, tmp_path / "gearfmu", ignore=shutil.ignore_patterns("__pycache__"))
    assert _run(tmp_path) == 2.0          # k_g f(w) = 1 * (3 - 1), cache written
    assert _run(tmp_path) == 2.0          # from cache
    mesh = tmp_path / "gearfmu" / "physics" / "mesh.py"
    mesh.write_text(mesh.read_text().replace("        return w - b\n", "        return 2.0 * (w - b)\n", 1))
    assert _run(tmp_path) == 4.0          # the cached mesh5 was recompiled


UNWRITABLE = textwrap.dedent("""
    import resource, warnings
    from gearfmu._jit import jit
    resource.setrlimit(resource.RLIMIT_FSIZE, (2048, 2048))    # after the imports

    @jit
    def f(x):
        return x + 1.5

    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        print(f(1.0), f(2.0))
    for x in w:
        print(type(x.message).__name__ + ":", x.message)
""")


def test_a_cache_that_cannot_be_written_costs_only_a_warning(tmp_path):
    """A file-size limit of 2 KiB (a full disk behaves the same: EFBIG / ENOSPC on write)
    makes numba's write of the compiled kernel fail. Without the guard of gearfmu._jit that
    OSError ended the call ("File too large", no file named); now the kernel runs (the sums
    are exact) and one CacheWarning names the cache folder and the reason."""
    (tmp_path / "k.py").write_text(UNWRITABLE)
    out = subprocess.run([sys.executable, "k.py"], cwd=tmp_path, capture_output=True,
                         text=True, timeout=300,
                         env={"PATH": "/usr/bin:/bin", "NUMBA_CACHE_DIR": str(tmp_path / "c"),
                              "PYTHONDONTWRITEBYTECODE": "1",      # no .pyc cut at 2 KiB
                              "PYTHONPATH": str(Path(gearfmu.__file__).parent.parent)})
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0] == "2.5 3.5"
    assert len(lines) == 2 and lines[1].startswith("CacheWarning: numba's kernel cache in "
                                                   f"{tmp_path / 'c'}")
    assert lines[1].endswith("(File too large); kernels compile in memory and the run goes on")
