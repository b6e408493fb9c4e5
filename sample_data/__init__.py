"""The bundled sample scans, installed as ``glasscore.sample_data`` (see
:func:`glasscore.sample_path`); each folder holds ``<name>.laz``, its
``<name>.scanner.txt`` and, in the repository, its hand-cut truth."""
