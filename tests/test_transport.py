"""The bus layer: spec strings, the host-local fallback between processes, and the documented errors."""

from __future__ import annotations

import socket
import subprocess
import sys
import textwrap

import can
import pytest

from canbus.frame import Frame
from canbus.transport import TransportError, TransportSpec, default_spec, open_bus, receive
from tests.conftest import HAS_AF_CAN, needs_socketcan


@pytest.mark.parametrize(
    ("spec", "interface", "channel_2", "bitrate"),
    [
        ("socketcan:vcan*", "socketcan", "vcan2", None),
        ("socketcan:can0", "socketcan", "can0", None),
        ("virtual:bench*", "virtual", "bench2", None),
        ("udp", "udp", "239.74.163.10:43202", None),
        ("udp:239.1.2.3:50000", "udp", "239.1.2.3:50002", None),
        ("pcan:PCAN_USBBUS*@1000000", "pcan", "PCAN_USBBUS2", 1_000_000),
    ],
)
def test_spec_strings(spec, interface, channel_2, bitrate):
    parsed = TransportSpec.parse(spec)
    assert (parsed.interface, parsed.channel_for(2), parsed.bitrate) == (interface, channel_2, bitrate)
    assert TransportSpec.parse(str(parsed)) == parsed


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("", "empty transport spec"),
        ("foo:bar", "unknown transport 'foo'"),
        ("socketcan", "has no channel"),
        ("pcan:PCAN_USBBUS1@fast", "bit rate 'fast'"),
        ("udp:239.1.2.3:80", "UDP port '80'"),
    ],
)
def test_garbage_specs_are_rejected_with_a_reason(spec, message):
    with pytest.raises(TransportError, match=message):
        TransportSpec.parse(spec)


def test_udp_group_must_be_ipv4_multicast():
    with pytest.raises(TransportError, match="not an IPv4 multicast group"):
        open_bus("udp:192.168.1.5:50000")


def test_fallback_sends_with_ttl_zero(udp_spec):
    bus = open_bus(udp_spec, 0, node="probe")
    try:
        sock = bus._multicast._socket  # python-can keeps the socket private; the TTL is the safety property
        assert sock.getsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL) == 0
    finally:
        bus.shutdown()


@pytest.mark.skipif(HAS_AF_CAN, reason="checks the message for a kernel without AF_CAN")
def test_missing_socketcan_says_what_to_run():
    with pytest.raises(TransportError) as info:
        open_bus("socketcan:vcan0")
    text = str(info.value)
    for command in ("sudo modprobe vcan", "sudo ip link add dev vcan0 type vcan", "sudo ip link set up vcan0"):
        assert command in text
    assert default_spec(5) == "udp"


@needs_socketcan
def test_missing_vcan_interface_says_what_to_run():
    with pytest.raises(TransportError) as info:
        open_bus("socketcan:vcan97")
    assert "vcan97 does not exist" in str(info.value)
    assert "sudo ip link add dev vcan97 type vcan" in str(info.value)


@needs_socketcan
def test_socketcan_round_trip_between_two_bus_objects():
    tx, rx = open_bus("socketcan:vcan0", node="a"), open_bus("socketcan:vcan0", node="b")
    try:
        tx.send(can.Message(arbitration_id=0x123, data=b"\x01\x02", is_extended_id=False))
        frame = receive(rx, "can0", 2.0)
        assert frame is not None and (frame.arbitration_id, frame.data) == (0x123, b"\x01\x02")
        assert isinstance(frame.timestamp_ns, int) and frame.timestamp_ns > 0
    finally:
        tx.shutdown()
        rx.shutdown()


SENDER = textwrap.dedent(
    """
    import sys
    from canbus.transport import open_bus, receive
    spec, count = sys.argv[1], int(sys.argv[2])
    bus = open_bus(spec, 1, node="child")
    try:
        print("ready", flush=True)
        go = None
        while go is None or go.arbitration_id != 0x080:
            go = receive(bus, "can1", 10.0)
            if go is None:
                sys.exit("no go frame")
        import can
        for i in range(count):
            bus.send(can.Message(arbitration_id=0x180 + i % 17, data=i.to_bytes(4, "little"), is_extended_id=False))
    finally:
        bus.shutdown()
    """
)


def test_fallback_between_two_processes_delivers_every_frame_in_order(udp_spec):
    bus = open_bus(udp_spec, 1, node="parent")
    child = subprocess.Popen([sys.executable, "-c", SENDER, udp_spec, "500"], stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "ready"
        received: list[Frame] = []
        go = can.Message(arbitration_id=0x080, data=b"\x00\x00", is_extended_id=False)
        bus.send(go)
        while len(received) < 500:
            frame = receive(bus, "can1", 5.0)
            assert frame is not None, f"only {len(received)} of 500 frames arrived"
            received.append(frame)
        assert [int.from_bytes(f.data, "little") for f in received] == list(range(500))
        assert all(f.sender == "child" and f.bus == "can1" for f in received)
        assert all(isinstance(f.timestamp_ns, int) for f in received)
        assert receive(bus, "can1", 0.2) is None  # own "go" frame was not echoed back, nothing extra
        assert child.wait(10) == 0
    finally:
        if child.poll() is None:
            child.kill()
        child.wait(5)
        bus.shutdown()


def test_frame_message_conversion_keeps_integer_nanoseconds():
    frame = Frame("can0", 0x181, b"\x01" * 8, timestamp_ns=1_797_000_000_123_456_789)
    msg = frame.to_message()
    back = Frame.from_message("can0", msg, frame.timestamp_ns)
    assert back == frame


def test_missing_vcan_interface_message_on_any_kernel(monkeypatch):
    """The message for an absent vcan interface, checked here too (the VM lane checks it with real SocketCAN)."""
    import canbus.transport as transport

    monkeypatch.setattr(transport, "socketcan_available", lambda: True)
    monkeypatch.setattr(transport, "network_interface_exists", lambda name: False)
    with pytest.raises(TransportError) as info:
        open_bus("socketcan:vcan*", 3)
    text = str(info.value)
    assert "CAN interface vcan3 does not exist" in text
    for command in ("sudo modprobe vcan", "sudo ip link add dev vcan3 type vcan", "sudo ip link set up vcan3"):
        assert command in text


@pytest.mark.parametrize(
    ("af_can", "interfaces", "expected"),
    [(True, 5, "socketcan:vcan*"), (True, 4, "udp"), (False, 5, "udp")],
)
def test_transport_selection_prefers_socketcan_when_every_vcan_exists(monkeypatch, af_can, interfaces, expected):
    import canbus.transport as transport

    monkeypatch.setattr(transport, "socketcan_available", lambda: af_can)
    monkeypatch.setattr(transport, "network_interface_exists", lambda name: int(name[4:]) < interfaces)
    assert default_spec(5) == expected


@needs_socketcan
def test_with_vcan0_to_4_the_default_transport_is_socketcan():
    assert default_spec(5) == "socketcan:vcan*"
