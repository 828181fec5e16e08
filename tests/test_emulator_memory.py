"""The emulator's memories through cflib's own memory classes, as cflib's memory and LED-ring examples use them."""

import json
import threading

import pytest

from tornadodrone.link import firmware_mem as fm
from tornadodrone.link import firmware_toc as toc
from tornadodrone.link.emulate import emulator_env, load_emulate_config
from tornadodrone.link.emulator import CrazyflieEmulator
from tornadodrone.profiles import resolve_profile

CFG = load_emulate_config(resolve_profile("emulator", "flight"), {})
DECKS = ("bcFlow2", "bcLedRing", "bcLighthouse4")
pytestmark = pytest.mark.slow


def _emulator(state_path=None, decks=DECKS):
    return CrazyflieEmulator(emulator_env(CFG), port=0, drone_start_m=CFG.drone_start_m, decks=decks,
                             state_path=state_path)  # fmt: skip


def _session(emu):
    import cflib.crtp
    from cflib.crazyflie import Crazyflie
    from cflib.crazyflie.syncCrazyflie import SyncCrazyflie

    cflib.crtp.init_drivers()
    return SyncCrazyflie(emu.uri, cf=Crazyflie())


def _wait(start) -> tuple:
    """Run ``start(callback)`` and wait for the callback's arguments."""
    done, got = threading.Event(), []

    def cb(*args):
        got.extend(args)
        done.set()

    start(cb)
    assert done.wait(10)
    return tuple(got)


def _mems(scf, type_id):
    return scf.cf.mem.get_mems(type_id)


def test_the_eeprom_holds_the_factory_radio_configuration_and_survives_a_restart(tmp_path):
    from cflib.crazyflie.mem import MemoryElement

    state = tmp_path / "cf.json"
    with _emulator(state) as emu, _session(emu) as scf:
        (eeprom,) = _mems(scf, MemoryElement.TYPE_I2C)
        _wait(eeprom.update)
        assert eeprom.valid and eeprom.elements["radio_channel"] == 80 and eeprom.elements["radio_speed"] == 2
        assert eeprom.elements["radio_address"] == 0xE7E7E7E7E7
        eeprom.elements["radio_channel"] = 42
        eeprom.elements["radio_address"] = 0xE7E7E7E701
        _wait(eeprom.write_data)
        scf.cf.param.set_value("pid_rate.roll_kp", 200.0)
        scf.cf.param.persistent_store("pid_rate.roll_kp", lambda *a: None)
        assert emu.wait_for(lambda e: e.stored.get(toc.param_index("pid_rate", "roll_kp")) == 200.0, 5)
    assert json.loads(state.read_text())["stored_params"] == {"pid_rate.roll_kp": 200.0}
    with _emulator(state) as emu, _session(emu) as scf:  # power-cycled: EEPROM and stored params are back
        (eeprom,) = _mems(scf, MemoryElement.TYPE_I2C)
        _wait(eeprom.update)
        assert eeprom.valid and eeprom.elements["radio_channel"] == 42
        assert eeprom.elements["radio_address"] == 0xE7E7E7E701
        assert float(scf.cf.param.get_value("pid_rate.roll_kp")) == 200.0
        assert emu.world.params.ctrl.cf.rate_kp_rp == 200.0  # and the controller flies it


def _state(stored: dict) -> str:
    return json.dumps({"eeprom": fm.eeprom_image().hex(), "stored_params": stored})


@pytest.mark.parametrize(("text", "names"), [
    ('{"eeprom": "zz"}', ""),
    (json.dumps({"eeprom": fm.eeprom_image().hex(), "stored_params": {}, "lighthouse": {"geo": {"0": "00ff"}}}),
     "lighthouse geo"),
    (_state({"posCtlPid.thrustBase": float("nan")}), "stored param posCtlPid.thrustBase"),
    (_state({"pid_rate.roll_kp": 1e308}), "stored param pid_rate.roll_kp"),  # beyond a float32
    (_state({"pid_rate.roll_kp": "1e5"}), "stored param pid_rate.roll_kp"),  # text, not a number
    (_state({"posCtlPid.thrustBase": 1e9}), "stored param posCtlPid.thrustBase"),  # beyond its uint16
])  # fmt: skip
def test_a_corrupt_state_file_is_refused_naming_it(tmp_path, text, names):
    state = tmp_path / "cf.json"
    state.write_text(text)
    with pytest.raises(ValueError, match="cf.json: not an emulator state file") as exc:
        _emulator(state)
    assert names in str(exc.value)


