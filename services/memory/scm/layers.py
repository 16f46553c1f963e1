"""The SCM as arrays for the offline reasoner (``shared.schemas.ScmLayers``)."""

from __future__ import annotations

import base64
from collections.abc import Sequence

import numpy as np

from services.memory.hsg.nodes import ObjectNode
from services.memory.scm.state import CognitiveMap
from shared.geometry import Point2D
from shared.schemas.decision import ObjectSummary, ScmLayers
from shared.schemas.priors import BoundsModel


def object_summary(node: ObjectNode) -> ObjectSummary:
    return ObjectSummary.model_validate(
        {
            "id": node.id,
            "class": node.object_class,
            "color": node.color,
            "position": Point2D(*node.centroid),
            "confidence": min(max(node.confidence, 0.0), 1.0),
            "sightings": node.sightings,
        }
    )


def scm_layers(cmap: CognitiveMap, objects: Sequence[ObjectNode], cell_m: float) -> ScmLayers:
    """Explored grid (np.packbits of a row-major bool grid, row 0 = north edge) and the object layer."""
    grid = cmap.explored_grid(cell_m)
    height, width = grid.shape
    packed = np.packbits(grid.ravel())
    return ScmLayers(
        bounds=BoundsModel.of(cmap.bounds),
        cell_m=cell_m,
        width=width,
        height=height,
        explored_b64=base64.b64encode(packed.tobytes()).decode("ascii"),
        objects=[object_summary(o) for o in objects],
    )


def unpack_explored(layers: ScmLayers) -> np.ndarray:
    """Inverse of the packing: the (height, width) bool grid."""
    bits = np.unpackbits(np.frombuffer(base64.b64decode(layers.explored_b64), dtype=np.uint8))
    return bits[: layers.width * layers.height].reshape(layers.height, layers.width).astype(bool)
