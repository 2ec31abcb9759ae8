"""Line commands on the emulated board, sent through the UART's receiver.

Every line gets one answer, OK or ERR; bad lines change nothing and never disturb the
stream. The receive buffer holds 64 bytes while the firmware is busy configuring, so each
run's script stays under that (a real host waits for the banner first).
"""

import numpy as np

from fixahrs import protocol


def _run(sim_run, tmp_path, script, seconds=2.0, board="uno", **kw):
    path = tmp_path / "commands.txt"
    path.write_bytes(script)
    run, _ = sim_run(board=board, scenario="static", seconds=seconds, uart_in=path, **kw)
    return run


def _replies(run):
    return [(m.ok, m.text) for m in run.messages if m.name == "REPLY"]


def _raw_t(run):
    return np.array([m.t_us for m in run.messages if m.name == "RAW"], dtype=float) * 1e-6


def test_commands_are_answered_and_applied(sim_run, tmp_path, board):
    # RAW and ATTITUDE together need 72 bytes a sample: at 200 Hz more than 115200 baud
    # carries, so this run streams RAW only.
    run = _run(sim_run, tmp_path, b"att off\nid\nset rate 200\nbogus\nget config\n", board=board)
    replies = _replies(run)[1:]
    assert replies[0] == (1, f"OK fixahrs 0.1 {board} mpu9250")
    assert replies[1] == (1, "OK")
    assert replies[2] == (0, "ERR unknown command")
    assert replies[3] == (1, "OK rate=200 9dof beta=0.02267 zeta=0.0001512 decl=0.00 "
                             "gyro=500 accel=4")
    configs = [m for m in run.messages if m.name == "CONFIG"]
    assert configs[-1].rate_hz == 200 and configs[-1].smplrt_div == 4
    assert run.emu.mpu_regs[0x19] == 4  # SMPLRT_DIV in the chip
    dt = np.diff(_raw_t(run))
    assert abs(np.median(dt[-100:]) - 0.005) < 2e-5
    # 200 Hz of RAW frames fit the 115200 baud line: no frame lost after the change.
    assert run.stream.seq_gaps == 0 and run.stream.crc_errors == 0


def test_bad_lines_get_err_and_change_nothing(sim_run, tmp_path):
    script = (b"set beta 2\nset rate 7\nset gyro 300\nset beta 0.123456\n"
              b"raw maybe\n" + b"x" * 50 + b"\n")
    run = _run(sim_run, tmp_path, script)
    replies = _replies(run)
    assert [ok for ok, _ in replies] == [0] * 6
    assert replies[0][1] == "ERR beta: 0..0.99999 rad/s"
    assert replies[1][1] == "ERR rate: 10..1000 Hz dividing 1000"
    assert replies[2][1] == "ERR gyro: 250, 500, 1000 or 2000 dps"
    assert replies[3][1] == "ERR beta: 0..0.99999 rad/s"  # more decimals than kept
    assert replies[4][1] == "ERR on or off"
    assert replies[5][1] == "ERR line too long"
    config = [m for m in run.messages if m.name == "CONFIG"][-1]
    assert (config.rate_hz, config.gyro_fs) == (100, 1)
    # The stream went on undisturbed: every frame in sequence, samples at the full rate.
    assert run.stream.seq_gaps == 0
    t = _raw_t(run)
    assert np.all(np.diff(t) < 0.015)


def test_a_value_past_int32_is_refused(sim_run, tmp_path):
    """zeta keeps 7 decimals: 215 would be 2.15e9 once scaled, past an int32, and used to
    wrap into range."""
    run = _run(sim_run, tmp_path, b"set zeta 215\nset zeta 0.0002\nget config\n")
    replies = _replies(run)
    assert replies[0][0] == 0 and replies[0][1].startswith("ERR zeta: ")
    assert replies[1] == (1, "OK")
    assert " zeta=0.0002000 " in replies[2][1]


def test_settings_persist_across_a_reset(sim_run, tmp_path):
    run = _run(sim_run, tmp_path, b"set rate 50\nsave\nreset\n", seconds=2.0)
    assert run.emu.raw["avr_resets"] == 1
    banners = [m for m in run.messages if m.name == "TEXT" and m.text.startswith("fixahrs")]
    assert len(banners) == 2
    configs = [m for m in run.messages if m.name == "CONFIG"]
    assert configs[-1].rate_hz == 50
    last = [m for m in run.messages if m.name == "STATUS"][-1]
    assert "EEPROM_DEFAULTS" not in protocol.flag_names(last.flags)
    dt = np.diff(_raw_t(run)[-20:])
    assert np.allclose(dt, 0.02, atol=2e-5)


