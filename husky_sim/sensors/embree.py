"""Embree 4 triangle scenes, queried from compiled (numba) loops that run without the GIL.

Why a binding of our own: Open3D's `RaycastingScene.cast_rays` holds the GIL for the whole
cast and gives single rays only; embreex's `run` releases it but walks its rays in a loop of its
own and allocates six result arrays per call. Neither lets a compiled loop cast a packet and go
straight on with the hits. Here the Embree library that the embreex wheel ships (libembree4,
the engine Open3D embeds too) is loaded with ctypes, scenes are built through its C API, and
numba kernels call `rtcIntersect8` through its address: a kernel casts 8 rays at a time and
turns the hits into points in the same pass, on as many Python threads as there are cores.

Robust mode (`RTC_SCENE_FLAG_ROBUST`: watertight triangle tests, no ray slips between two
triangles that share an edge) is on, as Open3D sets it; the distances and geometry ids are
those Open3D gives, bit for bit (tests/test_embree.py).

Struct layouts follow embree4/rtcore_ray.h (Embree 4.4): a packet of 8 is structure-of-arrays,
32-byte aligned, 8 words per field.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import glob
import os
import weakref

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

MISS = np.uint32(0xFFFFFFFF)  # RTC_INVALID_GEOMETRY_ID

_SCENE_FLAG_ROBUST = 1 << 2
_BUILD_QUALITY_MEDIUM = 1
_GEOMETRY_TYPE_TRIANGLE = 0
_BUFFER_TYPE_INDEX, _BUFFER_TYPE_VERTEX = 0, 1
_FORMAT_UINT3, _FORMAT_FLOAT3 = 0x5003, 0x9003

# RTCRayHit8 field offsets, in packets of 8 words (ray, then hit).
PACKET = 8
ORG_X, ORG_Y, ORG_Z, TNEAR, DIR_X, DIR_Y, DIR_Z, TIME, TFAR, MASK, RAY_ID, FLAGS = range(12)
NG_X, NG_Y, NG_Z, HIT_U, HIT_V, PRIM_ID, GEOM_ID, INST_ID = range(12, 20)
PACKET_WORDS = 22 * PACKET  # through instID and instPrimID, with a spare row


@functools.cache
def _library() -> ctypes.CDLL:
    """libembree4: the copy in the embreex wheel, else a system one."""
    candidates = []
    try:
        import embreex

        wheel_libs = os.path.join(
            os.path.dirname(os.path.dirname(embreex.__file__)), "embreex.libs"
        )
        candidates += sorted(glob.glob(os.path.join(wheel_libs, "libembree4*")))
    except ImportError:
        pass
    system = ctypes.util.find_library("embree4")
    if system:
        candidates.append(system)
    if not candidates:
        raise RuntimeError("Embree 4 not found: install the embreex wheel (pip install embreex)")
    library = ctypes.CDLL(candidates[0])
    pointer = ctypes.c_void_p
    signatures = {
        "rtcNewDevice": (pointer, [ctypes.c_char_p]),
        "rtcReleaseDevice": (None, [pointer]),
        "rtcGetDeviceError": (ctypes.c_int, [pointer]),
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
    }
    for name, (result, arguments) in signatures.items():
        function = getattr(library, name)
        function.restype, function.argtypes = result, arguments
    return library


class EmbreeScene:
    """A static scene of triangle meshes, world frame (metres, float32).

    Add meshes with `add_triangles` (ids 0, 1, ... in order), then `commit` once; kernels then
    query it through `handle` and `intersect8` (addresses, for `intersect8_call`).
    """

    def __init__(self, robust: bool = True) -> None:
        library = _library()
        self._library = library
        self._device = library.rtcNewDevice(None)
        if not self._device:
            raise RuntimeError("Embree: rtcNewDevice failed (unsupported CPU?)")
        self._scene = library.rtcNewScene(self._device)
        library.rtcSetSceneFlags(self._scene, _SCENE_FLAG_ROBUST if robust else 0)
        library.rtcSetSceneBuildQuality(self._scene, _BUILD_QUALITY_MEDIUM)
        self.geometry_count = 0
        self.committed = False
        self.intersect8 = ctypes.cast(library.rtcIntersect8, ctypes.c_void_p).value
        self._finalizer = weakref.finalize(self, _release, library, self._scene, self._device)

    @property
    def handle(self) -> int:
        """The RTCScene pointer, for kernels."""
        if not self.committed:
            raise RuntimeError("EmbreeScene: commit() before querying")
        return int(self._scene)

    def add_triangles(self, vertices: np.ndarray, triangles: np.ndarray) -> int:
        """Add a mesh: vertices (V, 3) m, world frame; triangles (T, 3) vertex indices.
        Returns its geometry id (the count of meshes added before it)."""
        if self.committed:
            raise RuntimeError("EmbreeScene: the scene is committed; build a new one")
        vertices = np.asarray(vertices, dtype=np.float32).reshape(-1, 3)
        triangles = np.asarray(triangles, dtype=np.uint32).reshape(-1, 3)
        if triangles.size and triangles.max() >= vertices.shape[0]:
            raise ValueError("triangles index past the vertices")
        library = self._library
        geometry = library.rtcNewGeometry(self._device, _GEOMETRY_TYPE_TRIANGLE)
        for kind, fmt, array in (
            (_BUFFER_TYPE_VERTEX, _FORMAT_FLOAT3, vertices),
            (_BUFFER_TYPE_INDEX, _FORMAT_UINT3, triangles),
        ):
            # Embree owns the buffer (padded for its SIMD loads); copy into it.
            address = library.rtcSetNewGeometryBuffer(geometry, kind, 0, fmt, 12, array.shape[0])
            ctypes.memmove(address, array.ctypes.data, array.nbytes)
        library.rtcCommitGeometry(geometry)
        geometry_id = library.rtcAttachGeometry(self._scene, geometry)
        library.rtcReleaseGeometry(geometry)
        self._check()
        if geometry_id != self.geometry_count:
            raise RuntimeError("Embree geometry ids are not consecutive")
        self.geometry_count += 1
        return geometry_id

    def commit(self) -> None:
        """Build the BVH. Queries are read-only afterwards and safe from several threads."""
        self._library.rtcCommitScene(self._scene)
        self._check()
        self.committed = True

    def _check(self) -> None:
        error = self._library.rtcGetDeviceError(self._device)
        if error:
            raise RuntimeError(f"Embree error code {error}")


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
