"""Many sites on hosts of their own (``benchmarks/sites.py``): network namespaces linked by
veth pairs, the central services and each site's router and UAV agents started with the
project's own commands. At the smallest size that shows it: 2 sites x 2 UAVs, site 1 cut
off for 20 s mid-flight, its UAVs flying on by their local fallback, nothing lost once the
link is back, site 2 answered all along, the rApp and the SDL agreeing on every mission; a
study sent with ``--address`` to a Ray head runs on the worker at a site. The harness leaves
no namespace or process behind, a failure included. Nothing about time is asserted."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks.sites import (
    Host,
    SitesConfig,
    Topology,
    remove_stale_namespaces,
    run_ray_study,
    run_sites,
)
from tests.support.loopback import wait_until

pytestmark = pytest.mark.skipif(
    os.geteuid() != 0 or shutil.which("ip") is None,
    reason="network namespaces need root and iproute2",
)


def _namespaces() -> set[str]:
    listed = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    return {line.split()[0] for line in listed.splitlines() if line.split()}


def test_the_harness_removes_what_it_made_even_when_the_test_fails(tmp_path: Path) -> None:
    with pytest.raises(RuntimeError, match="a failing test"), Topology(2, tmp_path) as topology:
        made = {topology.central.ns, *(s.ns for s in topology.sites)}
        assert made <= _namespaces()
        server = [sys.executable, "-m", "http.server", "9000", "--bind", "0.0.0.0"]
        listening = topology.sites[0].spawn("server", server, {})
        target = (topology.sites[0].address, 9000)
        assert wait_until(lambda: _reaches(topology.sites[1], *target))  # through central
        assert _reaches(topology.central, *target)
        topology.cut(1)
        assert not _reaches(topology.sites[1], *target)  # cut off
        topology.mend(1)
        assert wait_until(lambda: _reaches(topology.sites[1], *target))
        raise RuntimeError("a failing test")
    assert not made & _namespaces()
    assert listening.popen.poll() is not None


def _reaches(host: Host, address: str, port: int) -> bool:
    """Whether a TCP connection from ``host`` to ``address:port`` opens within 1 s."""
    connect = f"import socket; socket.create_connection(({address!r}, {port}), timeout=1)"
    return host.run([sys.executable, "-c", connect]).returncode == 0


def test_namespaces_left_by_a_killed_run_are_removed_by_the_next() -> None:
    stale = "uo4000001-c"  # no such pid: its run is gone
    subprocess.run(["ip", "netns", "add", stale], check=True)
    try:
        assert stale in remove_stale_namespaces()
        assert stale not in _namespaces()
    finally:
        subprocess.run(["ip", "netns", "del", stale], capture_output=True)


@pytest.mark.slow
def test_two_sites_one_cut_off_for_20_s_lose_nothing(tmp_path: Path) -> None:
    config = SitesConfig(sites=2, uavs_per_site=2, cuts_s=(20.0,), calm_s=10.0, probe_s=3.0)
    report = run_sites(config, tmp_path)
    print(json.dumps({k: report[k] for k in ("checks", "by_site", "cuts", "latency")}, indent=1))
    context = json.dumps(
        {k: report[k] for k in ("checks", "missions", "by_site", "cuts", "disagreements")},
        indent=1,
    )
    for site in ("site-1", "site-2"):
        figures = report["by_site"][site]
        assert figures["missions"].get("completed", 0) > 0, context
        assert figures["telemetry_stored"] == figures["telemetry_sent"] > 0, context
        assert figures["telemetry_duplicated"] == 0, context
    assert report["fallback_site_1"]["fallback_while_cut"] > 0, context
    assert report["cuts"][0]["flying_when_cut"], context
    assert report["cuts"][0]["site_1_seen_again_after_s"] is not None, context
    (while_cut,) = report["latency"]["other_sites_while_cut"]
    assert while_cut["site-2"]["errors"] == {} and while_cut["site-2"]["answered"] > 0, context
    for host in ("central", "site-1", "site-2"):
        assert report["latency"]["idle"][host]["errors"] == {}, context
    assert report["missions"]["stuck"] == [] and report["disagreements"] == [], context
    assert report["dead_parts"] == [], context
    assert report["ok"], context


@pytest.mark.slow
def test_a_study_sent_to_the_head_runs_on_the_worker_at_a_site(tmp_path: Path) -> None:
    with Topology(1, tmp_path) as topology:
        ray = run_ray_study(topology, tmp_path / "ray")
    print(json.dumps(ray, indent=1))
    assert ray["cluster_status"] == 0 and ray["local_status"] == 0, ray
    assert {"env2-scratch-seed0", "env2-planning-seed0"} <= set(ray["task_names"]), ray
    assert ray["runs_equal"], ray["runs_differing"]
