"""The Ray sweep against the `tdfalcon` command, with real Ray: in local mode, on a loopback
cluster of two nodes started and stopped here, and with a worker killed mid-task."""

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")
pd = pytest.importorskip("pandas")

import tdfalcon  # noqa: E402
from tdfalcon.sweep import grid, sweep  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
CLI = Path(os.environ.get("TDFALCON_BIN", ROOT / "target" / "release" / "tdfalcon"))

# A cell away from the defaults, so the preset + overrides path is exercised.
CELL_TOML = """preset = "paper"

[agent]
state = { vigilance = 0.3 }

[experiment]
schemes = ["AV", "P1-AV"]
runs = 2
trials = 200
seed = 7
"""


@pytest.fixture(scope="module")
def cli_report(tmp_path_factory):
    """`tdfalcon experiment --config CELL` (its own thread pool), once."""
    if not CLI.exists():
        pytest.skip(f"no tdfalcon binary at {CLI} (cargo build --release -p tdfalcon-cli)")
    folder = tmp_path_factory.mktemp("cli")
    config = folder / "cell.toml"
    config.write_text(CELL_TOML)
    out = folder / "out"
    subprocess.run([str(CLI), "experiment", "--config", str(config), "--out", str(out),
                    "--quiet"], check=True, capture_output=True)
    return out


@pytest.fixture(scope="module")
def local_ray():
    """Ray in local mode with this machine's 2 CPUs, as `sweep` starts it by default."""
    ray.shutdown()
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_local_sweep_matches_the_command_byte_for_byte(local_ray, cli_report, tmp_path):
    result = sweep({"cell": CELL_TOML}, out=tmp_path, progress=False)
    assert result.workers == 2
    assert result.curves_csv("cell") == (cli_report / "curves.csv").read_text()
    assert result.summary_csv("cell") == (cli_report / "summary.csv").read_text()
    for name in ["curves.csv", "summary.csv", "success.svg", "steps.svg", "nodes.svg"]:
        assert (tmp_path / "cell" / name).read_bytes() == (cli_report / name).read_bytes(), name
    report = (tmp_path / "cell" / "report.md").read_text()
    assert "vigilance = 0.3" in report and 'preset = "paper"' in report
    # The table: curves.csv's columns plus the cell, one row per (scheme, run, checkpoint).
    curves = result.curves
    assert list(curves.columns) == ["cell", "scheme", "run", "trial", "success_rate",
                                    "normalized_step", "nodes"]
    cli_curves = pd.read_csv(cli_report / "curves.csv")
    pd.testing.assert_frame_equal(curves.drop(columns="cell"), cli_curves)
    assert list(result.summary.columns)[:3] == ["cell", "scheme", "trial"]


def test_same_runs_from_a_dict_config_and_overrides(local_ray, cli_report):
    """A dict config and the sweep's keyword settings give the same runs as the TOML text."""
    cells = grid({"preset": "paper", "experiment": {"seed": 7}},
                 **{"agent.state.vigilance": [0.3, 0.5]})
    assert list(cells) == ["agent.state.vigilance=0.3", "agent.state.vigilance=0.5"]
    result = sweep(cells, schemes=["AV", "P1-AV"], runs=2, trials=200, progress=False)
    assert result.curves_csv("agent.state.vigilance=0.3") == (cli_report / "curves.csv").read_text()
    assert result.curves_csv("agent.state.vigilance=0.5") != (cli_report / "curves.csv").read_text()


def test_bad_cells_fail_before_any_task(local_ray):
    with pytest.raises(ValueError, match=r"cell bad: .*unknown scheme `XX`"):
        sweep({"bad": {"experiment": {"schemes": ["XX"]}}}, progress=False)
    with pytest.raises(ValueError, match=r"cell typo: .*vigilanc"):
        sweep({"typo": {"agent": {"state": {"vigilanc": 0.2}}}}, progress=False)
    # A dict whose keys are all config keys is one config; any other dict names its cells.
    with pytest.raises(ValueError, match=r"cell cell: .*unknown scheme `XX`"):
        sweep({"preset": "paper", "experiment": {"schemes": ["XX"]}}, progress=False)
    with pytest.raises(ValueError, match=r"cell rules: .*unknown scheme `YY`"):
        sweep({"rules": {"experiment": {"schemes": ["YY"]}}, "other": {}}, progress=False)