def test_a_state_file_in_a_missing_folder_is_refused_at_start(tmp_path):
    """Else a stored param would be acknowledged to cflib and lost."""
    with pytest.raises(ValueError, match="its folder .* does not exist"):
        _emulator(tmp_path / "nodir" / "cf.json")


def test_each_deck_present_has_a_valid_one_wire_memory_that_can_be_rewritten():
    from cflib.crazyflie.mem import MemoryElement

    with _emulator() as emu, _session(emu) as scf:
        ows = _mems(scf, MemoryElement.TYPE_1W)
        assert len(ows) == len(DECKS)
        for ow, deck in zip(ows, DECKS, strict=True):  # cflib reads every 1-wire memory on connect
            assert ow.valid and ow.elements["Board name"] == deck and (ow.vid, ow.pid) == fm.DECK_IDS[deck]
        ow = ows[0]
        ow.elements["Board name"] = "bcFlow2-test"
        _wait(ow.write_data)
        ow.valid = False
        _wait(ow.update)
        assert ow.valid and ow.elements["Board name"] == "bcFlow2-test"


def test_led_ring_colours_and_timings_reach_their_memories():
    from cflib.crazyflie.mem import MemoryElement

    with _emulator() as emu, _session(emu) as scf:
        (leds,) = _mems(scf, MemoryElement.TYPE_DRIVER_LED)
        leds.leds[0].set(r=255, g=0, b=0)
        leds.leds[11].set(r=0, g=0, b=255)
        _wait(leds.write_data)
        colours = next(m for m in emu.memories if m.type_id == fm.MEM_TYPE_LED).data
        assert colours[:2] == bytes([0xF8, 0x00]) and colours[22:24] == bytes([0x00, 0x1F])  # RGB565 red, blue
        (timing,) = _mems(scf, MemoryElement.TYPE_DRIVER_LEDTIMING)
        timing.add(25, {"r": 100, "g": 0, "b": 0})
        timing.add(50, {"r": 0, "g": 100, "b": 0}, fade=True)
        _wait(timing.write_data)
        quads = next(m for m in emu.memories if m.type_id == fm.MEM_TYPE_LED_TIMING).data
        assert quads[0] == 25 and quads[4] == 50 and quads[7] & 0x10 and bytes(quads[8:12]) == bytes(4)
        scf.cf.param.set_value("ring.fadeTime", 1.5)
        assert emu.wait_for(lambda e: e.params[toc.param_index("ring", "fadeTime")] == 1.5, 5)


def test_deck_memory_lists_the_decks_with_a_memory_and_reads_them():
    from cflib.crazyflie.mem import MemoryElement

    with _emulator() as emu, _session(emu) as scf:
        (decks,) = _mems(scf, MemoryElement.TYPE_DECK_MEMORY)
        (found,) = _wait(decks.query_decks)
        assert {k: m.name for k, m in found.items()} == {0: "bcLighthouse4"}
        (mem,) = found.values()
        # lighthouse.c: read, write and upgrade (its FPGA bitstream), no reset commands
        assert mem.is_started and mem.supports_read and mem.supports_write and mem.supports_fw_upgrade
        assert not (mem.is_fw_upgrade_required or mem.is_bootloader_active or mem.supports_reset_to_bootloader)
        addr, data = _wait(lambda cb: mem.read(0, 10, cb))
        assert addr == 0 and bytes(data) == bytes(10)
        mem.write_sync(0x100, b"bitstream")  # an upload, read back
        addr, data = _wait(lambda cb: mem.read(0x100, 9, cb))
        assert bytes(data) == b"bitstream"


