"""Every use of pymunk's internals, each with a fallback on pymunk's public API.

The world's step is a few microseconds of Chipmunk and, through pymunk's public wrappers, a few
more of Python: ``pymunk.batch.get_space_bodies`` / ``set_space_bodies`` allocate a C struct and
resolve an enum on every call, and ``Space.step`` adds bookkeeping for changes made inside a step
(post-step callbacks, deferred adds) that the world never makes. This module builds those
structs once per space and calls Chipmunk's body iterator and ``cpSpaceStep`` directly, exactly
as pymunk's functions do, so the results are the same bits. It also cuts the reference from a
dropped space's collision handlers back to the space, so reference counting frees its C memory
at once instead of at the next full garbage collection.

Nothing else in herd_marl touches a private name of pymunk. Where pymunk's internals are not as
expected, or when the environment variable ``HERD_MARL_PYMUNK_PUBLIC`` is set to a non-empty
value other than ``0`` (CI runs the world's tests so), the public API is used instead: slower,
with the same trajectories.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import numpy as np
import pymunk
import pymunk.batch as pb
from numpy.typing import NDArray

__all__ = ["PUBLIC", "BodyIO", "release"]

PUBLIC = os.environ.get("HERD_MARL_PYMUNK_PUBLIC", "") not in ("", "0")
"""True when the environment asks for pymunk's public API only."""


def release(space: pymunk.Space) -> None:
    """Cut the link from ``space``'s collision handlers back to it (a pymunk
    ``CollisionHandler`` keeps its space, and the space keeps its handlers), so that reference
    counting frees the space as soon as its owner drops it; with the public API only, the
    garbage collector frees it later. The space must not be stepped again."""
    if PUBLIC:
        return
    handlers = getattr(space, "_handlers", None)
    if isinstance(handlers, dict):
        for handler in handlers.values():
            if hasattr(handler, "_space"):
                handler._space = None


def _prepared_iterator(
    space: pymunk.Space, fields: pb.BodyFields, buffer: pb.Buffer, kind: str
) -> tuple[Any, ...] | None:
    """``(cpSpaceEachBody, space handle, iterator, data, float array)`` of a batch get or set,
    or None where pymunk's internals differ (or :data:`PUBLIC`)."""
    if PUBLIC:
        return None
    try:
        from pymunk._chipmunk import ffi, lib

        name = (
            "pmSpaceBodySetIteratorFuncBatched"
            if kind == "set"
            else ("pmSpaceBodyGetIteratorFuncBatched")
        )
        data = ffi.new("pmBatchedData *")
        data.fields = fields.value
        data.floatArray = buffer._float_arr
        data.intArray = buffer._int_arr
        return (
            lib.cpSpaceEachBody,
            space._space,
            ffi.addressof(lib, name),
            data,
            buffer._float_arr,
        )
    except (ImportError, AttributeError, TypeError):  # pragma: no cover - other pymunk
        return None


def _direct_step() -> Callable[..., None] | None:
    """Chipmunk's ``cpSpaceStep(space, dt)``, or None (other pymunk, or :data:`PUBLIC`)."""
    if PUBLIC:
        return None
    try:
        from pymunk._chipmunk import lib

        return lib.cpSpaceStep
    except (ImportError, AttributeError):  # pragma: no cover - other pymunk
        return None


class BodyIO:
    """The per-step traffic of one space: write force records, step, read body records.

    Args:
        space: the space (its bodies fixed until the next BodyIO is made).
        set_buffer, get_buffer: the batch buffers of the writes and reads. pymunk never frees
            a Buffer's C arrays, so the caller keeps two for its whole life and passes them to
            every BodyIO it makes.
        forces: (records, 2) float64 forces in the batch API's body order; the space reads
            this memory at every substep, so the caller writes forces into it in place.
        fields: the body fields a read returns (record layout: ``pb.get_body_layout``).
        stride: floats per read record.
        direct_step: whether ``cpSpaceStep`` may be called directly: only without collision
            handlers, whose Python callbacks expect ``Space.step``'s locking.
    """

    def __init__(
        self,
        space: pymunk.Space,
        set_buffer: pb.Buffer,
        get_buffer: pb.Buffer,
        forces: NDArray[np.float64],
        fields: pb.BodyFields,
        stride: int,
        direct_step: bool,
    ) -> None:
        self.space = space
        self._fields = fields
        self._stride = stride
        self._set_buffer = set_buffer
        self._set_buffer.set_float_buf(forces)
        self._get_buffer = get_buffer
        self._set = _prepared_iterator(space, pb.BodyFields.FORCE, self._set_buffer, "set")
        self._get = _prepared_iterator(space, fields, self._get_buffer, "get")
        step = _direct_step() if direct_step else None
        self._step = step if self._set is not None else None
        self._view: NDArray[np.float64] | None = None

    @property
    def fast(self) -> bool:
        """Whether steps and reads call Chipmunk directly."""
        return self._step is not None and self._get is not None

    def step(self, substeps: int, dt: float) -> None:
        """``substeps`` steps of ``dt``, the forces written before each (Chipmunk clears them
        after every step)."""
        cp_step = self._step
        if cp_step is not None:
            each, raw, iterator, data, array = self._set  # type: ignore[misc]
            for _ in range(substeps):
                array.num = 0  # the set pops the force records from the beginning
                each(raw, iterator, data)
                cp_step(raw, dt)
            return
        for _ in range(substeps):
            if self._set is not None:
                each, raw, iterator, data, array = self._set
                array.num = 0
                each(raw, iterator, data)
            else:
                pb.set_space_bodies(self.space, pb.BodyFields.FORCE, self._set_buffer)
            self.space.step(dt)

    def read(self) -> NDArray[np.float64]:
        """(records, stride) body records in the batch API's order: a view of pymunk's buffer,
        valid until the next read."""
        get = self._get
        if get is None:
            self._get_buffer.clear()
            pb.get_space_bodies(self.space, self._fields, self._get_buffer)
            return np.frombuffer(self._get_buffer.float_buf(), dtype=np.float64).reshape(
                -1, self._stride
            )
        each, raw, iterator, data, floats = get
        floats.num = 0
        each(raw, iterator, data)
        view = self._view
        # pymunk refills the same memory while the record count fits in it, so one view
        # serves every read of as many bodies
        if view is None or view.size != floats.num:
            view = np.frombuffer(self._get_buffer.float_buf(), dtype=np.float64).reshape(
                -1, self._stride
            )
            self._view = view
        return view
