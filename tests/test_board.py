"""The emulated board end to end: the real firmware, the modelled MPU-9250 and AK8963.

Covers issue 2's test list: the registers the model holds after boot are the intended
configuration, both boards stream at the configured rate with nothing dropped and every raw
sample bit-exact, and every injected fault is reported on the stream without a hang.
"""

import numpy as np
import pytest

from fixahrs import protocol

# The configuration firmware/drivers/mpu9250.cpp writes by default (100 Hz, DLPF 41 Hz,
# +-500 dps, +-4 g, bypass on, data-ready on), by register address.
MPU_EXPECTED = {
    0x19: 9,     # SMPLRT_DIV: 1 kHz / 10
    0x1A: 3,     # CONFIG: DLPF_CFG 41 Hz
    0x1B: 0x08,  # GYRO_CONFIG: FS_SEL 1, FCHOICE_B 0
    0x1C: 0x08,  # ACCEL_CONFIG: AFS_SEL 1
    0x1D: 3,     # ACCEL_CONFIG2: A_DLPFCFG 44.8 Hz
    0x37: 0x02,  # INT_PIN_CFG: BYPASS_EN, active high, 50 us pulse
    0x38: 0x01,  # INT_ENABLE: RAW_RDY_EN
    0x6A: 0x00,  # USER_CTRL: I2C master off
    0x6B: 0x01,  # PWR_MGMT_1: awake, auto clock
    0x6C: 0x00,  # PWR_MGMT_2: all axes on
    0x75: 0x71,  # WHO_AM_I
}
AK_CNTL1 = 0x16  # 16-bit, continuous measurement mode 2 (100 Hz)
RATE_HZ = 100


def _of(run, name):
    return [m for m in run.messages if m.name == name]


def _status_faults(run):
    return [protocol.fault_name(m.fault) for m in _of(run, "STATUS")]


def _status_flags(run):
    flags = set()
    for m in _of(run, "STATUS"):
        flags.update(protocol.flag_names(m.flags))
    return flags


def _raw_times_s(run):
    return np.array([m.t_us for m in _of(run, "RAW")], dtype=float) * 1e-6


def test_registers_after_boot_are_the_configuration(sim_run, board):
    run, _ = sim_run(board=board, scenario="static", seconds=1.0)
    regs = run.emu.mpu_regs
    assert len(regs) == 128
    for addr, value in MPU_EXPECTED.items():
        assert regs[addr] == value, f"register 0x{addr:02x}: {regs[addr]:#04x} != {value:#04x}"
    assert run.emu.ak_regs[0x00] == 0x48
    assert run.emu.ak_regs[0x0A] == AK_CNTL1
    config = _of(run, "CONFIG")[-1]
    assert (config.smplrt_div, config.dlpf, config.gyro_fs, config.accel_fs) == (9, 3, 1, 1)
    assert config.ak_cntl1 == AK_CNTL1
    assert list(config.asa) == list(run.emu.ak_regs[0x10:0x13])  # ASA read from fuse ROM


def test_streams_at_rate_with_nothing_dropped(sim, sim_run, board):
    report = sim(board=board, scenario="thesis", seconds=4.0)
    assert report["dropped"] == 0
    assert report["board_dropped"] == 0
    assert report["raw_mismatches"] == 0
    assert report["raw_matched"] == report["samples"]
    assert report["model_count_mismatches"] == 0
    # Boot (H_RESET's 100 ms, AK8963 set-up) costs less than 0.25 s of samples.
    assert report["samples"] >= report["expected_samples"] - 0.25 * RATE_HZ
    assert report["mag_checked"] >= 0.9 * report["samples"]
    assert report["crc_errors"] == 0 and report["stream"]["seq_gaps"] == 0


def test_sample_spacing_is_the_output_data_rate(sim_run):
    run, _ = sim_run(board="uno", scenario="static", seconds=2.0)
    dt = np.diff(_raw_times_s(run))
    assert np.median(dt) == pytest.approx(1.0 / RATE_HZ, rel=1e-3)
    assert dt.max() < 1.5 / RATE_HZ


