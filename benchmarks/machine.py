"""What a benchmark ran on: the CPU, the BLAS pools and the libraries' versions.

Every benchmark prints and records these beside its numbers, so that a table says which
machine and which software produced it.
"""

from __future__ import annotations

import os
import platform
import subprocess
from importlib import metadata
from typing import Any

BLAS_VARIABLES = ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")
"""Environment variables that change OpenBLAS's kernels (recorded, never changed)."""


def cpu_model() -> str:
    """The CPU's model name as ``lscpu`` prints it (``Model name``), else the platform's."""
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            if line.startswith("Model name:"):
                return line.split(":", 1)[1].strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    return platform.processor() or platform.machine() or "unknown"


def blas_pools() -> list[dict[str, Any]]:
    """The BLAS and OpenMP pools numpy and scipy use (threadpoolctl): API, version,
    threads and the kernels' architecture."""
    from threadpoolctl import threadpool_info

    keys = ("internal_api", "version", "num_threads", "architecture")
    return [{k: pool.get(k) for k in keys} for pool in threadpool_info()]


def blas_report() -> dict[str, Any]:
    """:func:`blas_pools`, the OpenBLAS variables set (or ``unset``) and the CPU count."""
    env = {k: os.environ.get(k, "unset") for k in BLAS_VARIABLES}
    return {"threadpools": blas_pools(), "env": env, "cpus": os.cpu_count()}


def blas_text(report: dict[str, Any]) -> str:
    """One line of :func:`blas_report`: ``openblas 0.3.30 (Haswell, 2 threads); ...``."""
    pools = ", ".join(_pool_text(p) for p in report["threadpools"])
    env = ", ".join(f"{k}={v}" for k, v in report["env"].items())
    return f"{pools}; {env}"


def _pool_text(pool: dict[str, Any]) -> str:
    """``openblas 0.3.30 (Haswell, 2 threads)``; the fields a pool does not report left out."""
    name = " ".join(str(pool[k]) for k in ("internal_api", "version") if pool.get(k))
    detail = [str(pool["architecture"])] if pool.get("architecture") else []
    detail.append(f"{pool.get('num_threads')} threads")
    return f"{name} ({', '.join(detail)})"


def library_versions(dists: tuple[str, ...]) -> dict[str, str | None]:
    """The installed version of each distribution in ``dists`` (None where absent)."""
    versions: dict[str, str | None] = {}
    for dist in dists:
        try:
            versions[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            versions[dist] = None
    return versions