def test_text_stream_is_serial_plotter_lines(sim_run, tmp_path):
    run = _run(sim_run, tmp_path, b"stream text\n", seconds=1.5)
    data = (tmp_path / "uno-static" / "uart.bin").read_bytes()
    tail = data[data.rfind(b"OK\n") + 3:]
    lines = [ln for ln in tail.split(b"\n")[:-1] if ln and not ln.startswith(b"#")]
    samples = [dict(p.split(b":") for p in ln.split(b","))
               for ln in lines if ln.startswith(b"yaw:")]
    assert len(samples) > 50
    for pairs in samples:
        assert list(pairs) == [b"yaw", b"pitch", b"roll", b"ax", b"ay", b"az",
                               b"gx", b"gy", b"gz", b"mx", b"my", b"mz"]
    # level and still at +-4 g: az reads +1 g = 8192 counts, pitch and roll near zero
    az = np.array([int(p[b"az"]) for p in samples])
    assert abs(np.mean(az) - 8192) < 50
    pitch = np.array([float(p[b"pitch"]) for p in samples])
    roll = np.array([float(p[b"roll"]) for p in samples])
    assert np.all(np.abs(pitch) < 0.5) and np.all(np.abs(roll) < 0.5)
    assert any(ln.startswith(b"status:") for ln in lines)


def test_received_bytes_wake_an_idle_board(sim_run, tmp_path, board):
    # With the MPU-9250 absent no sample wakes the main loop, and a timer overflow comes only
    # every 32.8 ms: 600 carriage returns then take 52 ms at the line's rate, more than the
    # 128-byte receive buffer holds in that time. Each received byte must wake the loop, or
    # the line after them is lost.
    run = _run(sim_run, tmp_path, b"\r" * 600 + b"id\n", seconds=1.0, board=board,
               faults=("mpu-absent",))
    assert _replies(run) == [(1, f"OK fixahrs 0.1 {board} mpu9250")]


def test_lost_input_breaks_the_line_instead_of_running_it(sim_run, tmp_path):
    # 240 bytes arrive while the firmware is busy resetting the MPU-9250 (100 ms = 1,150
    # byte times): the 128-byte receive buffer overflows. No fragment may run as a command.
    run = _run(sim_run, tmp_path, b"set rate 250\n" * 18 + b"id\n", seconds=1.5)
    replies = _replies(run)
    assert (0, "ERR input lost (receive buffer full)") in replies
    assert all(r in ((1, "OK"), (0, "ERR input lost (receive buffer full)"),
                     (1, "OK fixahrs 0.1 uno mpu9250")) for r in replies), replies
    config = [m for m in run.messages if m.name == "CONFIG"][-1]
    assert config.rate_hz in (100, 250)


def test_commands_leave_stack_headroom_and_the_filter_running(sim_run, tmp_path, board):
    # The Uno has 2 KB of RAM: the deepest command paths (reconfigure, save, restore, get cal)
    # must leave stack to spare, and the filter must keep using the accelerometer after them
    # (a stack that ran into .bss once corrupted the filter's state here).
    script = (b"get config\nset rate 100\nsave\nget cal accel-row 1\n"
              b"cal accel-row 1 0.0 1.0 0.0\nrestore\n")
    # 3.5 s: a STATUS reports the stack count the one before it started (docs/protocol.md),
    # so the last of the three after the commands has counted all they used
    run = _run(sim_run, tmp_path, script, board=board, seconds=3.5)
    status = [m for m in run.messages if m.name == "STATUS"]
    assert min(m.stack_free for m in status) >= 100
    att = [m for m in run.messages if m.name == "ATTITUDE"]
    rejected = sum(1 for m in att if m.flags & 0x04)  # kAhrsAccelRejected
    assert len(att) > 150 and rejected == 0


def test_per_message_rates(sim_run, tmp_path):
    run = _run(sim_run, tmp_path, b"set att-div 5\nset raw-div 2\n", seconds=2.5)
    assert _replies(run) == [(1, "OK"), (1, "OK")]
    late = [m for m in run.messages if m.t_us > 1.0e6]
    att = [m.t_us for m in late if m.name == "ATTITUDE"]
    raw = [m.t_us for m in late if m.name == "RAW"]
    assert np.allclose(np.diff(att), 50000, atol=20)   # 100 Hz / 5
    assert np.allclose(np.diff(raw), 20000, atol=20)   # 100 Hz / 2
    assert run.stream.seq_gaps == 0
