"""The DMC-4030's full data record (190 bytes, every block and three axes), packed compiled.

Why compiled: ``DR 2`` sends 512 records a stand second, and a struct call fed from Python
lists was most of what the servo loop cost once the servo itself was compiled. The layout is
the driver's codec (:func:`drivers.galil.record.record_dtype`), the one definition of the
wire format: this module only reads its field offsets.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from drivers.galil import record as record_layout
from drivers.galil.record import record_dtype
from drivers.numba_cache import depends_on

depends_on(__file__, record_layout)

#: Header byte 0 of a record with the general, S and T blocks; the A, B and C axes.
FULL_HEADER, FULL_AXES = 0x87, 0x07
FULL = record_dtype(FULL_HEADER, FULL_AXES)
SIZE = FULL.itemsize
_AXIS = FULL.fields["A"][0]
#: Offsets of the fields the servo fills in an axis block, in
#: :data:`~.servo.RECORD_FIELDS` order, then the analog input and the user variable.
_AXIS_FIELDS = ("status", "switches", "stop_code", "reference_position", "motor_position",
                "position_error", "aux_position", "velocity_x64", "torque_code",
                "analog_code", "user_variable")
AXIS_OFFSETS = np.array([[FULL.fields[a][1] + _AXIS.fields[f][1] for f in _AXIS_FIELDS]
                         for a in "ABC"], dtype=np.int64)
AXIS_WIDTHS = np.array([_AXIS.fields[f][0].itemsize for f in _AXIS_FIELDS], dtype=np.int64)
SAMPLE_OFFSET = FULL.fields["sample_number"][1]


def template(inputs: int, outputs: int, handle_status: tuple[int, ...], error_code: int,
             thread_status: int) -> np.ndarray:
    """One record's bytes with everything that holds for a whole batch of samples."""
    rec = np.zeros(1, FULL)
    rec["byte0"], rec["mask"], rec["size"] = FULL_HEADER, FULL_AXES, SIZE
    rec["inputs"][0, 0] = inputs & 0xFF
    rec["outputs"][0, 0] = outputs & 0xFF
    rec["handle_status"][0] = handle_status
    rec["error_code"] = error_code & 0xFF
    rec["thread_status"] = thread_status & 0xFF
    return rec.view(np.uint8)


@njit(cache=True)
def _put(buf, offset: int, value: int, width: int) -> None:
    for b in range(width):  # little-endian, two's complement
        buf[offset + b] = (value >> (8 * b)) & 0xFF


@njit(cache=True)
def pack(base, numbers, rows, analog, user, offsets, widths, out) -> None:
    """Records ``out[r]`` from the batch's ``base`` bytes.

    Sample ``numbers[r]``, each axis's servo fields ``rows[r, k]``, analog input ``analog[r, k]``
    (volts, AQ2: ±10 V in 16 bits) and user variable ``user[k]``.
    """
    n_fields = rows.shape[2]
    for r in range(numbers.size):
        buf = out[r]
        buf[:] = base
        _put(buf, SAMPLE_OFFSET, numbers[r] & 0xFFFF, 2)
        for k in range(rows.shape[1]):
            for f in range(n_fields):
                _put(buf, offsets[k, f], rows[r, k, f], widths[f])
            code = max(-32768.0, min(32767.0, np.rint(analog[r, k] * 3276.8)))
            _put(buf, offsets[k, n_fields], np.int64(code), widths[n_fields])
            _put(buf, offsets[k, n_fields + 1], user[k], widths[n_fields + 1])
