"""Publishing output folders whole or not at all: the lock, the ownership marker, staging and
swap with recovery, the provenance of generated files, and the named checkpoints tests kill at.

Used by ``derive`` and by the runtime's ``simulate`` and campaigns alike.
"""
