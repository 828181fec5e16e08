"""Reboot an emulated Crazyflie as its user would: through cflib's ``PowerSwitch``."""

from __future__ import annotations

from tornadodrone.link.emulator import CrazyflieEmulator


def reboot(emu: CrazyflieEmulator, tries: int = 3) -> None:
    """``PowerSwitch(emu.uri).reboot_to_fw()``, asked again when its 0.1 s wait for the nRF's answer ends
    empty (a busy machine); returns once the emulator has rebooted."""
    from cflib.utils.power_switch import PowerSwitch

    reboots = emu.reboots
    for _ in range(tries):
        switch = PowerSwitch(emu.uri)
        try:
            switch.reboot_to_fw()
            break
        except Exception:  # noqa: BLE001 - cflib raises a bare Exception when no answer came
            continue
        finally:
            switch.close()
    assert emu.wait_for(lambda e: e.reboots > reboots and e.powered, 2), emu.counters