def test_the_ai_and_colour_led_decks_memories_are_the_firmwares_and_reset_to_their_bootloaders():
    """aideck.c: two write-only memories, the ESP32's and the GAP8's; color_led_deck.c: one, with both resets."""
    from cflib.crazyflie.mem import MemoryElement

    with _emulator(decks=("bcAI", "bcColorLedBot")) as emu, _session(emu) as scf:
        (decks,) = _mems(scf, MemoryElement.TYPE_DECK_MEMORY)
        (found,) = _wait(decks.query_decks)
        assert {k: m.name for k, m in found.items()} == {0: "bcAI:esp", 1: "bcAI:gap8", 2: "bcColorLedBot:col"}
        esp, gap8, col = found[0], found[1], found[2]
        for m in (esp, gap8):
            assert m.supports_write and m.supports_fw_upgrade and not m.supports_read
            assert m.supports_reset_to_bootloader and not m.supports_reset_to_fw
        assert col.supports_read and col.supports_write
        assert col.supports_reset_to_fw and col.supports_reset_to_bootloader
        col.reset_to_bootloader()
        (found,) = _wait(decks.query_decks)
        assert found[2].is_bootloader_active and found[2].is_started and not found[0].is_bootloader_active
        found[2].reset_to_fw()
        (found,) = _wait(decks.query_decks)
        assert not found[2].is_bootloader_active


