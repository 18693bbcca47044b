"""Test set-up shared by every area: offscreen MuJoCo, Ctrl-C for the commands tests start, the
longest files first, and the path to ../shared."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

# Offscreen rendering needs its GL backend chosen before mujoco is first imported.
os.environ.setdefault("MUJOCO_GL", "egl")

# Tests press Ctrl-C (SIGINT) on the commands they start, as a user would. A shell without job
# control that starts the suite in the background (`make test &` in a script) makes SIGINT
# ignored, and an ignored signal stays ignored in every child: those commands never saw it.
# With a handler here, the children start with the default (Python's KeyboardInterrupt).
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """``../shared`` when present; tests that need it are skipped (with a message) otherwise."""
    path = Path(os.environ.get("NARROB_SHARED_DIR", REPO.parent / "shared"))
    if not path.is_dir():
        pytest.skip(f"../shared is not beside this checkout ({path}); this test reads its real data")
    return path


# The test files that take longest (seconds in one process on a quiet 2-core machine,
# measured 2026-12-16), longest first. `make test` runs the suite on two processes, a file at
# a time (pytest-xdist's loadfile, a file's module fixtures are built once); handing out the
# long files first lets both processes finish together instead of one waiting on a long
# file that came last. The order changes only how long the suite takes, never what it checks;
# files not listed follow in their usual order.
SLOW_FIRST = (
    "dialogue/test_scripts.py",        # 52 s: stories told to the end on MuJoCo
    "robot/test_naoqi_sim.py",         # 41 s: the NAOqi simulator over libqi
    "tui/test_app.py",                 # 38 s: stories on the wall clock
    "test_reliability.py",             # 36 s: one narrob process per case
    "narrate/test_batch.py",           # 34 s: worker processes, a Dask cluster
    "service/test_api.py",             # 29 s: real servers, two agents on the wall clock
    "gestures/test_hand.py",           # 21 s
    "test_packaging.py",               # 19 s: a wheel built and installed
    "ontology/test_persistence.py",    # 17 s
    "service/test_page.py",            # 17 s: a real Chromium
    "service/test_cli.py",             # 15 s
    "dialogue/test_agent_story.py",    # 14 s
    "narrate/test_sequencer.py",       # 12 s
    "dialogue/test_agent_processes.py",  # 11 s
    "ontology/test_reasoner.py",       # 11 s: HermiT on Java
    "test_cli.py",                     # 8 s
    "robot/test_follow.py",            # 8 s
    "dialogue/test_actions.py",        # 6 s
)


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(SLOW_FIRST)}
    tests_dir = Path(__file__).resolve().parent

    def order(item) -> int:
        try:
            name = Path(str(item.path)).resolve().relative_to(tests_dir).as_posix()
        except ValueError:
            return len(rank)
        return rank.get(name, len(rank))

    items.sort(key=order)  # stable: the order inside a file is kept
