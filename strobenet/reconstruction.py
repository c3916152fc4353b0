"""From a few photos to an animatable reconstruction (stages 1-3 at inference).

:func:`reconstruct` runs a trained :class:`strobenet.model.StrobeNet` on Q views (any
number, any order, each possibly in its own articulation) and returns a
:class:`Reconstruction`: the canonical mesh (NOCS frame), the part-labelled canonical point
cloud, the estimated joints, and two ways to re-pose it: rigid skinning of the canonical
mesh (``method="skinning"``) or network re-posing (``method="network"``: the canonical points
are moved to the new joint values and stage 2 runs again, as in the paper).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch
import trimesh

from datagen.frames import JointLabel
from strobenet.canonicalize import (
    Kinematics,
    apply_part_motions,
    joint_motions,
    part_motions,
    part_weights_from_ids,
    repose_votes,
)
from strobenet.data import prepare_views
from strobenet.mesh import occupancy_mesh, part_levels, repose_vertices, skin, split_parts


@dataclass
class Reconstruction:
    """One object reconstructed from Q views. Everything in the NOCS frame.

    mesh_canonical: the mesh at the canonical articulation (may be empty).
    points (N, 3) float32: canonical (NAOCS) points of every view's foreground; part_ids (N,)
    int64 (1 = base ...); point_views (N,) the view each point came from.
    joints: the joints at the canonical articulation (``datagen.frames.JointLabel``, value 0).
    view_values (Q, J): each view's estimated joint value relative to canonical (radians /
    NOCS units). vertex_parts (V,): the skinning of the canonical mesh.
    nocs (Q, 3, h, w), masks (Q, h, w) bool, part_maps (Q, h, w): stage-1 maps per view at the
    network's size; images (Q, 3, h, w): the network's inputs. category: the model's
    :class:`strobenet.config.CategorySpec`; unit_scale (J,): relative value per manifest unit.
    """

    mesh_canonical: trimesh.Trimesh
    points: np.ndarray
    part_ids: np.ndarray
    point_views: np.ndarray
    joints: list[JointLabel]
    view_values: np.ndarray
    vertex_parts: np.ndarray
    nocs: np.ndarray
    masks: np.ndarray
    part_maps: np.ndarray
    images: np.ndarray
    category: object = None
    unit_scale: np.ndarray | None = None
    _model: object = field(default=None, repr=False)
    _features: torch.Tensor | None = field(default=None, repr=False)

    @property
    def num_parts(self) -> int:
        return len(self.joints) + 1

    def view_values_in_units(self) -> np.ndarray:
        """(Q, J) each view's joint values in the category's convention and unit (e.g. the
        laptop lid's opening angle in degrees)."""
        canonical = np.array([j.canonical for j in self.category.joints])
        return canonical + self.view_values / np.asarray(self.unit_scale)

    def joint_values(self, values: Sequence[float] | Mapping[str, float]) -> list[float]:
        """``values`` as a list in joint order (a mapping may name a subset; others stay 0)."""
        names = [j.name for j in self.joints]
        if isinstance(values, Mapping):
            unknown = [k for k in values if k not in names]
            if unknown:
                raise ValueError(f"Unknown joint(s) {unknown}. Valid values are: {', '.join(names)}")
            return [float(values.get(n, 0.0)) for n in names]
        values = [float(v) for v in values]
        if len(values) != len(names):
            raise ValueError(f"expected {len(names)} joint values ({', '.join(names)}), got {len(values)}")
        return values

    def part_meshes(self, values: Sequence[float] | Mapping[str, float] | None = None) -> list[trimesh.Trimesh]:
        """One mesh per part (rigid skinning), at the canonical articulation or at ``values``."""
        mesh = self.mesh_canonical if values is None else self.repose(values)
        return split_parts(mesh, self.vertex_parts, self.num_parts)

    def repose(self, values: Sequence[float] | Mapping[str, float], method: str = "skinning",
               resolution: int | None = None) -> trimesh.Trimesh:
        """The object at joint ``values`` relative to canonical (radians / NOCS units), NOCS frame.

        method: ``skinning`` (the canonical mesh's vertices follow their parts; same topology,
        so ``vertex_parts`` still applies) or ``network`` (stage 2 on the re-posed points; a new
        mesh over the category's posed volume at ``resolution``).
        """
        values = self.joint_values(values)
        if method == "skinning":
            vertices = repose_vertices(self.mesh_canonical.vertices, self.vertex_parts, self.joints, values,
                                       self.num_parts)
            return trimesh.Trimesh(vertices, np.asarray(self.mesh_canonical.faces), process=False)
        if method != "network":
            raise ValueError(f"Unknown method {method!r}. Valid values are: network, skinning")
        model = self._model
        if model is None:
            raise ValueError("network re-posing needs the model (this reconstruction was loaded without it)")
        points = self.network_points(values)
        probabilities = model.occupancy_function(points, self._features, torch.from_numpy(self.point_views),
                                                  len(self.images))
        config = model.config
        return occupancy_mesh(lambda q: probabilities(torch.from_numpy(q)).numpy(), config.grid_box,
                              resolution or config.mesh_resolution, config.mesh_threshold,
                              surface_levels(config, points.numpy(), self.part_ids))

    def network_points(self, values: Sequence[float]) -> torch.Tensor:
        """The canonical points (N, 3) moved to ``values`` with the estimated joints (torch)."""
        model = self._model
        kin: Kinematics = model.kinematics
        canonical = _canonical_joints_tensor(self.joints)
        pivot, vote = repose_votes(kin, canonical, torch.tensor(values, dtype=torch.float32))
        motions = part_motions(kin, joint_motions(kin, pivot, vote))
        weights = part_weights_from_ids(torch.from_numpy(self.part_ids), kin.num_parts)
        return apply_part_motions(motions, torch.from_numpy(self.points), weights)


def surface_levels(config, points: np.ndarray, part_ids: np.ndarray):
    """The per-node levels :func:`strobenet.mesh.occupancy_mesh` takes for a model ``config`` with
    ``mesh_part_thresholds`` and the cloud ``points`` (N, 3) with ``part_ids`` (N,); None (one level,
    ``mesh_threshold``) without them."""
    if not config.mesh_part_thresholds:
        return None
    return part_levels(points, part_ids, config.mesh_part_thresholds)


def _canonical_joints_tensor(joints: Sequence[JointLabel]):
    from strobenet.canonicalize import CanonicalJoints

    pivot = torch.tensor(np.array([j.pivot for j in joints]).reshape(-1, 3), dtype=torch.float32)
    axis = torch.tensor(np.array([j.axis for j in joints]).reshape(-1, 3), dtype=torch.float32)
    return CanonicalJoints(pivot, axis, torch.zeros(1, len(joints)))


def _as_tensor(image) -> torch.Tensor:
    return torch.as_tensor(np.asarray(image), dtype=torch.float32)


@torch.no_grad()
def reconstruct(model, views: Sequence[Mapping], *, mesh_resolution: int | None = None) -> Reconstruction:
    """Reconstruct one object from ``views``: each a mapping with ``rgb`` (3, H, W) float in
    [0, 1] (any size; centre-cropped to the network's aspect and resized) and optionally
    ``mask`` (H, W) in {0, 1} (used instead of the predicted foreground)."""
    if len(views) == 0:
        raise ValueError("reconstruct needs at least one view")
    rgbs, masks = [], []
    for i, view in enumerate(views):
        if "rgb" not in view:
            raise ValueError(f"view {i}: expected a mapping with 'rgb' (3, H, W), got keys {sorted(view)}")
        rgb = _as_tensor(view["rgb"])
        if rgb.dim() != 3 or rgb.shape[0] != 3 or min(rgb.shape[1:]) < 1:
            raise ValueError(f"view {i}: expected rgb of shape (3, H, W), got {tuple(rgb.shape)}")
        rgbs.append(rgb)
        masks.append(None if view.get("mask") is None else _as_tensor(view["mask"]))
    model.eval()
    device = next(model.parameters()).device
    config = model.config
    rgb, mask = prepare_views(rgbs, config.image_size, masks)
    inference = model.infer(rgb.to(device), None if mask is None else mask.to(device))
    points, features = inference.points.cpu(), inference.point_features.cpu()
    part_ids = inference.point_parts.cpu().numpy().astype(np.int64)
    kin = model.kinematics
    joints = []
    for k, spec in enumerate(config.category.joints):
        joints.append(JointLabel(spec.name, spec.type, inference.joints.pivot[k].cpu().numpy().astype(np.float64),
                                 inference.joints.axis[k].cpu().numpy().astype(np.float64), 0.0, kin.parents[k],
                                 k + 2))
    if len(points):
        model_cpu = model.cpu() if device.type != "cpu" else model
        probabilities = model_cpu.occupancy_function(points, features, inference.point_views.cpu(), len(views))
        mesh = occupancy_mesh(lambda q: probabilities(torch.from_numpy(q)).numpy(), config.category.canonical_volume,
                              mesh_resolution or config.mesh_resolution, config.mesh_threshold,
                              surface_levels(config, points.numpy(), part_ids))
    else:
        mesh = trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), process=False)
    vertex_parts = skin(mesh.vertices, points.numpy(), part_ids) if len(points) else np.zeros(0, dtype=np.int64)
    out = inference.stage1
    return Reconstruction(
        mesh_canonical=mesh, points=points.numpy().astype(np.float32), part_ids=part_ids,
        point_views=inference.point_views.cpu().numpy(), joints=joints,
        view_values=inference.joints.values.cpu().numpy().astype(np.float64), vertex_parts=vertex_parts,
        nocs=out.nocs.cpu().numpy(), masks=inference.foreground.cpu().numpy(),
        part_maps=(out.part_logits.argmax(1)).cpu().numpy(), images=rgb.numpy(), category=config.category,
        unit_scale=model.unit_scale.cpu().numpy().astype(np.float64),
        _model=model if device.type == "cpu" else model.cpu(), _features=features)
