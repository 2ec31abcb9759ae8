"""platformio.ini describes the same build as firmware/Makefile, for users with internet.

PlatformIO cannot fetch its AVR platform here, but `pio project config` parses the file
offline (PlatformIO is a test dependency in pyproject.toml). The flags checked are the
Makefile's, so the two cannot drift apart unnoticed.
"""

import re
import shutil
import subprocess

import pytest

from fixahrs.paths import repo_root

pytestmark = pytest.mark.host

MAKEFILE_FLAGS = ("-Os", "-std=gnu++11", "-ffunction-sections", "-fdata-sections",
                  "-fno-exceptions", "-fno-rtti", "-fno-threadsafe-statics",
                  "-fdeclone-ctor-dtor", "-mrelax", "-mcall-prologues", "-flto")


def _ini():
    return (repo_root() / "platformio.ini").read_text()


def test_environments_and_flags_match_the_makefile():
    ini = _ini()
    make = (repo_root() / "firmware" / "Makefile").read_text()
    assert re.search(r"^\[env:uno\]", ini, re.M) and re.search(r"^\[env:megaatmega2560\]", ini, re.M)
    for flag in MAKEFILE_FLAGS:
        assert flag in make, flag
        assert re.search(rf"^\s+{re.escape(flag)}\s*$", ini, re.M), flag
    assert "upload_protocol = arduino" in ini and "upload_protocol = wiring" in ini


def test_pio_parses_it_offline():
    assert shutil.which("pio"), "pio not found: scripts/setup.sh installs the test extras"
    out = subprocess.run(["pio", "project", "config"], cwd=repo_root(), capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "env:uno" in out.stdout and "env:megaatmega2560" in out.stdout
