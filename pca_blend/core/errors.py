"""The one exception type of pca_blend: a message a user can act on."""


class PcaBlendError(Exception):
    """Bad input or an impossible request.

    The message names the file, line, joint or channel at fault. The Blender layer turns it
    into an operator report, the batch command into one line on stderr and exit status 2.
    """
