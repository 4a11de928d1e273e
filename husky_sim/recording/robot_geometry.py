"""The robot as its MJCF draws it: visual geoms -> rerun archetypes in the base body's frame.

`robot_shapes` reads the geoms a MuJoCo viewer shows by default (groups 0-2; the Husky's
collision geoms are group 3) of the robot's bodies, posed relative to the root body at qpos0,
with their material or rgba colour. `shape_archetype` turns one into a rerun archetype. Wheels
are drawn fixed to the base: they spin about their axle, which leaves a tyre cylinder unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import rerun as rr

from husky_sim.sim.semantics import GeomSemantics

GEOM = mujoco.mjtGeom
SHOWN_GROUPS = 3  # mjvOption's default shows geom groups 0, 1 and 2
# MuJoCo takes a geom's material colour unless the geom sets an rgba of its own.
_DEFAULT_RGBA = np.array([0.5, 0.5, 0.5, 1.0], dtype=np.float32)
_KINDS = {
    GEOM.mjGEOM_BOX: "box",
    GEOM.mjGEOM_CYLINDER: "cylinder",
    GEOM.mjGEOM_CAPSULE: "capsule",
    GEOM.mjGEOM_ELLIPSOID: "ellipsoid",
    GEOM.mjGEOM_SPHERE: "sphere",
    GEOM.mjGEOM_MESH: "mesh",
}


@dataclass(frozen=True)
class GeomShape:
    """One visual geom of the robot, in the root body's frame (x forward, z up, m).

    size: MuJoCo's geom_size (box half sizes; cylinder/capsule radius and half length;
    ellipsoid semi-axes; sphere radius first). color: RGBA 0-255. vertices/faces: a mesh's
    triangles in the geom's own frame (None for primitives).
    """

    body: str
    name: str
    kind: str
    translation: np.ndarray  # (3,) m
    quaternion_xyzw: np.ndarray  # (4,) rotation geom -> root body
    size: np.ndarray  # (3,)
    color: tuple[int, int, int, int]
    vertices: np.ndarray | None = None  # (N, 3) m
    faces: np.ndarray | None = None  # (M, 3)

    @property
    def entity_path(self) -> str:
        """Path below the robot's entity: `<body>/<geom>`."""
        return f"{self.body}/{self.name}"

    @property
    def rotation(self) -> np.ndarray:
        """3x3 rotation geom -> root body."""
        matrix = np.zeros(9)
        x, y, z, w = self.quaternion_xyzw
        mujoco.mju_quat2Mat(matrix, np.array([w, x, y, z]))
        return matrix.reshape(3, 3)


def robot_shapes(model: mujoco.MjModel, semantics: GeomSemantics) -> list[GeomShape]:
    """The robot's shown geoms (primitives and meshes; planes and hfields skipped), posed in the
    frame of its root body with every joint at qpos0."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    shapes = []
    for geom_id in np.flatnonzero(semantics.is_robot):
        kind = _KINDS.get(int(model.geom_type[geom_id]))
        if kind is None or model.geom_group[geom_id] >= SHOWN_GROUPS:
            continue
        if model.geom_rgba[geom_id][3] == 0:
            continue  # invisible by its own rgba
        body_id = int(model.geom_bodyid[geom_id])
        root_id = int(model.body_rootid[body_id])
        root_rotation = data.xmat[root_id].reshape(3, 3)
        translation = root_rotation.T @ (data.geom_xpos[geom_id] - data.xpos[root_id])
        rotation = root_rotation.T @ data.geom_xmat[geom_id].reshape(3, 3)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, rotation.ravel())
        vertices = faces = None
        if kind == "mesh":
            mesh = model.geom_dataid[geom_id]
            vstart, vcount = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
            fstart, fcount = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
            vertices = model.mesh_vert[vstart : vstart + vcount].astype(float)
            faces = model.mesh_face[fstart : fstart + fcount].astype(np.int64)
        shapes.append(
            GeomShape(
                body=model.body(body_id).name or f"body_{body_id}",
                name=model.geom(geom_id).name or f"geom_{geom_id}",
                kind=kind,
                translation=translation,
                quaternion_xyzw=np.concatenate([quat[1:], quat[:1]]),
                size=model.geom_size[geom_id].copy(),
                color=geom_color(model, int(geom_id)),
                vertices=vertices,
                faces=faces,
            )
        )
    return shapes


def geom_color(model: mujoco.MjModel, geom_id: int) -> tuple[int, int, int, int]:
    """The RGBA (0-255) a MuJoCo renderer gives a geom: its material's colour unless the geom
    sets its own rgba."""
    rgba = model.geom_rgba[geom_id]
    material = model.geom_matid[geom_id]
    if material >= 0 and np.array_equal(rgba, _DEFAULT_RGBA):
        rgba = model.mat_rgba[material]
    red, green, blue, alpha = (int(round(255 * float(c))) for c in np.clip(rgba, 0.0, 1.0))
    return red, green, blue, alpha


def shape_archetype(shape: GeomShape) -> rr.AsComponents:
    """A solid rerun archetype for one shape, in the root body's frame."""
    center, quat, color = [shape.translation], [shape.quaternion_xyzw], [shape.color]
    size = shape.size
    if shape.kind == "box":
        return rr.Boxes3D(
            centers=center, half_sizes=[size], quaternions=quat, colors=color, fill_mode="solid"
        )
    if shape.kind == "cylinder":
        return rr.Cylinders3D(
            centers=center,
            radii=[size[0]],
            lengths=[2.0 * size[1]],
            quaternions=quat,
            colors=color,
            fill_mode="solid",
        )
    if shape.kind == "capsule":
        # rerun's capsule runs from its translation along local +z; MuJoCo's is centred
        start = shape.translation - shape.rotation[:, 2] * size[1]
        return rr.Capsules3D(
            translations=[start],
            radii=[size[0]],
            lengths=[2.0 * size[1]],
            quaternions=quat,
            colors=color,
            fill_mode="solid",
        )
    if shape.kind in ("ellipsoid", "sphere"):
        half = np.full(3, size[0]) if shape.kind == "sphere" else size
        return rr.Ellipsoids3D(
            centers=center, half_sizes=[half], quaternions=quat, colors=color, fill_mode="solid"
        )
    if shape.kind == "mesh":
        return rr.Mesh3D(
            vertex_positions=shape.vertices @ shape.rotation.T + shape.translation,
            triangle_indices=shape.faces,
            albedo_factor=[c / 255 for c in shape.color],
        )
    raise ValueError(f"no rerun archetype for geom kind {shape.kind!r}")
