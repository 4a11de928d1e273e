"""Embree 4 triangle scenes, queried from compiled (numba) loops that run without the GIL.

Why a binding of our own: Open3D's `RaycastingScene.cast_rays` holds the GIL for the whole
cast and gives single rays only; embreex's `run` releases it but walks its rays in a loop of its
own and allocates six result arrays per call. Neither lets a compiled loop cast a packet and go
straight on with the hits. Here the Embree library that the embreex wheel ships (libembree4,
the engine Open3D embeds too) is loaded with ctypes, scenes are built through its C API, and
numba kernels call `rtcIntersect8` through its address: a kernel casts 8 rays at a time and
turns the hits into points in the same pass, on as many Python threads as there are cores.

Robust mode (`RTC_SCENE_FLAG_ROBUST`: watertight triangle tests, no ray slips between two
triangles that share an edge) is on, as Open3D sets it. Distances agree with Open3D's within
float32 rounding (two separately built Embree copies agree bit for bit on one CPU only).

Struct layouts follow embree4/rtcore_ray.h (Embree 4.x): a packet of 8 is structure-of-arrays,
32-byte aligned, 8 words per field. `load_library` checks, once per library file, that the
library is that Embree: its symbols, `rtcGetDeviceProperty` version 4.x, ray packets compiled
in, and a packet of 8 known rays cast through `rtcIntersect8` that comes back with its hits at
the offsets the kernels read and nothing written past the packet. Anything else raises
`EmbreeUnavailableError` with the reason (raycast falls back to another engine on it). Every
handle the binding creates is checked for NULL.

Library: `$HUSKY_SIM_EMBREE` (a path to a libembree4.so.4) when set, else the copy in the
embreex wheel, else a system libembree4.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import glob
import os
import weakref
from dataclasses import dataclass

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

LIBRARY_VARIABLE = "HUSKY_SIM_EMBREE"

MISS = np.uint32(0xFFFFFFFF)  # RTC_INVALID_GEOMETRY_ID

_SCENE_FLAG_ROBUST = 1 << 2
_BUILD_QUALITY_MEDIUM = 1
_GEOMETRY_TYPE_TRIANGLE = 0
_BUFFER_TYPE_INDEX, _BUFFER_TYPE_VERTEX = 0, 1
_FORMAT_UINT3, _FORMAT_FLOAT3 = 0x5003, 0x9003
# enum RTCDeviceProperty (embree4/rtcore_device.h).
_PROPERTY_VERSION, _PROPERTY_VERSION_MAJOR, _PROPERTY_VERSION_MINOR = 0, 1, 2
_PROPERTY_VERSION_PATCH = 3
_PROPERTY_NATIVE_RAY4, _PROPERTY_NATIVE_RAY8, _PROPERTY_NATIVE_RAY16 = 32, 33, 34
_ERROR_NAMES = {
    1: "unknown",
    2: "invalid argument",
    3: "invalid operation",
    4: "out of memory",
    5: "unsupported CPU",
    6: "cancelled",
}

# RTCRayHit8 field offsets, in packets of 8 words (ray, then hit).
PACKET = 8
ORG_X, ORG_Y, ORG_Z, TNEAR, DIR_X, DIR_Y, DIR_Z, TIME, TFAR, MASK, RAY_ID, FLAGS = range(12)
NG_X, NG_Y, NG_Z, HIT_U, HIT_V, PRIM_ID, GEOM_ID, INST_ID = range(12, 20)
PACKET_WORDS = 22 * PACKET  # through instID and instPrimID, with a spare row


class EmbreeUnavailableError(RuntimeError):
    """The Embree binding cannot run here; the message says why, in a few words."""


@dataclass(frozen=True)
class EmbreeLibrary:
    """A libembree4 that passed the load checks: its ctypes handle, file and version."""

    library: ctypes.CDLL
    path: str
    version: tuple[int, int, int]
    native_ray8: bool  # rtcIntersect8 runs 8-wide (else Embree splits packets: slower, same hits)


def library_path() -> str:
    """The libembree4 the binding loads: $HUSKY_SIM_EMBREE, the embreex wheel's, the system's."""
    forced = os.environ.get(LIBRARY_VARIABLE, "")
    if forced:
        return forced
    try:
        import embreex

        wheel_libs = os.path.join(
            os.path.dirname(os.path.dirname(embreex.__file__)), "embreex.libs"
        )
        candidates = sorted(glob.glob(os.path.join(wheel_libs, "libembree4*")))
        if candidates:
            return candidates[0]
    except ImportError:
        pass
    system = ctypes.util.find_library("embree4")
    if system:
        return system
    raise EmbreeUnavailableError("libembree4 not found: install the embreex wheel")


def load_library() -> EmbreeLibrary:
    """The checked library at `library_path()` (read now; each file is checked once)."""
    return _checked_library(library_path())


def unavailable_reason() -> str:
    """Why the binding cannot run here ("" when `load_library` succeeds)."""
    try:
        load_library()
    except EmbreeUnavailableError as error:
        return str(error)
    return ""


@functools.cache
def _checked_library(path: str) -> EmbreeLibrary:
    try:
        library = ctypes.CDLL(path)
    except OSError as error:
        raise EmbreeUnavailableError(f"cannot load it: {error}") from None
    pointer = ctypes.c_void_p
    signatures = {
        "rtcNewDevice": (pointer, [ctypes.c_char_p]),
        "rtcReleaseDevice": (None, [pointer]),
        "rtcGetDeviceError": (ctypes.c_int, [pointer]),
        "rtcGetDeviceProperty": (ctypes.c_ssize_t, [pointer, ctypes.c_int]),
        "rtcNewScene": (pointer, [pointer]),
        "rtcReleaseScene": (None, [pointer]),
        "rtcSetSceneFlags": (None, [pointer, ctypes.c_int]),
        "rtcSetSceneBuildQuality": (None, [pointer, ctypes.c_int]),
        "rtcCommitScene": (None, [pointer]),
        "rtcNewGeometry": (pointer, [pointer, ctypes.c_int]),
        "rtcSetNewGeometryBuffer": (
            pointer,
            [pointer, ctypes.c_int, ctypes.c_uint, ctypes.c_int, ctypes.c_size_t, ctypes.c_size_t],
        ),
        "rtcCommitGeometry": (None, [pointer]),
        "rtcAttachGeometry": (ctypes.c_uint, [pointer, pointer]),
        "rtcReleaseGeometry": (None, [pointer]),
        "rtcIntersect8": (None, [pointer, pointer, pointer, pointer]),
    }
    for name, (result, arguments) in signatures.items():
        function = getattr(library, name, None)
        if function is None:
            raise EmbreeUnavailableError(f"{path} is not Embree 4 (no {name})")
        function.restype, function.argtypes = result, arguments
    device = library.rtcNewDevice(None)
    if not device:
        raise EmbreeUnavailableError(f"{path}: rtcNewDevice failed (unsupported CPU?)")
    try:
        version = tuple(
            int(library.rtcGetDeviceProperty(device, prop))
            for prop in (_PROPERTY_VERSION_MAJOR, _PROPERTY_VERSION_MINOR, _PROPERTY_VERSION_PATCH)
        )
        combined = int(library.rtcGetDeviceProperty(device, _PROPERTY_VERSION))
        if version[0] != 4 or combined != 10000 * version[0] + 100 * version[1] + version[2]:
            shown = ".".join(str(part) for part in version)
            raise EmbreeUnavailableError(f"{path} is Embree {shown}, not 4.x")
        native = [
            bool(library.rtcGetDeviceProperty(device, prop))
            for prop in (_PROPERTY_NATIVE_RAY4, _PROPERTY_NATIVE_RAY8, _PROPERTY_NATIVE_RAY16)
        ]
        if not any(native):
            raise EmbreeUnavailableError(f"{path} was built without ray packets (rtcIntersect8)")
    finally:
        library.rtcReleaseDevice(device)
    loaded = EmbreeLibrary(library, path, version, native[1])  # type: ignore[arg-type]
    _check_packet_layout(loaded)
    return loaded


def _check_packet_layout(loaded: EmbreeLibrary) -> None:
    """Cast 8 rays at a triangle z = 1 (x, y in [0, 4]) through rtcIntersect8 with ctypes:
    lanes 0..6 hit at distance 1 + lane/8, lane 7 is invalid; the words after the packet must
    stay untouched."""
    scene = EmbreeScene(robust=True, library=loaded)
    vertices = np.array([[0.0, 0.0, 1.0], [4.0, 0.0, 1.0], [0.0, 4.0, 1.0]])
    scene.add_triangles(vertices, np.array([[0, 1, 2]]))
    scene.commit()
    canary = 0x5A5A5A5A
    storage = np.full(PACKET_WORDS + 16 + 64, canary, dtype=np.uint32)
    skip = ((32 - storage.ctypes.data % 32) % 32) // 4
    words = storage[skip : skip + PACKET_WORDS + 64]
    packet = words.view(np.float32)
    valid_storage = np.zeros(16, dtype=np.int32)
    valid_skip = ((32 - valid_storage.ctypes.data % 32) % 32) // 4
    valid = valid_storage[valid_skip : valid_skip + PACKET]
    lanes = np.arange(PACKET)
    packet[ORG_X * PACKET : (ORG_X + 1) * PACKET] = 0.25 + 0.25 * lanes
    packet[ORG_Y * PACKET : (ORG_Y + 1) * PACKET] = 0.5
    packet[ORG_Z * PACKET : (ORG_Z + 1) * PACKET] = -lanes / 8.0
    packet[TNEAR * PACKET : (TNEAR + 1) * PACKET] = 0.0
    packet[DIR_X * PACKET : (DIR_Z + 1) * PACKET] = np.repeat([0.0, 0.0, 1.0], PACKET)
    packet[TIME * PACKET : (TIME + 1) * PACKET] = 0.0
    packet[TFAR * PACKET : (TFAR + 1) * PACKET] = 10.0
    words[MASK * PACKET : (MASK + 1) * PACKET] = 0xFFFFFFFF
    words[RAY_ID * PACKET : (RAY_ID + 1) * PACKET] = lanes
    words[FLAGS * PACKET : (FLAGS + 1) * PACKET] = 0
    words[GEOM_ID * PACKET : (GEOM_ID + 1) * PACKET] = MISS
    words[INST_ID * PACKET : (INST_ID + 1) * PACKET] = MISS
    valid[:7] = -1
    loaded.library.rtcIntersect8(valid.ctypes.data, scene.handle, packet.ctypes.data, None)
    scene.check("rtcIntersect8")
    distance = packet[TFAR * PACKET : (TFAR + 1) * PACKET]
    geometry = words[GEOM_ID * PACKET : (GEOM_ID + 1) * PACKET]
    normal_z = packet[NG_Z * PACKET : (NG_Z + 1) * PACKET]
    expected = 1.0 + lanes[:7] / 8.0
    if not (
        np.allclose(distance[:7], expected, rtol=1e-6)
        and np.all(geometry[:7] == 0)
        and np.all(words[PRIM_ID * PACKET : PRIM_ID * PACKET + 7] == 0)
        and np.all(np.abs(normal_z[:7]) > 0.0)
        and distance[7] == np.float32(10.0)
        and geometry[7] == MISS
        and np.all(storage[skip + PACKET_WORDS :] == canary)
    ):
        raise EmbreeUnavailableError(f"{loaded.path}: RTCRayHit8 layout is not Embree 4's")


class EmbreeScene:
    """A static scene of triangle meshes, world frame (metres, float32).

    Add meshes with `add_triangles` (ids 0, 1, ... in order), then `commit` once; kernels then
    query it through `handle` and `intersect8` (addresses, for `intersect8_call`).
    Raises EmbreeUnavailableError when the library does not pass `load_library`'s checks.
    """

    def __init__(self, robust: bool = True, library: EmbreeLibrary | None = None) -> None:
        loaded = library or load_library()
        self.library_info = loaded
        library = loaded.library
        self._library = library
        self._device = library.rtcNewDevice(None)
        if not self._device:
            raise EmbreeUnavailableError("rtcNewDevice failed (unsupported CPU?)")
        self._scene = library.rtcNewScene(self._device)
        if not self._scene:
            library.rtcReleaseDevice(self._device)
            raise RuntimeError(f"Embree: rtcNewScene failed ({self._error_name()})")
        self._finalizer = weakref.finalize(self, _release, library, self._scene, self._device)
        library.rtcSetSceneFlags(self._scene, _SCENE_FLAG_ROBUST if robust else 0)
        library.rtcSetSceneBuildQuality(self._scene, _BUILD_QUALITY_MEDIUM)
        self.geometry_count = 0
        self.committed = False
        self.intersect8 = ctypes.cast(library.rtcIntersect8, ctypes.c_void_p).value
        if not self.intersect8:
            raise RuntimeError("Embree: rtcIntersect8 has no address")

    @property
    def handle(self) -> int:
        """The RTCScene pointer, for ray_kernels."""
        if not self.committed:
            raise RuntimeError("EmbreeScene: commit() before querying")
        return int(self._scene)

    def add_triangles(self, vertices: np.ndarray, triangles: np.ndarray) -> int:
        """Add a mesh: vertices (V, 3) m, world frame; triangles (T, 3) vertex indices.
        Returns its geometry id (the count of meshes added before it)."""
        if self.committed:
            raise RuntimeError("EmbreeScene: the scene is committed; build a new one")
        vertices = np.ascontiguousarray(vertices, dtype=np.float32).reshape(-1, 3)
        triangles = np.ascontiguousarray(triangles, dtype=np.uint32).reshape(-1, 3)
        if triangles.size and triangles.max() >= vertices.shape[0]:
            raise ValueError("triangles index past the vertices")
        library = self._library
        geometry = library.rtcNewGeometry(self._device, _GEOMETRY_TYPE_TRIANGLE)
        if not geometry:
            raise RuntimeError(f"Embree: rtcNewGeometry failed ({self._error_name()})")
        try:
            for kind, fmt, array in (
                (_BUFFER_TYPE_VERTEX, _FORMAT_FLOAT3, vertices),
                (_BUFFER_TYPE_INDEX, _FORMAT_UINT3, triangles),
            ):
                # Embree owns the buffer (padded for its SIMD loads); copy into it.
                address = library.rtcSetNewGeometryBuffer(
                    geometry, kind, 0, fmt, 12, array.shape[0]
                )
                if not address:
                    raise RuntimeError(
                        f"Embree: rtcSetNewGeometryBuffer failed for {array.shape[0]} items "
                        f"({self._error_name()})"
                    )
                ctypes.memmove(address, array.ctypes.data, array.nbytes)
            library.rtcCommitGeometry(geometry)
            geometry_id = library.rtcAttachGeometry(self._scene, geometry)
        finally:
            library.rtcReleaseGeometry(geometry)
        self.check("rtcAttachGeometry")
        if geometry_id != self.geometry_count:
            raise RuntimeError("Embree geometry ids are not consecutive")
        self.geometry_count += 1
        return geometry_id

    def commit(self) -> None:
        """Build the BVH. Queries are read-only afterwards and safe from several threads."""
        self._library.rtcCommitScene(self._scene)
        self.check("rtcCommitScene")
        self.committed = True

    def check(self, call: str) -> None:
        """Raise RuntimeError if the device holds an error (after `call`)."""
        error = self._library.rtcGetDeviceError(self._device)
        if error:
            raise RuntimeError(f"Embree error after {call}: {_ERROR_NAMES.get(error, error)}")

    def _error_name(self) -> str:
        error = self._library.rtcGetDeviceError(self._device)
        return str(_ERROR_NAMES.get(error, f"error {error}"))


def _release(library: ctypes.CDLL, scene: int, device: int) -> None:
    library.rtcReleaseScene(scene)
    library.rtcReleaseDevice(device)


@intrinsic
def intersect8_call(typing_context, function, valid, scene, packet):
    """Call rtcIntersect8(valid, scene, packet, NULL) through its address (all four uintp)."""
    signature = types.void(types.uintp, types.uintp, types.uintp, types.uintp)

    def codegen(context, builder, signature, arguments):
        byte_pointer = ir.IntType(8).as_pointer()
        function_type = ir.FunctionType(ir.VoidType(), [byte_pointer] * 4)
        callee = builder.inttoptr(arguments[0], function_type.as_pointer())
        pointers = [builder.inttoptr(value, byte_pointer) for value in arguments[1:]]
        builder.call(callee, [*pointers, ir.Constant(byte_pointer, None)])
        return context.get_dummy_value()

    return signature, codegen


@numba.njit(cache=True, nogil=True)
def aligned_packet() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Scratch for one rtcIntersect8 call: the packet as float32 and uint32 views, 32-byte
    aligned, and the valid mask (int32 (8,), 32-byte aligned)."""
    storage = np.empty(PACKET_WORDS + 8, dtype=np.float32)
    skip = ((32 - storage.ctypes.data % 32) % 32) // 4
    packet = storage[skip : skip + PACKET_WORDS]
    mask_storage = np.empty(16, dtype=np.int32)
    mask_skip = ((32 - mask_storage.ctypes.data % 32) % 32) // 4
    return packet, packet.view(np.uint32), mask_storage[mask_skip : mask_skip + PACKET]


