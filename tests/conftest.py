import numpy as np
import pytest

import hsi_sim  # noqa: F401  (GL backend before mujoco)
from hsi_sim.humanoid.model import Humanoid


@pytest.fixture(scope="session")
def humanoid() -> Humanoid:
    return Humanoid()


@pytest.fixture(scope="session")
def fk_motion(humanoid):
    """(qpos, joints) of 400 frames of random smooth motion made by the humanoid's own FK."""
    from hsi_sim.humanoid.sampling import random_motion

    qpos = random_motion(humanoid, 400, seed=3)
    return qpos, humanoid.joints_from_qpos(qpos)


@pytest.fixture
def rng():
    return np.random.default_rng(0)


_passed = 0


def pytest_runtest_logreport(report):
    global _passed
    if report.when == "call" and report.passed:
        _passed += 1


def pytest_sessionfinish(session, exitstatus):
    """No test executed (everything skipped or deselected) is a failure, not a green run."""
    if exitstatus == 0 and _passed == 0:
        session.exitstatus = 5
