"""ATI F/T sensor model: counts, noise, weight, saturation, status, sample counter, faults."""

from __future__ import annotations

import statistics

import numpy as np
import pytest

from fakes.plant.ftsensor import FtSensor, SensorParams

CPF = 1_000_000
STANDARD_GRAVITY_M_PER_S2 = 9.80665  # the conventional value (CGPM 1901), not the plant's constant
# ATI Net F/T status word (the sensor's manual; FB_FtSensor reads the same bits): bit 31 is the
# error summary, bit 17 saturation or an A/D error. Written here, not imported from the plant.
STATUS_ERROR = 1 << 31
STATUS_SATURATION = 1 << 17


def quiet(**kw: object) -> FtSensor:
    return FtSensor(SensorParams(noise_force_n=0.0, noise_torque_nm=0.0, **kw))  # type: ignore[arg-type]


def test_counts_scaling_weight_bias_and_lever() -> None:
    s = quiet(tool_mass_kg=0.5, bias_n=(0.1, 0.0, -0.2), tool_length_m=0.1, counts_per_nm=2e6)
    s.step(0.001, (1.0, 2.0, 3.0))
    r = s.reading
    assert (r.fx, r.fy) == (1_100_000, 2_000_000)
    assert r.fz == round((3.0 - 0.2 - 0.5 * STANDARD_GRAVITY_M_PER_S2) * CPF)  # 0.5 kg tool weight
    # T = r x F with r = (0, 0, -0.1): Tx = 0.1 Fy, Ty = -0.1 Fx, in counts at 2e6 per N·m.
    assert (r.tx, r.ty, r.tz) == (400_000, -200_000, 0)
    assert r.status == 0


def test_noise_statistics_and_reproducibility() -> None:
    s = FtSensor(SensorParams(seed=7))
    fz = []
    for _ in range(20_000):
        s.step(0.001, (0.0, 0.0, 10.0))
        fz.append(s.reading.fz / CPF)
    assert statistics.fmean(fz) == pytest.approx(10.0, abs=0.01)
    assert statistics.stdev(fz) == pytest.approx(0.15, rel=0.03)
    again = FtSensor(SensorParams(seed=7))
    other = FtSensor(SensorParams(seed=8))
    again.step(0.001, (0.0, 0.0, 10.0))
    other.step(0.001, (0.0, 0.0, 10.0))
    assert again.reading.fz / CPF == fz[0]
    assert other.reading.fz / CPF != fz[0]


def test_the_noise_is_the_seeded_generator_s_stream_sample_after_sample() -> None:
    """Sample k's noise is row k of one draw of standard normals from the seeded generator
    (fx, fy, fz, tx, ty, tz per row), whatever block size the sensor draws them in: a run
    reads the same noise however it is cut into refills. fz carries sigma 0.15 N on 10 N."""
    s = FtSensor(SensorParams(seed=11))
    rows = np.random.default_rng(11).standard_normal((3000, 6))
    tool_weight_n = SensorParams().tool_mass_kg * STANDARD_GRAVITY_M_PER_S2
    bias_z = SensorParams().bias_n[2]
    for k in range(3000):
        s.step(0.001, (0.0, 0.0, 10.0))
        if k in (0, 255, 256, 2047, 2048, 2999):
            expected = 10.0 + 0.15 * rows[k, 2] + bias_z - tool_weight_n
            assert s.reading.fz == round(expected * CPF), k


@pytest.mark.parametrize(
    "force",
    [(331.0, 0.0, 0.0), (0.0, -331.0, 0.0), (0.0, 0.0, 991.0), (0.0, 301.0, 0.0)],
)
def test_saturation_clips_and_sets_bits_31_and_17(force: tuple[float, float, float]) -> None:
    s = quiet()  # the last case saturates Tx = 0.1 m * 301 N > 30 N·m
    s.step(0.001, force)
    r = s.reading
    assert r.status == STATUS_ERROR | STATUS_SATURATION
    assert max(abs(r.fx), abs(r.fy)) <= 330 * CPF
    assert abs(r.fz) <= 990 * CPF
    assert abs(r.tx) <= 30 * CPF


def test_within_range_is_healthy() -> None:
    s = quiet()
    s.step(0.001, (299.0, -299.0, 989.0))
    assert s.reading.status == 0
    assert s.reading.fz == 989 * CPF


def test_counter_advances_per_sample_and_wraps() -> None:
    s = quiet(initial_counter=2**32 - 2)
    counts = []
    for _ in range(4):
        s.step(0.001, (0.0, 0.0, 0.0))
        counts.append(s.reading.sample_counter)
    assert counts == [2**32 - 1, 0, 1, 2]


def test_counter_follows_the_sample_rate_not_the_step() -> None:
    s = quiet()
    for _ in range(1000):
        s.step(0.0005, (0.0, 0.0, 0.0))
    assert s.reading.sample_counter == 500
    s = quiet()
    for _ in range(10_000):
        s.step(0.001, (0.0, 0.0, 0.0))
    assert s.reading.sample_counter == 10_000  # no drift from accumulated rounding


def test_freeze_stops_counter_and_values_until_cleared() -> None:
    s = quiet()
    s.step(0.001, (0.0, 0.0, 5.0))
    s.freeze()
    frozen = (s.reading.sample_counter, s.reading.fz)
    for _ in range(10):
        s.step(0.001, (0.0, 0.0, 9.0))
    assert (s.reading.sample_counter, s.reading.fz) == frozen
    s.clear_fault()
    s.step(0.001, (0.0, 0.0, 9.0))
    assert s.reading.sample_counter == frozen[0] + 1
    assert s.reading.fz == 9 * CPF


def test_corrupt_status_keeps_values_flowing() -> None:
    s = quiet()
    s.corrupt_status()
    s.step(0.001, (0.0, 0.0, 5.0))
    assert s.reading.status & STATUS_ERROR
    assert s.reading.fz == 5 * CPF
    assert s.reading.sample_counter == 1


def test_corrupt_status_word_is_a_udint() -> None:
    s = quiet()
    with pytest.raises(ValueError, match="UDINT"):
        s.corrupt_status(2**32)
    s.corrupt_status(0x8000_0001)
    s.step(0.001, (0.0, 0.0, 0.0))
    assert s.reading.status == 0x8000_0001


def test_garbage_has_healthy_status_and_random_counts() -> None:
    s = quiet()
    s.garbage()
    seen = set()
    for _ in range(5):
        s.step(0.001, (0.0, 0.0, 5.0))
        assert s.reading.status == 0
        assert -(2**31) <= s.reading.fx < 2**31
        seen.add(s.reading.fz)
    assert len(seen) == 5
    assert s.reading.sample_counter == 5


def test_scaling_that_overflows_a_dint_is_refused() -> None:
    with pytest.raises(ValueError, match="DINT"):
        FtSensor(SensorParams(counts_per_n=1e7))


def test_the_sensor_reads_the_tools_inertial_force() -> None:
    # F_meas = F_contact + m (g - a): a 2 kg tool braking a downward motion (a = +5 m/s^2 along
    # z) reads 10 N less along z than at rest, and 2 N less along x for a = +1 m/s^2
    s = quiet(tool_mass_kg=2.0)
    s.step(0.001, (0.0, 0.0, 3.0), (1.0, 0.0, 5.0))
    r = s.reading
    assert r.fz == round((3.0 - 2.0 * (STANDARD_GRAVITY_M_PER_S2 + 5.0)) * CPF)
    assert r.fx == round(-2.0 * CPF)
    assert r.fy == 0
