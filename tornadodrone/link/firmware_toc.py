"""The log and parameter tables (TOCs) the Crazyflie emulator serves, with the firmware's names and types.

Names, groups and storage types follow the ``LOG_ADD``/``PARAM_ADD`` declarations of
bitcraze/crazyflie-firmware (read through the search tool):

| group | firmware source |
|---|---|
| ``stateEstimate``, ``stateEstimateZ``, ``stabilizer``, ``ctrltarget`` | src/modules/src/stabilizer.c |
| ``kalman`` (log and params) | src/modules/src/kalman_core/kalman_core.c, src/modules/src/estimator_kalman.c |
| ``pm`` | src/hal/src/pm_stm32f4.c |
| ``motor`` | src/modules/src/power_distribution_quadrotor.c (``LOG_UINT32 m1..m4``) |
| ``pwm`` | src/drivers/src/motors.c (``LOG_UINT32 m1_pwm..m4_pwm``) |
| ``supervisor.info``, ``sys.*``, ``stabilizer.stop``, ``system.arm`` | src/modules/src/supervisor.c |
| ``pid_attitude``, ``pid_rate`` | src/modules/src/controller/attitude_pid_controller.c |
| ``posCtlPid``, ``velCtlPid`` | src/modules/src/controller/position_controller_pid.c |
| ``commander.enHighLevel`` | src/modules/src/crtp_commander_high_level.c |
| ``locSrv`` | src/modules/src/crtp_localization_service.c |
| ``deck.bc*`` | src/deck/core/deck_core.c (one read-only ``uint8`` per deck driver) |
| ``led.bitmask`` | src/modules/src/platformservice (led param) |
| ``ring.*`` | src/deck/drivers/src/ledring12.c (the glowstep and fadeTime defaults are ours) |
| ``activeMarker.*`` | src/deck/drivers/src/activeMarkerDeck.c |
| ``colorLedBot.*``, ``colorLedTop.*``, ``deckTest.bcColorLed*`` | src/deck/drivers/src/color_led_deck.c |
| ``controller.*`` | src/modules/src/controller/controller_pid.c |
| ``range.*`` | src/deck/drivers/src/zranger2.c, multiranger.c |
| ``cpu.*``, ``firmware.*`` | src/hal/src/... (read-only build facts) |

Default gains are the firmware's platform defaults (src/platform/interface/platform_defaults.h);
with the ``dsl`` controller the emulator stores them but flies the world's own PID, so they take
effect only with a controller that reads them. Values here are our own table, not copied code.
"""

from __future__ import annotations

from typing import NamedTuple

# Log type ids (cflib/crazyflie/log.py LogTocElement.types; firmware log.h LOG_UINT8 ...).
LOG_UINT8, LOG_UINT16, LOG_UINT32, LOG_INT8, LOG_INT16, LOG_INT32, LOG_FLOAT, LOG_FP16 = 1, 2, 3, 4, 5, 6, 7, 8
# struct format per log type id
LOG_FORMATS = {LOG_UINT8: "<B", LOG_UINT16: "<H", LOG_UINT32: "<I", LOG_INT8: "<b", LOG_INT16: "<h",
               LOG_INT32: "<i", LOG_FLOAT: "<f", LOG_FP16: "<e"}  # fmt: skip
# Param type ids (cflib/crazyflie/param.py ParamTocElement.types; firmware param.h).
P_INT8, P_INT16, P_INT32, P_FP16, P_FLOAT, P_UINT8, P_UINT16, P_UINT32 = 0x00, 0x01, 0x02, 0x05, 0x06, 0x08, 0x09, 0x0A
PARAM_FORMATS = {P_INT8: "<b", P_INT16: "<h", P_INT32: "<i", P_FP16: "<e", P_FLOAT: "<f", P_UINT8: "<B",
                 P_UINT16: "<H", P_UINT32: "<I"}  # fmt: skip
PARAM_RONLY = 0x40  # metadata bit: read-only (firmware param.h PARAM_RONLY)
PARAM_EXTENDED = 0x10  # metadata bit: extended type follows (persistent), cflib param.py


class LogVar(NamedTuple):
    """One log TOC entry: ``group.name`` stored as ``type_id`` (a ``LOG_*`` id)."""

    group: str
    name: str
    type_id: int


class ParamDef(NamedTuple):
    """One param TOC entry with its default value."""

    group: str
    name: str
    type_id: int
    default: float
    readonly: bool = False
    persistent: bool = False


def _logs(group: str, type_id: int, names: str) -> list[LogVar]:
    return [LogVar(group, n, type_id) for n in names.split()]


