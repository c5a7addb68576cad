"""Fault tolerance of the whole stack (issue 10 item 4): each scenario of :mod:`graspcycle.faults`
on a fresh demo stack (lockstep, headless), about two minutes each.

Always asserted (the stack's own fault tolerance): the launcher restarted what was killed and every
service is alive again, the stack answers afterwards, and the library holds exactly the versions
the learner announced (nothing acknowledged lost, no duplicate). That the demonstration after the
fault is also *learned* needs perception and the learner to succeed on it: if they fail there, with
their reason, the test is an expected failure naming it.
"""

from __future__ import annotations

import pytest

from graspcycle.demo import SCIENCE_CAUSES
from graspcycle.faults import SCENARIOS, run_scenario

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("name", SCENARIOS)
def test_the_cycle_survives(name, tmp_path):
    result = run_scenario(name, seed=0, data_dir=tmp_path)
    assert result.recovered, f"{name}: the stack did not recover: {result.error}"
    assert result.consistent, f"{name}: library {result.detail['library']} vs announced {result.detail['announced']}"
    if name.startswith("kill_"):
        assert result.detail["restarts"].get(name.removeprefix("kill_"), 0) >= 1
    if not result.cycle_completed:
        cause = result.error.split(":", 1)[0]
        assert cause in SCIENCE_CAUSES, f"{name}: after the fault the stack itself failed: {result.error}"
        pytest.xfail(f"{name}: recovered, but the demonstration afterwards was not learned: {result.error}")
    assert result.ok
