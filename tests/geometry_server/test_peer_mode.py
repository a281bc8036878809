"""`--mode peer`: a one-shot peer's first query waits for its route to the server, so it is answered."""

from __future__ import annotations

import subprocess

from bus.config import BusOptions
from bus.presence import wait_for_roles
from bus.session import open_session
from geobdi.supervise import geobdi_command
from tests.conftest import ROOT, _env

CELL = "peer"
RUNS = 50
AT_ONCE = 5


def test_fifty_one_shot_peer_queries_to_a_peer_server_all_answer(procs, router) -> None:
    procs.start("geometry", geobdi_command("geometry", *router.flags(CELL), "--mode", "peer"))
    with open_session(BusOptions(cell=CELL, connect=(router.endpoint,))) as s:
        wait_for_roles(s, CELL, [("geometry", "server")], timeout_s=60)
    argv = geobdi_command("query", "canMov", "k1", "curr", "gr1", *router.flags(CELL), "--mode", "peer")
    failures = []
    for _ in range(RUNS // AT_ONCE):
        batch = [subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                                  env=_env(), start_new_session=True) for _ in range(AT_ONCE)]
        for p in batch:
            out, err = p.communicate(timeout=60)
            if p.returncode != 0 or not out.startswith("true"):
                failures.append((p.returncode, err.strip()))
    # Before the route wait, about 4 in 10 (9 in 10 on this machine) said "no geometry server answers".
    assert failures == [], f"{len(failures)} of {RUNS} failed, e.g. {failures[0]}"
