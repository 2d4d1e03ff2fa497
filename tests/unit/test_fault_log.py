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


def test_actuator_failures_say_what_they_are_and_what_is_done():
    log = FaultLog()
    dead = log.add_actuator("motor", 1, "off", 10)
    assert dead.text == "Motor 1 failure: no response, terminating"
    assert dead.action == "beyond the airframe: flight termination (COM_ACT_TERM)"
    wrong = log.add_actuator("motor", 2, "wrong", 20)
    assert wrong.text == "Motor 2 failure: wrong output, flying on its pitch"
    assert "blade pitch" in wrong.action and "fitted error" in wrong.action
    slow = log.add_actuator("blade", 3, "slow", 30)
    assert slow.text == "Blade pitch 3 failure: slow response, flying on its speed"
    assert log.add_actuator("motor", 1, "stuck", 40) is None          # once per actuator
    assert not log.healthy("motor") and log.healthy("servo")
    log.update(50, (), False, "gyro", "slow")
    assert log.faults[-1].text == "Gyro #0 fail: TIMEOUT!"