def test_absent_mpu_is_reported_and_retried(sim_run):
    run, _ = sim_run(board="uno", scenario="static", seconds=3.5, faults=("mpu-absent",))
    assert not _of(run, "RAW")
    assert "MPU_NACK" in _status_faults(run)
    assert "MPU_FAULT" in _status_flags(run)
    # One STATUS a second keeps coming: the firmware is alive, retrying.
    assert len(_of(run, "STATUS")) >= 3
    assert any("mpu9250: no answer" in m.text for m in _of(run, "TEXT"))


def test_wrong_whoami_is_named(sim_run):
    run, _ = sim_run(board="uno", scenario="static", seconds=1.5, faults=("whoami=0x70",))
    assert not _of(run, "RAW")
    assert "MPU_WHOAMI" in _status_faults(run)
    assert any("WHO_AM_I 0x70" in m.text for m in _of(run, "TEXT"))


def test_mpu9255_is_accepted_and_named(sim_run):
    run, _ = sim_run(board="uno", scenario="static", seconds=1.5, faults=("whoami=0x73",))
    assert len(_of(run, "RAW")) > 100
    assert "MPU9255" in _status_flags(run)
    assert any("MPU-9255" in m.text for m in _of(run, "TEXT"))


def test_absent_magnetometer_leaves_six_axes_streaming(sim_run):
    run, _ = sim_run(board="uno", scenario="static", seconds=2.0, faults=("ak-absent",))
    raw = _of(run, "RAW")
    assert len(raw) > 150
    assert all(m.mag_flags & 0x08 for m in raw)  # ABSENT
    assert "AK_NACK" in _status_faults(run)
    assert {"MAG_FAULT", "MAG_INVALID"} <= _status_flags(run)


def test_magnetometer_lost_mid_run_falls_back_to_six_axes(sim_run):
    run, _ = sim_run(board="uno", scenario="static", seconds=3.0, faults=("ak-lost@1.5",))
    raw = _of(run, "RAW")
    t = _raw_times_s(run)
    before, after = [m for m in raw if 0.5 < m.t_us * 1e-6 < 1.4], [m for m in raw if m.t_us * 1e-6 > 1.6]
    assert before and not any(m.mag_flags & 0x08 for m in before)
    assert after and all(m.mag_flags & 0x08 for m in after)  # ABSENT
    att = [m for m in _of(run, "ATTITUDE") if m.t_us * 1e-6 > 1.6]
    assert att and all(m.flags & 0x02 for m in att)  # MAG_UNUSED: 6-DOF
    assert "AK_NACK" in _status_faults(run)
    assert "ak8963: stopped answering" in [m.text for m in _of(run, "TEXT")]
    # the MPU-9250 streams on at the full rate, nothing dropped
    assert np.sum(t > 1.6) >= 0.98 * RATE_HZ * (run.emu.emulated_s - 1.6)
    assert _of(run, "STATUS")[-1].dropped == 0


def test_stuck_bus_is_recovered(sim_run, board):
    run, analysis = sim_run(board=board, scenario="static", seconds=4.0, faults=("stuck@2.0",))
    assert "BUS_TIMEOUT" in _status_faults(run)
    assert "BUS_RECOVERY" in _status_flags(run)
    t = _raw_times_s(run)
    # Samples flow again after the recovery, at the full rate for the last second.
    assert np.sum(t > 3.0) >= 0.95 * RATE_HZ * (run.emu.emulated_s - 3.0)
    assert _of(run, "STATUS")[-1].fault == 0
    assert _of(run, "STATUS")[-1].recoveries >= 1


def test_sensor_reset_mid_run_is_reconfigured(sim_run):
    run, _ = sim_run(board="uno", scenario="static", seconds=4.0, faults=("reset@2.0",))
    assert "SENSOR_RESET" in _status_faults(run)
    last = _of(run, "STATUS")[-1]
    assert last.reconfigs >= 1 and last.fault == 0
    t = _raw_times_s(run)
    gap = np.diff(t).max()
    assert 0.04 < gap < 0.5  # the outage: detected within 50 ms, then H_RESET's 100 ms
    assert np.sum(t > 3.0) >= 0.95 * RATE_HZ * (run.emu.emulated_s - 3.0)
    for addr, value in MPU_EXPECTED.items():  # configuration restored
        assert run.emu.mpu_regs[addr] == value
