"""`fixahrs bench --board uno --json` (issue 3, part 6) on the emulator (~4 s)."""

import json
import subprocess

from typer.testing import CliRunner

from fixahrs.bench import rate_trial
from fixahrs.cli import app


def test_bench_uno_json(emulator, monkeypatch):
    res = CliRunner().invoke(app, ["bench", "--board", "uno", "--json"])
    assert res.exit_code == 0, res.output
    r = json.loads(res.output)
    assert r["board"] == "uno"
    for key in ("cycles", "float_cycles"):
        for call in ("update9", "update6", "angles"):
            c = r[key][call]
            assert 0 < c["min"] <= c["median"] <= c["max"]
    assert r["float_cycles"]["update9"]["median"] > r["cycles"]["update9"]["median"]
    # dt alternating as a board's: the constants of both intervals stay cached (a loose
    # bound; recomputing them on every sample costs ~340 cycles)
    board_dt = r["cycles_board_dt"]["update9"]["median"]
    assert board_dt < r["cycles"]["update9"]["median"] + 150
    # 1 kHz, the field renewed every tenth update: its unit vector is reused meanwhile
    # (~250 cycles; without the memo this is ~35 below update9, from the shorter Q30 shift)
    held = r["cycles_1khz_held_field"]["update9"]["median"]
    assert held < r["cycles"]["update9"]["median"] - 150
    assert 0 < r["flash_bytes"] <= 32256 and 0 < r["ram_bytes"] < 2048
    # (a loose bound: the reads run in the background, firmware/README.md; 1 kHz measured)
    assert r["max_rate_hz"] in (500, 1000)
    assert all(t["dropped"] == 0 for t in r["rate_trials"] if t["sustained"])
    t100 = r["rate_trials"][0]
    assert t100["rate_hz"] == 100 and t100["sustained"] and t100["settings_via"]
    # the filter really runs, as in the benchmark's call of it (a rejected accelerometer
    # would make updates ~500 cycles)
    assert t100["update_cycles"]["median"] > 0.8 * r["cycles"]["update9"]["median"]
    assert t100["filter_flags"][0] == 0
    assert 0 < r["cpu_share_100hz"] < 1
    # awake: the sample, the interrupts and the loop's checks, more than the sample alone
    for t in r["rate_trials"]:
        assert t["cpu_share"] < t["awake_share"] < 1, t
    assert t100["awake_share"] < 0.25
    best = next(t for t in r["rate_trials"] if t["rate_hz"] == r["max_rate_hz"])
    assert r["awake_share_max_rate"] == round(best["awake_share"], 4)
    assert t100["awake_share"] < r["awake_share_max_rate"] < 1
    # the table shows the same figures
    monkeypatch.setattr("fixahrs.bench.run_bench", lambda board: r)
    out = CliRunner().invoke(app, ["bench", "--board", "uno"]).output.splitlines()
    rows = {cells[0]: cells[1:4] for cells in
            ([c.strip() for c in ln.split("│")[1:-1]] for ln in out if ln.startswith("│"))}
    for name, c in (("update9", r["cycles"]["update9"]),
                    ("board dt", r["cycles_board_dt"]["update9"]),
                    ("1 kHz held", r["cycles_1khz_held_field"]["update9"])):
        assert rows[name] == [str(c[k]) for k in ("min", "median", "max")], (name, rows)


def test_mega_starts_at_1khz_without_a_drop(emulator):
    """Missed samples count from the first sample read after the reads are armed. The
    Mega's start at 1 kHz puts a data-ready inside the arming (the emulated timing is
    deterministic, with the MPU-9250's clock at nominal): that one starts no read, and
    STATUS once counted it as dropped."""
    t = rate_trial("mega2560", 1000, seconds=1.2, mpu_clock_ppm=0)
    assert t["applied"] and t["sample_cycles"]["count"] > 1000
    assert t["dropped"] == 0


def test_firmware_profile_charges_the_awake_cycles(emulator, tmp_path):
    """The emulator's --profile during a rate trial: the cycles awake at each address, from
    the first sample on. They add up to the awake share of the run, and the filter's
    assembly and the bus interrupt are where the time goes at 1 kHz."""
    from fixahrs.bench import ensure_firmware

    out = tmp_path / "profile.txt"
    t = rate_trial("uno", 1000, seconds=1.0, profile=out)
    rows = [(int(a, 16), int(c)) for a, c in (ln.split() for ln in out.read_text().splitlines())]
    awake = sum(c for _, c in rows)
    # from the first sample to the end of the run, 16,000 cycles a sample
    assert abs(awake / (t["awake_share"] * 16000 * t["sample_cycles"]["count"]) - 1) < 0.02
    syms = {}
    for line in subprocess.run(["avr-nm", "-S", str(ensure_firmware("uno"))],
                               capture_output=True, text=True, check=True).stdout.splitlines():
        p = line.split()
        if len(p) == 4:
            syms[p[3]] = (int(p[0], 16), int(p[1], 16))

    def cycles(name):
        a, n = syms[name]
        return sum(c for pc, c in rows if a <= pc < a + n)

    per_sample = t["sample_cycles"]["count"]
    assert 400 < cycles("integrate_body") / per_sample < 900
    assert 500 < cycles("__vector_24") / per_sample < 2000  # TWI: a sample's bus bytes