def test_a_killed_worker_costs_no_result(local_ray, cli_report, sweep_with_a_killed_worker):
    """The first attempt of AV run 1 writes its worker's pid and sleeps; the test kills that
    worker; Ray runs the task again and the sweep returns every run, unchanged."""
    result = sweep_with_a_killed_worker(
        lambda scheme, run: (scheme, run) == ("AV", 0),
        lambda hook: sweep({"cell": CELL_TOML}, before_run=hook, max_retries=2, progress=False),
    )
    assert result.curves_csv("cell") == (cli_report / "curves.csv").read_text()


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def ray_node(*args):
    """`ray start --block ...` as our own process group, so that only it is stopped."""
    ports = ["--dashboard-agent-listen-port", str(free_port()),
             "--dashboard-agent-grpc-port", str(free_port()),
             "--metrics-export-port", str(free_port()),
             "--runtime-env-agent-port", str(free_port())]
    ray_cli = os.path.join(os.path.dirname(sys.executable), "ray")
    return subprocess.Popen([ray_cli, "start", "--block", "--node-ip-address", "127.0.0.1",
                             "--disable-usage-stats", *ports, *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)


def stop(node):
    """SIGTERM to the node's process group, SIGKILL after 5 s (a head node with `--block`
    often takes 30 s or more to wind down on SIGTERM)."""
    if node.poll() is None:
        os.killpg(node.pid, signal.SIGTERM)
        try:
            node.wait(timeout=5)
        except subprocess.TimeoutExpired:
            os.killpg(node.pid, signal.SIGKILL)
            node.wait()


def test_loopback_cluster_gives_the_same_runs(cli_report, tmp_path):
    """A head (1 CPU) and a worker node (2 CPUs) on 127.0.0.1: 3 workers on 2 nodes, the same
    bytes as the command and as local mode."""
    ray.shutdown()
    port = free_port()
    address = f"127.0.0.1:{port}"
    head = ray_node("--head", "--port", str(port), "--num-cpus", "1",
                    "--include-dashboard", "false", "--ray-client-server-port", str(free_port()))
    worker = None
    try:
        deadline = time.monotonic() + 90
        ray_cli = os.path.join(os.path.dirname(sys.executable), "ray")
        while subprocess.run([ray_cli, "status", "--address", address],
                             capture_output=True).returncode != 0:
            assert head.poll() is None, "the head node exited"
            assert time.monotonic() < deadline, "the head node did not come up"
            time.sleep(1)
        worker = ray_node("--address", address, "--num-cpus", "2")
        ray.init(address=address, log_to_driver=False)
        while ray.cluster_resources().get("CPU", 0) < 3:
            assert worker.poll() is None, "the worker node exited"
            assert time.monotonic() < deadline, "the worker node did not join"
            time.sleep(0.5)
        assert len([n for n in ray.nodes() if n["Alive"]]) == 2
        result = sweep({"cell": CELL_TOML}, address=address, progress=False)
        assert result.workers == 3
        assert result.curves_csv("cell") == (cli_report / "curves.csv").read_text()
    finally:
        ray.shutdown()
        if worker is not None:
            stop(worker)
        stop(head)
        forget_cluster(port)


def forget_cluster(port):
    """Stopping the nodes by their process group (not `ray stop`, which stops every Ray of
    this machine) leaves the head's address in Ray's "current cluster" file, which a later
    bare `ray.init()` would try to join: remove it when it still names our head."""
    from ray._common.utils import get_default_ray_temp_dir

    path = Path(get_default_ray_temp_dir()) / "ray_current_cluster"
    try:
        if path.read_text().strip().endswith(f":{port}"):
            path.unlink()
    except FileNotFoundError:
        pass
