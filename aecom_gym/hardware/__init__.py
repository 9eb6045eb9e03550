"""Hardware adapter layer: FeeTech STS servo bus, sensor-board link, UAV state sources.

Needs the ``hardware`` extra (pyserial, pymavlink): ``pip install aecom-gym[hardware]``.
Names are imported lazily, so ``import aecom_gym.hardware`` stays cheap and pymavlink is only
loaded when :class:`MavlinkSource` is used. Usage: ``docs/hardware.md``.

Submodules: :mod:`.registers` (STS control table), :mod:`.sts_codec` (frames),
:mod:`.sts` (:class:`STSBus`), :mod:`.sim_servo` (:class:`SimulatedServoBus`),
:mod:`.board_protocol`, :mod:`.board` (:class:`SensorBoard`), :mod:`.sim_board`
(:class:`SimulatedSensorBoard`), :mod:`.uav_state`, :mod:`.errors`.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

try:
    import serial as _serial

    _serial.serial_for_url  # noqa: B018 - the wrong "serial" package lacks it
except (ImportError, AttributeError) as _exc:
    raise ImportError(
        "aecom_gym.hardware needs pyserial (and pymavlink): pip install aecom-gym[hardware]"
    ) from _exc

_EXPORTS = {
    "STSBus": "sts",
    "STSBusConfig": "sts",
    "ServoFeedback": "sts",
    "FEEDBACK_ADDRESS": "sts",
    "FEEDBACK_LENGTH": "sts",
    "SimulatedServoBus": "sim_servo",
    "ServoModel": "sim_servo",
    "ServoCommand": "sim_servo",
    "Fault": "sim_servo",
    "SensorBoard": "board",
    "SensorBoardConfig": "board",
    "PwmConfig": "board",
    "BoardSample": "board_protocol",
    "BoardVersion": "board_protocol",
    "BoardStatus": "board_protocol",
    "SimulatedSensorBoard": "sim_board",
    "BoardState": "sim_board",
    "BoardFault": "sim_board",
    "UavState": "uav_state",
    "UavStateSource": "uav_state",
    "BenchMountSource": "uav_state",
    "MavlinkSource": "uav_state",
    "STEPS_PER_REV": "registers",
    "HardwareAeComEnv": "env",
    "SafetyConfig": "safety",
    "SafetyFilter": "safety",
    "SafetyStop": "safety",
    "Calibration": "calibration",
    "CalibrationConfig": "calibration",
    "SimulatedAecomPlant": "sim_plant",
    "ServoErrorBit": "sts_codec",
    **{
        name: "errors"
        for name in (
            "SerialPortError",
            "PortNotFoundError",
            "PortBusyError",
            "STSError",
            "STSTimeout",
            "STSChecksumError",
            "STSProtocolError",
            "STSServoError",
            "BoardError",
            "BoardTimeout",
            "BoardStaleError",
            "BoardCRCError",
            "BoardVersionError",
            "BoardNack",
            "UavStateError",
            "UavStateStale",
        )
    },
}

__all__ = [
    "BenchMountSource",
    "Calibration",
    "CalibrationConfig",
    "HardwareAeComEnv",
    "SafetyConfig",
    "SafetyFilter",
    "SafetyStop",
    "SimulatedAecomPlant",
    "BoardCRCError",
    "BoardError",
    "BoardFault",
    "BoardNack",
    "BoardSample",
    "BoardStaleError",
    "BoardState",
    "BoardStatus",
    "BoardTimeout",
    "BoardVersion",
    "BoardVersionError",
    "FEEDBACK_ADDRESS",
    "FEEDBACK_LENGTH",
    "Fault",
    "MavlinkSource",
    "PortBusyError",
    "PortNotFoundError",
    "PwmConfig",
    "STEPS_PER_REV",
    "STSBus",
    "STSBusConfig",
    "STSChecksumError",
    "STSError",
    "STSProtocolError",
    "STSServoError",
    "STSTimeout",
    "SensorBoard",
    "SensorBoardConfig",
    "SerialPortError",
    "ServoCommand",
    "ServoErrorBit",
    "ServoFeedback",
    "ServoModel",
    "SimulatedSensorBoard",
    "SimulatedServoBus",
    "UavState",
    "UavStateError",
    "UavStateSource",
    "UavStateStale",
]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:
    from .board import PwmConfig, SensorBoard, SensorBoardConfig
    from .board_protocol import BoardSample, BoardStatus, BoardVersion
    from .errors import (
        BoardCRCError,
        BoardError,
        BoardNack,
        BoardStaleError,
        BoardTimeout,
        BoardVersionError,
        PortBusyError,
        PortNotFoundError,
        SerialPortError,
        STSChecksumError,
        STSError,
        STSProtocolError,
        STSServoError,
        STSTimeout,
        UavStateError,
        UavStateStale,
    )
    from .registers import STEPS_PER_REV
    from .sim_board import BoardFault, BoardState, SimulatedSensorBoard
    from .sim_servo import Fault, ServoCommand, ServoModel, SimulatedServoBus
    from .sts import FEEDBACK_ADDRESS, FEEDBACK_LENGTH, ServoFeedback, STSBus, STSBusConfig
    from .sts_codec import ServoErrorBit
    from .uav_state import BenchMountSource, MavlinkSource, UavState, UavStateSource
