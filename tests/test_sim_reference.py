"""`fixahrs sim` scores the board against the float64 reference fed its own RAW samples
(issue 3, part 4): within 0.01 deg RMS and 0.05 deg max per axis (emulator, ~6 s)."""

import numpy as np
import pytest

AXES = ("yaw", "pitch", "roll")


@pytest.mark.parametrize("scenario", ["thesis", "aerobatic"])
def test_board_matches_reference(sim, scenario):
    r = sim("uno", scenario, 20.0)
    assert r["dropped"] == 0
    assert r["ref_samples"] >= r["samples"] - 1 >= 1990 - 2
    for ax in AXES:
        assert r["ref_rms_deg"][ax] <= 0.01, (ax, r["ref_rms_deg"])
        assert r["ref_max_deg"][ax] <= 0.05, (ax, r["ref_max_deg"])


def test_board_matches_reference_with_its_clock_off_nominal(sim, tmp_path):
    """A chip samples on its own clock (within +-1 % of nominal, datasheet), so the
    intervals the board timestamps alternate between two values; the filter keeps the
    constants of both (docs/filter.md) and still matches the reference."""
    ppm = -3700
    r = sim("uno", "thesis", 10.0, mpu_clock_ppm=ppm)
    assert r["dropped"] == 0
    period_us = 1e4 / (1 + ppm * 1e-6)  # 10,037.1
    t_us = np.loadtxt(tmp_path / "uno-thesis" / "log.csv", delimiter=",", skiprows=1,
                      usecols=0) * 1e6
    values, counts = np.unique(np.round(np.diff(t_us)), return_counts=True)
    common = set(values[counts > 50].astype(int))
    assert common == {int(period_us), int(period_us) + 1}, dict(zip(values, counts))
    for ax in AXES:
        assert r["ref_rms_deg"][ax] <= 0.01, (ax, r["ref_rms_deg"])
        assert r["ref_max_deg"][ax] <= 0.05, (ax, r["ref_max_deg"])
