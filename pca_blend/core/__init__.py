"""The numpy-only core: BVH files, angles, timing, the PCA and the recipes. Never imports bpy."""
