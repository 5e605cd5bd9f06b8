"""The fused `LegVisionServo` stands in for LegCamera + LegDirectionEstimator + LegServoController (closed_loop,
fused=True): with the defaults of both, its control step happens when the separate controller's does."""
from legvision.systems.leg_servo_controller import LegServoController
from legvision.systems.leg_vision_servo import LegVisionServo


def test_default_rate_and_latency_are_the_separate_controllers(cfg):
    A = cfg.camera.X_CW.apply(cfg.geometry.p_WA)
    fused = LegVisionServo(cfg.geometry, cfg.camera, cfg.goal_pose(), A).GetUniquePeriodicDiscreteUpdateAttribute()
    separate = LegServoController(A, cfg.geometry).GetUniquePeriodicDiscreteUpdateAttribute()
    assert (fused.period_sec(), fused.offset_sec()) == (separate.period_sec(), separate.offset_sec())
    assert 0.0 < fused.offset_sec() < fused.period_sec()  # after the sample at k / rate, before the next
