"""pca_blend: PCA-based motion blending of two BVH clips (Jung & Lee), for Blender.

`pca_blend.core` is numpy only; `pca_blend.blender` is the Blender layer. This file imports
neither bpy nor the Blender layer, so the core can be used anywhere.
"""

__version__ = "0.1.0"
