"""The experiments and sweeps that ship with lfbd's core (the planning task).

This folder is the data package ``lfbd.experiments`` of the wheel:
``<group>/<name>.yaml`` is the experiment ``<group>-<name>`` (``lfbd run
planning-multimodal``) and ``ablations/<name>.yaml`` the sweep ``<name>`` (``lfbd ablate
encodings``). Plugins ship theirs the same way, through the ``lfbd.experiments``
entry-point group (see ``lfbd.config._catalog``).
"""
