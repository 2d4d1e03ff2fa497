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


def test_a_re_anchored_fix_is_reported_once_per_jump_and_stays_healthy():
    # design.md §5.3: a jump of the fix's frame taken as an offset is reported ("Vision position
    # reset", PX4's words), listed as a wrong fix, and the fix is still fused: healthy
    import numpy as np

    from autopilot.fault_log import REANCHOR_ACTION, fault_from_text

    log = FaultLog()
    jumps = [(60_080_000, np.array([0.6, 0.0, 0.8]), False)]
    new = log.update(60_090_000, [], False, None, reanchors=jumps)
    assert [(f.unit, f.type, f.detected_us, f.action, f.text) for f in new] == [
        ("vio", "wrong", 60_080_000, REANCHOR_ACTION, "Vision position reset: 1.00 m")]
    assert log.update(60_100_000, [], False, None, reanchors=jumps) == []
    assert log.healthy("vio")
    jumps.append((70_000_000, np.array([0.0, -0.25, 0.0]), True))
    assert [f.text for f in log.update(70_010_000, [], False, None, reanchors=jumps)] == [
        "Vision position reset: 0.25 m"]
    # the fix starving after a re-anchoring is still its own, new failure
    assert [f.text for f in log.update(80_000_000, [], True, None, reanchors=jumps)] == [
        "Vision #0 fail: TIMEOUT!"]
    assert fault_from_text("Vision position reset: 1.00 m") == ("vio", 1, "wrong", REANCHOR_ACTION)
