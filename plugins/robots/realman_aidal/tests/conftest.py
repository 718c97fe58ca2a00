import pytest


@pytest.fixture(scope="session")
def aidal():
    """One SAPIEN living room with the AIDAL, shared by the whole run."""
    from anyuser_robot_realman_aidal.robot import AidalRobot

    return AidalRobot(category="living_room", seed=4)