def _geometry(origin, valid=True):
    from cflib.crazyflie.mem import LighthouseBsGeometry

    geo = LighthouseBsGeometry()
    geo.origin, geo.valid = list(origin), valid
    geo.rotation_matrix = [[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]
    return geo


def _calibration(uid, phase):
    from cflib.crazyflie.mem import LighthouseBsCalibration

    calib = LighthouseBsCalibration()
    calib.uid, calib.valid, calib.sweeps[0].phase, calib.sweeps[1].tilt = uid, True, phase, -0.0475
    return calib


def test_lighthouse_geometry_and_calibration_are_written_stored_and_back_after_a_restart(tmp_path):
    """What cfclient's lighthouse tab and bitcraze's upload_geos do through cflib's LighthouseConfigWriter."""
    from cflib.crazyflie.mem import LighthouseMemHelper, MemoryElement
    from cflib.localization import LighthouseConfigWriter

    state = tmp_path / "cf.json"
    with _emulator(state) as emu, _session(emu) as scf:
        (mem,) = _mems(scf, MemoryElement.TYPE_LH)
        assert mem.size == fm.LH_CALIB_ADDRESS + 4 * fm.LH_CALIB_BYTES  # how cfclient counts 4 base stations
        assert scf.cf.param.get_value("lighthouse.systemType") == "2"
        writer = LighthouseConfigWriter(scf.cf, nr_of_base_stations=4)
        geos = {0: _geometry([-1.9, 2.4, 2.6]), 1: _geometry([1.8, -2.2, 2.5])}
        ok = _wait(lambda cb: writer.write_and_store_config(cb, geos=geos, calibs={1: _calibration(0x2C4E7A11, 0.011)}))
        assert ok == (True,)  # every write done and the firmware's LH_PERSIST_DATA answer says stored
        stored = json.loads(state.read_text())["lighthouse"]
        assert sorted(stored["geo"]) == ["0", "1", "2", "3"] and sorted(stored["calib"]) == ["0", "1", "2", "3"]
    with _emulator(state) as emu, _session(emu) as scf:  # power-cycled: the firmware reads them back from storage
        helper = LighthouseMemHelper(scf.cf)
        (read,) = _wait(helper.read_all_geos)
        assert sorted(read) == [0, 1, 2, 3]  # channels beyond the firmware's 4 fail to read and are skipped
        assert read[0].valid and read[1].valid and not read[2].valid
        assert read[0].origin == pytest.approx([-1.9, 2.4, 2.6]) and read[1].rotation_matrix[0] == [0.0, 0.0, -1.0]
        (calibs,) = _wait(helper.read_all_calibs)
        assert calibs[1].valid and calibs[1].uid == 0x2C4E7A11 and not calibs[0].valid
        assert calibs[1].sweeps[0].phase == pytest.approx(0.011) and calibs[1].sweeps[1].tilt == pytest.approx(-0.0475)


def test_lighthouse_writes_beyond_the_firmwares_base_stations_fail_and_a_partial_geometry_is_invalid():
    from cflib.crazyflie.mem import LighthouseMemHelper, MemoryElement
    from cflib.localization import LighthouseConfigWriter

    with _emulator() as emu, _session(emu) as scf:
        writer = LighthouseConfigWriter(scf.cf)  # cflib's default: 16 base stations
        assert _wait(lambda cb: writer.write_and_store_config(cb, geos={0: _geometry([0.0, 0.0, 2.0])})) == (False,)
        (mem,) = _mems(scf, MemoryElement.TYPE_LH)
        lh = next(m for m in emu.memories if m.type_id == fm.MEM_TYPE_LH)
        assert lh.struct_bytes(0, calibration=False)[fm.LH_GEO_VALID] == 1  # channel 0 was still written
        # the firmware invalidates a geometry on each write; only the write ending with the valid byte sets it
        scf.cf.mem.write(mem, 0, bytes(12), flush_queue=True)  # the origin alone
        assert emu.wait_for(lambda e: lh.struct_bytes(0, calibration=False)[fm.LH_GEO_VALID] == 0, 5)
        (read,) = _wait(LighthouseMemHelper(scf.cf).read_all_geos)
        assert not read[0].valid and read[0].origin == [0.0, 0.0, 0.0]


def test_a_colour_led_deck_takes_its_colour_and_logs_its_temperature():
    """What bitcraze's color_led_set / color_led_cycle do: find the deck, log its thermal state, set a colour."""
    from cflib.crazyflie.log import LogConfig
    from cflib.crazyflie.mem import MemoryElement

    with _emulator(decks=("bcFlow2", "bcColorLedBot")) as emu, _session(emu) as scf:
        param = scf.cf.param
        assert (param.get_value("deck.bcColorLedBot"), param.get_value("deck.bcColorLedTop")) == ("1", "0")
        assert param.get_value("deckTest.bcColorLedBot") == "0"  # a bit per failed self-test: none failed
        assert param.get_value("colorLedBot.brightCorr") == "1"  # the firmware's default: corrected
        thermal = LogConfig(name="ThermalStatus", period_in_ms=100)
        for name in ("colorLedBot.deckTemp", "colorLedBot.throttlePct"):
            thermal.add_variable(name, "uint8_t")
        got = threading.Event()
        samples: list[dict] = []
        thermal.data_received_cb.add_callback(lambda _t, data, _c: (samples.append(data), got.set()))
        scf.cf.log.add_config(thermal)
        thermal.start()
        assert got.wait(10)
        assert samples[0] == {"colorLedBot.deckTemp": 25, "colorLedBot.throttlePct": 0}
        wrgb = (0 << 24) | (255 << 16) | (0 << 8) | 100  # 0xWWRRGGBB
        param.set_value("colorLedBot.wrgb8888", wrgb)
        assert emu.wait_for(lambda e: e.params[toc.param_index("colorLedBot", "wrgb8888")] == wrgb, 5)
        (deck_mems,) = _mems(scf, MemoryElement.TYPE_DECK_MEMORY)
        (found,) = _wait(deck_mems.query_decks)
        assert [m.name for m in found.values()] == ["bcColorLedBot:col"]  # driver name ":" memory id
        (ow_flow,) = _mems(scf, MemoryElement.TYPE_1W)  # the colour LED deck is a DeckCtrl deck, not 1-wire
        (ctrl,) = _mems(scf, MemoryElement.TYPE_DECKCTRL)
        _wait(ctrl.update)
        assert ctrl.valid and (ctrl.vid, ctrl.pid, ctrl.name) == (0xBC, 0x13, "bcColorLedBot")
        assert ctrl.elements["Manufacturing date"] == "2025-06-01"


def test_the_active_marker_deck_has_the_firmwares_ids_and_deck_id():
    with _emulator(decks=("bcActiveMarker",)) as emu, _session(emu) as scf:
        ids = [int(scf.cf.param.get_value(f"activeMarker.{side}")) for side in ("front", "back", "left", "right")]
        assert ids == [1, 3, 4, 2] and scf.cf.param.get_value("activeMarker.mode") == "3"  # qualisys
        assert fm.DECK_IDS["bcActiveMarker"] == (0xBC, 0x11) and emu.memories[1].data[5:7] == bytes([0xBC, 0x11])


def test_a_deckctrl_image_keeps_its_size_and_checksum_with_a_name_too_long_for_it():
    image = fm.deckctrl_image("bcSomeVeryLongDeckName", 0xBC, 0x13)
    assert len(image) == fm.DECKCTRL_BYTES and sum(image[:32]) % 256 == 0
    assert bytes(image[7:22]) == b"bcSomeVeryLongD"[:14] + b"\x00"  # 14 characters and the NUL