LOG_TOC: list[LogVar] = [
    *_logs("stateEstimate", LOG_FLOAT, "x y z vx vy vz ax ay az roll pitch yaw qx qy qz qw"),
    *_logs("stateEstimateZ", LOG_INT16, "x y z vx vy vz"),  # mm, mm/s
    *_logs("stabilizer", LOG_FLOAT, "roll pitch yaw thrust"),
    *_logs("ctrltarget", LOG_FLOAT, "x y z vx vy vz ax ay az roll pitch yaw"),
    *_logs("gyro", LOG_FLOAT, "x y z"),  # deg/s
    *_logs("acc", LOG_FLOAT, "x y z"),  # g
    *_logs("pm", LOG_FLOAT, "vbat chargeCurrent"),
    LogVar("pm", "vbatMV", LOG_UINT16),
    LogVar("pm", "state", LOG_INT8),
    LogVar("pm", "batteryLevel", LOG_UINT8),
    LogVar("kalman", "inFlight", LOG_UINT8),
    *_logs("kalman", LOG_FLOAT, "stateX stateY stateZ statePX statePY statePZ stateD0 stateD1 stateD2 "
                                "varX varY varZ varPX varPY varPZ varD0 varD1 varD2 q0 q1 q2 q3"),  # fmt: skip
    *_logs("motor", LOG_UINT32, "m1 m2 m3 m4"),
    *_logs("motor", LOG_INT32, "m1req m2req m3req m4req"),
    *_logs("pwm", LOG_UINT32, "m1_pwm m2_pwm m3_pwm m4_pwm"),  # src/drivers/src/motors.c: the timers' ratios
    LogVar("supervisor", "info", LOG_UINT16),
    *_logs("sys", LOG_UINT8, "canfly isFlying isTumbled"),
    *_logs("locSrv", LOG_FLOAT, "x y z qx qy qz qw"),
    LogVar("range", "zrange", LOG_UINT16),  # mm, from the flow deck's ToF sensor
    *_logs("range", LOG_UINT16, "front back left right up"),  # mm, multiranger deck (multiranger.c)
    *_logs("controller", LOG_FLOAT, "cmd_thrust cmd_roll cmd_pitch cmd_yaw roll pitch yaw rollRate pitchRate yawRate"),
    *_logs("activeMarker", LOG_UINT8, "btSns i2cOk"),
    LogVar("lighthouse", "status", LOG_UINT8),  # lighthouse_core.c: 0 no base station received
    *_logs("lighthouse", LOG_UINT16, "bsAvailable bsReceive bsActive bsCalUd bsCalCon"),  # bitmaps by channel
    *[v for side in ("Bot", "Top") for v in (*_logs(f"colorLed{side}", LOG_UINT8, "deckTemp throttlePct"),
                                             *_logs(f"colorLed{side}", LOG_UINT16, "ledCurR ledCurG ledCurB ledCurW"))],
]


def _params(group: str, type_id: int, spec: str, **flags: bool) -> list[ParamDef]:
    """``spec``: ``name=default`` pairs separated by spaces."""
    out = []
    for item in spec.split():
        name, value = item.split("=")
        out.append(ParamDef(group, name, type_id, float(value), **flags))
    return out


_ATT = "roll_kp=6 roll_ki=3 roll_kd=0 roll_kff=0 pitch_kp=6 pitch_ki=3 pitch_kd=0 pitch_kff=0 " \
       "yaw_kp=6 yaw_ki=1 yaw_kd=0.35 yaw_kff=0"  # fmt: skip
_RATE = "roll_kp=250 roll_ki=500 roll_kd=2.5 roll_kff=0 pitch_kp=250 pitch_ki=500 pitch_kd=2.5 pitch_kff=0 " \
        "yaw_kp=120 yaw_ki=16.7 yaw_kd=0 yaw_kff=0"  # fmt: skip
_POS = "xKp=2 xKi=0 xKd=0 xKff=0 yKp=2 yKi=0 yKd=0 yKff=0 zKp=2 zKi=0.5 zKd=0 zKff=0 " \
       "rLimit=20 pLimit=20 xVelMax=1 yVelMax=1 zVelMax=1"  # fmt: skip
_VEL = "vxKp=25 vxKi=1 vxKd=0 vxKFF=0 vyKp=25 vyKi=1 vyKd=0 vyKFF=0 vzKp=25 vzKi=15 vzKd=0 vzKFF=0"
DECKS = ("bcFlow2", "bcZRanger2", "bcLighthouse4", "bcLoco", "bcMultiranger", "bcLedRing", "bcAI", "bcActiveMarker",
         "bcColorLedBot", "bcColorLedTop")
COLOR_LED_DECKS = ("bcColorLedBot", "bcColorLedTop")

