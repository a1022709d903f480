"""Flight-software targets: one module per framework (``NAME``, ``DESCRIPTION``, ``files``)."""
