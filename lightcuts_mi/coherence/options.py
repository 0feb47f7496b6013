"""The options of the coherence modes and their XML parameters: what the integrator's
schema and the command line read without loading the strategies (no Dr.Jit here)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..props import Param, Schema


@dataclass
class SpatialOptions:
    grid_k: int = 0               #: 0: derived from the covered pixels
    grid_density: float = 8.0     #: pixels per cell edge in the default k
    normal_cone_deg: float = 30.0
    adjust_visibility: bool = False  #: slower on every scene tried (docs/results.md)
    adjust_geometry: bool = False
    common_cut_relax: float = 1.0  #: threshold multiplier of the common-cut search
    coarsen: bool = False          #: slower on the loop engine: merged pairs refined again

    #: XML name -> field
    FIELDS = {"grid_k": "grid_k", "grid_density": "grid_density",
              "normal_cone_deg": "normal_cone_deg", "adjust_visibility": "adjust_visibility",
              "adjust_geometry": "adjust_geometry", "common_cut_relax": "common_cut_relax",
              "coarsen_start_cuts": "coarsen"}

    @classmethod
    def from_values(cls, values: dict) -> "SpatialOptions":
        """The options of an integrator's parameter values (:data:`PARAMS`), validated."""
        out = cls(**{f: values[name] for name, f in cls.FIELDS.items()})
        out.validate()
        return out

    def validate(self) -> None:
        if self.grid_k < 0:
            raise ValueError(f"parameter 'grid_k' must be >= 0 (got {self.grid_k})")
        if not self.grid_density > 0:
            raise ValueError(f"parameter 'grid_density' must be > 0 (got {self.grid_density})")
        if not self.common_cut_relax >= 1.0:
            raise ValueError("parameter 'common_cut_relax' must be >= 1 "
                             f"(got {self.common_cut_relax})")
        if not 0 < self.normal_cone_deg <= 180:
            raise ValueError("parameter 'normal_cone_deg' must be in (0, 180] "
                             f"(got {self.normal_cone_deg})")


_SO = SpatialOptions()   # (its defaults)
#: the XML parameters of coherence "spatial"
SPATIAL_PARAMS = Schema(
    Param("grid_k", int, _SO.grid_k, "spatial: cells along the longest side of the shading "
          "points' box; 0: ``ceil(sqrt(n) / grid_density)`` with n the pixels covered by the "
          "scene, and cells no larger than the footprint of ``4 * grid_density`` pixels"),
    Param("grid_density", float, _SO.grid_density, "spatial: pixels per cell edge in the "
          "default ``grid_k``"),
    Param("normal_cone_deg", float, _SO.normal_cone_deg, "spatial: largest angle between a "
          "member's normal and its representative's"),
    Param("adjust_visibility", bool, _SO.adjust_visibility, "spatial: a light seen by the "
          "cluster's farthest member counts as visible for the representative's common cut"),
    Param("adjust_geometry", bool, _SO.adjust_geometry, "spatial: the common cut's G_up "
          "distance term from the cell's farthest corner"),
    Param("common_cut_relax", float, _SO.common_cut_relax, "spatial: the common cut is "
          "searched with ``common_cut_relax * error_threshold``"),
    Param("coarsen_start_cuts", bool, _SO.coarsen, "spatial: before tracing any ray, a "
          "member replaces two sibling nodes of its start cut by their parent where the "
          "parent's bound at the member meets the threshold (of the representative's total); "
          "fewer rays, but most merged pairs are refined again and a packet's lanes load out "
          "of step: slower on the loop engine"),
)


@dataclass
class ImageCoherenceOptions:
    block_size: int = 8       #: largest block edge (pixels)
    min_block: int = 2        #: smallest block edge; block_size = min_block * 2^k
    normal_deg: float = 30.0  #: reconstruction: largest angle between corner normals

    @classmethod
    def from_values(cls, values: dict) -> "ImageCoherenceOptions":
        """The options of an integrator's parameter values (:data:`PARAMS`), validated."""
        out = cls(**{f: values[f] for f in ("block_size", "min_block", "normal_deg")})
        out.validate()
        return out

    def validate(self) -> None:
        if not isinstance(self.block_size, (int, np.integer)) or self.block_size < 1:
            raise ValueError(f"parameter 'block_size' must be an int >= 1 (got {self.block_size!r})")
        if not isinstance(self.min_block, (int, np.integer)) or self.min_block < 1:
            raise ValueError(f"parameter 'min_block' must be an int >= 1 (got {self.min_block!r})")
        r = self.block_size // self.min_block
        if self.block_size % self.min_block or r & (r - 1):
            raise ValueError(f"parameter 'block_size' ({self.block_size}) must be 'min_block' "
                             f"({self.min_block}) times a power of two")
        if not 0 < self.normal_deg <= 180:
            raise ValueError(f"parameter 'normal_deg' must be in (0, 180] (got {self.normal_deg})")

    def sizes(self) -> list:
        out, s = [], self.block_size
        while s >= self.min_block:
            out.append(s)
            s //= 2
        return out


_IO = ImageCoherenceOptions()   # (its defaults)
#: the XML parameters of the image-block modes ("sharing", "reconstruction")
IMAGE_PARAMS = Schema(
    Param("block_size", int, _IO.block_size, "reconstruction, sharing: largest image block "
          "edge (pixels); ``min_block`` times a power of two"),
    Param("min_block", int, _IO.min_block, "reconstruction, sharing: smallest block edge of "
          "the quadtree subdivision"),
    Param("normal_deg", float, _IO.normal_deg, "reconstruction: largest angle between a "
          "block's corner normals"),
)
