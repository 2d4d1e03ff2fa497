"""The detected-failure log (autopilot.fault_log, design.md §5.3): each failure once, in PX4's words."""

from autopilot.fault_log import FaultLog


def test_each_failure_is_reported_once_in_px4_words():
    log = FaultLog()
    new = log.update(1_000, [("mag", "garbage", 900)], False, None)
    assert [(f.unit, f.type, f.detected_us, f.text) for f in new] == [("mag", "garbage", 900,
                                                                       "Mag #0 fail: ERR DNST!")]
    assert log.update(2_000, [("mag", "garbage", 900)], False, None) == []
    new = log.update(3_000, [("mag", "garbage", 900), ("baro", "off", 2_500)], True, "gyro")
    assert [(f.unit, f.text) for f in new] == [("baro", "Baro #0 fail: TIMEOUT!"),
                                               ("vio", "Vision #0 fail: TIMEOUT!"),
                                               ("gyro", "Gyro #0 fail: TIMEOUT!")]
    assert [f.unit for f in log.faults] == ["mag", "baro", "vio", "gyro"]


def test_a_failed_sensor_is_no_longer_healthy_until_cleared():
    log = FaultLog()
    assert log.healthy("mag")
    log.update(0, [("mag", "off", 0)], False, None)
    assert not log.healthy("mag") and log.healthy("baro")
    log.clear()
    assert log.healthy("mag") and log.faults == []
