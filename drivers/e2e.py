"""End-to-end protection of a frame: CRC-8 SAE J1850 and the alive counter (AUTOSAR E2E profile 1).

The CRC is the AUTOSAR CRC library's ``Crc_CalculateCRC8``: polynomial 0x1D, start value 0xFF,
final XOR 0xFF, no reflection (AUTOSAR SWS CRC Library, "8-bit SAE J1850 CRC Calculation"; check
value of ASCII "123456789" is 0x4B). E2E profile 1 chains that function over the data ID and the
payload, and removes the final XOR once more at the end (AUTOSAR SWS E2E Library, E2E_P01Protect
with data ID mode BOTH). The net effect, which is what a firmware author implements, is the same
polynomial with start value 0x00 and no final XOR over, in order:

    data ID low byte, data ID high byte, every payload byte except the CRC byte (byte 0 first)

:func:`p01_crc` computes exactly that; the tests check it against the AUTOSAR CRC vectors and
against published E2E profile 1 vectors.
"""

from __future__ import annotations

from enps_drivers.generated import define

POLYNOMIAL = 0x1D  # x^8 + x^4 + x^3 + x^2 + 1, SAE J1850


def _table(poly: int) -> tuple[int, ...]:
    rows = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ poly) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        rows.append(crc)
    return tuple(rows)


_TABLE = _table(POLYNOMIAL)
CRC_TABLE = _TABLE          # for generated code that computes the CRC inline (p01_crc_source)


def _register(data: bytes | bytearray, register: int) -> int:
    table = _TABLE
    for byte in data:
        register = table[register ^ byte]
    return register


def crc8_sae_j1850(data: bytes | bytearray, start: int = 0xFF, first_call: bool = True) -> int:
    """AUTOSAR ``Crc_CalculateCRC8(data, len, start, first_call)``.

    With ``first_call`` the register starts at 0xFF and ``start`` is ignored; otherwise ``start`` is
    the result of the previous call (the library undoes its final XOR before going on).
    """
    register = 0xFF if first_call else (start ^ 0xFF)
    return _register(data, register) ^ 0xFF


def p01_crc(data_id: int, payload: bytes | bytearray, crc_byte: int) -> int:
    """E2E profile 1 CRC (data ID mode BOTH) of ``payload``, skipping the byte at ``crc_byte``."""
    register = _TABLE[_TABLE[data_id & 0xFF] ^ (data_id >> 8)]
    register = _register(payload[:crc_byte], register)
    return _register(payload[crc_byte + 1:], register)


def p01_crc_function(data_id: int, crc_byte: int, length: int):
    """A CRC function for one frame, with the data ID folded in and the loop unrolled.

    Returns ``f(payload) -> int``; the per-tick path calls it, so it is built once per frame.
    """
    source = "def crc(p, t=_t):\n" + p01_crc_source(data_id, crc_byte, length) + "    return r\n"
    return define(source, f"<p01 crc 0x{data_id:04X}>", {"_t": _TABLE})["crc"]


def p01_crc_source(data_id: int, crc_byte: int, length: int, indent: str = "    ") -> str:
    """The lines of :func:`p01_crc_function`'s body: ``r`` becomes the CRC of the payload ``p``,
    with the table as ``t`` (for a generated function that checks the CRC inline)."""
    seed = _TABLE[_TABLE[data_id & 0xFF] ^ (data_id >> 8)]
    lines = [f"r = {seed}"] + [f"r = t[r ^ p[{i}]]" for i in range(length) if i != crc_byte]
    return "".join(f"{indent}{line}\n" for line in lines)


def next_counter(counter: int, modulus: int) -> int:
    """The alive counter after ``counter`` (profile 1 counts 0..14 and wraps: modulus 15)."""
    return (counter + 1) % modulus


def counter_delta(previous: int, current: int, modulus: int) -> int:
    """Frames sent from ``previous`` to ``current``: 1 in order, 0 repeated, n > 1 means n − 1 lost."""
    return (current - previous) % modulus
