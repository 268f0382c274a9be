"""The Dask executor's embedded cluster.  The pipeline runs on Dask (a real ``dask scheduler``
with two ``dask worker`` processes and a worker killed mid-task; the client killed with its
embedded workers alive) are in test_processes.py, beside the undisturbed serial run they are
compared with byte for byte; the rest of the suite runs serially (tests/conftest.py says why).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from synpipe.errors import ConfigError


def test_embedded_cluster_listens_on_localhost_only(tmp_path: Path) -> None:
    """Scheduler, nannies and workers bind 127.0.0.1 and no dashboard is served; a worker that
    cannot read the raw folder is named in the error."""
    import psutil
    from rich.console import Console

    from synpipe.engine.executor import DaskExecutor

    ex = DaskExecutor(Console(), jobs=2)
    try:
        pids = {os.getpid(), *(p.pid for p in psutil.Process().children(recursive=True))}
        listening = [c for c in psutil.net_connections(kind="inet")
                     if c.status == psutil.CONN_LISTEN and c.pid in pids]
        assert len(listening) >= 3  # the scheduler and two workers at least
        assert {c.laddr.ip for c in listening} == {"127.0.0.1"}, listening
        assert not [c for c in listening if c.laddr.port == 8787]  # no dashboard
        # the scheduler's HTTP server (Dask always starts one) answers nothing
        import urllib.error
        import urllib.request

        port = ex.cluster.scheduler.http_server.port
        for path in ("/", "/health", "/status", "/metrics", "/info/main/workers.html"):
            with pytest.raises(urllib.error.HTTPError, match="404"):
                urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=10)
        assert ex.workers == 2
        with pytest.raises(ConfigError, match=r"^worker tcp://127\.0\.0\.1:\d+: cannot read the raw "
                                              r"folder /nonexistent/raw \(and 1 more worker\(s\)\)"):
            ex._check([Path("/nonexistent/raw")], tmp_path / "cache")
        ex._check([tmp_path], tmp_path / "cache")  # both can
    finally:
        ex.close()
