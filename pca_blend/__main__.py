"""`python -m pca_blend A.bvh B.bvh -o OUT.bvh ...`: the batch command under the bpy module."""

import sys

from .cli import main, script_arguments

sys.exit(main(script_arguments(sys.argv)))
