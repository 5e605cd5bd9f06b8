"""The drive's constants: its default speed limit is the configuration's (robot.max_leg_speed), one value."""
from legvision.models.config import RobotConfig
from legvision.systems.leg_velocity_actuation import DEFAULT_MAX_LEG_SPEED


def test_the_drives_default_speed_limit_is_the_configurations():
    """diagrams that build a drive without a configuration (bare_plant, actuation) use the same limit as the runs."""
    assert DEFAULT_MAX_LEG_SPEED == RobotConfig().max_leg_speed
