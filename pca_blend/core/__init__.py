"""The numpy-only core; it never imports bpy. One folder per family, lowest first:

- ``rotations``: Euler angles, continuity near gimbal lock, the heading split;
- ``motion``: the clip object, skeleton checks, forward kinematics, resampling;
- ``gait``: feet, contacts, gait cycles;
- ``align``: time alignment (resample, gait cycles, time warp);
- ``cleanup``: joint limits, smoothing, the foot lock;
- ``method``: the PCA, the recipes, the whole blend and its figures;
- ``io``: BVH files, the safe writer, the report and the SVG picture.

A module imports only its own family and the ones above it in this list (tests/test_layout.py).
"""
