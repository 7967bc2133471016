"""The firmware's logic units, compiled with g++ and run on the host."""

from __future__ import annotations

import subprocess

from robomagellan.hardware.emulator import BUILD_DIR, FIRMWARE_DIR


def test_host_unit_tests_pass(firmware_built: None) -> None:
    result = subprocess.run(
        [str(BUILD_DIR / "host_tests"), str(FIRMWARE_DIR / "tests" / "protocol_vectors.txt")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert " 0 failed" in result.stdout


def test_both_firmware_images_fit_the_mega(firmware_built: None) -> None:
    """Flash and RAM use of both ELFs, as avr-size reports them (8 KB RAM on a Mega 2560)."""
    for board in ("sensor_board", "motor_board"):
        out = subprocess.run(["avr-size", str(BUILD_DIR / f"{board}.elf")], capture_output=True, text=True, check=True)
        text, data, bss = (int(v) for v in out.stdout.splitlines()[1].split()[:3])
        assert text + data < 256 * 1024
        assert data + bss < 4 * 1024, f"{board}: {data + bss} bytes of static RAM leaves too little stack"
        assert (BUILD_DIR / f"{board}.hex").is_file()
