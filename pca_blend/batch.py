"""The batch command inside Blender: `blender -b --python pca_blend/batch.py -- A.bvh B.bvh -o OUT.bvh`.

Blender runs this file as a script, outside any package, and passes the command's own
arguments after `--`; so it puts the checkout on sys.path and hands over to `pca_blend.cli`.
"""

import os
import sys

if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    from pca_blend.threads import one_blas_thread

    one_blas_thread()  # before numpy loads (threads.py says why)
    from pca_blend.core.io import interrupts

    interrupts.install()  # before numpy loads: a Ctrl-C even then ends with one line
    from pca_blend.cli import main, script_arguments

    sys.exit(main(script_arguments(sys.argv)))
