import pytest

from ctr_hw_can import busload


def test_frame_bits_hand_values():
    assert busload.frame_bits(0) == 47
    assert busload.frame_bits(6) == 95
    assert busload.frame_bits(8) == 111
    assert busload.frame_bits(8, worst_case_stuffing=True) == pytest.approx(133.2)
    with pytest.raises(ValueError, match='data_bytes'):
        busload.frame_bits(9)


def test_exact_worst_case_stuffing_hand_values():
    # 47 + 8n + floor((34 + 8n - 1) / 4)
    assert busload.exact_worst_case_frame_bits(0) == 47 + 8
    assert busload.exact_worst_case_frame_bits(1) == 55 + 10
    assert busload.exact_worst_case_frame_bits(8) == 111 + 24


def test_five_drive_cycle_matches_design_card():
    frames = busload.motor_cycle_frames(5)
    assert frames == [0, 6, 6, 6, 6, 6, 8, 8, 8, 8, 8]
    assert busload.traffic_bits(frames) == 47 + 5 * 95 + 5 * 111 == 1077
    assert busload.traffic_bits(frames, True) == pytest.approx(1292.4)
    # design card: 100 % of the bus at 780-930 cycles/s, 70 % at 540-650
    assert 1e6 / 1292.4 == pytest.approx(773.8, abs=0.1)
    assert 1e6 / 1077 == pytest.approx(928.5, abs=0.1)


def test_bus_load_report_hand_computed():
    r = busload.bus_load(5, 500, 1_000_000, heartbeat_period_s=0.1, limit=0.7)
    heartbeats = 5 * 55 / 0.1                     # 2750 bit/s nominal
    assert r.load == pytest.approx((1077 * 500 + heartbeats) / 1e6)
    assert r.load_worst == pytest.approx((1292.4 * 500 + 1.2 * heartbeats) / 1e6)
    assert r.max_rate_hz == pytest.approx((0.7e6 - 1.2 * heartbeats) / 1292.4)
    assert r.within_limit
    assert '54.1 %' in r.format() and '65.0 %' in r.format()


def test_check_bus_load_refuses_1khz_with_field_and_max_rate():
    with pytest.raises(busload.BusLoadError) as info:
        busload.check_bus_load(5, 1000)
    assert info.value.field == 'motor_loop_rate_hz'
    assert '539 Hz' in str(info.value) and '70 %' in str(info.value)
    # a 500 kbit/s bus halves the budget
    with pytest.raises(busload.BusLoadError):
        busload.check_bus_load(5, 500, bitrate=500_000)
    assert busload.check_bus_load(5, 500).within_limit


@pytest.mark.parametrize('kwargs, field', [
    ({'motor_loop_rate_hz': 0}, 'motor_loop_rate_hz'),
    ({'bitrate': -1}, 'bitrate'),
    ({'limit': 1.5}, 'bus_load_limit'),
    ({'heartbeat_period_s': 0}, 'heartbeat_period_s'),
])
def test_bus_load_rejects_bad_input(kwargs, field):
    args = {'n_drives': 5, 'motor_loop_rate_hz': 500} | kwargs
    with pytest.raises(ValueError, match=field):
        busload.bus_load(**args)


def test_traffic_meter_window():
    meter = busload.TrafficMeter(1_000_000)
    assert meter.take_load(10.0) == 0.0          # opens the window
    for _ in range(100):
        meter.add(8)                              # 100 x 111 bits
    assert meter.take_load(10.1) == pytest.approx(11100 / (0.1 * 1e6))
    assert meter.take_load(10.2) == 0.0
    assert meter.total_bits == 11100
