"""``paintplan batch --scheduler`` on a cluster that shares nothing with the client (issue 23,
section 5): workers in another working directory plan what the client reads and the client
writes what they planned; no worker, a wrong address or the dashboard's URL fail at once
in one line and leave nothing behind. Each test failed on the code before the fix."""

from __future__ import annotations

import json
import os
import socket
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from planner.batch import items_for, run_batch
from planner.check import validate_files
from planner.cli.main import main
from planner.cluster import ClusterError, read_input
from planner.job import PlanJob
from robot.cell import default_cell
from tests.planner.cli.test_cli_plan import small_strokes

distributed = pytest.importorskip("dask.distributed")


@pytest.fixture(scope="module")
def elsewhere(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Path]]:
    """A LocalCluster of one worker process whose working directory is an empty folder
    of its own: (scheduler address, that folder)."""
    cwd = tmp_path_factory.mktemp("worker-cwd")
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster, distributed.Client(cluster) as client:  # fmt: skip
        client.run(os.chdir, str(cwd))
        assert set(client.run(os.getcwd).values()) == {str(cwd)}
        yield cluster.scheduler_address, cwd


def test_relative_paths_plan_on_workers_in_another_directory(
    elsewhere: tuple[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    address, worker_cwd = elsewhere
    monkeypatch.chdir(tmp_path)
    small_strokes(Path("a.json"))
    Path("c.png").write_bytes(b"not a picture")
    items = items_for(["a.json", "c.png", "gone.png"], Path("out"))
    heard: list[str] = []
    doc = run_batch(items, PlanJob(None, Path("out"), default_cell()), Path("out"),
                    scheduler=address, notify=heard.append)  # fmt: skip
    status = {k: v["status"] for k, v in doc["inputs"].items()}
    assert status == {"a.json": "ok", "c.png": "error", "gone.png": "error"}, doc
    assert validate_files(Path("out/a")).ok  # written here, by the client
    assert doc["inputs"]["a.json"]["out"] == str(Path("out/a"))
    assert "c.png" in doc["inputs"]["c.png"]["error"]
    assert "paintplan-batch-" not in json.dumps(doc)  # no worker path in any message
    assert doc["inputs"]["gone.png"]["error"] == "gone.png: no such file"
    assert list(worker_cwd.iterdir()) == []  # the worker wrote nothing where it runs
    assert any("planning on 1 Dask workers" in m for m in heard)
    # a rerun resumes from the client's folders
    again = run_batch(items, PlanJob(None, Path("out"), default_cell()), Path("out"),
                      scheduler=address)  # fmt: skip
    assert again["inputs"]["a.json"].get("resumed") is True


def test_a_scheduler_without_workers_says_so_and_gives_up(tmp_path: Path) -> None:
    heard: list[str] = []
    with distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=":0") as c:
        out = tmp_path / "new" / "out"
        with pytest.raises(ClusterError, match="no workers after 1 s"):
            run_batch(items_for([str(small_strokes(tmp_path / "a.json"))], out),
                      PlanJob(None, out, default_cell()), out, scheduler=c.scheduler_address,
                      wait_workers=1.0, notify=heard.append)  # fmt: skip
    assert any("waiting for Dask workers" in m and "0 connected" in m for m in heard), heard
    assert not (tmp_path / "new").exists()  # no empty batch.json, no folders


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])  # closed again when the block ends


def test_a_wrong_address_fails_at_once_and_leaves_nothing(tmp_path: Path) -> None:
    out = tmp_path / "out"
    with pytest.raises(ClusterError, match="cannot reach the Dask scheduler"):
        run_batch([], PlanJob(None, out, default_cell()), out,
                  scheduler=f"tcp://127.0.0.1:{_closed_port()}")  # fmt: skip
    assert not out.exists()


@pytest.mark.parametrize(
    ("address", "says"),
    [("http://127.0.0.1:8786", "dashboard"), ("tcp://nohost", "HOST:PORT")],
)
def test_a_bad_address_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], address: str, says: str
) -> None:
    src = small_strokes(tmp_path / "a.json")
    code = main(["-q", "batch", str(src), "-o", str(tmp_path / "out"), "--scheduler", address])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("paintplan: error:") and err.count("\n") == 1, err
    assert says in err and not (tmp_path / "out").exists()


def test_inputs_are_read_here_with_a_limit(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "fifo.png")
    big = tmp_path / "big.png"
    big.write_bytes(b"x" * 2048)
    cases: list[tuple[Any, str]] = [
        (tmp_path / "fifo.png", "not a regular file"),
        (tmp_path, "is a directory"),
        (tmp_path / "none.png", "no such file"),
    ]
    for path, says in cases:
        with pytest.raises(Exception, match=says):
            read_input(path)
    with pytest.raises(Exception, match="larger than"):
        read_input(big, limit=1024)
    assert read_input(big) == b"x" * 2048
