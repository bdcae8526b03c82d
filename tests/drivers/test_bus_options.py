"""Bus options as python-can has them: the command line first, then python-can's own
configuration (CAN_* environment, then ~/.canrc) exactly as ``can.util.load_config`` merges it,
``--bus`` as the shorthand, slcan's ``@`` as its serial speed. Buses are python-can's
``virtual`` interface; HOME is a temporary folder so that no real configuration takes part."""

from __future__ import annotations

import inspect
import uuid

import can
import cantools
import pytest

from enps_drivers.bus import bus_config, bus_settings, describe, open_bus
from enps_drivers.dbc import BENCH_DBC, load_protocol
from hil.cli import build_parser, bus_argv, bus_from_args, main

PROTOCOL = load_protocol()
HOST_CMD = PROTOCOL.frame("HOST_CMD").frame_id


def _canrc(home, **values):
    lines = ["[default]"] + [f"{k} = {v}" for k, v in values.items()]
    (home / ".canrc").write_text("\n".join(lines) + "\n")


def _channel() -> str:
    return f"hil-opt-{uuid.uuid4().hex[:8]}"


def test_the_config_file_alone_names_the_bus(home):
    ch = _channel()
    _canrc(home, interface="virtual", channel=ch, bitrate=250000)
    assert bus_settings(None) == {"interface": "virtual", "channel": ch, "bitrate": 250000}
    with open_bus(None) as rx, can.Bus(interface="virtual", channel=ch) as tx:
        tx.send(can.Message(arbitration_id=HOST_CMD, data=b"\0" * 8, is_extended_id=False))
        assert rx.recv(timeout=1.0).arbitration_id == HOST_CMD


def test_environment_before_file_and_command_line_before_both(home, monkeypatch):
    # python-can's order (can.util.load_config): given config, CAN_* environment, config files
    _canrc(home, interface="virtual", channel="from-file", bitrate=250000, receive_own_messages="True")
    monkeypatch.setenv("CAN_CHANNEL", "from-env")
    assert bus_settings(None) == {"interface": "virtual", "channel": "from-env", "bitrate": 250000,
                                  "receive_own_messages": True}
    assert bus_settings(bus_config(channel="from-cli", bitrate=500000)) == {
        "interface": "virtual", "channel": "from-cli", "bitrate": 500000,
        "receive_own_messages": True}
    # the same as python-can's own merge of the same sources
    assert bus_settings(bus_config(channel="from-cli")) == dict(
        can.util.load_config(config={"channel": "from-cli"}))


def _parse(argv):
    return build_parser("send").parse_args(["send", "HOST_CMD", *argv])


@pytest.mark.parametrize("argv, settings", [
    (["-i", "virtual", "-c", "x", "-b", "500000"],
     {"interface": "virtual", "channel": "x", "bitrate": 500000}),
    (["--bus", "virtual:x@500000"], {"interface": "virtual", "channel": "x", "bitrate": 500000}),
    (["--bus", "virtual:x", "-b", "500000"], {"interface": "virtual", "channel": "x", "bitrate": 500000}),
    (["--interface", "virtual", "--channel", "x", "--fd", "--data-bitrate", "2000000"],
     {"interface": "virtual", "channel": "x", "fd": True, "data_bitrate": 2000000}),
    # values cast as python-can's --bus-kwargs casts them (can.util.cast_from_string)
    (["-i", "virtual", "-c", "x", "--bus-kwargs", "receive_own_messages=true", "preserve_timestamps=0",
      "app_name=HiL", "timeout=0.5"],
     {"interface": "virtual", "channel": "x", "receive_own_messages": True, "preserve_timestamps": 0,
      "app_name": "HiL", "timeout": 0.5}),
    # python-can's slcan reads CHANNEL@N as the serial speed; the CAN bit rate is -b
    (["--bus", "slcan:/dev/ttyACM0@115200", "-b", "500000"],
     {"interface": "slcan", "channel": "/dev/ttyACM0", "tty_baudrate": 115200, "bitrate": 500000}),
])
def test_options_give_the_settings(home, argv, settings):
    assert bus_settings(bus_from_args(_parse(argv))) == settings


def test_slcan_serial_speed_is_the_keyword_python_can_takes():
    from can.interfaces.slcan import slcanBus
    params = inspect.signature(slcanBus.__init__).parameters
    assert "tty_baudrate" in params and "bitrate" in params
    assert bus_settings("slcan:/dev/ttyACM0@115200")["tty_baudrate"] == 115200
    assert "bitrate" not in bus_settings("slcan:/dev/ttyACM0@115200")


def test_bus_kwargs_reach_the_interface(home):
    # receive_own_messages is python-can's virtual bus keyword: on, a bus hears its own frames
    cfg = bus_config(interface="virtual", channel=_channel(), bus_kwargs={"receive_own_messages": True})
    with open_bus(cfg) as bus:
        bus.send(can.Message(arbitration_id=HOST_CMD, data=b"\0" * 8, is_extended_id=False))
        echo = bus.recv(timeout=1.0)
    assert echo is not None and echo.arbitration_id == HOST_CMD


def test_another_process_gets_the_same_bus(home):
    settings = bus_settings(bus_config("virtual:x@500000", fd=True, data_bitrate=2000000,
                                       bus_kwargs={"receive_own_messages": True}))
    again = bus_settings(bus_from_args(_parse(bus_argv(settings))))
    assert again == settings
    assert describe(settings) == "virtual:x@500000 fd data_bitrate=2000000 receive_own_messages=True"


@pytest.mark.parametrize("how", ["options", "environment", "file"])
def test_hil_send_on_each_way_of_naming_the_bus(home, monkeypatch, how):
    ch = _channel()
    argv = ["send", "HOST_CMD", "Tick=321"]
    if how == "options":
        argv[1:1] = ["-i", "virtual", "-c", ch]
    elif how == "environment":
        monkeypatch.setenv("CAN_INTERFACE", "virtual")
        monkeypatch.setenv("CAN_CHANNEL", ch)
    else:
        _canrc(home, interface="virtual", channel=ch)
    db = cantools.database.load_file(str(BENCH_DBC))
    with can.Bus(interface="virtual", channel=ch) as listener:
        assert main(argv) == 0
        msg = listener.recv(timeout=1.0)
    assert msg is not None and msg.arbitration_id == HOST_CMD
    assert db.decode_message(msg.arbitration_id, bytes(msg.data))["Tick"] == 321
