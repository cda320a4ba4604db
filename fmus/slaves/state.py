"""FMU state (``fmi2GetFMUstate``/``fmi2SetFMUstate``/``fmi2SerializeFMUstate``) as bytes.

pythonfmu 0.7.0 keeps whatever ``_get_fmu_state`` returns as the opaque ``fmi2FMUstate`` and
hands it back to ``_set_fmu_state``; its serialization calls the class's ``_fmu_state_to_bytes``
and ``_fmu_state_from_bytes``. Here a state is an :class:`FmuState`: the pickled instance
attributes (everything but the declaration structure: the model objects, the controller's memory,
the parameters, flags, the failure) and a copy of the buffer
:attr:`fmus.slaves.base.IwmSlave.reals` (inputs, outputs, locals), pickled by :func:`dump_state`,
which keeps numpy views views of the same memory. Model objects that hold something pickle cannot
capture (OSQP's solver) define ``__getstate__`` and ``__setstate__`` themselves
(fmus/models/qp.py). States carry the FMU's package and variable signature; one from another FMU,
or bytes that are not a state, are refused (logged as an error, instance failed). Deserializing
unpickles: load only states this FMU serialized.
"""

from __future__ import annotations

import io
import pickle
from dataclasses import dataclass

import numpy as np

__all__ = ["FmuState", "dump_state", "load_state"]

_STATE_MAGIC = b"iwm-cosim FMU state 1\n"


class _ViewPickler(pickle.Pickler):
    """Pickles a numpy view as (its root array, offset, shape, strides), so that arrays sharing
    memory still share it after unpickling (a model keeps views of its state vector)."""

    def reducer_override(self, obj):
        if type(obj) is np.ndarray and isinstance(obj.base, np.ndarray):
            root = obj.base
            while isinstance(root.base, np.ndarray):
                root = root.base
            # root: the array the view rests on; its own base, if any, is no array (an unpickled
            # array may keep its data in the pickle's bytes), so a restored instance's views are
            # views in its next state too
            offset = obj.__array_interface__["data"][0] - root.__array_interface__["data"][0]
            return _rebuild_view, (root, offset, obj.shape, obj.strides, obj.dtype, obj.flags.writeable)
        if type(obj) is memoryview and isinstance(obj.obj, np.ndarray) and obj.nbytes == obj.obj.nbytes:
            # jit.view on the plain-Python path: a memoryview of a whole array
            return memoryview, (obj.obj,)
        return NotImplemented


def _rebuild_view(root, offset, shape, strides, dtype, writeable):
    out = np.ndarray(shape, dtype, buffer=root, offset=offset, strides=strides)
    out.flags.writeable = writeable
    return out


def dump_state(obj) -> bytes:
    """Pickle ``obj`` keeping numpy views (and whole-array memoryviews) aliased to their arrays."""
    buf = io.BytesIO()
    # protocol 4, not 5: from protocol 5 an unpickled array rests on a memoryview of a bytearray,
    # and a view rebuilt on it (np.ndarray(buffer=root)) does not have it as its base
    _ViewPickler(buf, protocol=4).dump(obj)
    return buf.getvalue()


def load_state(data: bytes):
    """The object :func:`dump_state` pickled."""
    return pickle.loads(data)


@dataclass(frozen=True)
class FmuState:
    """One saved FMU state: ``signature`` names the FMU (bundle package and variables), ``data``
    the pickled attributes and buffer; ``error`` says why a deserialized state is unusable."""

    signature: str
    data: bytes
    error: str | None = None

    def to_bytes(self) -> bytes:
        sig = self.signature.encode()
        return _STATE_MAGIC + len(sig).to_bytes(4, "little") + sig + self.data

    @classmethod
    def from_bytes(cls, raw: bytes) -> FmuState:
        """The state serialized by :meth:`to_bytes`; never raises (an unusable one has ``error``)."""
        raw = bytes(raw)
        head = len(_STATE_MAGIC)
        if not raw.startswith(_STATE_MAGIC) or len(raw) < head + 4:
            return cls("", b"", f"{len(raw)} bytes that are not a serialized iwm-cosim FMU state")
        n = int.from_bytes(raw[head : head + 4], "little")
        try:
            sig = raw[head + 4 : head + 4 + n].decode()
        except UnicodeDecodeError:
            return cls("", b"", "a serialized FMU state with a corrupt signature")
        return cls(sig, raw[head + 4 + n :])