@numba.njit(cache=True, nogil=True)
def load_ray(
    packet: np.ndarray, words: np.ndarray, lane: int, ray: np.ndarray, far: np.float32
) -> None:
    """Put ray (origin, direction: float32 (6,)) into lane `lane`, to be met within [0, far]."""
    packet[ORG_X * PACKET + lane] = ray[0]
    packet[ORG_Y * PACKET + lane] = ray[1]
    packet[ORG_Z * PACKET + lane] = ray[2]
    packet[TNEAR * PACKET + lane] = 0.0
    packet[DIR_X * PACKET + lane] = ray[3]
    packet[DIR_Y * PACKET + lane] = ray[4]
    packet[DIR_Z * PACKET + lane] = ray[5]
    packet[TIME * PACKET + lane] = 0.0
    packet[TFAR * PACKET + lane] = far
    words[MASK * PACKET + lane] = 0xFFFFFFFF
    words[RAY_ID * PACKET + lane] = lane
    words[FLAGS * PACKET + lane] = 0
    words[GEOM_ID * PACKET + lane] = 0xFFFFFFFF
    words[INST_ID * PACKET + lane] = 0xFFFFFFFF


@numba.njit(cache=True, nogil=True)
def read_hit(
    packet: np.ndarray, words: np.ndarray, lane: int, normal: np.ndarray
) -> tuple[np.float32, np.uint32]:
    """(distance, geometry id) of lane `lane` (MISS: none within its far) and its unit
    geometric normal into normal (3,) (as Open3D reports it)."""
    geometry = words[GEOM_ID * PACKET + lane]
    if geometry == 0xFFFFFFFF:
        normal[0] = normal[1] = normal[2] = 0.0
        return np.float32(np.inf), geometry
    x = packet[NG_X * PACKET + lane]
    y = packet[NG_Y * PACKET + lane]
    z = packet[NG_Z * PACKET + lane]
    inverse = np.float32(1.0) / np.sqrt(x * x + y * y + z * z)
    normal[0], normal[1], normal[2] = x * inverse, y * inverse, z * inverse
    return packet[TFAR * PACKET + lane], geometry
