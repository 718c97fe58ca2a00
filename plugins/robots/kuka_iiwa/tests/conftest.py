import pytest


@pytest.fixture(scope="session")
def iiwa():
    """One SAPIEN world with the iiwa beside a table, shared by the whole run (rendering
    set-up is paid once)."""
    from anyuser_robot_kuka_iiwa.robot import IiwaRobot

    return IiwaRobot(seed=3, cup_at=(0.55, 0.40), clutter=0, table_size_xy=(0.75, 1.0))