PARAM_TOC: list[ParamDef] = [
    ParamDef("commander", "enHighLevel", P_UINT8, 1),
    *_params("stabilizer", P_UINT8, "estimator=2 controller=1 stop=0"),
    ParamDef("system", "arm", P_INT8, 0),
    *_params("pid_attitude", P_FLOAT, _ATT, persistent=True),
    ParamDef("pid_attitude", "yawMaxDelta", P_FLOAT, 0.0, persistent=True),
    *_params("pid_rate", P_FLOAT, _RATE, persistent=True),
    *_params("posCtlPid", P_FLOAT, _POS, persistent=True),
    ParamDef("posCtlPid", "thrustBase", P_UINT16, 36000, persistent=True),
    ParamDef("posCtlPid", "thrustMin", P_UINT16, 20000, persistent=True),
    *_params("velCtlPid", P_FLOAT, _VEL, persistent=True),
    *_params("kalman", P_UINT8, "resetEstimation=0 quadIsFlying=0 robustTdoa=0 robustTwr=0"),
    *_params("kalman", P_FLOAT, "pNAcc_xy=0.5 pNAcc_z=1 pNVel=0 pNPos=0 pNAtt=0 mNBaro=2 mNGyro_rollpitch=0.1 "
                                "mNGyro_yaw=0.1 initialX=0 initialY=0 initialZ=0 initialYaw=0"),  # fmt: skip
    ParamDef("locSrv", "enRangeStreamFP32", P_UINT8, 0),
    *_params("locSrv", P_FLOAT, "extPosStdDev=0.01 extQuatStdDev=0.0045"),
    *[ParamDef("deck", d, P_UINT8, 0, readonly=True) for d in DECKS],
    ParamDef("led", "bitmask", P_UINT8, 0),
    ParamDef("ring", "effect", P_UINT8, 6, persistent=True),
    ParamDef("ring", "neffect", P_UINT32, 19, readonly=True),
    *_params("ring", P_UINT8, "solidRed=20 solidGreen=20 solidBlue=20 headlightEnable=0"),
    *_params("ring", P_FLOAT, "glowstep=0.05 emptyCharge=3.1 fullCharge=4.2"),
    ParamDef("ring", "fadeColor", P_UINT32, 0),
    ParamDef("ring", "fadeTime", P_FLOAT, 0.5),
    *_params("activeMarker", P_UINT8, "front=1 back=3 left=4 right=2 mode=3", persistent=True),
    ParamDef("activeMarker", "poll", P_UINT8, 0),
    *[p for side in ("Bot", "Top") for p in (ParamDef(f"colorLed{side}", "wrgb8888", P_UINT32, 0),
                                             ParamDef(f"colorLed{side}", "brightCorr", P_UINT8, 1))],
    # deckTest.bcColorLed*: a bit per failed self-test (protocol version, LED position, I2C address pin), 0 all passed
    *[ParamDef("deckTest", d, P_UINT8, 0, readonly=True) for d in COLOR_LED_DECKS],
    *_params("lighthouse", P_UINT8, "method=1 bsCalibReset=0 systemType=2"),  # lighthouse_core.c
    *_params("lighthouse", P_FLOAT, "sweepStd=0.0004 sweepStd2=0.001"),  # lighthouse_position_est.c
    ParamDef("cpu", "flash", P_UINT16, 1024, readonly=True),
    *_params("cpu", P_UINT32, "id0=84 id1=79 id2=82", readonly=True),
    *_params("firmware", P_UINT32, "revision0=0 revision1=0", readonly=True),
    ParamDef("firmware", "modified", P_UINT8, 0, readonly=True),
]


def _gain_fields() -> dict[tuple[str, str], str]:
    """Which :class:`~tornadodrone.env.controllers.crazyflie_pid.CrazyfliePidParams` field each gain param sets.

    The modelled cascade has one gain for x and y (roll and pitch), as the firmware's defaults
    do: writing either of a pair sets it. The attitude and rate ``kff`` terms are not modelled.
    """
    out: dict[tuple[str, str], str] = {}
    for axis, field in (("roll", "rp"), ("pitch", "rp"), ("yaw", "yaw")):
        for term in ("kp", "ki", "kd"):
            out[("pid_attitude", f"{axis}_{term}")] = f"att_{term}_{field}"
            out[("pid_rate", f"{axis}_{term}")] = f"rate_{term}_{field}"
    for axis, field in (("x", "xy"), ("y", "xy"), ("z", "z")):
        for term, ours in (("Kp", "kp"), ("Ki", "ki"), ("Kd", "kd"), ("Kff", "kff")):
            out[("posCtlPid", f"{axis}{term}")] = f"pos_{ours}_{field}"
        for term, ours in (("Kp", "kp"), ("Ki", "ki"), ("Kd", "kd"), ("KFF", "kff")):
            out[("velCtlPid", f"v{axis}{term}")] = f"vel_{ours}_{field}"
    out |= {("pid_attitude", "yawMaxDelta"): "yaw_max_delta_deg", ("posCtlPid", "rLimit"): "rp_limit_deg",
            ("posCtlPid", "pLimit"): "rp_limit_deg", ("posCtlPid", "xVelMax"): "vel_max_xy_mps",
            ("posCtlPid", "yVelMax"): "vel_max_xy_mps", ("posCtlPid", "zVelMax"): "vel_max_z_mps",
            ("posCtlPid", "thrustBase"): "thrust_base", ("posCtlPid", "thrustMin"): "thrust_min"}  # fmt: skip
    return out


GAIN_FIELDS = _gain_fields()


def param_index(group: str, name: str) -> int:
    """TOC index of ``group.name``; raises KeyError."""
    for i, p in enumerate(PARAM_TOC):
        if (p.group, p.name) == (group, name):
            return i
    raise KeyError(f"{group}.{name}")


def log_index(group: str, name: str) -> int:
    """TOC index of log variable ``group.name``; raises KeyError."""
    for i, v in enumerate(LOG_TOC):
        if (v.group, v.name) == (group, name):
            return i
    raise KeyError(f"{group}.{name}")
